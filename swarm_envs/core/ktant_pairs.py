"""What one agent reads of one neighbour: the pair arithmetic every k-tant path shares.

The dense (all pairs at once) and the cell-grid (large swarms) paths both compute their pairs here,
with the same numpy calls in the same order, so they agree bit for bit. Each function works in place
on arrays of any shape (the dense path's (B, N, N) scratch, the grid path's 1-D pair lists).
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi
MIN_DISTANCE = 0.01  # 1/d is clamped at 100 (authors' code)
# The grid searches' margins against rounding (both the numpy and the numba one)
WIDEN = 1e-6  # radians each wedge is widened by (bearing errors are < 1e-9 here)
SLACK = 1e-9  # relative slack on the distances the rings guarantee (rounding is ~1e-15)


def pair_distance(deltas, dist: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """Euclidean length of the offsets into ``dist``, summed in coordinate order (x, y, then z).

    ``deltas`` yields each coordinate's offset p_j - p_i; it may write its z offsets into
    ``scratch``, which is squared in place.
    """
    deltas = iter(deltas)
    dx, dy = next(deltas), next(deltas)
    np.multiply(dx, dx, out=dist)
    np.multiply(dy, dy, out=scratch)
    dist += scratch
    for dz in deltas:
        if dz is not scratch:
            np.copyto(scratch, dz)
        scratch *= scratch
        dist += scratch
    return np.sqrt(dist, out=dist)


def pair_sector(dx, dy, k, headings, bearing, sector, negative, scratch) -> np.ndarray:
    """Sector ``int(k * bearing / 2 pi)`` of every offset into ``sector`` (``headings``: local frame)."""
    np.arctan2(dy, dx, out=bearing)
    if headings is not None:
        bearing -= headings
        np.mod(bearing, TWO_PI, out=bearing)
    else:
        # arctan2 lies in [-pi, pi]: adding 2 pi to the negative ones is exactly np.mod(b, 2 pi), and
        # several times cheaper
        np.less(bearing, 0.0, out=negative)
        np.multiply(negative, TWO_PI, out=scratch)
        bearing += scratch
    bearing *= k / TWO_PI
    np.copyto(sector, bearing, casting="unsafe")  # truncation, as astype(intp)
    return np.minimum(sector, k - 1, out=sector)  # guards bearing == 2 pi after float rounding


def pair_value(dist, mode, sensing_range, value, negative) -> np.ndarray:
    """Reading of every pair into ``value``: 1/max(d, 0.01) (``"distance"``) or 1 (``"count"``),
    0 beyond ``sensing_range``."""
    if mode == "distance":
        np.maximum(dist, MIN_DISTANCE, out=value)
        np.divide(1.0, value, out=value)
        if sensing_range is not None:
            value[dist > sensing_range] = 0.0
    elif sensing_range is not None:
        np.less_equal(dist, sensing_range, out=negative)
        np.copyto(value, negative)
    else:
        value.fill(1.0)
    return value


def reduce_pairs(flat_index: np.ndarray, value: np.ndarray, size: int, mode: str) -> np.ndarray:
    """(size,) readings: per flat (agent, sector) index the max (``"distance"``) or sum of values."""
    if mode == "distance":
        out = np.zeros(size)
        np.maximum.at(out, flat_index, value)
        return out
    return np.bincount(flat_index, weights=value, minlength=size)
