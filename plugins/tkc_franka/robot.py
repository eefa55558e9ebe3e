"""The Franka robot (Panda or FR3) through franky-control.

All motion is relative to the end effector; the sensor plane maps to two EE axes
(:mod:`tkc_franka.mapping`). Every motion is bounded here as well as in the loop: per step,
in total from the pose at connect, and by a workspace box in the base frame. Any franky error
stops the arm, clears the error once (``recover_from_errors``) and ends the run with a
:class:`~tkc.errors.HardwareError`; a Ctrl-C during a move stops the arm and ends the run as
interrupted (:func:`_sigint_noted`).
"""
from __future__ import annotations

import contextlib
import logging
import math
import signal
import threading
from types import ModuleType
from typing import Annotated, Any, Callable, Iterator, Sequence, TypeVar

import numpy as np

from tkc.errors import ConfigError, HardwareError, SafetyError
from tkc.interfaces import Robot
from tkc.settings import Range, checked
from tkc.types import Pose2D

from tkc_franka.mapping import PlaneMapping, as_box, rotation_angle_deg

#: a bound, speed or force of the robot: a finite number > 0 (checked with the other options)
_Positive = Annotated[float, Range(gt=0)]

log = logging.getLogger(__name__)
T = TypeVar("T")

INSTALL_HINT = (
    "install franky-control ('pip install franky-control': its wheel drives a Franka Research 3); "
    "a Franka Emika Panda (system 4.x) needs franky built against libfranka 0.9.2 "
    "(see docs/hardware.md)"
)


def load_franky() -> ModuleType:
    """Import franky lazily so tkc works without it; the boundary tests replace this."""
    try:
        import franky  # type: ignore[import-not-found]
    except ImportError as e:
        raise ConfigError(f"robot=franka needs the franky package, which is not installed ({e}); {INSTALL_HINT}") from None
    return franky


def _first_line(e: BaseException) -> str:
    """libfranka messages carry extra lines (e.g. control_command_success_rate); keep the first."""
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


@contextlib.contextmanager
def _sigint_noted() -> Iterator[list[BaseException]]:
    """Note what the SIGINT (or SIGTERM, SIGHUP) handler raises while franky waits for the arm.

    franky's ``join_motion`` runs Python's signal handlers while it waits; when one raises
    (Ctrl-C: KeyboardInterrupt), franky preempts the motion and raises its own exception
    (libfranka's "Move command preempted!") in place of the KeyboardInterrupt. The list yielded
    holds what the handler raised, so the caller can raise it again. The previous handler is
    chained (it decides whether a SIGINT interrupts) and restored on exit; outside the main
    thread, or when SIGINT is ignored or not handled by Python, nothing is installed.
    """
    raised: list[BaseException] = []
    if threading.current_thread() is not threading.main_thread():
        yield raised
        return
    # SIGTERM and SIGHUP too: tkc's handler raises them as a KeyboardInterrupt (tkc.jobguard.signals_interrupt)
    sigs = [s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
            if s is not None and callable(signal.getsignal(s))]
    saved = {s: signal.getsignal(s) for s in sigs}

    def note(signum: int, frame: Any) -> Any:
        try:
            return saved[signum](signum, frame)
        except BaseException as e:
            raised.append(e)
            raise

    for s in sigs:
        signal.signal(s, note)
    try:
        yield raised
    finally:
        for s, previous in saved.items():
            signal.signal(s, previous)


