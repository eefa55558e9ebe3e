"""Sweep aggregation: after a multirun (``tkc run -m`` or ``tkc eval -m``), one table in the
sweep folder with a row per configuration (see :mod:`tkc.eval.table`):

    results.csv   one row per job (choices, overrides, seed, metrics)
    table.csv     one row per configuration: chosen options + metrics (over seeds)
    table.md      the same as Markdown
    errors.png    the error distribution per configuration

:class:`SweepTable` is the Hydra callback (conf/config.yaml, conf/eval.yaml) that writes them at
the end of a multirun, for every launcher; ``tkc report DIR...`` rebuilds or merges them later.
"""
from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any, Iterator

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from tkc.errors import Interrupted, TkcError, signal_name
from tkc.eval.table import job_rows, write_csv, write_tables
from tkc.fsutil import folder_lock
from tkc.jobguard import PARALLEL, forward_signals, stop_forwarding
from tkc.records import Status, summary_from_json

__all__ = ["SweepTable", "collect", "failed_jobs", "write_csv", "write_tables"]


def collect(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """One flat row per job folder's ``summary.json`` below ``sweep_dir``, in job order."""
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in job_rows([sweep_dir])]


def sweep_size(overrides: list[str]) -> int | None:
    """Number of jobs a basic sweep of these command-line overrides launches (None if unknown)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        n = 1
        for o in OverridesParser.create().parse_overrides(list(overrides)):
            if o.is_sweep_override():
                n *= len(list(o.sweep_iterator()))
        return n
    except Exception:  # an exotic sweeper syntax: no total, the bar still counts
        return None


def failed_jobs(sweep_dir: str | Path) -> list[str]:
    """Errors of the jobs below ``sweep_dir`` that failed (a wrong config, input or a hardware
    fault), from their ``summary.json``; a step refused at a safety bound is a trial outcome."""
    import json

    out = []
    for p in sorted(Path(sweep_dir).glob("*/summary.json")):
        try:
            s = summary_from_json(json.loads(p.read_text()))
        except (OSError, ValueError):  # not JSON, or a damaged summary (RecordError)
            out.append(f"{p.parent.name}: unreadable summary.json")
            continue
        if s.status is Status.ERROR and s.error_type != "SafetyError":
            out.append(f"{p.parent.name}: {s.error or 'failed'}")
    return out


def exit_if_failed(sweep_dir: str | Path) -> None:
    """End the sweep with exit code 1 (``SystemExit``, which Hydra's callback runner lets through)
    if a job failed, read back from the jobs' ``summary.json`` -- the same for every launcher,
    in-process or not (joblib, ray, submitit jobs fail in another process)."""
    import sys

    failed = failed_jobs(sweep_dir)
    if failed:
        print(f"tkc: error: {len(failed)} job(s) of the sweep failed: {'; '.join(failed)}", file=sys.stderr)
        raise SystemExit(1)


def held_sweep(sweep_dir: Path) -> str | None:
    """What of an earlier sweep ``sweep_dir`` holds (its table, job folders with records), or None."""
    jobs = sorted({p.parent.name for pat in ("*/summary.json", "*/iterations.jsonl", "*/config.yaml") for p in sweep_dir.glob(pat)
                   if not p.parent.name.startswith(".")})
    table = [n for n in ("results.csv", "table.csv") if (sweep_dir / n).exists()]
    if not jobs and not table:
        return None
    return ", ".join([*table, *([f"{len(jobs)} job folder(s)"] if jobs else [])])


def refuse(msg: str) -> None:
    """End the sweep before its first job: one ``tkc: error:`` line, exit 2."""
    import sys

    print(f"tkc: error: {msg}", file=sys.stderr)
    raise SystemExit(2)


class SweepTable(Callback):
    """Writes ``results.csv``, ``table.csv``, ``table.md`` and ``errors.png`` into the sweep folder,
    and shows a progress bar over the jobs (in-process launchers; quiet when not a TTY). One sweep
    at a time writes a sweep folder: the sweep holds its OS lock (:func:`tkc.fsutil.folder_lock`)
    from before its first job to after its tables; a folder holding another sweep is refused."""

    _bar: Any = None
    _lock: Any = None

    def __getstate__(self) -> dict[str, Any]:
        """A launcher's workers get a copy of the callbacks (joblib, ray pickle them): the sweep's lock
        stays with the process that holds it."""
        state = dict(self.__dict__)
        state["_lock"] = None
        return state

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        import contextlib

        sweep_dir = Path(config.hydra.sweep.dir)
        try:
            sweep_dir.mkdir(parents=True, exist_ok=True)
        except OSError:  # below a file, read-only, ...: Hydra's own sentence about the folder follows
            return self._start_bar(config)
        hint = "give a new hydra.sweep.dir"
        lock = contextlib.ExitStack()
        try:
            lock.enter_context(folder_lock(sweep_dir, "sweep folder", hint))
        except TkcError as e:
            refuse(str(e))
        if (held := held_sweep(sweep_dir)) is not None:
            lock.close()
            refuse(f"the sweep folder {str(sweep_dir)!r} already holds a sweep ({held}); {hint} or remove that "
                   f"folder first")
        self._lock = lock
        if "joblib" in parallel_launcher(config):  # its workers' jobs end interrupted on a signal, then the tables
            forward_signals(sweep_dir)
            PARALLEL["jobs"] = sweep_size(list(config.hydra.overrides.task))
        self._start_bar(config)

    def _start_bar(self, config: DictConfig) -> None:
        import sys

        from tqdm import tqdm

        total = sweep_size(list(config.hydra.overrides.task))
        self._bar = tqdm(total=total, desc="sweep", unit="job", file=sys.__stderr__, disable=not sys.__stderr__.isatty())

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        if self._bar is not None:
            self._bar.update(1)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        sweep_dir = Path(config.hydra.sweep.dir)
        if not sweep_dir.is_dir():
            return
        try:
            res = write_tables([sweep_dir], sweep_dir)
            if res["jobs"]:
                print(res["markdown"], end="")
                for kind, (csv_p, md_p, table) in res["tables"].items():
                    print(f"sweep table: {md_p} and {csv_p.name} ({len(table)} configurations from {res['jobs']} jobs)")
        finally:
            stop_forwarding()
            if self._lock is not None:
                self._lock.close()
                self._lock = None
            exit_if_failed(sweep_dir)


def sweep_tables_after_interrupt() -> str:
    """In a multirun interrupted by Ctrl-C: write the sweep's tables of the jobs so far (Hydra's
    end-of-sweep callback does not run); returns a clause for the message ('' if none)."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hc = HydraConfig.get()
        if hc.mode != RunMode.MULTIRUN or parallel_launcher(hc):  # a worker's job: the launching process writes them
            return ""
        sweep = Path(hc.sweep.dir)
        with contextlib.redirect_stdout(None):
            res = write_tables([sweep], sweep, plots=False)
        return f"; the sweep's tables of {res['jobs']} job(s) so far are in {str(sweep)!r}" if res["jobs"] else ""
    except Exception:  # the tables are a courtesy here: never mask the interruption
        return ""


