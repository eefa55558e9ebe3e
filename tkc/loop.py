"""Algorithm 1 of the paper: demonstration, then grasp -> capture -> estimate -> release, shift,
re-grasp until |dP| < tau, with every motion bounded and every step recorded.

The run is assembled by :mod:`tkc.app` (context, rig, demonstration) from the checked
:class:`~tkc.settings.Settings`. The loop reports what it does only as events (:mod:`tkc.events`):
the run log (:class:`tkc.runlog.RunLogObserver`: the run folder, ``summary.json`` included), the
console (:class:`tkc.console.ConsoleObserver`) and the ``viz`` observers consume them."""
from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from tkc import app, registry
from tkc.demo import Demonstration
from tkc.profiles import check_same_sensor
from tkc.errors import (ConfigError, FolderTaken, HardwareError, InternalError, Interrupted,
                        SafetyError, TkcError)
from tkc import events as ev
from tkc.console import ConsoleObserver
from tkc.geometry import wrap_deg
from tkc.fsutil import describe_exception, disk_full, disk_full_error, folder_lock, inside, record_failure
from tkc.interfaces import Demonstrable, Robot, Sensor, hardware_devices, no_truth_reason, truth_observed
from tkc.pipeline import Pipeline, build_pipeline, finite_pose, show_pose
from tkc.records import IterationRecord, Kind, Outcome, RunSummary, Status, failure
from tkc.runlog import RunLog, RunLogObserver, figure_path
from tkc.settings import LoopSettings, Settings, settings_of  # LoopSettings: the loop/safety schema (re-exported)
from tkc.types import Pose2D


def check_bounds(command: Pose2D, total: Pose2D, s: LoopSettings) -> None:
    """Raise SafetyError if a step is not finite, or it or the accumulated motion after it exceeds a
    bound (a NaN compares False with every bound: it is refused first)."""
    if not finite_pose(command):
        raise SafetyError(
            f"refusing a non-finite step {show_pose(command)}: the estimate holds NaN or inf (a bug in tkc or a "
            f"plugin); nothing moved"
        )
    if command.norm_mm > s.max_step_mm or abs(command.theta_deg) > s.max_step_deg:
        raise SafetyError(
            f"refusing a step of {command.norm_mm:.2f} mm / {command.theta_deg:.2f} deg: beyond safety.max_step_mm="
            f"{s.max_step_mm} / max_step_deg={s.max_step_deg}; check the sensor calibration or raise the bound"
        )
    after = total.compose(command)
    if after.norm_mm > s.max_total_mm or abs(after.theta_deg) > s.max_total_deg:
        raise SafetyError(
            f"refusing a step that would take the gripper {after.norm_mm:.2f} mm / {after.theta_deg:.2f} deg from "
            f"its first grasp: beyond safety.max_total_mm={s.max_total_mm} / max_total_deg={s.max_total_deg}"
        )


def run(cfg: Settings | Mapping[str, Any], run_dir: str | Path, extra: Mapping[str, Any] | None = None,
        echo: Callable[[str], Any] = print) -> dict[str, Any]:
    """Run Algorithm 1 once with checked settings. Writes the run folder and returns the summary.

    Args:
        cfg: the :class:`~tkc.settings.Settings` (``tkc run`` passes the ones it checked); a plain
            config is checked here, once (:func:`tkc.settings.settings_of`).
        extra: merged into the summary (e.g. the Hydra choices and overrides of a sweep job).
        echo: where the console lines go.

    One process at a time writes into ``run_dir`` (:func:`tkc.fsutil.folder_lock`): a second is
    refused (:class:`~tkc.errors.FolderTaken`) before it writes anything.
    """
    with folder_lock(run_dir):
        return _run(cfg, run_dir, extra, echo)


