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
"""
from __future__ import annotations

import sys
from typing import Any, Callable

import numpy as np
import torch

from tkc import registry
from tkc.errors import PluginError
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


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr)
