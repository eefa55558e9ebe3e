"""The event stream of a run and of an offline evaluation, and the observers that consume it.

The closed loop (:mod:`tkc.loop`) and ``tkc eval`` (:mod:`tkc.eval.evaluate`) emit small event
objects at the points where something happens::

    Demonstration   the goal: image, keypoints, gripper width (once per run / eval job)
    Capture         a current tactile image (loop: once per iteration)
    Estimated       the pipeline's estimate for it (matches, scores, inliers, dP, the true dP in simulation)
    Iteration       the loop's decision for it: the run log's record and the outcome (stop, refuse, shift)
    Command         the relative motion sent to the robot (release, shift, re-grasp)
    Refusal         the loop stopped instead of moving (unconfident estimate or a safety bound)
    Trial           one offline-eval trial: image, estimate, ground truth and error
    Result          the run's (or eval job's) summary, once at the end

An *observer* is any object with ``handle(event)`` (and optionally ``close()``); subclass
:class:`Observer` to get one method per event kind. Observers are plugins registered under the
entry-point group ``tkc.observer`` and chosen by the ``viz`` config node::

    viz:
      observers: [rerun]     # entry-point names (or module:Class), several at once
      save: null             # options: every observer receives the keys its constructor accepts,
      rerun: {...}           # and viz.<name> (a mapping) only for that observer

The records an event carries are typed (:mod:`tkc.records`): ``Iteration.record``,
``Command.record`` and ``Refusal.record`` an :class:`IterationRecord`, ``Result.summary`` a
:class:`RunSummary` or :class:`EvalSummary` (all four importable from here, for observer plugins).

A failing observer never stops the run: :class:`Observers` prints one warning for it and keeps
calling it (a viewer that went away costs nothing but that line).

The run's own records are observers too, but required ones: the loop sends its events through a
:class:`Stream` to the run log (:class:`tkc.runlog.RunLogObserver`: the run folder) and the
console (:class:`tkc.console.ConsoleObserver`: one line per iteration) first -- their failure
stops the run like any other error -- and then to the ``viz`` observers.
"""
from __future__ import annotations

import inspect
import sys
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

from tkc import registry
from tkc.demo import Demonstration as Demo
from tkc.errors import ConfigError, SafetyError
from tkc.records import EvalSummary, IterationRecord, Kind, Outcome, Record, RunSummary, Status, failure, summary_from_json
from tkc.types import Estimate, Pose2D, Shape
from tkc.validation import check_options

if TYPE_CHECKING:
    from tkc.settings import Settings

GROUP = "tkc.observer"


# ---- events --------------------------------------------------------------------------------------

@dataclass
class Event:
    """Base of all events; ``kind`` names the :class:`Observer` method that handles it."""

    kind = "event"


@dataclass
class Demonstration(Event):
    """The demonstration the run (or eval job) corrects towards."""

    demo: Demo
    kind = "demonstration"


@dataclass
class Capture(Event):
    """A current tactile image, at loop ``iteration``."""

    iteration: int
    image: np.ndarray
    kind = "capture"


@dataclass
class Estimated(Event):
    """The pipeline's estimate of ``image`` at ``iteration``.

    Attributes:
        estimate: the :class:`tkc.types.Estimate`.
        goal: the goal image (the demonstration's).
        truth: the true dP (simulator only), else None.
        tau_mm, tau_deg: the loop's convergence thresholds (None offline).
        shape: the frame's reconstructed gel surface (:class:`tkc.shape.Shape`), when measured.
    """

    iteration: int
    image: np.ndarray
    estimate: Estimate
    goal: np.ndarray | None = None
    truth: Pose2D | None = None
    tau_mm: float | None = None
    tau_deg: float | None = None
    shape: Shape | None = None
    kind = "estimated"


@dataclass
class Iteration(Event):
    """The loop's decision at ``iteration``, once per iteration after :class:`Estimated`.

    Attributes:
        estimate: the :class:`tkc.types.Estimate` decided on.
        record: the run log's record of the iteration, a :class:`tkc.records.IterationRecord`
            (``iterations.jsonl`` holds its ``to_json()``; its ``action`` is ``stop``,
            ``ambiguous``, ``refused`` or ``shift``).
        outcome: a :class:`tkc.records.Outcome`: ``converged``, ``ambiguous`` or ``refused``
            (unconfident: nothing moves), ``bound`` (a safety bound refused the step) or ``shift``.
        truth: the true dP (simulator only), else None.
        step: the estimate's :class:`tkc.records.Kind` as the loop read it (``full``, ``partial``, ``ambiguous``).
        reason: why the loop stopped (``refused``, ``ambiguous``, ``bound``), else None.
    """

    iteration: int
    estimate: Estimate
    record: IterationRecord
    outcome: Outcome
    truth: Pose2D | None = None
    step: Kind = Kind.FULL
    reason: str | None = None
    kind = "iteration"

    def __post_init__(self) -> None:  # a word ("shift", "full") or a JSON record from older callers: the types
        self.outcome, self.step = Outcome(self.outcome), Kind(self.step)
        self.record = _iteration_record(self.record)