class FrankaRobot(Robot):
    """A Franka arm and gripper.

    Args:
        ip: robot (FCI) address; ``null`` only with ``dry_run`` (no robot at all).
        relative_dynamics_factor: velocity/acceleration/jerk scale in (0, 1].
        x_axis, z_axis: EE axes of the plane's +x_mm and +z_mm ("+y", "-z", or a 3-vector).
        rotation_axis: EE axis of +theta_deg; default ``x_axis x z_axis``.
        max_step_mm, max_step_deg: largest single move.
        max_total_mm, max_total_deg: largest offset from the pose at connect.
        workspace_min_m, workspace_max_m: TCP box in the base frame, metres (both or neither).
        gripper_speed_mps: finger speed, m/s.
        grasp_force_n: grasp force, N.
        epsilon_inner_mm, epsilon_outer_mm: the grasp succeeds if the measured width lies in
            ``(width - inner, width + outer)``.
        release_margin_mm: open to the grasp width plus this margin; ``null`` opens fully.
        motion_timeout_s, gripper_timeout_s: longest wait for one arm / gripper command.
        dry_run: log every command and move a virtual pose; sends nothing that moves (with an
            ``ip`` it still connects to read the real start pose and width).
        realtime: require a realtime kernel (franky's RealtimeConfig.Enforce).
    """

    is_hardware = True

    @checked("robot")
    def __init__(
        self,
        ip: str | None = "172.16.0.2",
        relative_dynamics_factor: Annotated[float, Range(gt=0, le=1)] = 0.05,
        x_axis: Any = "+y",
        z_axis: Any = "+z",
        rotation_axis: Any = None,
        max_step_mm: _Positive = 6.0,
        max_step_deg: _Positive = 15.0,
        max_total_mm: _Positive = 15.0,
        max_total_deg: _Positive = 30.0,
        workspace_min_m: Sequence[float] | None = None,
        workspace_max_m: Sequence[float] | None = None,
        gripper_speed_mps: _Positive = 0.05,
        grasp_force_n: _Positive = 20.0,
        epsilon_inner_mm: float = 5.0,
        epsilon_outer_mm: float = 5.0,
        release_margin_mm: Annotated[float, Range(ge=0)] | None = 10.0,
        motion_timeout_s: float = 30.0,
        gripper_timeout_s: float = 15.0,
        dry_run: bool = False,
        realtime: bool = False,
    ) -> None:
        if ip in (None, "") and not dry_run:
            raise ConfigError("robot=franka needs robot.ip=ADDRESS (or robot.dry_run=true to run without a robot)")
        self.ip = None if ip in (None, "") else str(ip)
        self.relative_dynamics_factor = float(relative_dynamics_factor)
        self.mapping = PlaneMapping.from_config(x_axis, z_axis, rotation_axis)
        self.max_step_mm, self.max_step_deg = float(max_step_mm), float(max_step_deg)
        self.max_total_mm, self.max_total_deg = float(max_total_mm), float(max_total_deg)
        self.workspace = as_box(workspace_min_m, workspace_max_m)
        self.gripper_speed = float(gripper_speed_mps)
        self.grasp_force = float(grasp_force_n)
        self.eps_inner_mm, self.eps_outer_mm = float(epsilon_inner_mm), float(epsilon_outer_mm)
        self.release_margin_mm = None if release_margin_mm is None else float(release_margin_mm)
        self.motion_timeout_s, self.gripper_timeout_s = float(motion_timeout_s), float(gripper_timeout_s)
        self.dry_run = bool(dry_run)
        self.realtime = bool(realtime)
        self._franky: ModuleType | None = None
        self._robot: Any = None
        self._gripper: Any = None
        self._connected = False
        self._start = np.eye(4)
        self._reference = np.eye(4)
        self._virtual = np.eye(4)
        self._virtual_width_mm: float | None = None
        self._last_grasp_mm: float | None = None
        #: every command, as logged (dry run or not): ("move", Pose2D) / ("grasp", mm) / ("release", mm|None)
        self.commands: list[tuple[str, Any]] = []

    # -- connection --------------------------------------------------------------------------
    def connect(self) -> None:
        if self._connected:
            return
        if self.ip is not None:
            fr = self._franky = load_franky()
            rt = fr.RealtimeConfig.Enforce if self.realtime else fr.RealtimeConfig.Ignore
            try:
                self._robot = fr.Robot(self.ip, realtime_config=rt)
                self._robot.relative_dynamics_factor = self.relative_dynamics_factor
                self._gripper = fr.Gripper(self.ip)
            except fr.IncompatibleVersionException as e:
                raise HardwareError(
                    f"franky's libfranka does not speak this robot's protocol ({_first_line(e)}); {INSTALL_HINT}"
                ) from None
            except fr.Exception as e:
                raise HardwareError(
                    f"could not connect to the Franka at {self.ip} ({_first_line(e)}); check the cable and robot.ip, that "
                    f"FCI is activated in Desk and the brakes are open"
                ) from None
            if self._robot.has_errors and not self.dry_run:
                log.warning("the robot reports errors at connect; recovering")
                self._robot.recover_from_errors()
            self._start = self._read_pose()
        self._virtual = self._start.copy()
        self._reference = self._start.copy()
        self._connected = True
        log.info("franka %s connected%s", self.ip or "(none)", " in DRY RUN: nothing will move" if self.dry_run else "")

    def disconnect(self) -> None:
        self._robot = None
        self._gripper = None
        self._connected = False

    def _require(self) -> None:
        if not self._connected:
            self.connect()

    # -- state -------------------------------------------------------------------------------
    def _read_pose(self) -> np.ndarray:
        return np.asarray(self._robot.current_cartesian_state.pose.end_effector_pose.matrix, dtype=np.float64)

    def ee_pose(self) -> np.ndarray:
        """Current 4x4 TCP pose in the base frame (metres); the virtual pose in a dry run."""
        self._require()
        if self.dry_run or self._robot is None:
            return self._virtual.copy()
        return self._read_pose()

    def set_reference(self) -> None:
        """Make the current pose the reference of :meth:`plane_offset` (the demonstrated grasp)."""
        self._reference = self.ee_pose()

    def plane_offset(self, reference: np.ndarray | None = None) -> Pose2D:
        """The gripper's offset from ``reference`` (default: :meth:`set_reference`'s pose) in the
        plane, from the robot's kinematics (mm, deg)."""
        ref = self._reference if reference is None else reference
        return self.mapping.from_ee(np.linalg.inv(ref) @ self.ee_pose())

    def gripper_width_mm(self) -> float | None:
        self._require()
        if self._gripper is None:
            return self._virtual_width_mm
        return float(self._gripper.width) * 1000.0

    # -- safety ------------------------------------------------------------------------------
    def check_motion(self, command: Pose2D) -> np.ndarray:
        """The 4x4 EE-relative motion for ``command`` if it stays within every bound, else SafetyError."""
        if command.norm_mm > self.max_step_mm + 1e-9 or abs(command.theta_deg) > self.max_step_deg + 1e-9:
            raise SafetyError(
                f"refusing a robot step of {command.norm_mm:.2f} mm / {command.theta_deg:.2f} deg: the limit is "
                f"{self.max_step_mm:g} mm / {self.max_step_deg:g} deg (robot.max_step_mm, robot.max_step_deg)"
            )
        rel = self.mapping.to_ee(command)
        target = self.ee_pose() @ rel
        total = np.linalg.inv(self._start) @ target
        total_mm = float(np.linalg.norm(total[:3, 3]) * 1000.0)
        total_deg = rotation_angle_deg(total[:3, :3])
        if total_mm > self.max_total_mm + 1e-9 or total_deg > self.max_total_deg + 1e-9:
            raise SafetyError(
                f"refusing a robot step that would end {total_mm:.2f} mm / {total_deg:.2f} deg from the start pose: "
                f"the limit is {self.max_total_mm:g} mm / {self.max_total_deg:g} deg (robot.max_total_mm, "
                f"robot.max_total_deg); check the estimate or re-demonstrate"
            )
        if self.workspace is not None and (self.ip is not None or not self.dry_run):
            lo, hi = self.workspace
            p = target[:3, 3]
            if np.any(p < lo) or np.any(p > hi):
                raise SafetyError(
                    f"refusing a robot step to {np.round(p, 4).tolist()} m: outside the workspace box "
                    f"{lo.tolist()}..{hi.tolist()} m (robot.workspace_min_m, robot.workspace_max_m)"
                )
        return rel

    # -- franky calls ------------------------------------------------------------------------
    def _guard(self, what: str, fn: Callable[[], T]) -> T:
        """Run a franky call; on any franky error stop, recover once, raise HardwareError. A
        Ctrl-C stops the arm too and is raised again, also where franky turned it into its own
        exception or swallowed it (:func:`_sigint_noted`)."""
        fr = self._franky
        assert fr is not None
        with _sigint_noted() as interrupt:
            try:
                result = fn()
            except KeyboardInterrupt:  # Ctrl-C while the arm moves: stop it before the run ends
                log.warning("interrupted during %s: stopping the arm", what)
                self._stop_and_recover()
                raise
            except fr.Exception as e:
                if interrupt:  # franky preempted the motion for the Ctrl-C ("Move command preempted!")
                    log.warning("interrupted during %s (franky: %s): stopping the arm", what, _first_line(e))
                    self._stop_and_recover()
                    raise interrupt[0] from None
                log.error("franka %s failed: %s", what, e)
                recovered = self._stop_and_recover()
                raise HardwareError(
                    f"the Franka failed during {what} ({_first_line(e)}); the arm was stopped and "
                    f"{'its error cleared' if recovered else 'error recovery FAILED (use Desk)'}; check the "
                    f"object and the surroundings before the next run"
                ) from None
            if interrupt:  # franky swallowed the handler's exception and finished the call
                log.warning("interrupted during %s: stopping the arm", what)
                self._stop_and_recover()
                raise interrupt[0] from None
            return result

    def _stop_and_recover(self) -> bool:
        fr = self._franky
        assert fr is not None
        try:
            self._robot.stop()
        except fr.Exception as e:  # stopping a robot in reflex can itself raise
            log.warning("robot.stop() raised %s", e)
        try:
            return bool(self._robot.recover_from_errors())
        except fr.Exception as e:
            log.error("recover_from_errors() raised %s", e)
            return False

    def _gripper_call(self, what: str, start: Callable[[], Any]) -> bool:
        """Start an asynchronous gripper command and wait for it with a timeout."""
        fr = self._franky
        assert fr is not None
        try:
            fut = start()
            try:
                finished = fut.wait(self.gripper_timeout_s)
            except KeyboardInterrupt:  # Ctrl-C while the fingers move: stop them before the run ends
                try:
                    self._gripper.stop()
                except fr.Exception:
                    pass
                raise
            if not finished:
                try:
                    self._gripper.stop()
                except fr.Exception:
                    pass
                raise HardwareError(
                    f"the gripper did not finish {what} within {self.gripper_timeout_s:g} s; check the fingers for "
                    f"obstructions, home the gripper in Desk, then rerun"
                )
            return bool(fut.get())
        except fr.Exception as e:
            raise HardwareError(f"the gripper failed during {what} ({_first_line(e)}); home it in Desk, then rerun") from None

    # -- the Robot interface -----------------------------------------------------------------
    def move_relative(self, command: Pose2D) -> None:
        self._require()
        rel = self.check_motion(command)
        self.commands.append(("move", command))
        if self.dry_run:
            log.info("DRY RUN move_relative x=%.3f mm z=%.3f mm theta=%.3f deg", command.x_mm, command.z_mm, command.theta_deg)
            self._virtual = self._virtual @ rel
            return
        fr = self._franky
        assert fr is not None
        log.info("move_relative x=%.3f mm z=%.3f mm theta=%.3f deg", command.x_mm, command.z_mm, command.theta_deg)
        motion = fr.CartesianMotion(fr.Affine(rel), fr.ReferenceType.Relative)

        def run() -> None:
            self._robot.move(motion, asynchronous=True)
            if not self._robot.join_motion(self.motion_timeout_s):
                raise fr.CommandException(f"motion not finished after {self.motion_timeout_s:g} s")

        self._guard(f"a relative move {command.as_dict()}", run)

    def grasp(self, width_mm: float) -> None:
        self._require()
        width_mm = float(width_mm)
        if not math.isfinite(width_mm) or width_mm < 0:
            raise ConfigError(f"grasp width must be a non-negative number of mm, got {width_mm}")
        self.commands.append(("grasp", width_mm))
        self._last_grasp_mm = width_mm
        if self.dry_run:
            log.info("DRY RUN grasp width=%.2f mm force=%.1f N", width_mm, self.grasp_force)
            self._virtual_width_mm = width_mm
            return
        g = self._gripper
        ok = self._gripper_call(
            f"a grasp at {width_mm:.1f} mm",
            lambda: g.grasp_async(width_mm / 1000.0, self.gripper_speed, self.grasp_force,
                                  self.eps_inner_mm / 1000.0, self.eps_outer_mm / 1000.0),
        )
        if not ok:
            measured = float(g.width) * 1000.0
            raise HardwareError(
                f"the gripper did not grasp the object at {width_mm:.1f} mm (fingers at {measured:.1f} mm, accepted "
                f"{width_mm - self.eps_inner_mm:.1f}..{width_mm + self.eps_outer_mm:.1f} mm); check that the object "
                f"is between the fingers, or widen robot.epsilon_inner_mm / robot.epsilon_outer_mm"
            )

    def release(self) -> None:
        self._require()
        target = None
        if self.release_margin_mm is not None and self._last_grasp_mm is not None:
            target = self._last_grasp_mm + self.release_margin_mm
        self.commands.append(("release", target))
        if self.dry_run:
            log.info("DRY RUN release to %s", "fully open" if target is None else f"{target:.1f} mm")
            self._virtual_width_mm = target
            return
        g = self._gripper
        if target is None:
            ok = self._gripper_call("opening", lambda: g.open_async(self.gripper_speed))
        else:
            w = min(target / 1000.0, float(g.max_width))
            ok = self._gripper_call("opening", lambda: g.move_async(w, self.gripper_speed))
        if not ok:
            raise HardwareError("the gripper did not open; check the fingers for obstructions, home it in Desk, then rerun")
