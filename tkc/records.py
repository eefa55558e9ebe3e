"""Typed records of a run folder and an eval job, and the one vocabulary of kinds and statuses.

Files (docs/conventions.md, "Run folder")::

    iterations.jsonl   one IterationRecord per line       {"format": "tkc-iteration", "version": 1, ...}
    summary.json       a RunSummary (tkc run)             {"format": "tkc-run", "version": 1, ...}
                       or an EvalSummary (tkc eval)       {"format": "tkc-eval", "version": 1, "kind": "eval", ...}
    predictions.csv    one TrialRecord per row (tkc eval)

Each record has one ``to_json()`` (the JSON object written, with the same keys as before the
types existed plus ``format`` and ``version``) and one ``from_json(obj)`` that checks every
known key's type and raises :class:`RecordError` naming the key of a damaged value. Files written
before ``format``/``version`` existed read as version 0. Keys a record does not know (a newer
tkc's, a plugin's) are kept in ``extra`` and written back unchanged, so a field is added by
adding an optional dataclass field (default ``None``) with its check.

The vocabulary (one word, one meaning):

* :class:`Kind` -- what an estimate is: ``full``, ``partial``, ``ambiguous``, ``refused``;
* :class:`Outcome` -- the loop's decision on an iteration: ``converged``, ``shift``,
  ``ambiguous``, ``refused`` (unconfident), ``bound`` (a safety bound refused the step); its
  :attr:`~Outcome.action` is the record's ``action`` (``stop``, ``shift``, ``ambiguous``,
  ``refused``) and its :attr:`~Outcome.status` the run's status when it ends the run;
* :class:`Status` -- how a run or an eval job ended.
"""
from __future__ import annotations

import json
import math
import numbers
import sys
from dataclasses import MISSING, dataclass, field, fields
from enum import Enum
from pathlib import Path
from typing import Any, Callable, ClassVar, Iterator, Mapping, TypeVar

if sys.version_info >= (3, 11):
    from enum import StrEnum
else:  # pragma: no cover - Python 3.10
    class StrEnum(str, Enum):
        def __str__(self) -> str:
            return str(self.value)

VERSION = 1  #: the format version every record is written with


class Kind(StrEnum):
    """What an estimate is (``Estimate.kind``, the record's ``kind``)."""

    FULL = "full"            # verified, unambiguous: may converge
    PARTIAL = "partial"      # a damped step that never counts as convergence
    AMBIGUOUS = "ambiguous"  # the contact does not determine the pose; only the constrained part moves
    REFUSED = "refused"      # unverified: nothing moves


class Action(StrEnum):
    """What the loop did with an iteration (the record's ``action``)."""

    SHIFT = "shift"
    STOP = "stop"
    AMBIGUOUS = "ambiguous"
    REFUSED = "refused"


class Status(StrEnum):
    """How a run (``tkc run``) or an eval job (``tkc eval``) ended (the summary's ``status``)."""

    CONVERGED = "converged"
    MAX_ITERS = "max_iters"
    REFUSED = "refused"
    AMBIGUOUS = "ambiguous"
    ERROR = "error"
    INTERRUPTED = "interrupted"
    KILLED = "killed"      # records but no summary.json (read only, never written)
    RUNNING = "running"    # the same while its process still holds the folder's lock
    OK = "ok"              # an eval job that finished


class Outcome(StrEnum):
    """The loop's decision on one iteration (:class:`tkc.events.Iteration`)."""

    CONVERGED = "converged"
    SHIFT = "shift"
    AMBIGUOUS = "ambiguous"
    REFUSED = "refused"
    BOUND = "bound"

    @property
    def action(self) -> Action:
        """The record's ``action`` for this outcome."""
        return {Outcome.CONVERGED: Action.STOP, Outcome.SHIFT: Action.SHIFT, Outcome.AMBIGUOUS: Action.AMBIGUOUS,
                Outcome.REFUSED: Action.REFUSED, Outcome.BOUND: Action.REFUSED}[self]

    @property
    def status(self) -> Status | None:
        """The run's status when this outcome ends the run (None: the run goes on)."""
        return {Outcome.CONVERGED: Status.CONVERGED, Outcome.AMBIGUOUS: Status.AMBIGUOUS,
                Outcome.REFUSED: Status.REFUSED, Outcome.BOUND: Status.REFUSED}.get(self)


