"""The paper's correspondence f^C: cosine similarity of each goal keypoint's descriptor against
every current descriptor, argmax."""
from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
import torch
import torch.nn.functional as F

from tkc.interfaces import Correspondence
from tkc.settings import Range, checked
from tkc.types import DenseDescriptors, Matches


def similarity_maps(goal: DenseDescriptors, current: DenseDescriptors, goal_uv: np.ndarray) -> torch.Tensor:
    """Cosine similarity ``[K, h, w]`` of the K goal-keypoint descriptors to every current cell.

    Only K queries are compared (no all-pairs matrix); target lengths are computed once per
    descriptor map (:meth:`DenseDescriptors.norms`).
    """
    q = F.normalize(goal.at(goal_uv).float(), dim=1)  # [K, C]
    h, w = current.grid_shape
    return (current.dot(q) / current.norms()).reshape(-1, h, w)


class ArgmaxCorrespondence(Correspondence):
    """Best cell per keypoint, optionally refined to sub-cell precision.

    Args:
        subpixel: fit a parabola through the similarity around the peak along each axis.
        keep_heatmaps: return the ``[K, h, w]`` similarity maps (for pictures).
        mutual: cycle check: match each found location back into the goal image; a match whose
            back-match lands more than ``mutual_px`` from its goal keypoint is marked invalid
            (this catches the paper's left/right corner confusion at the sensor boundary).
        mutual_px: tolerance of the cycle check, pixels of the source image.
        refine: ``"none"`` or ``"ncc"``: refine each match to sub-pixel precision by normalised
            cross-correlation of the goal patch around the keypoint within ``refine_radius_px`` of
            the coarse match (needs ``DenseDescriptors.image``; removes the grid quantisation, e.g.
            4 px = 0.25 mm for stride-4 descriptors).
        refine_patch_px: side of the square template, px (odd).
        refine_radius_px: search radius around the coarse match, px.
    """

    @checked("correspondence")
    def __init__(self, subpixel: bool = False, keep_heatmaps: bool = True, mutual: bool = True,
                 mutual_px: Annotated[float, Range(gt=0)] = 12.0, refine: Literal["none", "ncc"] = "none",
                 refine_patch_px: Annotated[int, Range(ge=3, le=201)] = 41,
                 refine_radius_px: Annotated[int, Range(ge=1, le=100)] = 8) -> None:
        self.subpixel = bool(subpixel)
        self.keep_heatmaps = bool(keep_heatmaps)
        self.mutual, self.mutual_px = bool(mutual), float(mutual_px)
        self.refine, self.patch, self.radius = refine, int(refine_patch_px) | 1, int(refine_radius_px)

    @torch.inference_mode()
    def match(self, goal: DenseDescriptors, current: DenseDescriptors, goal_uv: np.ndarray) -> Matches:
        sim = similarity_maps(goal, current, goal_uv)
        k, h, w = sim.shape
        flat = sim.reshape(k, -1)
        score, idx = flat.max(dim=1)
        iy, ix = (idx // w).cpu().numpy(), (idx % w).cpu().numpy()
        u = current.u.cpu().double().numpy()
        v = current.v.cpu().double().numpy()
        cu, cv = u[ix].copy(), v[iy].copy()
        if self.subpixel:
            s = sim.cpu().double().numpy()
            for i in range(k):
                cu[i] += _parabola(s[i, iy[i], :], ix[i]) * _spacing(u)
                cv[i] += _parabola(s[i, :, ix[i]], iy[i]) * _spacing(v)
        current_uv = np.stack([cu, cv], axis=1)
        if self.refine == "ncc" and goal.image is not None and current.image is not None:
            current_uv = np.stack([refine_ncc(goal.image, current.image, g, c, self.patch, self.radius)
                                   for g, c in zip(np.asarray(goal_uv, float), current_uv)])
        valid = None
        if self.mutual:
            back = similarity_maps(current, goal, np.stack([u[ix], v[iy]], axis=1)).reshape(k, -1).argmax(dim=1)
            gw = goal.grid_shape[1]
            bu = goal.u.cpu().double().numpy()[(back % gw).cpu().numpy()]
            bv = goal.v.cpu().double().numpy()[(back // gw).cpu().numpy()]
            dist = np.hypot(bu - np.asarray(goal_uv)[:, 0], bv - np.asarray(goal_uv)[:, 1])
            valid = dist <= self.mutual_px
        return Matches(
            goal_uv=np.asarray(goal_uv, dtype=np.float64),
            current_uv=current_uv,
            scores=score.float().cpu().numpy().astype(np.float64),
            heatmaps=sim.float().cpu().numpy() if self.keep_heatmaps else None,
            valid=valid,
        )


def _spacing(coords: np.ndarray) -> float:
    return float(coords[1] - coords[0]) if len(coords) > 1 else 0.0


def _parabola(line: np.ndarray, i: int) -> float:
    """Sub-sample offset in (-0.5, 0.5) of a peak at index i of a 1-D profile."""
    if i <= 0 or i >= len(line) - 1:
        return 0.0
    a, b, c = line[i - 1], line[i], line[i + 1]
    den = a - 2 * b + c
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den < 0 else 0.0


def refine_ncc(goal: np.ndarray, current: np.ndarray, g_uv: np.ndarray, c_uv: np.ndarray, patch: int,
               radius: int) -> np.ndarray:
    """Sub-pixel location ``[2]`` (u, v) of the goal patch around ``g_uv`` near ``c_uv`` in ``current``.

    Returns ``c_uv`` unchanged when either window leaves the image or the correlation is flat.
    """
    import cv2

    half = patch // 2
    gu, gv = int(round(g_uv[0])), int(round(g_uv[1]))
    cu, cv_ = int(round(c_uv[0])), int(round(c_uv[1]))
    h, w = goal.shape[:2]
    if not (half <= gu < w - half and half <= gv < h - half):
        return c_uv
    r = half + radius
    if not (r <= cu < w - r and r <= cv_ < h - r):
        return c_uv
    gray = lambda im: cv2.cvtColor(np.ascontiguousarray(im), cv2.COLOR_RGB2GRAY).astype(np.float32)
    tpl = gray(goal[gv - half: gv + half + 1, gu - half: gu + half + 1])
    win = gray(current[cv_ - r: cv_ + r + 1, cu - r: cu + r + 1])
    if tpl.std() < 1e-3:
        return c_uv
    res = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED)  # [2r-patch+2]^2 = [2*radius+1]^2
    _, _, _, (px, py) = cv2.minMaxLoc(res)
    dx = _parabola(res[py, :], px)
    dy = _parabola(res[:, px], py)
    return np.array([cu + (px - radius) + dx + (g_uv[0] - gu), cv_ + (py - radius) + dy + (g_uv[1] - gv)])
