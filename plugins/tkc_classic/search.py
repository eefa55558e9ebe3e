"""The default global search (``search=grid``): every rotation of the prior's angle grid and every
shift, scored by the overlap-normalised cosine of the two fields (FFT correlation,
:func:`tkc.alignment.plan_search`); the separated optima are the proposals."""
from __future__ import annotations

import numpy as np

from tkc import alignment as al
from tkc.interfaces import GlobalSearch
from tkc.registration import Pyramid, RegistrationContext


class GridSearch(GlobalSearch):
    """Rotation-aware FFT search on the field block-averaged to ``context.coarse_scale`` px per cell.

    Args:
        keep: optima scoring under this fraction of the best are not proposed (they cannot win
            after refinement; each costs a refinement).
    """

    def __init__(self, keep: float = 0.5) -> None:
        self.keep = float(keep)

    def prepare(self, goal: Pyramid, context: RegistrationContext) -> al.SearchPlan:
        n = max(1, int(round(context.max_rotation_deg / context.theta_step_deg)))
        cs = context.coarse_scale
        return al.plan_search(goal[cs], context.center_px, cs, np.arange(-n, n + 1) * context.theta_step_deg,
                              context.max_shift_px)

    def propose(self, prepared: al.SearchPlan, current: Pyramid, context: RegistrationContext) -> list[np.ndarray]:
        vol = prepared.search(current[context.coarse_scale])
        peaks = vol.peaks(context.min_separation_px, context.candidates)
        return [vol.warp(i) for i, v in peaks if v >= self.keep * peaks[0][1]] if peaks else []
