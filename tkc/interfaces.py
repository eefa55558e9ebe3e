"""The plugin contracts. A plugin is a class (or factory) registered under an entry-point
group (``tkc.descriptor``, ``tkc.correspondence``, ``tkc.solver``, ``tkc.search``,
``tkc.refiner``, ``tkc.verifier``, ``tkc.sensor``, ``tkc.robot``); the registry calls it with the options of its config node as keyword
arguments, plus ``context=`` (:class:`tkc.registry.BuildContext`) if it accepts one.

Sensors and robots are :class:`Device` s (as lerobot's cameras and robots): ``connect`` /
``disconnect`` (idempotent), ``is_connected``, ``is_hardware`` and ``with device: ...``.
Optional capabilities are explicit runtime-checkable Protocols, tested with ``isinstance``:
:class:`Demonstrable` (go to the demonstrated grasp), :class:`GroundTruth` (the true offset; used only
where :func:`truth_observed`: the sensor images the world the truth is of) and
:class:`KinematicOffset` (the gripper's measured offset from a reference grasp). A class has a
capability when it has the methods; subclassing the Protocol only documents it.
:mod:`tkc.testing` checks a plugin against its contract.
"""
from __future__ import annotations

import abc
from typing import Any, Callable, Protocol, Sequence, runtime_checkable

import numpy as np

from tkc.registration import ContactResult, Hypothesis, Pyramid, Registered, RegistrationContext
from tkc.types import DenseDescriptors, Image, Matches, Pose2D, SolverResult


class DescriptorModel(abc.ABC):
    """f^D: image -> dense descriptors on a known pixel grid."""

    #: name printed in tables; set by the registry to the entry-point name.
    name: str = ""

    @abc.abstractmethod
    def describe(self, images: Sequence[Image]) -> list[DenseDescriptors]:
        """Describe a batch of uint8 ``[H, W, 3]`` RGB images (all of one size)."""

    def describe_one(self, image: Image) -> DenseDescriptors:
        return self.describe([image])[0]


class Correspondence(abc.ABC):
    """f^C: goal descriptors, current descriptors, goal keypoints -> current keypoints."""

    name: str = ""

    @abc.abstractmethod
    def match(self, goal: DenseDescriptors, current: DenseDescriptors, goal_uv: np.ndarray) -> Matches:
        """Find each goal keypoint ``goal_uv`` ``[K, 2]`` (u, v pixels) in ``current``."""


class DisplacementSolver(abc.ABC):
    """Keypoint pairs in the gripper plane (mm) -> rigid motion of the object."""

    name: str = ""
    #: fewest keypoint pairs the solver needs.
    min_points: int = 2
    #: most keypoint pairs it accepts (None = any); the pipeline proposes no extras beyond it.
    max_points: int | None = None

    @abc.abstractmethod
    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> SolverResult:
        """Fit ``T`` with ``current_mm ~ T.apply(goal_mm)`` from inputs ``[K, 2]`` (mm), ``[K]`` (scores).

        Returns ``SolverResult(pose=T, rms=RMS residual of the kept pairs in mm (inf = no fit),
        inliers=[K] bool of the pairs kept, or None = all)``."""


# ---- the registration stages: dense fields -> verified pose (frames: tkc.registration) ----------------

class GlobalSearch(abc.ABC):
    """Proposals over (x, z, theta) from the whole field, within the context's prior."""

    name: str = ""

    @abc.abstractmethod
    def prepare(self, goal: Pyramid, context: RegistrationContext) -> Any:
        """What depends on the goal only, once per demonstration; returned, and passed back to
        :meth:`propose` (the stage keeps no state)."""

    @abc.abstractmethod
    def propose(self, prepared: Any, current: Pyramid, context: RegistrationContext) -> list[np.ndarray]:
        """Separated candidate warps ``[2, 3]`` (full-resolution goal -> current pixels:
        ``current(W x) ~ goal(x)``), best first, at most ``context.candidates``."""


class Refiner(abc.ABC):
    """Direct alignment of a field at one scale, started at a warp."""

    name: str = ""

    @abc.abstractmethod
    def refine(self, goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int,
               iterations: int = 60, eps: float = 1e-6, blur: int = 1) -> np.ndarray | None:
        """``goal``/``current``: fields ``[h, w, C]`` at ``scale`` pixels per cell; ``warp`` and the
        result ``[2, 3]`` in full-resolution goal -> current pixels; None when it fails."""


#: ``register(current) -> the refined best hypothesis`` (or None): the search and refinement as the
#: pipeline runs them, for a verifier that measures the goal's chance level on surrogates
RegisterFn = Callable[[Pyramid], "Hypothesis | None"]


class Verifier(abc.ABC):
    """The verdict: does the best pose explain the image, and does anything else explain it as well?"""

    name: str = ""

    @abc.abstractmethod
    def prepare(self, goal: Pyramid, context: RegistrationContext, register: RegisterFn) -> Any:
        """The goal's own evidence (chance level, repeats, information matrix), once per
        demonstration; returned and passed back to :meth:`judge`."""

    @abc.abstractmethod
    def judge(self, prepared: Any, case: Registered, context: RegistrationContext,
              refiner: Refiner | None) -> ContactResult:
        """The verdict on ``case``; ``best`` of the result is the pose it vouches for (goal ->
        current, gripper mm and deg), ``refiner`` (None: refinement off) for rivals it re-aligns."""


