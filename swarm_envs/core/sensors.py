"""Sensors computed on (B, N, ...) arrays: k-tant neighbour sensing and the wall term.

k-tant convention of the authors' code: the sector of a neighbour at bearing b (radians, mod 2 pi) is
``int(k * b / (2 pi))``; sector i spans [2 pi i / k, 2 pi (i + 1) / k). In the ``local`` frame the
bearing is measured relative to the agent's heading.
"""

from __future__ import annotations

from functools import cache, lru_cache

import numpy as np

TWO_PI = 2.0 * np.pi
MIN_DISTANCE = 0.01  # 1/d is clamped at 100 (authors' code)
SENSING_MODES = ("distance", "count")
FRAMES = ("global", "local")

# With a finite range and at least this many agents, neighbour pairs come from a KD-tree instead of
# the full (N, N) matrix.
_KDTREE_MIN_AGENTS = 128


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
    if sensing_range is not None and n >= _KDTREE_MIN_AGENTS:
        return _ktant_pairs(positions, k, mode, headings, sensing_range)
    # pairwise offsets per coordinate ([b, i, j] = p_j - p_i): (B, N, N) arrays per coordinate are
    # several times faster than one (B, N, N, D) array reduced over its last axis
    x, y = positions[..., 0], positions[..., 1]
    dx = x[:, None, :] - x[:, :, None]
    dy = y[:, None, :] - y[:, :, None]
    dist = dx * dx  # squared first, in place: fewer (B, N, N) temporaries
    dist += dy * dy
    for c in range(2, positions.shape[-1]):
        z = positions[..., c]
        dz = z[:, None, :] - z[:, :, None]
        dz *= dz
        dist += dz
    np.sqrt(dist, out=dist)
    bearing = np.arctan2(dy, dx)
    if headings is not None:
        sector = sector_of(bearing - headings[:, :, None], k)
    else:
        # arctan2 lies in [-pi, pi]: adding 2 pi to the negative ones is exactly np.mod(b, 2 pi), and
        # several times cheaper
        bearing += TWO_PI * (bearing < 0)
        bearing *= k / TWO_PI
        sector = np.minimum(bearing.astype(np.intp), k - 1)
    others = _off_diagonal(n)  # 0 on the diagonal: an agent does not sense itself
    if mode == "distance":
        value = 1.0 / np.maximum(dist, MIN_DISTANCE)
        if sensing_range is not None:
            value[dist > sensing_range] = 0.0
    else:
        value = (dist <= sensing_range) if sensing_range is not None else np.ones_like(dist)
    value = value * others
    # scatter every (i, j) pair into its (world, agent, sector) cell: max for distance, sum for count
    flat = (_row_base(b, n, k) + sector).ravel()
    return _reduce(flat, value.ravel(), b * n * k, mode).reshape(b, n, k)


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


def _reduce(flat_index: np.ndarray, value: np.ndarray, size: int, mode: str) -> np.ndarray:
    if mode == "distance":
        out = np.zeros(size)
        np.maximum.at(out, flat_index, value)
        return out
    return np.bincount(flat_index, weights=value, minlength=size)


def _ktant_pairs(positions, k, mode, headings, sensing_range):
    """Same result as the dense path, from the KD-tree's neighbour pairs (for hundreds of agents)."""
    from scipy.spatial import cKDTree

    b, n, _ = positions.shape
    out = np.zeros(b * n * k)
    for w in range(b):
        pairs = cKDTree(positions[w]).query_pairs(sensing_range, output_type="ndarray")
        if len(pairs) == 0:
            continue
        i = np.concatenate([pairs[:, 0], pairs[:, 1]])
        j = np.concatenate([pairs[:, 1], pairs[:, 0]])
        delta = positions[w, j] - positions[w, i]
        dist = np.sqrt(np.einsum("md,md->m", delta, delta))
        bearing = np.arctan2(delta[:, 1], delta[:, 0])
        if headings is not None:
            bearing = bearing - headings[w, i]
        flat = (w * n + i) * k + sector_of(bearing, k)
        value = 1.0 / np.maximum(dist, MIN_DISTANCE) if mode == "distance" else np.ones(len(i))
        part = _reduce(flat, value, b * n * k, mode)
        out = np.maximum(out, part) if mode == "distance" else out + part
    return out.reshape(b, n, k)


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