def _run(cfg: Settings | Mapping[str, Any], run_dir: str | Path, extra: Mapping[str, Any] | None,
         echo: Callable[[str], Any]) -> dict[str, Any]:
    """:func:`run` with the run folder locked."""
    check_fresh_run_dir(run_dir)
    # the run folder and the console first; the viz observers join once built
    stream = ev.Stream([RunLogObserver(RunLog(run_dir)), ConsoleObserver(echo)])
    summary = RunSummary(status=Status.ERROR, success=False, converged=False, iterations=0).update(**(extra or {}))
    t_start = time.perf_counter()
    try:
        s = settings_of(cfg)  # a bad key or value is a ConfigError in summary.json
        context = app.build_context(s, run_dir)
        if s.task.demo:  # a broken demonstration file, or another sensor's, fails before any device is built
            check_same_sensor(Demonstration.load(s.task.demo).calibration, context.calibration,
                              f"the demonstration {s.task.demo!r}")
        registry.seed_everything(context.seed)
        pipeline = build_pipeline(s, context)
        sensor, robot = app.build_rig(s, context)
        hardware = hardware_devices(sensor, robot)
        if hardware and extra and extra.get("parallel_launcher"):
            what = " and ".join(f"{'sensor' if d is sensor else 'robot'} {d.name!r}" for d in hardware)
            raise ConfigError(
                f"{what} {'is' if len(hardware) == 1 else 'are'} real hardware and may not run under the parallel "
                f"launcher {extra['parallel_launcher']!r}; use the basic launcher (drop hydra/launcher=...)"
            )
        events = ev.build_observers(s, context, summary)  # viz: observers of the loop's events
        stream.observers = events
        with sensor, robot, events:
            demo = app.obtain_demo(s.task, sensor, robot, context.calibration)
            if not s.task.demo and s.loop.contact_stats:  # recorded now: with which gel calibration
                from tkc.shape.contact_stats import stamp  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

                stamp(demo, context)
            stream.emit(ev.Demonstration(demo))  # written to the run folder before set_goal can fail
            pipeline.set_goal(demo)
            if pipeline.field_info:  # what the registration aligns (the descriptor's field)
                summary.field = pipeline.field_info
            monitor = _contact_monitor(s.loop, context, demo, sensor, summary, echo)
            _execute(pipeline, sensor, robot, demo, s.loop, summary, stream, monitor)
    except TkcError as e:
        summary.update(**_failed(e))
        raise
    except KeyboardInterrupt as e:  # Ctrl-C, SIGTERM, SIGHUP: the sensor and robot are already released (with-block)
        kept = _records(run_dir)
        err = Interrupted.of(e, f" during iteration {kept}; {kept} record(s) kept in {str(run_dir)!r}")
        summary.update(**_failed(err), iterations=kept)  # a record cut short by the signal is not counted
        raise err from None
    except Exception as e:  # a bug or the environment: the reason in summary.json, the traceback in error.txt
        if disk_full(e):  # one sentence naming the folder and what was kept (summary.json only if it fits)
            kept = _records(run_dir)
            err = disk_full_error(run_dir, f"{kept} record(s) kept", "choose another hydra.run.dir")
            summary.update(**_failed(err, error_type="DiskFull"), iterations=kept)
            raise err from None
        tb = record_failure(run_dir, e)
        msg = (f"the run failed with {describe_exception(e)}"
               + (f"; the traceback is in {str(tb)!r}" if tb else ""))
        summary.update(**_failed(msg, error_type=type(e).__name__))
        raise InternalError(msg) from e
    finally:
        summary.wall_s = round(time.perf_counter() - t_start, 3)
        try:
            stream.finish(copy.deepcopy(summary))  # summary.json, also when the run failed before any other event
        except OSError as e:
            if not disk_full(e):
                raise
            if summary.error_type != "DiskFull":  # the run ended, but its summary.json does not fit
                raise disk_full_error(run_dir, f"{_records(run_dir)} record(s) kept, no summary.json",
                                      "choose another hydra.run.dir") from None
    return summary.to_json()


def _failed(error: BaseException | str, error_type: str | None = None) -> dict[str, Any]:
    """The error fields of the summary of a run that failed with ``error``."""
    f = failure(error, error_type=error_type)
    return {k: getattr(f, k) for k in ("status", "success", "error", "error_type", "signal") if getattr(f, k) is not None}


#: what a run writes in its folder (none of them may be a symbolic link)
RUN_OUTPUTS = ("demo", "images", "matches", "heatmaps", "iterations.jsonl")  # appended or written into


def check_fresh_run_dir(run_dir: str | Path) -> None:
    """Refuse a run folder that already holds a run's records (a second run would mix its
    iterations into the first's log); the earlier run is left untouched."""
    if (Path(run_dir) / "iterations.jsonl").exists():
        raise FolderTaken(f"the run folder {str(run_dir)!r} already holds a run (iterations.jsonl); give a new "
                         f"hydra.run.dir or remove that folder first")

    for name in RUN_OUTPUTS:  # a symbolic link where the run writes: refused before anything runs
        inside(run_dir, name)


