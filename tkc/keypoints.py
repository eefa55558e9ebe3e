"""Automatic keypoint proposal (the paper's future work), generic over any descriptor model.

A good goal keypoint is one whose match is unambiguous: its descriptor is unlike the
descriptor anywhere else in the image (outside its own small neighbourhood, where
descriptors are naturally similar). Keypoints also keep away from the border (a shifted
object must stay in view) and spread apart (a longer baseline gives a better angle).

Distinctiveness of grid cell i:  s_i = 1 - max_{j : |p_j - p_i| > exclusion_px} cos(d_i, d_j).
"""
from __future__ import annotations

import math

import cv2
import numpy as np
import torch

from tkc.alignment import contact_strength
from tkc.errors import InputError
from tkc.types import DenseDescriptors, Image


def _grid_subsample(h: int, w: int, max_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of a regular sub-grid with at most ``max_cells`` cells."""
    step = max(1, math.ceil(math.sqrt(h * w / max(1, max_cells))))
    return np.arange(0, h, step), np.arange(0, w, step)


def distinctiveness(
    desc: DenseDescriptors,
    exclusion_px: float = 16.0,
    max_candidates: int = 3000,
    max_reference: int = 8000,
    chunk: int = 512,
) -> tuple[np.ndarray, np.ndarray]:
    """Distinctiveness of (a sub-grid of) the descriptor cells.

    Args:
        desc: dense descriptors ``[C, h, w]`` on pixel grid ``u`` ``[w]``, ``v`` ``[h]``.
        exclusion_px: neighbours closer than this (pixels) do not count as "elsewhere".
        max_candidates, max_reference: sub-grid sizes that bound the cost
            (``max_candidates x max_reference x C`` multiply-adds).
    Returns:
        ``(uv, score)``: candidate pixels ``[N, 2]`` (u, v) and their scores ``[N]`` in [0, 2]
        (higher is more distinctive; ``-inf`` for cells with an empty descriptor).
    """
    d = desc.desc.detach().float().cpu()
    c, h, w = d.shape
    u = desc.u.detach().cpu().double().numpy()
    v = desc.v.detach().cpu().double().numpy()
    flat = d.reshape(c, -1).T  # [h*w, C]
    norms = flat.norm(dim=1)
    valid = norms > 1e-6 * float(norms.max().clamp_min(1e-12))
    unit = flat / norms.clamp_min(1e-12)[:, None]

    def cells(max_cells: int) -> np.ndarray:
        iy, ix = _grid_subsample(h, w, max_cells)
        return (iy[:, None] * w + ix[None, :]).ravel()

    cand, ref = cells(max_candidates), cells(max_reference)
    pix = np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 2)  # [h*w, 2] (u, v) of each flat cell
    ref_t = unit[torch.as_tensor(ref)]  # [R, C]
    ref_uv = torch.as_tensor(pix[ref], dtype=torch.float32)
    ref_valid = valid[torch.as_tensor(ref)]
    scores = np.empty(len(cand))
    for s in range(0, len(cand), chunk):
        idx = torch.as_tensor(cand[s : s + chunk])
        sim = unit[idx] @ ref_t.T  # [B, R]
        dist = torch.cdist(torch.as_tensor(pix[cand[s : s + chunk]], dtype=torch.float32), ref_uv)
        sim = sim.masked_fill((dist <= exclusion_px) | ~ref_valid[None, :], -1.0)
        best = sim.max(dim=1).values
        sc = (1.0 - best).double().numpy()
        sc[~valid[idx].numpy()] = -np.inf
        scores[s : s + chunk] = sc
    return pix[cand], scores


def propose_keypoints(
    desc: DenseDescriptors,
    k: int = 2,
    border_px: float | None = None,
    min_separation_px: float | None = None,
    exclusion_px: float = 16.0,
) -> np.ndarray:
    """Propose ``k`` goal keypoints that are distinctive, away from the border, and spread apart.

    Greedy: take the most distinctive cell at least ``border_px`` from every image edge, drop
    the cells within ``min_separation_px`` of it, repeat.

    Args:
        desc: dense descriptors of the goal image (any :class:`~tkc.interfaces.DescriptorModel`).
        k: number of keypoints (>= 1).
        border_px: least distance from the image border; default 10 % of the shorter side.
        min_separation_px: least distance between keypoints; default 30 % of the shorter side.
        exclusion_px: see :func:`distinctiveness`.
    Returns:
        ``[k, 2]`` float (u, v) pixels, most distinctive first.
    Raises:
        InputError: fewer than ``k`` places satisfy the constraints.
    """
    if int(k) < 1:
        raise InputError(f"the number of keypoints must be at least 1, got {k}")
    k = int(k)
    img_h, img_w = desc.image_size
    short = min(img_h, img_w)
    border = 0.10 * short if border_px is None else float(border_px)
    sep = 0.30 * short if min_separation_px is None else float(min_separation_px)
    uv, score = distinctiveness(desc, exclusion_px=exclusion_px)
    inside = (
        (uv[:, 0] >= border) & (uv[:, 0] <= img_w - 1 - border) & (uv[:, 1] >= border) & (uv[:, 1] <= img_h - 1 - border)
    )
    score = np.where(inside, score, -np.inf)
    chosen = spread_greedy(uv, score, k, sep)
    if len(chosen) < k:
        raise InputError(
            f"only {len(chosen)} of {k} keypoints fit {border:g} px from the border and {sep:g} px apart in the "
            f"{img_w}x{img_h} image; lower border_px or min_separation_px, or give the keypoints by hand"
        )
    return chosen


def spread_greedy(uv: np.ndarray, score: np.ndarray, n: int, min_separation_px: float) -> np.ndarray:
    """Up to ``n`` of the points ``uv`` ``[N, 2]`` (px), best ``score`` ``[N]`` first, each at least
    ``min_separation_px`` from those before it; a point scored ``-inf`` is never chosen.
    Returns ``[m, 2]`` float64 (u, v), ``m <= n``."""
    chosen: list[np.ndarray] = []
    while len(chosen) < n:
        i = int(np.argmax(score))
        if not np.isfinite(score[i]):
            break
        chosen.append(uv[i].astype(np.float64))
        score = np.where(np.hypot(*(uv - uv[i]).T) < min_separation_px, -np.inf, score)
    return np.asarray(chosen, dtype=np.float64).reshape(-1, 2)


def propose_on_contact(goal: DenseDescriptors, fixed: np.ndarray, n: int, min_ratio: float, min_separation_px: float,
                       image: Image | None = None, background: Image | None = None) -> np.ndarray:
    """Up to ``n`` distinctive goal points beside the ``fixed`` keypoints ``[K, 2]`` (px): on the
    contact (where ``image`` differs from the no-contact ``background``, when given), 8 % of the
    shorter side from the border, scoring at least ``min_ratio`` times the least distinctive fixed
    keypoint, ``min_separation_px`` from each other and from the fixed ones; how many is decided
    by the image. Returns ``[m, 2]`` float64 (u, v), ``m <= n``."""
    uv, score = distinctiveness(goal)
    h, w = goal.image_size
    border = 0.08 * min(h, w)
    near = np.array([np.hypot(*(uv - k).T).argmin() for k in fixed])
    floor = min_ratio * float(np.min(score[near]))
    inside = (uv[:, 0] >= border) & (uv[:, 0] <= w - 1 - border) & (uv[:, 1] >= border) & (uv[:, 1] <= h - 1 - border)
    if image is not None and background is not None:  # only on the contact
        strength = contact_strength(image, background, scale=4)
        iy = np.clip((uv[:, 1] / 4).astype(int), 0, strength.shape[0] - 1)
        ix = np.clip((uv[:, 0] / 4).astype(int), 0, strength.shape[1] - 1)
        on = strength[iy, ix] > 0.25 * float(np.percentile(strength, 99))
        inside &= on
    score = np.where(inside & (score >= floor), score, -np.inf)
    for k in fixed:
        score = np.where(np.hypot(*(uv - k).T) < min_separation_px, -np.inf, score)
    return spread_greedy(uv, score, n, min_separation_px)


def keypoint_figure(image: Image, keypoints_uv: np.ndarray, scale: int = 2) -> Image:
    """The image enlarged ``scale`` times with each keypoint circled and numbered (RGB uint8)."""
    h, w = image.shape[:2]
    canvas = cv2.resize(np.ascontiguousarray(image), (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    for i, (u, v) in enumerate(np.asarray(keypoints_uv, dtype=np.float64)):
        p = (int(round((u + 0.5) * scale)), int(round((v + 0.5) * scale)))
        cv2.circle(canvas, p, 7, (0, 0, 0), 4, cv2.LINE_AA)
        cv2.circle(canvas, p, 7, (255, 255, 0), 2, cv2.LINE_AA)
        cv2.putText(canvas, str(i), (p[0] + 9, p[1] - 9), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(canvas, str(i), (p[0] + 9, p[1] - 9), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 0), 1, cv2.LINE_AA)
    return canvas