#: the statuses of a job that failed (wrong config, input, hardware, a bug; or killed)
FAILED = (Status.ERROR, Status.KILLED)


class RecordError(ValueError):
    """A damaged record: ``str(e)`` names the key and the value."""


# ---- checks of one JSON value (each returns the value or raises RecordError) -------------------------

def _is_bool(v: Any) -> bool:
    return isinstance(v, bool) or (type(v).__module__ == "numpy" and type(v).__name__ in ("bool_", "bool"))


def _number(v: Any, key: str) -> float | int | None:
    """A number (numpy's scalars too, as the writer's JSON accepts them), or None."""
    if v is None or (isinstance(v, numbers.Real) and not _is_bool(v)):
        return v
    raise RecordError(f"{key} must be a number, got {v!r}")


def _integer(v: Any, key: str) -> int | None:
    if v is None or (isinstance(v, numbers.Integral) and not _is_bool(v)):
        return v
    if isinstance(v, float) and v.is_integer():
        return int(v)
    raise RecordError(f"{key} must be an integer, got {v!r}")


def _text(v: Any, key: str) -> str | None:
    if v is None or isinstance(v, str):
        return v
    raise RecordError(f"{key} must be a string, got {v!r}")


def _flag(v: Any, key: str) -> bool | None:
    if v is None or _is_bool(v):
        return v
    raise RecordError(f"{key} must be true or false, got {v!r}")


def _object(v: Any, key: str) -> dict[str, Any] | None:
    if v is None or isinstance(v, dict):
        return v
    raise RecordError(f"{key} must be an object, got {v!r}")


def _pose(v: Any, key: str) -> dict[str, Any] | None:
    """``{"x_mm": .., "z_mm": .., "theta_deg": ..}`` (numbers or null; a subset allowed)."""
    v = _object(v, key)
    if v is not None:
        for k, x in v.items():
            _number(x, f"{key}.{k}")
    return v


def _numbers(v: Any, key: str) -> list[Any] | None:
    if v is None:
        return v
    if not isinstance(v, list):
        raise RecordError(f"{key} must be a list of numbers, got {v!r}")
    for i, x in enumerate(v):
        _number(x, f"{key}[{i}]")
    return v


def _points(v: Any, key: str) -> list[Any] | None:
    """``[[u, v], ...]`` pixels."""
    if v is None:
        return v
    if not isinstance(v, list):
        raise RecordError(f"{key} must be a list of [u, v] points, got {v!r}")
    for i, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 2:
            raise RecordError(f"{key}[{i}] must be a [u, v] point, got {p!r}")
        _numbers(p, f"{key}[{i}]")
    return v


def _flags(v: Any, key: str) -> list[bool] | None:
    if v is None:
        return v
    if not isinstance(v, list) or not all(isinstance(x, bool) for x in v):
        raise RecordError(f"{key} must be a list of true/false, got {v!r}")
    return v


def _texts(v: Any, key: str) -> list[str] | None:
    if v is None:
        return v
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise RecordError(f"{key} must be a list of strings, got {v!r}")
    return v


def _number_map(v: Any, key: str) -> dict[str, Any] | None:
    v = _object(v, key)
    for k, x in (v or {}).items():
        _number(x, f"{key}.{k}")
    return v


def _scalar_map(v: Any, key: str) -> dict[str, Any] | None:
    """``{"task": "gear", ...}``: each value a string, number, true/false or null."""
    v = _object(v, key)
    for k, x in (v or {}).items():
        if isinstance(x, (dict, list)):
            raise RecordError(f"{key}.{k} must be a string, got {x!r}")
    return v


def _enum(cls: type[StrEnum]) -> Callable[[Any, str], Any]:
    def check(v: Any, key: str) -> Any:
        if v is None:
            return v
        try:
            return cls(v)
        except (ValueError, TypeError):
            allowed = ", ".join(m.value for m in cls)
            raise RecordError(f"{key} must be one of {allowed}, got {v!r}") from None
    return check


