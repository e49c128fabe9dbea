"""Designed Surround Target policy (reference: 0.6 n(target offset) + 0.4 n(repulsion))."""

from __future__ import annotations

import numpy as np

from baselines.common import normalize, repulsion

TARGET_WEIGHT, REPULSION_WEIGHT = 0.6, 0.4


def surround_target(obs: np.ndarray) -> np.ndarray:
    """(M, k + 2) [distance k-tants, target dx, dy] -> (M, 2) (vx, vy) in m/s, world frame.

    Head for the target while moving away from the neighbours: once near the target the repulsion
    spreads the blimps around it.
    """
    obs = np.asarray(obs, dtype=np.float64)
    towards = normalize(obs[:, -2:])
    away = repulsion(obs[:, :-2])
    return TARGET_WEIGHT * towards + REPULSION_WEIGHT * away
