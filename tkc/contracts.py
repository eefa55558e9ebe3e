"""Run-time guards of the plugin contracts (:mod:`tkc.interfaces`): what a plugin hands the
pipeline is checked where it arrives, so a plugin that breaks its contract ends the run with one
sentence naming the plugin (its class and distribution) and suggesting ``tkc plugins --check``,
instead of an unexpected exception deep in a later stage.

* :func:`solver_result`: a solver's return value as a :class:`~tkc.types.SolverResult`. The
  contract before 0.2 was a ``(pose, rms)`` tuple with the inliers as a ``last_inliers``
  attribute; such a solver is adapted (its ``last_inliers`` still read) with one deprecation
  warning per class, and ``tkc plugins --check`` reports it as FAILED.
* :func:`check_descriptors`: the structure of a descriptor's output (type, torch tensors,
  ``desc [C, h, w]`` on the ``u [w]``, ``v [h]`` grid).
* :func:`search_warps`, :func:`refined_warp`, :func:`verdict`: what the registration stages
  (``tkc.search``, ``tkc.refiner``, ``tkc.verifier``) return. A wrong type or shape is a
  :class:`~tkc.errors.PluginError`; a non-finite warp or pose, or a hypothesis outside the prior, is
  a :class:`StageRefused` (a PluginError too): :class:`tkc.contact.ContactEstimator` refuses that
  estimate with its sentence (nothing moves). A few comparisons on ``2x3`` arrays per stage call.
"""
from __future__ import annotations

import math
import sys
from typing import Any, Callable

import numpy as np
import torch

from tkc import registry
from tkc.errors import PluginError
from tkc.registration import ContactResult, Hypothesis, Registered, RegistrationContext
from tkc.types import DenseDescriptors, Pose2D, SolverResult

CHECK_HINT = "run 'tkc plugins --check' to see what its contract asks"

_warned: set[type] = set()


def who(plugin: Any, kind: str) -> str:
    """``solver 'mine' (my_pkg.solve:Mine from my-dist 1.0)``: a plugin as a sentence names it."""
    name = str(getattr(plugin, "name", "") or type(plugin).__name__)
    info = registry.info(kind, name) if kind in registry.KINDS else None
    cls = f"{type(plugin).__module__}:{type(plugin).__qualname__}"
    return f"{kind} {name!r} ({cls}" + (f" from {info.dist} {info.version})" if info is not None else ")")


def solver_result(solver: Any, out: Any, warn: Callable[[str], Any] | None = None) -> SolverResult:
    """``solver.solve(...)``'s return value as a SolverResult.

    Raises:
        PluginError: neither a SolverResult nor a ``(Pose2D, rms)`` pair.
    """
    if isinstance(out, SolverResult):
        return out
    if isinstance(out, (tuple, list)) and len(out) == 2 and isinstance(out[0], Pose2D):
        if type(solver) not in _warned:
            _warned.add(type(solver))
            (warn or _stderr)(
                f"tkc: warning: {who(solver, 'solver')} returns a (pose, rms) tuple; solve() now returns "
                f"tkc.types.SolverResult(pose, rms, inliers) -- the tuple is adapted for now "
                f"({'its last_inliers attribute is read' if hasattr(solver, 'last_inliers') else 'every pair counts as an inlier'})")
        inl = getattr(solver, "last_inliers", None)
        return SolverResult(out[0], float(out[1]), None if inl is None else np.asarray(inl, bool))
    raise PluginError(f"{who(solver, 'solver')} returned {type(out).__name__} from solve(); it must return "
                      f"tkc.types.SolverResult(pose, rms, inliers); {CHECK_HINT}")