def _f(check: Callable[[Any, str], Any], default: Any = None, *, omit_none: bool = True, factory: Any = None) -> Any:
    """A record field: its check, and whether a None value is left out of the JSON (``omit_none``)
    or written as null."""
    meta = {"check": check, "omit_none": omit_none}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


R = TypeVar("R", bound="Record")


@dataclass
class Record:
    """Base of the typed records: :meth:`to_json` / :meth:`from_json` over the dataclass fields."""

    FORMAT: ClassVar[str] = ""
    extra: dict[str, Any] = field(default_factory=dict, repr=False, compare=True, kw_only=True)

    def to_json(self) -> dict[str, Any]:
        """The JSON object written: ``format``, ``version``, every set field, then ``extra``."""
        out: dict[str, Any] = {"format": self.FORMAT, "version": VERSION}
        for f in fields(self):
            if f.name == "extra":
                continue
            v = getattr(self, f.name)
            if v is None and f.metadata.get("omit_none", True):
                continue
            out[f.name] = v.value if isinstance(v, Enum) else v
        for k, v in self.extra.items():
            out.setdefault(k, v)
        return out

    @classmethod
    def from_json(cls: type[R], obj: Any) -> R:
        """The record of the JSON object ``obj``; raises :class:`RecordError` naming a damaged key."""
        if not isinstance(obj, dict):
            raise RecordError(f"a JSON {type(obj).__name__} {_short(obj)}, not an object")
        fmt, version = obj.get("format"), obj.get("version", 0)
        if fmt is not None and fmt != cls.FORMAT:
            raise RecordError(f"format must be {cls.FORMAT!r}, got {fmt!r}")
        if not isinstance(version, int) or isinstance(version, bool) or version < 0:
            raise RecordError(f"version must be an integer >= 0, got {version!r}")
        if version > VERSION:
            raise RecordError(f"it was written by a newer tkc (version {version}; this one reads up to {VERSION}); "
                              f"upgrade tkc")
        kwargs: dict[str, Any] = {}
        known = set()
        for f in fields(cls):
            if f.name == "extra":
                continue
            known.add(f.name)
            if f.name in obj:
                kwargs[f.name] = f.metadata["check"](obj[f.name], f.name)
            elif f.default is MISSING and f.default_factory is MISSING:  # type: ignore[misc]
                raise RecordError(f"{f.name} is missing")
        extra = {k: v for k, v in obj.items() if k not in known and k not in ("format", "version")}
        return cls(**kwargs, extra=extra)

    def update(self: R, **values: Any) -> R:
        """Set fields (unknown names go to ``extra``, e.g. a newer tkc's or a plugin's); returns self."""
        names = {f.name for f in fields(self)}
        for k, v in values.items():
            if k in names and k != "extra":
                setattr(self, k, v)
            else:
                self.extra[k] = v
        return self

    def get(self, key: str, default: Any = None) -> Any:
        """A field or an extra key by name (for code that reads a record generically)."""
        if key != "extra" and key in {f.name for f in fields(self)}:
            v = getattr(self, key)
            return default if v is None else v
        return self.extra.get(key, default)


def _short(v: Any) -> str:
    s = json.dumps(v, default=str)
    return s if len(s) <= 40 else s[:37] + "..."


# ---- the records -----------------------------------------------------------------------------------

