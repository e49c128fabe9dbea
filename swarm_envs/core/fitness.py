"""Episode fitness functions over (B, N, ...) arrays; each returns one value per world, shape (B,)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def grid_cells(xy: np.ndarray, bounds: tuple[float, float, float, float], split: int) -> np.ndarray:
    """Cell index (row-major, split x split grid over ``bounds``) of every agent, (B, N) ints.

    Agents outside the bounds are counted in the nearest edge cell (reference: clip to split - 0.5).
    """
    origin, scale = _grid_transform(tuple(bounds), split)
    scaled = xy - origin  # in place from here: the dense reward computes this every step
    scaled *= scale
    np.maximum(scaled, 0.0, out=scaled)
    cell = np.minimum(scaled, split - 0.5, out=scaled).astype(np.intp)
    return cell[..., 0] * split + cell[..., 1]


@lru_cache(maxsize=64)
def _grid_transform(bounds, split):
    xmin, xmax, ymin, ymax = bounds
    origin = np.array([xmin, ymin], dtype=np.float64)
    scale = np.array([split / (xmax - xmin), split / (ymax - ymin)])
    origin.flags.writeable = scale.flags.writeable = False
    return origin, scale


def deployment_entropy(
    xy: np.ndarray, bounds: tuple[float, float, float, float], split: int
) -> np.ndarray:
    """Deployment entropy H = sum_c p_c ln(1 / p_c) with p_c the share of agents in cell c.

    Args:
        xy: (B, N, 2) positions.
        bounds: (xmin, xmax, ymin, ymax) of the grid.
        split: cells per side (the reference uses int(sqrt(N))).
    """
    b, n = xy.shape[:2]
    cells = split * split
    flat = grid_cells(xy, bounds, split)
    if b > 1:
        flat = flat + cells * np.arange(b)[:, None]
    flat = flat.ravel()
    counts = np.bincount(flat, minlength=b * cells).reshape(b, cells)
    # p ln p per cell, looked up by the cell's agent count (the same products, in the same order)
    return -_p_log_p(n)[counts].sum(axis=1)


@lru_cache(maxsize=64)
def _p_log_p(n: int) -> np.ndarray:
    """(n + 1,) p ln p for p = c / n, c = 0..n; 0 for c = 0 (the limit)."""
    counts = np.arange(n + 1)
    p = counts / n
    table = p * np.log(np.where(counts > 0, p, 1.0))  # log of 1 keeps the c = 0 product at 0
    table.flags.writeable = False
    return table