class Device(abc.ABC):
    """What sensors and robots share: a lifecycle and whether it is real hardware.

    ``connect()`` and ``disconnect()`` are idempotent; ``with device:`` connects and always
    disconnects. The default ``is_connected`` follows this base class's ``connect`` /
    ``disconnect``; a device that overrides them without calling ``super()`` overrides
    ``is_connected`` too (:func:`tkc.testing.check_device` checks it).
    """

    name: str = ""
    #: True for real hardware: a run with any hardware device is refused under a parallel launcher.
    is_hardware: bool = False
    _connected: bool = False

    def connect(self) -> None:
        """Open the device (idempotent)."""
        self._connected = True

    def disconnect(self) -> None:
        """Release the device (idempotent)."""
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return bool(self._connected)

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()


class Sensor(Device):
    """A tactile camera: a :class:`Device` whose ``capture()`` gives the newest frame.

    A sensor declares the geometry it delivers (image size, mm per pixel): :attr:`profile` names a
    :mod:`tkc.profiles` geometry, or its config sets ``sensor.profile`` / ``sensor.calibration``;
    a sensor that does neither is refused in one sentence (:func:`tkc.profiles.sensor_geometry`).
    """

    #: the :mod:`tkc.profiles` name of the geometry it delivers (``gelsight_mini``, ``digit``);
    #: None = it declares none, and its config must set ``sensor.profile`` or ``sensor.calibration``.
    profile: str | None = None

    @abc.abstractmethod
    def capture(self) -> Image:
        """The newest frame, uint8 ``[H, W, 3]`` RGB, after the adapter's crop and resize."""


class Robot(Device):
    """A gripper that can release, shift in its own plane, and re-grasp (a :class:`Device`).

    All motion is relative to the current gripper frame; safety bounds are enforced by the
    loop before a command reaches ``move_relative`` and may be enforced again by the adapter.
    """

    @abc.abstractmethod
    def grasp(self, width_mm: float) -> None:
        """Close the gripper on the object at the demonstrated width; raise HardwareError on failure."""

    @abc.abstractmethod
    def release(self) -> None:
        """Open the gripper."""

    @abc.abstractmethod
    def move_relative(self, command: Pose2D) -> None:
        """Move the gripper by ``command`` expressed in its current frame (mm, deg)."""

    def gripper_width_mm(self) -> float | None:
        """Current finger opening in mm, if known."""
        return None


def hardware_devices(*devices: object) -> list[object]:
    """The devices among ``devices`` that are real hardware (``is_hardware``)."""
    return [d for d in devices if bool(getattr(d, "is_hardware", False))]


@runtime_checkable
class Demonstrable(Protocol):
    """Optional robot capability: put the gripper at the demonstrated grasp, then start a
    trial from a perturbed grasp (the simulator; a real robot is demonstrated by hand)."""

    def go_to_demonstration(self) -> None:
        """Grasp exactly at the demonstrated pose."""
        ...

    def start_trial(self) -> None:
        """Release and re-grasp at the trial's initial offset."""
        ...


@runtime_checkable
class GroundTruth(Protocol):
    """Optional capability of simulators and recorded datasets: the true dP.
    Only logged and scored; the pipeline never reads it."""

    def true_offset(self) -> Pose2D:
        """The gripper's true offset from the demonstrated grasp (mm, deg)."""
        ...


def truth_observed(sensor: object, robot: object) -> bool:
    """Whether ``robot``'s ground truth is the truth of what ``sensor`` images: ``robot`` is a
    :class:`GroundTruth` and, if it has ``observed_by(sensor) -> bool`` (the simulator: the sensor
    renders the robot's world), that says yes. A real or replay sensor never sees a simulated
    world, so its images get no simulated truth (no ``true (...)``, no ``true_offset``)."""
    if not isinstance(robot, GroundTruth):
        return False
    check = getattr(robot, "observed_by", None)
    return True if check is None else bool(check(sensor))


def no_truth_reason(sensor: object, robot: object) -> str | None:
    """One sentence when ``robot`` has ground truth that ``sensor`` does not observe, else None."""
    if not isinstance(robot, GroundTruth) or truth_observed(sensor, robot):
        return None
    return (f"no ground truth: sensor={getattr(sensor, 'name', '') or type(sensor).__name__} does not observe the "
            f"simulated world of robot={getattr(robot, 'name', '') or type(robot).__name__} (its true offset is not "
            f"of these images)")


@runtime_checkable
class KinematicOffset(Protocol):
    """Optional robot capability: the gripper's in-plane offset from a reference grasp measured
    by its own kinematics (``tkc calibrate`` and ``tkc record`` use it instead of the command)."""

    def set_reference(self) -> None:
        """Remember the current gripper pose as the reference."""
        ...

    def plane_offset(self) -> Pose2D:
        """The gripper's offset from the reference, in its plane (mm, deg)."""
        ...