@dataclass
class IterationRecord(Record):
    """One line of ``iterations.jsonl``: the estimate of one iteration and what the loop did.

    Pixels ``(u, v)``; poses ``{"x_mm", "z_mm", "theta_deg"}`` in the gripper frame (mm, deg);
    ``displacement`` is dP, ``command`` the motion that undoes it, ``command_sent`` the one sent.
    """

    FORMAT: ClassVar[str] = "tkc-iteration"

    iteration: int | None = _f(_integer)
    kind: Kind | None = _f(_enum(Kind))
    goal_uv: list[Any] | None = _f(_points)
    current_uv: list[Any] | None = _f(_points)
    scores: list[Any] | None = _f(_numbers)
    valid: list[bool] | None = _f(_flags)
    used: list[bool] | None = _f(_flags, omit_none=False)
    inliers: list[bool] | None = _f(_flags, omit_none=False)
    partial: bool | None = _f(_flag)
    theta_free: bool | None = _f(_flag)
    displacement: dict[str, Any] | None = _f(_pose)
    command: dict[str, Any] | None = _f(_pose)
    residual_mm: float | None = _f(_number, omit_none=False)
    confident: bool | None = _f(_flag)
    reason: str | None = _f(_text)
    contact: dict[str, Any] | None = _f(_object, omit_none=False)
    timings_s: dict[str, Any] | None = _f(_number_map)
    image: str | None = _f(_text)
    matches_figure: str | None = _f(_text)
    true_offset: dict[str, Any] | None = _f(_pose)
    estimate_error_mm: float | None = _f(_number)
    estimate_error_deg: float | None = _f(_number)
    background: str | None = _f(_text)
    # the gel's shape (tkc.shape.contact_stats; with a gel calibration) and, in simulation, its truth
    press_depth_mm: float | None = _f(_number)
    contact_area_mm2: float | None = _f(_number)
    tilt_x_deg: float | None = _f(_number)
    tilt_z_deg: float | None = _f(_number)
    true_press_depth_mm: float | None = _f(_number)
    true_tilt_x_deg: float | None = _f(_number)
    true_tilt_z_deg: float | None = _f(_number)
    action: Action | None = _f(_enum(Action))
    command_sent: dict[str, Any] | None = _f(_pose)

    @property
    def dp_norm_mm(self) -> float | None:
        """|dP| (mm) of the estimated displacement, None when not recorded."""
        return pose_norm(self.displacement)

    def kept(self) -> tuple[int, int] | None:
        """``(kept, of)``: the pairs the fit kept (``inliers``, else ``used``), None if unknown."""
        for m in (self.inliers, self.used):
            if m:
                return sum(m), len(m)
        return None


def pose_norm(p: Mapping[str, Any] | None) -> float | None:
    """``hypot(x_mm, z_mm)`` of a recorded pose, None when it has no finite x_mm."""
    if not p or not isinstance(p.get("x_mm"), (int, float)):
        return None
    z = p.get("z_mm")
    n = math.hypot(float(p["x_mm"]), float(z) if isinstance(z, (int, float)) else 0.0)
    return n if math.isfinite(n) else None


@dataclass
class Summary(Record):
    """What every job's ``summary.json`` says: how it ended, its configuration and its wall time."""

    status: Status | None = _f(_enum(Status))
    success: bool | None = _f(_flag)
    error: str | None = _f(_text)
    error_type: str | None = _f(_text)
    signal: str | None = _f(_text)
    choices: dict[str, Any] | None = _f(_scalar_map)
    overrides: list[str] | None = _f(_texts)
    output_dir: str | None = _f(_text)
    parallel_launcher: str | None = _f(_text)
    wall_s: float | None = _f(_number)

    @property
    def failed(self) -> bool:
        return self.status in FAILED


@dataclass
class RunSummary(Summary):
    """``summary.json`` of a ``tkc run`` (errors in mm/deg against the simulator's truth)."""

    FORMAT: ClassVar[str] = "tkc-run"

    converged: bool | None = _f(_flag)
    iterations: int | None = _f(_integer)
    reason: str | None = _f(_text)
    theta_free: bool | None = _f(_flag)
    theta: str | None = _f(_text)
    field: dict[str, Any] | None = _f(_object)
    initial_true_offset: dict[str, Any] | None = _f(_pose)
    initial_error_mm: float | None = _f(_number)
    last_estimate: dict[str, Any] | None = _f(_pose)
    final_true_offset: dict[str, Any] | None = _f(_pose)
    final_error_mm: float | None = _f(_number)
    final_error_deg: float | None = _f(_number)
    total_motion: dict[str, Any] | None = _f(_pose)