def _iteration_record(record: IterationRecord | Mapping[str, Any] | None) -> IterationRecord:
    """``record`` as an :class:`IterationRecord` (a JSON mapping is read as ``iterations.jsonl`` is)."""
    if isinstance(record, IterationRecord):
        return record
    return IterationRecord.from_json(dict(record or {}))


@dataclass
class Command(Event):
    """The relative motion sent to the robot at ``iteration`` (``step``: the estimate's kind, full,
    partial or ambiguous)."""

    iteration: int
    command: Pose2D
    step: Kind = Kind.FULL
    record: IterationRecord = field(default_factory=IterationRecord)
    kind = "command"

    def __post_init__(self) -> None:
        self.step, self.record = Kind(self.step), _iteration_record(self.record)


@dataclass
class Refusal(Event):
    """The loop refused to move at ``iteration`` and stopped, for ``reason``."""

    iteration: int
    reason: str
    record: IterationRecord = field(default_factory=IterationRecord)
    kind = "refusal"

    def __post_init__(self) -> None:
        self.record = _iteration_record(self.record)


@dataclass
class Trial(Event):
    """One trial of ``tkc eval``: its image, the estimate, the true dP and the error."""

    index: int
    trial: int
    image: np.ndarray | None
    estimate: Estimate
    goal: np.ndarray | None = None
    truth: Pose2D | None = None
    error_mm: float | None = None
    error_deg: float | None = None
    kind = "trial"


@dataclass
class Notice(Event):
    """Something the run says once (the console prints it), e.g. why it has no ground truth."""

    message: str
    kind = "notice"


@dataclass
class Result(Event):
    """The end: the job's summary (``summary.json``), a :class:`tkc.records.RunSummary` (``tkc run``)
    or :class:`tkc.records.EvalSummary` (``tkc eval``): ``status``, ``success``, ``iterations``, errors ..."""

    summary: RunSummary | EvalSummary
    kind = "result"

    def __post_init__(self) -> None:  # a JSON summary from older callers: read as summary.json is
        if not isinstance(self.summary, (RunSummary, EvalSummary)):
            self.summary = summary_from_json(dict(self.summary))


def inlier_mask(est: Estimate) -> np.ndarray | None:
    """``[K]`` bool: the pairs the fit kept (``inliers``, else the pairs it was given, ``used``),
    or None when the estimate had no keypoint fit."""
    m = est.inliers if est.inliers is not None else est.used
    return None if m is None else np.asarray(m, bool)


# ---- observers -----------------------------------------------------------------------------------

@runtime_checkable
class EventSink(Protocol):
    """What the loop needs of an observer."""

    def handle(self, event: Event) -> None: ...


class Observer:
    """Convenience base: :meth:`handle` calls ``on_<event.kind>(event)`` when defined."""

    name = "observer"

    def handle(self, event: Event) -> None:
        fn = getattr(self, f"on_{event.kind}", None)
        if fn is not None:
            fn(event)

    def close(self) -> None:
        """Flush and release (called once, also when the run failed)."""


class Observers:
    """Dispatches every event to several observers, isolating failures.

    An observer that raises is reported once on stderr (``tkc: warning: observer NAME failed
    ...``) and the run goes on; later failures of the same observer are counted silently in
    :attr:`failures`. Also a context manager: on exit it emits :class:`Result` (when
    ``summary`` was given) and closes every observer.
    """

    def __init__(self, observers: list[EventSink] | None = None, summary: Record | dict[str, Any] | None = None,
                 warn: Callable[[str], Any] | None = None) -> None:
        self.observers = list(observers or [])
        self.summary = summary
        self.failures: dict[str, int] = {}
        self._warn = warn or (lambda msg: print(msg, file=sys.stderr))
        self._closed = False

    def __bool__(self) -> bool:
        return bool(self.observers)

    @property
    def active(self) -> bool:
        return bool(self.observers) and not self._closed

    def _name(self, obs: EventSink) -> str:
        return str(getattr(obs, "name", type(obs).__name__))

    def _failed(self, obs: EventSink, what: str, e: BaseException) -> None:
        n = self._name(obs)
        self.failures[n] = self.failures.get(n, 0) + 1
        if self.failures[n] == 1:
            self._warn(f"tkc: warning: observer {n!r} failed on {what}: {type(e).__name__}: {e}; "
                       f"the run goes on (further failures of {n!r} are not shown)")

    def emit(self, event: Event) -> None:
        if self._closed:
            return
        for obs in self.observers:
            try:
                obs.handle(event)
            except Exception as e:  # an observer must never stop the robot's loop
                self._failed(obs, event.kind, e)

    def close(self, error: BaseException | None = None) -> None:
        if self._closed:
            return
        if self.summary is not None:
            s = summary_from_json(self.summary.to_json() if isinstance(self.summary, Record) else dict(self.summary))
            if error is not None:
                f = failure(error, status=Status.REFUSED if isinstance(error, SafetyError) else Status.ERROR)
                s.update(status=f.status, error=f.error, error_type=f.error_type)
            self.emit(Result(s))
        self._closed = True
        for obs in self.observers:
            close = getattr(obs, "close", None)
            if close is None:
                continue
            try:
                close()
            except Exception as e:
                self._failed(obs, "close", e)

    def __enter__(self) -> "Observers":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(exc if isinstance(exc, Exception) else None)


