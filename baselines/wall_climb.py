"""Designed Wall Climb policy (reference: v = 0.4 n(sum_i in_i (cos t_i, sin t_i)) + 0.6 (-1, 0))."""

from __future__ import annotations

import numpy as np

from baselines.common import normalize, sector_sum

TOWARDS_NEIGHBOURS = 0.4
TOWARDS_WALL = 0.6  # the wall is at x = 0, on the -x side of every start


def wall_climb(obs: np.ndarray) -> np.ndarray:
    """(M, k) k-tants (distance or count) -> (M, 2) (vx, vy) in m/s.

    Towards the neighbours (the closest ones with distance sensing, the most with count sensing),
    plus a constant pull towards the wall; |v| <= 1, inside the action Box.
    """
    towards = normalize(sector_sum(np.asarray(obs, dtype=np.float64)))
    return TOWARDS_NEIGHBOURS * towards + TOWARDS_WALL * np.array([-1.0, 0.0])