@dataclass
class EvalSummary(Summary):
    """``summary.json`` of a ``tkc eval`` job: eq. (1) metrics (mm, deg) and where they came from
    (what the dataset.json says of its source and renderer is kept as written, in ``extra``)."""

    FORMAT: ClassVar[str] = "tkc-eval"

    kind: str = _f(_text, "eval")
    dataset: str | None = _f(_text)
    dataset_task: str | None = _f(_text)
    n: int | None = _f(_integer)
    d_error_mm: float | None = _f(_number)
    d_error_std_mm: float | None = _f(_number)
    median_mm: float | None = _f(_number)
    p95_mm: float | None = _f(_number)
    max_mm: float | None = _f(_number)
    angle_error_deg: float | None = _f(_number)
    gross_failure_rate: float | None = _f(_number)
    gross_mm: float | None = _f(_number)
    confident_rate: float | None = _f(_number)
    visible_rate: float | None = _f(_number)
    d_error_visible_mm: float | None = _f(_number)
    describe_ms: float | None = _f(_number)
    cache: str | None = _f(_text)
    figures: list[str] | None = _f(_texts)


def summary_from_json(obj: Any) -> RunSummary | EvalSummary:
    """The typed summary of a ``summary.json`` object: an :class:`EvalSummary` when its ``kind``
    (or ``format``) says eval, else a :class:`RunSummary`."""
    if isinstance(obj, dict) and (obj.get("kind") == "eval" or obj.get("format") == EvalSummary.FORMAT):
        return EvalSummary.from_json(obj)
    return RunSummary.from_json(obj)


def failure(error: BaseException | str, *, eval_job: bool = False, status: Status | None = None,
            error_type: str | None = None, **fields_: Any) -> RunSummary | EvalSummary:
    """The summary of a job that failed with ``error`` (the one constructor of every error summary).

    Args:
        status: ``interrupted`` for a KeyboardInterrupt-like error (tkc.errors.Interrupted, which
            also records its ``signal``), ``refused`` for a safety bound; default ``error``.
        error_type: the name recorded (default: the exception's class name).
        fields_: the job's choices, overrides, output_dir ... (unknown names are kept as extra).
    """
    sig = getattr(error, "signal", None)
    if status is None:
        status = Status.INTERRUPTED if type(error).__name__ == "Interrupted" else Status.ERROR
    name = error_type or (type(error).__name__ if isinstance(error, BaseException) else "Error")
    cls = EvalSummary if eval_job else RunSummary
    s = cls(status=status, success=False, error=str(error), error_type=name,
            signal=str(sig) if sig and status is Status.INTERRUPTED else None)
    known = {f.name for f in fields(cls)}
    for k, v in fields_.items():
        if k in known and k != "extra":
            setattr(s, k, v)
        else:
            s.extra[k] = v
    return s


# ---- eval's per-trial record (predictions.csv) ------------------------------------------------------

@dataclass
class TrialRecord(Record):
    """One row of an eval job's ``predictions.csv``: the true and estimated dP (mm, deg) of a trial
    and its errors. ``scores`` and ``current_uv`` are JSON text in the CSV."""

    FORMAT: ClassVar[str] = "tkc-trial"

    trial: int = _f(_integer, 0)
    image: str | None = _f(_text)
    true_x_mm: float | None = _f(_number)
    true_z_mm: float | None = _f(_number)
    true_theta_deg: float | None = _f(_number)
    x_mm: float | None = _f(_number)
    z_mm: float | None = _f(_number)
    theta_deg: float | None = _f(_number)
    error_mm: float | None = _f(_number)
    error_deg: float | None = _f(_number)
    visible: bool | None = _f(_flag)
    residual_mm: float | None = _f(_number)
    used: int | None = _f(_integer)
    inliers: int | None = _f(_integer)
    confident: bool | None = _f(_flag)
    kind: Kind | None = _f(_enum(Kind))
    min_score: float | None = _f(_number)
    scores: str | None = _f(_text)
    current_uv: str | None = _f(_text)

    COLUMNS: ClassVar[tuple[str, ...]] = (
        "trial", "image", "true_x_mm", "true_z_mm", "true_theta_deg", "x_mm", "z_mm", "theta_deg", "error_mm",
        "error_deg", "visible", "residual_mm", "used", "inliers", "confident", "kind", "min_score", "scores",
        "current_uv")

    def to_row(self) -> dict[str, Any]:
        """The CSV row (None as an empty cell)."""
        return {c: ("" if getattr(self, c) is None else getattr(self, c).value if isinstance(getattr(self, c), Enum)
                    else getattr(self, c)) for c in self.COLUMNS}

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> "TrialRecord":
        """The record of a CSV row (strings): numbers, true/false and kinds parsed; an empty cell is
        None; raises :class:`RecordError` naming a damaged cell."""
        obj: dict[str, Any] = {}
        checks = {f.name: f.metadata["check"] for f in fields(cls) if f.name != "extra"}
        for k, v in row.items():
            if k is None or k not in checks:
                continue
            if v is None or v == "":
                continue
            check = checks[k]
            if check in (_number, _integer):
                try:
                    x = float(v)
                except ValueError:
                    raise RecordError(f"{k} must be a number, got {v!r}") from None
                obj[k] = int(x) if check is _integer and x.is_integer() else x
            elif check is _flag:
                if str(v).lower() not in ("true", "false"):
                    raise RecordError(f"{k} must be true or false, got {v!r}")
                obj[k] = str(v).lower() == "true"
            else:
                obj[k] = v
        if "trial" not in obj:
            raise RecordError("trial is missing")
        return cls.from_json(obj)