NO_OBSERVERS = Observers()


class Stream:
    """The loop's event stream: each event goes to the ``sinks`` first -- the run log and the
    console, required: an exception of theirs stops the run like any error of the loop -- then
    to the optional ``observers`` (the ``viz`` plugins, each failure isolated by :class:`Observers`)."""

    def __init__(self, sinks: list[EventSink] | None = None, observers: Observers = NO_OBSERVERS) -> None:
        self.sinks = list(sinks or [])
        self.observers = observers

    def emit(self, event: Event) -> None:
        for sink in self.sinks:
            sink.handle(event)
        self.observers.emit(event)

    def finish(self, summary: RunSummary | EvalSummary) -> None:
        """The end of the run: :class:`Result` to the sinks (the run log writes ``summary.json``);
        the optional observers get theirs when they are closed (:meth:`Observers.close`)."""
        for sink in self.sinks:
            sink.handle(Result(summary))


# ---- the tkc.observer plugins --------------------------------------------------------------------

def available() -> dict[str, metadata.EntryPoint]:
    """Registered observers: entry-point name -> entry point (:func:`tkc.registry.observers`: the
    registry's clash policy, as for every plugin kind)."""
    return dict(registry.observers())


def build_observer(name: str, options: Mapping[str, Any], context: registry.BuildContext | None = None,
                   checked: Mapping[str, Any] | None = None) -> EventSink:
    """Instantiate observer ``name`` from a ``viz`` node ``options``
    (:func:`tkc.registry.observer_options`), or from its ``checked`` options (those
    :func:`tkc.settings.validate` checked in its one pass, :attr:`tkc.settings.Settings.observers`).

    Raises:
        ConfigError: unknown observer, a bad option (checked as a plugin's), or the observer's own
            one-sentence error (e.g. a missing optional dependency) as a :class:`TkcError`.
    """
    factory = registry.load_observer(name)
    if checked is None:
        checked = check_options(factory, registry.observer_options(name, factory, options), f"viz.{name}",
                                f"observer {name!r}")
    kwargs = dict(checked)
    if "context" in inspect.signature(factory).parameters:
        kwargs["context"] = context
    return registry.instantiate("observer", name, factory, kwargs)


observer_names = registry.observer_names  # the one reader of viz.observers (re-exported)


def build_observers(cfg: Settings | Mapping[str, Any], context: registry.BuildContext | None = None,
                    summary: dict[str, Any] | None = None,
                    warn: Callable[[str], Any] | None = None) -> Observers:
    """The :class:`Observers` chosen by the ``viz`` node of ``cfg`` (a :class:`tkc.settings.Settings`
    or a plain config; none when absent)."""
    viz = cfg.get("viz") if isinstance(cfg, Mapping) else getattr(cfg, "viz", None)
    viz = dict(viz) if isinstance(viz, Mapping) else {}
    done = getattr(cfg, "observers", None)  # a Settings: the options its one pass checked
    obs = [build_observer(n, viz, context, done.get(n) if isinstance(done, Mapping) else None)
           for n in observer_names(viz)]
    bag = record_bag(cfg)
    if bag:  # record.bag=PATH: the ROS 2 bag recorder (tkc_ros), built here so a bad path fails first
        obs.append(build_observer("rosbag", {"bag": bag}, context))
    return Observers(obs, summary=summary, warn=warn)


def record_bag(cfg: Settings | Mapping[str, Any]) -> str | None:
    """``record.bag`` of a config or :class:`tkc.settings.Settings` (None when unset)."""
    nodes = getattr(cfg, "nodes", None)
    rec = nodes.get("record") if isinstance(nodes, Mapping) else (cfg.get("record") if isinstance(cfg, Mapping) else None)
    bag = rec.get("bag") if isinstance(rec, Mapping) else getattr(rec, "bag", None)
    return str(bag) if bag else None
