"""Designed Area Coverage policies (reference: move away from the neighbours)."""

from __future__ import annotations

import numpy as np

from baselines.common import repulsion

ANKI_MAX_WHEEL_SPEED = 0.22


def blimp_area_coverage(obs: np.ndarray) -> np.ndarray:
    """(M, k) blimp k-tants -> (M, 2) (vx, vy) = n(repulsion), in m/s."""
    return repulsion(np.asarray(obs, dtype=np.float64))


def anki_area_coverage(obs: np.ndarray) -> np.ndarray:
    """(M, 1 + k) [proximity, local k-tants] -> (M, 2) wheel speeds in m/s.

    The repulsion vector in the robot's frame gives fwd (x) and turn (y); L = fwd - turn,
    R = fwd + turn, each in [-1, 1], scaled to the 0.22 m/s wheel limit. Proximity is ignored.
    """
    v = repulsion(np.asarray(obs, dtype=np.float64)[:, 1:])
    fwd, turn = v[:, 0], v[:, 1]
    wheels = np.column_stack([fwd - turn, fwd + turn])
    return np.clip(wheels, -1.0, 1.0) * ANKI_MAX_WHEEL_SPEED