def _records(run_dir: str | Path) -> int:
    try:
        with open(Path(run_dir) / "iterations.jsonl", "rb") as f:
            return sum(1 for line in f if line.strip())
    except OSError:
        return 0


def _truth(robot: Robot, observed: bool) -> Pose2D | None:
    """The true dP, only where the sensor observes the world it is of (:func:`tkc.interfaces.truth_observed`)."""
    return robot.true_offset() if observed else None  # type: ignore[attr-defined]


def _record(i: int, est: Any, truth: Pose2D | None) -> IterationRecord:
    """The run log's record of iteration ``i`` so far (the action is added once decided)."""
    rec = IterationRecord.from_json({"iteration": i, **est.record(), "image": figure_path("images", i),
                                     "matches_figure": figure_path("matches", i)})
    if truth is not None:
        d = est.displacement
        rec.true_offset = _rounded(truth)
        rec.estimate_error_mm = round(math.hypot(d.x_mm - truth.x_mm, d.z_mm - truth.z_mm), 4)
        rec.estimate_error_deg = round(abs(float(wrap_deg(d.theta_deg - truth.theta_deg))), 4)
    return rec


def _contact_monitor(s: LoopSettings, context: Any, demo: Demonstration, sensor: Sensor, summary: dict[str, Any],
                     echo: Callable[[str], Any]) -> Any:
    """The gel-shape monitor of the run (:mod:`tkc.shape.contact_stats`) or None; its notes are said
    once, and the demonstration's numbers go into the summary."""
    from tkc.shape import contact_stats  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

    monitor, notes = contact_stats.for_run(s.contact_stats, context, demo, getattr(sensor, "name", type(sensor).__name__))
    for note in notes:
        echo(f"note: {note}")
    if notes:
        summary.update(contact_notes=notes)
    if monitor is not None and monitor.demo is not None:
        summary.update(demo_contact=monitor.demo.record())
    return monitor


def _robot_steps(robot: Robot, *steps: Callable[[], Any]) -> None:
    """Run robot commands in order; any robot error stops the loop (a HardwareError sentence)."""
    try:
        for step in steps:
            step()
    except TkcError:
        raise
    except Exception as e:
        raise HardwareError(f"robot {robot.name!r} failed during release/shift/re-grasp: {e}; the loop has stopped") from e


