"""Sensors computed on (B, N, ...) arrays: k-tant neighbour sensing and the wall term.

k-tant convention of the authors' code: the sector of a neighbour at bearing b (radians, mod 2 pi) is
``int(k * b / (2 pi))``; sector i spans [2 pi i / k, 2 pi (i + 1) / k). In the ``local`` frame the
bearing is measured relative to the agent's heading.
"""

from __future__ import annotations

import threading
from functools import cache, lru_cache

import numpy as np

from swarm_envs.core.ktant_grid import ktant_grid
from swarm_envs.core.ktant_pairs import (
    MIN_DISTANCE,
    TWO_PI,
    pair_distance,
    pair_sector,
    pair_value,
    reduce_pairs,
)

__all__ = ["MIN_DISTANCE", "TWO_PI", "ktant", "sector_of", "sector_centres", "wall_term"]
SENSING_MODES = ("distance", "count")
FRAMES = ("global", "local")

# From this many agents on, neighbours come from a cell grid instead of the full (N, N) matrices
# (equal results; the grid is faster from about here, and its memory is linear in N).
GRID_MIN_AGENTS = 128


def sector_of(bearing: np.ndarray, k: int) -> np.ndarray:
    """Sector index in [0, k) of bearings in radians (any range)."""
    sector = (np.mod(bearing, TWO_PI) * (k / TWO_PI)).astype(np.intp)
    return np.minimum(sector, k - 1)  # guards bearing == 2 pi after float rounding


def sector_centres(k: int) -> np.ndarray:
    """Centre angle t_i = 2 pi i / k + pi / k of every sector (the designed policies use these)."""
    return TWO_PI * np.arange(k) / k + np.pi / k


def ktant(
    positions: np.ndarray,
    k: int = 8,
    mode: str = "distance",
    headings: np.ndarray | None = None,
    sensing_range: float | None = None,
) -> np.ndarray:
    """k-tant neighbour sensing for B worlds of N agents.

    Args:
        positions: (B, N, D) with D = 2 or 3; distances use all D components, bearings use x and y.
        k: number of sectors.
        mode: ``"distance"``: per sector the max of 1/max(d, 0.01) over neighbours (0 if empty);
            ``"count"``: number of neighbours per sector.
        headings: (B, N) headings for the local frame, or None for the global frame.
        sensing_range: neighbours farther than this (3-D distance) are not seen; None = unlimited.

    Returns:
        (B, N, k) float64.
    """
    b, n, _ = positions.shape
    if n < 2:
        return np.zeros((b, n, k))
    if n >= GRID_MIN_AGENTS:
        return ktant_grid(positions, k, mode, headings, sensing_range)
    return ktant_dense(positions, k, mode, headings, sensing_range)


def ktant_dense(positions, k, mode, headings, sensing_range) -> np.ndarray:
    """:func:`ktant` from every pair at once, as (B, N, N) arrays (small swarms)."""
    b, n, _ = positions.shape
    # Pairwise offsets per coordinate, [b, i, j] = p_j - p_i, as (B, N, N) arrays (several times
    # faster than one (B, N, N, D) array reduced over its last axis). Every step reuses the same
    # scratch arrays: a fresh array of this size costs more in page faults than the arithmetic.
    ws = _workspace(b, n)
    dx, dy, dist, scratch = ws.dx, ws.dy, ws.dist, ws.scratch
    x, y = positions[..., 0], positions[..., 1]
    np.subtract(x[:, None, :], x[:, :, None], out=dx)
    np.subtract(y[:, None, :], y[:, :, None], out=dy)

    def offsets():
        yield dx
        yield dy
        for c in range(2, positions.shape[-1]):
            z = positions[..., c]
            yield np.subtract(z[:, None, :], z[:, :, None], out=scratch)

    pair_distance(offsets(), dist, scratch)
    local = None if headings is None else headings[:, :, None]
    sector = pair_sector(dx, dy, k, local, ws.bearing, ws.sector, ws.negative, scratch)
    value = pair_value(dist, mode, sensing_range, scratch, ws.negative)
    value *= _off_diagonal(n)  # 0 on the diagonal: an agent does not sense itself
    # scatter every (i, j) pair into its (world, agent, sector) cell: max for distance, sum for count
    np.add(_row_base(b, n, k), sector, out=sector)
    return reduce_pairs(sector.reshape(-1), value.reshape(-1), b * n * k, mode).reshape(b, n, k)


class _Scratch:
    """The (B, N, N) scratch arrays of one k-tant call."""

    def __init__(self, b: int, n: int):
        shape = (b, n, n)
        self.dx, self.dy, self.dist = np.empty(shape), np.empty(shape), np.empty(shape)
        self.scratch, self.bearing = np.empty(shape), np.empty(shape)
        self.sector = np.empty(shape, dtype=np.intp)
        self.negative = np.empty(shape, dtype=bool)


