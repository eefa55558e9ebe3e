"""Pictures of correspondences (OpenCV only, so run folders always get them)."""
from __future__ import annotations

import cv2
import numpy as np

from tkc.types import Image, Matches


def score_colour(score: float) -> tuple[int, int, int]:
    """RGB from red (score <= 0.5) through yellow to green (score 1)."""
    s = float(np.clip((score - 0.5) / 0.5, 0.0, 1.0))
    return (int(255 * (1 - s)), int(255 * min(1.0, 2 * s)), 0) if s < 0.5 else (int(255 * 2 * (1 - s)), 255, 0)


def match_figure(goal: Image, current: Image, matches: Matches, scale: int = 2) -> Image:
    """Goal (left) and current (right) side by side, each goal keypoint joined to its match.

    Returns an RGB uint8 image ``[scale*H, scale*2W, 3]``; lines are coloured by score.
    """
    h, w = goal.shape[:2]
    canvas = np.concatenate([goal, current], axis=1)
    canvas = cv2.resize(canvas, (2 * w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    for i, (g, c, s) in enumerate(zip(matches.goal_uv, matches.current_uv, matches.scores)):
        col = score_colour(float(s))
        p = (int(round((g[0] + 0.5) * scale)), int(round((g[1] + 0.5) * scale)))
        q = (int(round((c[0] + 0.5 + w) * scale)), int(round((c[1] + 0.5) * scale)))
        cv2.circle(canvas, p, 5, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.circle(canvas, q, 5, col, 2, cv2.LINE_AA)
        cv2.line(canvas, p, q, col, 1, cv2.LINE_AA)
        cv2.putText(canvas, f"{i}:{s:.2f}", (q[0] + 6, q[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, col, 1, cv2.LINE_AA)
    return canvas