def _execute(pipeline: Pipeline, sensor: Sensor, robot: Robot, demo: Demonstration, s: LoopSettings,
             summary: RunSummary, events: ev.Stream, monitor: Any = None) -> None:
    frame = None  # this grasp's no-contact frame (loop.fresh_background), taken with the fingers open
    if s.fresh_background:
        if isinstance(robot, Demonstrable):
            robot.release()  # from the demonstration's grasp (a hardware gripper is still open)
        frame = sensor.capture()
    if isinstance(robot, Demonstrable):
        robot.start_trial()
    else:
        robot.grasp(demo.gripper_width_mm)
    observed = truth_observed(sensor, robot)
    why = no_truth_reason(sensor, robot)
    if why:  # a real or replay sensor with the simulated robot: said once, no truth recorded
        summary.update(ground_truth=why)
        events.emit(ev.Notice(why))
    truth = _truth(robot, observed)
    if truth is not None:
        summary.initial_true_offset = _rounded(truth)
        summary.initial_error_mm = round(truth.norm_mm, 4)
    total = Pose2D()
    summary.status = Status.MAX_ITERS
    for i in range(s.max_iters):
        image = sensor.capture()
        events.emit(ev.Capture(i, image))
        background = frame if frame is not None and pipeline.untouched(frame) else None
        contact = _measure(monitor, image, background if background is not None else demo.background)
        est = pipeline.estimate(image, background=background)
        truth = _truth(robot, observed)
        events.emit(ev.Estimated(i, image, est, demo.image, truth, s.tau_mm, s.tau_deg,
                                 shape=contact[1] if contact else None))
        d = est.displacement
        kind = Kind(est.kind)
        small = d.norm_mm < s.tau_mm and abs(d.theta_deg) < s.tau_deg
        converged = kind is Kind.FULL and small  # verified, unambiguous and within tau
        stuck = kind is Kind.AMBIGUOUS and small  # only the unconstrained part is left: nothing to step
        rec = _record(i, est, truth)
        if s.fresh_background:
            rec.background = ("fresh" if background is not None else
                              "demonstration (the open-finger frame showed contact)" if frame is not None else "demonstration")
        summary.last_estimate = _rounded(d)

        def decided(outcome: Outcome, reason: str | None = None) -> IterationRecord:
            """The record with its action, sent as the Iteration event (and counted in the summary then,
            so a signal before it leaves the count equal to the records kept); returns that record (a copy)."""
            rec.action = outcome.action
            sent = copy.deepcopy(rec)
            events.emit(ev.Iteration(i, est, sent, outcome, truth, kind, reason))
            summary.iterations = i + 1
            return sent

        if contact:
            rec.update(**contact[0].record())
            if observed and callable(getattr(robot, "true_press", None)):  # the simulator's truth beside them
                rec.update(**robot.true_press())
            rec.timings_s = {**(rec.timings_s or {}), "shape": contact[2]}
            why = monitor.mismatch(contact[0], s.max_depth_change_mm, s.max_tilt_change_deg)
            if why:  # the estimate assumes the demonstrated grasp: it is recorded, never acted on
                reason = f"the re-grasp did not reproduce the grasp: {why}; nothing moved (check the grasp or the gel)"
                events.emit(ev.Refusal(i, reason, decided(Outcome.REFUSED, reason)))
                summary.update(status=Status.REFUSED, reason=reason)
                break
        if converged:
            decided(Outcome.CONVERGED)
            summary.update(status=Status.CONVERGED, converged=True)
            if est.theta_free:  # x and z verified; the rotation is not claimed
                summary.update(theta_free=True, theta="free", reason=est.reason)
            break
        if stuck or kind is Kind.REFUSED:  # ends the run with the reason; nothing moves
            outcome = Outcome.AMBIGUOUS if stuck else Outcome.REFUSED
            events.emit(ev.Refusal(i, est.reason, decided(outcome, est.reason)))
            summary.update(status=outcome.status, reason=est.reason)
            break
        try:
            check_bounds(est.command, total, s)
        except SafetyError as e:
            events.emit(ev.Refusal(i, str(e), decided(Outcome.BOUND, str(e))))
            summary.update(status=Outcome.BOUND.status, reason=str(e))
            raise
        rec.command_sent = _rounded(est.command)
        events.emit(ev.Command(i, est.command, est.kind, decided(Outcome.SHIFT)))
        _robot_steps(robot, robot.release, lambda: robot.move_relative(est.command))
        # the fingers are open: the next grasp's no-contact frame (none after the last iteration)
        frame = sensor.capture() if s.fresh_background and i + 1 < s.max_iters else None
        _robot_steps(robot, lambda: robot.grasp(demo.gripper_width_mm))
        total = total.compose(est.command)
        pipeline.moved(est.command)  # the last view, moved by the command, is evidence for the next
    truth = _truth(robot, observed)
    if truth is not None:
        summary.final_true_offset = _rounded(truth)
        summary.final_error_mm = round(truth.norm_mm, 4)
        summary.final_error_deg = round(abs(truth.theta_deg), 4)
        summary.success = success(summary, truth, s)
    else:
        summary.success = bool(summary.converged)
    summary.total_motion = _rounded(total)


def _measure(monitor: Any, image: Any, background: Any) -> tuple[Any, Any, float] | None:
    """``(ContactStats, Shape, seconds)`` of a frame, or None without a monitor or a no-contact frame."""
    if monitor is None or background is None:
        return None
    t0 = time.perf_counter()
    stats, shape = monitor.measure(image, background)
    return stats, shape, round(time.perf_counter() - t0, 4)


def success(summary: RunSummary, truth: Pose2D, s: LoopSettings) -> bool:
    """Simulation only: converged, the true position error below ``success_mm`` and the true
    rotation error below ``success_deg`` (default ``2 * tau_deg``), unless the run reported the
    rotation free (``theta_free``: a rotationally symmetric contact claims no rotation)."""
    limit_deg = s.success_deg if s.success_deg is not None else 2.0 * s.tau_deg
    rotation_ok = bool(summary.theta_free) or abs(float(wrap_deg(truth.theta_deg))) < limit_deg
    return bool(summary.converged and truth.norm_mm < s.success_mm and rotation_ok)


def _rounded(p: Pose2D) -> dict[str, float]:
    return {k: round(v, 4) for k, v in p.as_dict().items()}
