"""Random starts without overlap."""

from __future__ import annotations

import math

import numpy as np

# Random sequential placement jams at about 0.547 of the plane covered by disks; refuse well before.
_MAX_PACKING = 0.4


def check_spawn_fits(name: str, n: int, region, min_distance: float) -> None:
    """ValueError naming ``name`` when n points >= min_distance apart cannot be placed in region.

    The test is by area: the points' disks may cover at most 0.4 of the region grown by one
    ``min_distance`` (random sequential placement jams at about 0.547). One point always fits.
    """
    if n <= 1:
        return
    xmin, xmax, ymin, ymax = region
    disk = math.pi * (min_distance / 2) ** 2
    usable = (xmax - xmin + min_distance) * (ymax - ymin + min_distance)
    if n * disk > _MAX_PACKING * usable:
        raise ValueError(
            f"{name}: n_agents={n} agents at least {min_distance:g} m apart do not fit in the spawn region "
            f"x in [{xmin:g}, {xmax:g}], y in [{ymin:g}, {ymax:g}]; use fewer agents or a larger region"
        )


def sample_separated(
    rng: np.random.Generator, n: int, region, min_distance: float, max_tries: int = 10_000
) -> np.ndarray:
    """(n, 2) uniform points in ``region`` = (xmin, xmax, ymin, ymax), pairwise >= min_distance.

    Each point is resampled until it clears the ones already placed (the reference's rule).
    """
    xmin, xmax, ymin, ymax = region
    width, height = xmax - xmin, ymax - ymin
    limit = min_distance**2
    placed: list[tuple[float, float]] = []
    # Placed points binned in cells of side min_distance: a point two cells away or more is farther
    # than min_distance, so only the 5 x 5 cells around a try can refuse it, and the decisions (and
    # so the episodes) are those of checking every placed point, in linear instead of quadratic time.
    cells: dict[tuple[int, int], list[tuple[float, float]]] = {}
    cell = min_distance if min_distance > 0 else math.inf
    # Plain floats: the same draws and arithmetic as rng.uniform((xmin, ymin), (xmax, ymax)) and a
    # numpy distance check, at a fraction of the per-try cost (every reset of every world runs this).
    for i in range(n):
        for _ in range(max_tries):
            u, v = rng.random(2).tolist()
            x, y = xmin + width * u, ymin + height * v
            cx, cy = _cell_of(x - xmin, cell), _cell_of(y - ymin, cell)
            near = (
                p
                for gx in range(cx - 2, cx + 3)
                for gy in range(cy - 2, cy + 3)
                for p in cells.get((gx, gy), ())
            )
            if all((x - px) * (x - px) + (y - py) * (y - py) >= limit for px, py in near):
                placed.append((x, y))
                cells.setdefault((cx, cy), []).append((x, y))
                break
        else:
            raise RuntimeError(f"could not place agent {i} without overlap after {max_tries} tries")
    return np.array(placed, dtype=np.float64).reshape(n, 2)


def _cell_of(offset: float, cell: float) -> int:
    return 0 if cell == math.inf else math.floor(offset / cell)