# ---- readers ---------------------------------------------------------------------------------------

Warn = Callable[[str], Any]


def read_iterations(path: str | Path, warn: Warn | None = None) -> list[IterationRecord]:
    """The records of an ``iterations.jsonl``; a damaged line (not JSON, not an object, a value of
    the wrong type) is left out with one warning naming the file and line (a crash mid-line too)."""
    out = []
    p = Path(path)
    for n, line in _lines(p, warn):
        try:
            out.append(IterationRecord.from_json(json.loads(line)))
        except (ValueError, RecordError) as e:  # json.JSONDecodeError is a ValueError
            _warn(warn, f"left out line {n} of {str(p)!r}: {_why(e)}")
    return out


def read_summary(path: str | Path, warn: Warn | None = None) -> RunSummary | EvalSummary | None:
    """The typed ``summary.json`` at ``path``; None when it is absent, or damaged (one warning)."""
    p = Path(path)
    if not p.is_file():
        return None
    try:
        return summary_from_json(json.loads(p.read_text()))
    except (OSError, UnicodeDecodeError) as e:
        _warn(warn, f"left out {str(p)!r}: {e}")
    except (ValueError, RecordError) as e:
        _warn(warn, f"left out {str(p)!r}: {_why(e)}")
    return None


def summary_problem(path: str | Path) -> str | None:
    """Why the ``summary.json`` at ``path`` cannot be read (None when it reads)."""
    try:
        summary_from_json(json.loads(Path(path).read_text()))
    except (OSError, UnicodeDecodeError) as e:
        return f"cannot be read ({e})"
    except json.JSONDecodeError as e:
        return f"not valid JSON ({e}); the job was interrupted or the file damaged"
    except RecordError as e:
        return f"a damaged summary ({e})"
    return None


def read_trials(path: str | Path, warn: Warn | None = None) -> list[TrialRecord]:
    """The rows of a ``predictions.csv``; a damaged row is left out with one warning (file, line)."""
    import csv

    p = Path(path)
    out = []
    try:
        with p.open(newline="") as f:
            reader = csv.DictReader(f)
            for row in reader:
                try:
                    out.append(TrialRecord.from_row(row))
                except RecordError as e:
                    _warn(warn, f"left out line {reader.line_num} of {str(p)!r}: {e}")
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        _warn(warn, f"left out {str(p)!r}: {e}")
    return out


def _lines(p: Path, warn: Warn | None) -> Iterator[tuple[int, str]]:
    try:
        text = p.read_bytes().decode("utf-8", errors="replace")
    except OSError as e:
        if p.exists():
            _warn(warn, f"left out {str(p)!r}: {e.strerror or e}")
        return
    for n, line in enumerate(text.splitlines(), 1):
        if line.strip():
            yield n, line


def _why(e: Exception) -> str:
    if isinstance(e, json.JSONDecodeError):
        return f"not valid JSON ({e.msg}); the run was killed mid-line or the file damaged"
    return f"a damaged record ({e})"


def _one_line(msg: str) -> str:
    """``msg`` with control characters (a key such as ``"a\\rb"`` in a damaged record) escaped, so
    one warning stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in msg)


def _warn(warn: Warn | None, msg: str) -> None:
    (warn or (lambda m: print(f"tkc: warning: {m}", file=sys.stderr)))(_one_line(msg))
