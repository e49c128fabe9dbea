"""Designed Maze policy (reference: move away from the visible neighbours, never into a wall of the
agent's own cell)."""

from __future__ import annotations

import numpy as np

from baselines.common import normalize, repulsion

# unit direction through each side of a cell, in the observation's wall-bit order
SIDE_DIRECTIONS = np.array([(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)])
OPEN_WEIGHT = 0.5


def maze(obs: np.ndarray) -> np.ndarray:
    """(M, k + 4) [visible distance k-tants, walls right/top/left/bottom] -> (M, 2) (vx, vy) m/s.

    v = n(repulsion) + 0.5 n(sum of the directions through the open sides), rescaled to unit
    speed; then any component that points into a wall of the own cell is removed. Repulsion spreads
    the swarm along the corridors; the open-side term pulls agents out of dead ends and on through
    turns when no neighbour pushes them.
    """
    obs = np.asarray(obs, dtype=np.float64)
    walls = obs[:, -4:] > 0.5
    away = repulsion(obs[:, :-4])
    openings = normalize((~walls).astype(np.float64) @ SIDE_DIRECTIONS)
    v = normalize(away + OPEN_WEIGHT * openings)
    # never towards a wall: right/left bits gate vx, top/bottom bits gate vy
    vx, vy = v[:, 0], v[:, 1]
    vx = np.where((walls[:, 0] & (vx > 0)) | (walls[:, 2] & (vx < 0)), 0.0, vx)
    vy = np.where((walls[:, 1] & (vy > 0)) | (walls[:, 3] & (vy < 0)), 0.0, vy)
    return np.column_stack([vx, vy])
