"""Pieces the designed policies share (reference: t_i = 2 pi i / k + pi / k, n(v) = v / |v|)."""

from __future__ import annotations

import numpy as np

from swarm_envs.core.sensors import sector_centres


def normalize(v: np.ndarray) -> np.ndarray:
    """Row-wise v / |v|, and 0 for v = 0."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v, dtype=np.float64), where=norm > 0)


def sector_sum(ktants: np.ndarray) -> np.ndarray:
    """(M, k) readings -> (M, 2) sum_i in_i (cos t_i, sin t_i): where the neighbours are."""
    t = sector_centres(ktants.shape[-1])
    return ktants @ np.column_stack([np.cos(t), np.sin(t)])


def repulsion(ktants: np.ndarray) -> np.ndarray:
    """n(sum_i in_i (cos(t_i + pi), sin(t_i + pi))): the unit vector away from the neighbours."""
    return normalize(-sector_sum(ktants))