def check_descriptors(model: Any, d: Any, image_shape: tuple[int, ...]) -> None:
    """Raise PluginError unless ``d`` is DenseDescriptors with torch ``desc [C, h, w]``, ``u [w]``,
    ``v [h]`` for an image of ``image_shape`` (``[H, W, 3]``). Cheap: shapes and types only; a
    factorised subclass (tkc_dino's log-binning) is checked through ``channels``/``grid_shape``."""
    def bad(what: str) -> PluginError:
        return PluginError(f"{who(model, 'descriptor')} {what}; {CHECK_HINT}")

    if not isinstance(d, DenseDescriptors):
        raise bad(f"returned {type(d).__name__} from describe_one(), not tkc.types.DenseDescriptors")
    raw = vars(d).get("desc")  # None for a factorised subclass (its desc property builds the map: not read here)
    for field, value in (("desc", raw), ("u", d.u), ("v", d.v)):
        if value is not None and not isinstance(value, torch.Tensor):
            raise bad(f"returned DenseDescriptors.{field} as {type(value).__name__}, not a torch.Tensor "
                      f"(wrap arrays with torch.from_numpy)")
    shape = tuple(raw.shape) if raw is not None else (d.channels, *d.grid_shape)
    if len(shape) != 3 or shape[1:] != (len(d.v), len(d.u)):
        hint = " (channels last: desc must be [C, h, w])" if len(shape) == 3 and shape[:2] == (len(d.v), len(d.u)) else ""
        raise bad(f"returned desc of shape {list(shape)} for a grid of {len(d.v)} v x {len(d.u)} u values{hint}")
    if tuple(int(x) for x in d.image_size) != tuple(image_shape[:2]):
        raise bad(f"returned image_size {tuple(d.image_size)} for an image of {tuple(image_shape[:2])} (H, W)")


class StageRefused(PluginError):
    """A registration stage returned a value its contract forbids (a non-finite warp or pose, a
    hypothesis outside the prior). :meth:`refusal` is the estimate's reason (nothing moves);
    raised while the demonstration is prepared it ends the run like any PluginError."""

    def __init__(self, head: str) -> None:
        super().__init__(f"{head} while the demonstration was prepared; {CHECK_HINT}")
        self.head = head

    def refusal(self) -> str:
        """The refused estimate's reason: one sentence naming the stage plugin."""
        return f"{self.head}; the estimate is refused; {CHECK_HINT}"


def _stage_error(stage: Any, kind: str, what: str, refuse: bool = False) -> PluginError:
    """One sentence naming the stage plugin, what it returned and the check to run."""
    return StageRefused(f"{who(stage, kind)} {what}") if refuse else PluginError(f"{who(stage, kind)} {what}; {CHECK_HINT}")


def _shape_of(stage: Any, kind: str, call: str, x: Any) -> None:
    """Raise the stage's PluginError unless ``x`` is a ``2x3`` numpy array."""
    if not isinstance(x, np.ndarray):
        raise _stage_error(stage, kind, f"returned {type(x).__name__} from {call}, not a 2x3 numpy warp "
                                        f"(full-resolution goal -> current pixels)")
    if x.shape != (2, 3):
        raise _stage_error(stage, kind, f"returned a warp of shape {list(x.shape)} from {call}, not 2x3 "
                                        f"(full-resolution goal -> current pixels, without the homogeneous row)")
    if x.dtype.kind not in "fiu":
        raise _stage_error(stage, kind, f"returned a warp of dtype {x.dtype} from {call}, not a real number type")


def _non_finite(stage: Any, kind: str, call: str, x: np.ndarray) -> StageRefused:
    return StageRefused(f"{who(stage, kind)} returned a non-finite warp from {call} "
                        f"({', '.join(f'{v:.3g}' for v in np.asarray(x, np.float64).ravel())})")


def _warp(stage: Any, kind: str, call: str, x: Any) -> np.ndarray:
    """``x`` as a finite ``2x3`` warp, else the stage's error (wrong type or shape: a
    PluginError; NaN or inf: a StageRefused)."""
    _shape_of(stage, kind, call, x)
    if not math.isfinite(float(x.sum())):  # NaN or inf anywhere (six numbers: one sum)
        raise _non_finite(stage, kind, call, x)
    return x