# Scratch arrays are kept per thread for small problems only (a few MB); larger ones are allocated
# per call, where the page faults matter less than the memory they would pin.
_SCRATCH_MAX_PAIRS = 1 << 18
_scratch_local = threading.local()


def _workspace(b: int, n: int) -> _Scratch:
    if b * n * n > _SCRATCH_MAX_PAIRS:
        return _Scratch(b, n)
    cache = getattr(_scratch_local, "cache", None)
    if cache is None:
        cache = _scratch_local.cache = {}
    ws = cache.get((b, n))
    if ws is None:
        if len(cache) >= 4:  # a few shapes per process (the env's B = 1, a trainer's chunk sizes)
            cache.pop(next(iter(cache)))
        ws = cache[(b, n)] = _Scratch(b, n)
    return ws


@lru_cache(maxsize=64)
def _off_diagonal(n: int) -> np.ndarray:
    """(N, N) floats: 1 off the diagonal, 0 on it."""
    mask = 1.0 - np.eye(n)
    mask.flags.writeable = False
    return mask


@lru_cache(maxsize=64)
def _row_base(b: int, n: int, k: int) -> np.ndarray:
    base = np.arange(b * n).reshape(b, n, 1) * k
    base.flags.writeable = False
    return base


@cache
def wall_weights(k: int) -> np.ndarray:
    """(k, 4) weight cos(a) of each sector for the walls +x, +y, -x, -y in the global frame.

    A sector "faces" a wall when its centre is less than 90 deg from the wall normal; ``a`` is that
    offset rounded down to a multiple of the sector width. For k = 8 this is the reference rule: the two
    sectors around the normal get a = 0, the two outer ones a = pi/4, the rest see nothing.
    """
    normals = np.array([0.0, 0.5, 1.0, 1.5]) * np.pi
    offset = np.abs(np.angle(np.exp(1j * (sector_centres(k)[:, None] - normals[None, :]))))
    a = np.floor(offset / (TWO_PI / k) + 1e-9) * (TWO_PI / k)
    weights = np.where(offset < np.pi / 2, np.cos(a), 0.0)
    weights.flags.writeable = False  # cached: shared by every caller
    return weights


def wall_term(xy: np.ndarray, bounds: tuple[float, float, float, float], k: int = 8) -> np.ndarray:
    """(B, N, 2) positions -> (B, N, k) wall readings ``cos(a) / max(0.01, perpendicular distance)``.

    ``bounds`` = (xmin, xmax, ymin, ymax). Each sector keeps the largest value over the walls it faces.
    """
    edges, signs = _wall_edges(tuple(bounds))
    # perpendicular distances to the walls +x, +y, -x, -y, (B, N, 4): xmax - x, ymax - y and
    # -(xmin - x) = x - xmin, -(ymin - y) = y - ymin (exact), in three numpy calls
    perp = (edges - xy[..., _XYXY]) * signs
    inv = 1.0 / np.maximum(perp, MIN_DISTANCE)
    walls, weights = _facing_walls(k)
    # a sector faces at most two walls (their normals are 90 deg apart): the max of two products
    products = inv[..., walls] * weights
    return np.maximum(products[..., :k], products[..., k:])


_XYXY = np.array([0, 1, 0, 1])


@lru_cache(maxsize=64)
def _wall_edges(bounds):
    xmin, xmax, ymin, ymax = bounds
    edges = np.array([xmax, ymax, xmin, ymin], dtype=np.float64)
    signs = np.array([1.0, 1.0, -1.0, -1.0])
    edges.flags.writeable = signs.flags.writeable = False
    return edges, signs


@cache
def _facing_walls(k: int):
    """The (at most) two walls each sector faces, as (2k,) wall indices and weights (0 pads)."""
    weights = wall_weights(k)
    facing = [np.flatnonzero(row).tolist() for row in weights]
    if max(len(f) for f in facing) > 2:  # pragma: no cover - impossible for four walls at 90 deg
        raise AssertionError("a sector faces more than two walls")
    padded = [(f + [0, 0])[:2] for f in facing]
    first = np.array([p[0] for p in padded])
    second = np.array([p[1] for p in padded])
    rows = np.arange(k)
    first_weight = np.where([len(f) > 0 for f in facing], weights[rows, first], 0.0)
    second_weight = np.where([len(f) > 1 for f in facing], weights[rows, second], 0.0)
    # (2k,) wall index and weight: the first wall of every sector, then the second
    return np.concatenate([first, second]), np.concatenate([first_weight, second_weight])