def parallel_launcher(config: Any) -> str:
    """The launcher of ``config`` (the sweep's, or its ``hydra`` node) when it runs its jobs in
    other processes (joblib's workers, ray, submitit), else '' (Hydra's basic launcher, here)."""
    from omegaconf import OmegaConf

    node = config.hydra if "hydra" in config else config
    target = str(OmegaConf.select(node, "launcher._target_", default="") or "")
    return "" if target.endswith("BasicLauncher") else target


def _sweep_end(what: str) -> str:
    """The sweep's tables of the jobs so far, written in the launching process; a clause naming the
    jobs that were interrupted (or ``what`` they were) and those never started."""
    sweep = Path(PARALLEL["sweep_dir"])
    with contextlib.redirect_stdout(None):
        res = write_tables([sweep], sweep, plots=False)
    rows = collect(sweep)
    ended = [str(r["job"]) for r in rows if r.get("status") in (Status.INTERRUPTED.value, Status.KILLED.value)]
    total = PARALLEL.get("jobs")
    started = {str(r["job"]) for r in rows} | {d.name for d in sweep.iterdir() if d.is_dir()}
    waiting = [str(i) for i in range(total) if str(i) not in started] if isinstance(total, int) else []
    parts = [f"job(s) {', '.join(ended)} {what}" if ended else "", f"job(s) {', '.join(waiting)} not started" if waiting else ""]
    said = ", ".join(p for p in parts if p)
    return (f"{'; ' + said if said else ''}; the sweep's tables of {res['jobs']} job(s) are in {str(sweep)!r}"
            if res["jobs"] else f"{'; ' + said if said else ''}")


@contextlib.contextmanager
def parallel_sweep_ending() -> Iterator[None]:
    """Around a multirun in the process that launches it: when a parallel launcher's sweep ends by a
    signal (its workers' jobs ended ``interrupted``: :func:`tkc.jobguard.forward_signals`) or by a
    worker killed outright (its job: ``killed``), the tables of the jobs so far are written and the
    sweep ends with one sentence (exit 128 + N, or 1)."""
    try:
        yield
    except KeyboardInterrupt as e:
        if not PARALLEL:
            raise
        signum = int(getattr(e, "signum", 2))
        by = "" if signum == 2 else f" by {signal_name(signum)}"
        raise Interrupted(f"interrupted{by}{_sweep_end('interrupted')}", signum) from None
    except SystemExit as e:  # a job interrupted by a signal sent to its worker alone: the sweep stops there
        code = e.code if isinstance(e.code, int) else 0
        if not PARALLEL or code <= 128:
            raise
        raise Interrupted(f"interrupted by {signal_name(code - 128)}{_sweep_end('interrupted')}",
                          code - 128) from None
    except Exception as e:
        if not PARALLEL or type(e).__name__ != "TerminatedWorkerError":
            raise
        err = TkcError(f"a worker process of the parallel launcher was killed outright (SIGKILL, out of memory, ...)"
                       f"{_sweep_end('ended killed or interrupted')}; rerun the jobs left into a new "
                       f"hydra.sweep.dir")
        err.exit_code = 1
        raise err from None
    finally:
        stop_forwarding()