def search_warps(stage: Any, out: Any, context: RegistrationContext) -> list[np.ndarray]:
    """The proposals of ``search.propose`` checked: a list (or tuple) of at most
    ``context.candidates`` finite ``2x3`` warps inside the prior (rotation within
    ``max_rotation_deg`` plus half an angle step, the rotation centre's shift within
    ``max_shift_mm`` plus one search cell along each axis: the grid's rounding)."""
    if not isinstance(out, (list, tuple)):
        raise _stage_error(stage, "search", f"returned {type(out).__name__} from propose(), not a list of 2x3 warps")
    if len(out) > context.candidates:
        raise _stage_error(stage, "search", f"returned {len(out)} warps from propose(); at most context.candidates = "
                                            f"{context.candidates}")
    for w in out:
        _shape_of(stage, "search", "propose()", w)
    if not out:
        return list(out)
    a = np.asarray(out, np.float64)  # [n, 2, 3]: every check at once
    if not math.isfinite(float(a.sum())):
        raise _non_finite(stage, "search", "propose()", next(w for w in out if not np.isfinite(w).all()))
    cal = context.calibration
    c = np.asarray(cal.center_px, np.float64)
    shift = a[:, :, :2] @ c + a[:, :, 2] - c  # [n, 2]: where each warp moves the rotation centre, px
    deg = np.degrees(np.arctan2(a[:, 1, 0], a[:, 0, 0]))
    mm_px = 0.5 * (float(cal.mm_per_px[0]) + float(cal.mm_per_px[1]))
    bad = (np.abs(deg) > context.max_rotation_deg + 0.5 * context.theta_step_deg + 1e-6) | \
          (np.abs(shift).max(1) > context.max_shift_mm / mm_px + context.coarse_scale)
    if bad.any():
        i = int(np.argmax(bad))
        mm = shift[i] * mm_px
        raise StageRefused(f"{who(stage, 'search')} proposed a hypothesis outside the prior ({deg[i]:+.2f} deg, shift "
                           f"({mm[0]:+.2f}, {mm[1]:+.2f}) mm in image axes; the prior is {context.max_rotation_deg:g} "
                           f"deg and {context.max_shift_mm:g} mm)")
    return list(out)


def refined_warp(stage: Any, out: Any) -> np.ndarray | None:
    """``refiner.refine``'s result checked: None (it failed) or a finite ``2x3`` warp."""
    return None if out is None else _warp(stage, "refiner", "refine()", out)


def _finite_pose(p: Any) -> bool:
    try:
        return all(math.isfinite(float(v)) for v in (p.x_mm, p.z_mm, p.theta_deg))
    except (TypeError, ValueError, AttributeError):
        return False


def verdict(stage: Any, res: Any, case: Registered, context: RegistrationContext) -> ContactResult:
    """``verifier.judge``'s result checked: a ContactResult whose ``best`` (None or a Hypothesis)
    has a finite ``2x3`` warp and a finite pose whose rotation is within the prior (or within that
    of the best it was given), and whose steps (``partial_pose``, ``cautious_pose``) and
    ``unconstrained_dir`` are finite."""
    if not isinstance(res, ContactResult):
        raise _stage_error(stage, "verifier", f"returned {type(res).__name__} from judge(), not a "
                                              f"tkc.registration.ContactResult")
    b = res.best
    if b is None:
        if res.verified:
            raise _stage_error(stage, "verifier", "returned a verified verdict without a best hypothesis from judge()")
        return res
    if not isinstance(b, Hypothesis) or not isinstance(b.pose, Pose2D):
        raise _stage_error(stage, "verifier", f"returned best = {type(b).__name__} from judge(), not a "
                                              f"tkc.registration.Hypothesis with a Pose2D pose")
    _warp(stage, "verifier", "judge() as best.warp", b.warp)
    for name, p in (("best.pose", b.pose), ("partial_pose", res.partial_pose), ("cautious_pose", res.cautious_pose)):
        if p is not None and not _finite_pose(p):
            raise _stage_error(stage, "verifier", f"returned a non-finite {name} from judge() ({p})", refuse=True)
    d = res.unconstrained_dir
    if d is not None and not (len(d) == 2 and all(math.isfinite(float(v)) for v in d)):
        raise _stage_error(stage, "verifier", f"returned a non-finite unconstrained_dir from judge() ({d})", refuse=True)
    limit = max(context.max_rotation_deg, abs(case.best.pose.theta_deg)) + 1e-6
    if abs(b.pose.theta_deg) > limit:
        raise _stage_error(stage, "verifier", f"vouched for a pose outside the prior from judge() "
                                              f"({b.pose.theta_deg:+.2f} deg; the prior is "
                                              f"{context.max_rotation_deg:g} deg)", refuse=True)
    return res


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr)
