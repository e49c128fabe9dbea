"""The cell-grid k-tant path (large swarms) against the dense all-pairs path: equal bit for bit."""

import numpy as np
import pytest

from swarm_envs.core import ktant_grid as grid_module
from swarm_envs.core.ktant_grid import ktant_grid
from swarm_envs.core.sensors import GRID_MIN_AGENTS, ktant, ktant_dense

N = 200


def _disc(rng, n, radius):
    r = np.sqrt(rng.uniform(0, 1, (2, n))) * radius
    t = rng.uniform(0, 2 * np.pi, (2, n))
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=-1)


def _swarms():
    rng = np.random.default_rng(7)
    line = np.linspace(-10, 10, N)[None].repeat(2, 0)
    lattice = np.stack(np.meshgrid(np.arange(16.0), np.arange(13.0)), -1).reshape(1, -1, 2)
    return {
        "uniform": rng.uniform(-20, 20, (2, N, 2)),
        "uniform_3d": np.concatenate(
            [rng.uniform(-20, 20, (2, N, 2)), rng.uniform(0.8, 1.2, (2, N, 1))], axis=-1
        ),
        "tall_3d": np.concatenate(
            [rng.uniform(-3, 3, (2, N, 2)), rng.uniform(0, 30, (2, N, 1))], axis=-1
        ),
        "clumps": np.concatenate([rng.normal(c, 0.3, (2, N // 3, 2)) for c in (-5, 0, 9)], 1),
        "disc": _disc(rng, N, 15.0),
        "collinear_x": np.stack([line, np.zeros((2, N))], axis=-1),
        "collinear_diagonal": np.stack([line, line], axis=-1),
        "lattice": lattice.repeat(2, 0),  # every axis pair sits on a sector boundary for k = 4, 8
        "coincident": np.concatenate(
            [np.zeros((2, N - 20, 2)), rng.uniform(-1, 1, (2, 20, 2))], axis=1
        ),
        "far_outlier": np.concatenate(
            [rng.normal(0, 0.5, (2, N - 1, 2)), np.full((2, 1, 2), 900.0)], axis=1
        ),
    }


SWARMS = _swarms()


@pytest.fixture(params=["numba", "numpy"], autouse=True)
def search(request, monkeypatch):
    """Every test runs on both searches: the numba kernel (where installed) and numpy's."""
    if request.param == "numba":
        if grid_module.compiled() is None:
            pytest.skip("numba is not installed (pip install swarm-envs[scale])")
    else:
        monkeypatch.setattr(grid_module, "compiled", lambda: None)
    return request.param


SETTINGS = [("distance", None), ("distance", 2.5), ("count", 4.0), ("count", None)]


def assert_bits_equal(got, expected):
    assert got.shape == expected.shape
    differ = got.view(np.int64) != expected.view(np.int64)
    assert not differ.any(), (
        f"{differ.sum()} readings differ, e.g. {got[differ][:3]} vs {expected[differ][:3]}"
    )


@pytest.mark.parametrize("name", sorted(SWARMS))
@pytest.mark.parametrize("k", [3, 8, 12])
@pytest.mark.parametrize("mode,sensing_range", SETTINGS)
def test_grid_equals_dense_in_the_global_frame(name, k, mode, sensing_range):
    positions = SWARMS[name]
    expected = ktant_dense(positions, k, mode, None, sensing_range)
    assert_bits_equal(ktant_grid(positions, k, mode, None, sensing_range), expected)


@pytest.mark.parametrize("name", sorted(SWARMS))
@pytest.mark.parametrize("mode,sensing_range", [("distance", None), ("count", 4.0)])
def test_grid_equals_dense_in_the_local_frame(name, mode, sensing_range):
    positions = SWARMS[name]
    rng = np.random.default_rng(1)
    headings = rng.uniform(-np.pi, np.pi, positions.shape[:2])
    headings[:, :10] = [0.0, np.pi / 2, np.pi, -np.pi / 4, 2 * np.pi, 0, 1e-17, np.pi / 4, 3, -3]
    for k in (4, 8):
        expected = ktant_dense(positions, k, mode, headings, sensing_range)
        assert_bits_equal(ktant_grid(positions, k, mode, headings, sensing_range), expected)


def test_large_swarms_take_the_grid_and_small_ones_the_dense_path(monkeypatch):
    calls = []
    real = grid_module.ktant_grid
    monkeypatch.setattr(
        "swarm_envs.core.sensors.ktant_grid", lambda *a: calls.append(1) or real(*a)
    )
    rng = np.random.default_rng(0)
    ktant(rng.uniform(-5, 5, (1, GRID_MIN_AGENTS - 1, 2)))
    assert not calls
    positions = rng.uniform(-5, 5, (2, GRID_MIN_AGENTS, 3))
    got = ktant(positions)
    assert calls
    assert_bits_equal(got, ktant_dense(positions, 8, "distance", None, None))


def test_the_wedge_test_proves_boundary_sectors_empty_without_reading_every_pair(
    monkeypatch, search
):
    """A uniform swarm: agents on its edge have empty sectors; proving them empty must not fall back
    to reading the whole swarm (the number of pairs read stays near linear in N)."""
    if search == "numba":
        pytest.skip("numpy's search: the kernel reads its pairs inside numba")
    read = []
    real_read = grid_module._read
    monkeypatch.setattr(
        grid_module, "_read", lambda pos, i, *a: read.append(len(i)) or real_read(pos, i, *a)
    )
    rng = np.random.default_rng(3)
    n = 4000
    positions = rng.uniform(-50, 50, (1, n, 2))
    got = ktant_grid(positions, 8, "distance", None, None)
    assert (got == 0).any()  # the edge agents have empty sectors
    assert sum(read) < 200 * n  # all pairs would be n * n = 4000 n


def test_memory_stays_linear_at_ten_thousand_agents():
    import tracemalloc

    rng = np.random.default_rng(5)
    positions = rng.uniform(-270, 270, (1, 10_000, 3))
    tracemalloc.start()
    ktant_grid(positions, 8, "distance", None, None)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 300e6  # a dense (N, N) float64 array alone would be 800 MB
