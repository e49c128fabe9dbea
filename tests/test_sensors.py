"""k-tant sensing and the wall term against a plain-Python reference of the authors' rules."""

import math

import numpy as np
import pytest

from swarm_envs.core.sensors import ktant, sector_of, wall_term


def reference_ktant(points, k, mode, headings=None, sensing_range=None):
    """Loop-by-loop version of the reference: int(k * bearing / 2pi), max 1/d or count."""
    n = len(points)
    out = [[0.0] * k for _ in range(n)]
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            d = math.dist(points[i], points[j])
            if sensing_range is not None and d > sensing_range:
                continue
            bearing = math.atan2(points[j][1] - points[i][1], points[j][0] - points[i][0])
            if headings is not None:
                bearing -= headings[i]
            bearing %= 2 * math.pi
            s = min(int(k * bearing / (2 * math.pi)), k - 1)
            if mode == "distance":
                out[i][s] = max(out[i][s], 1.0 / max(d, 0.01))
            else:
                out[i][s] += 1.0
    return np.array(out)


@pytest.mark.parametrize("k", [4, 8, 12])
@pytest.mark.parametrize(
    "mode,sensing_range", [("distance", None), ("distance", 3.0), ("count", 5.0)]
)
@pytest.mark.parametrize("frame", ["global", "local"])
@pytest.mark.parametrize("dims", [2, 3])
def test_ktant_matches_reference_on_random_swarms(k, mode, sensing_range, frame, dims):
    rng = np.random.default_rng(k * 100 + dims)
    positions = rng.uniform(-4, 4, (3, 15, dims))
    headings = rng.uniform(-np.pi, np.pi, (3, 15)) if frame == "local" else None
    got = ktant(positions, k, mode, headings, sensing_range)
    for w in range(3):
        expected = reference_ktant(
            positions[w].tolist(), k, mode, None if headings is None else headings[w], sensing_range
        )
        assert np.allclose(got[w], expected)


def test_kdtree_path_matches_dense_path_for_large_swarms():
    rng = np.random.default_rng(3)
    positions = rng.uniform(-20, 20, (2, 300, 3))
    headings = rng.uniform(-np.pi, np.pi, (2, 300))
    for mode in ("distance", "count"):
        fast = ktant(positions, 8, mode, headings, 4.0)  # >= 128 agents with a range: KD-tree
        for w in range(2):
            ref = reference_ktant(positions[w].tolist(), 8, mode, headings[w], 4.0)
            assert np.allclose(fast[w], ref)


def test_sector_binning_global_and_local():
    # neighbour straight "north" of agent 0: bearing pi/2 -> sector 2 of 8 in the global frame
    positions = np.array([[[0.0, 0.0], [0.0, 2.0]]])
    obs = ktant(positions, 8, "distance")
    assert obs[0, 0].tolist() == [0, 0, 0.5, 0, 0, 0, 0, 0]
    assert obs[0, 1, 6] == 0.5  # agent 1 sees agent 0 to its south (3 pi / 2 -> sector 6)
    # facing north, the same neighbour is straight ahead: sector 0 in the local frame
    local = ktant(positions, 8, "distance", headings=np.array([[np.pi / 2, 0.0]]))
    assert local[0, 0, 0] == 0.5
    assert sector_of(np.array([0.0, 2 * np.pi - 1e-12, -1e-12, np.pi]), 8).tolist() == [0, 7, 7, 4]


def test_inverse_distance_is_clamped_and_max_per_sector():
    positions = np.array([[[0.0, 0.0], [0.001, 0.0001], [3.0, 0.1]]])
    obs = ktant(positions, 8, "distance")
    assert obs[0, 0, 0] == pytest.approx(100.0)  # d clamped at 0.01 -> 1/d = 100, the max
    count = ktant(positions, 8, "count", sensing_range=5.0)
    assert count[0, 0, 0] == 2.0
    assert ktant(positions, 8, "count", sensing_range=1.0)[0, 0, 0] == 1.0


def test_wall_term_reference_values():
    bounds = (-12.5, 12.5, -12.5, 12.5)
    xy = np.array([[[10.5, 0.0]]])  # 2 m from the +x wall, 12.5 m from the +y and -y walls
    w = wall_term(xy, bounds)[0, 0]
    # +x wall: sectors 7 and 0 with a = 0, sectors 6 and 1 with a = pi/4
    assert w[0] == pytest.approx(0.5) and w[7] == pytest.approx(0.5)
    assert w[1] == pytest.approx(max(np.cos(np.pi / 4) / 2, 1 / 12.5))
    # -x wall (23 m away) faces sectors 3, 4 (a = 0) and 2, 5 (pi/4); +y faces 1, 2 and 0, 3
    assert w[3] == pytest.approx(max(1 / 23, np.cos(np.pi / 4) / 12.5))
    assert w[2] == pytest.approx(max(1 / 12.5, np.cos(np.pi / 4) / 23))
    # an agent outside the bounds is clamped at 0.01 m
    assert wall_term(np.array([[[13.0, 0.0]]]), bounds)[0, 0, 0] == pytest.approx(100.0)


def _anki_task(**kw):
    from swarm_envs.tasks.area_coverage import AreaCoverageTask

    return AreaCoverageTask(robot="anki", **kw)


def _place(task, xy, headings):
    from swarm_envs.core.sim import SwarmSim

    sim = SwarmSim(task, 1)
    sim.reset([0])
    sim.backend.reset(np.asarray(xy, float)[None], np.asarray(headings, float)[None])
    return sim


def test_anki_proximity_reads_walls_robots_and_nothing():
    task = _anki_task(n_agents=2)
    xmax = task.arena_bounds[1]
    # agent 0 faces the +x wall 0.25 m ahead of its centre; agent 1 faces -x across open table
    sim = _place(task, [[xmax - 0.25, 0.3], [0.0, -0.3]], [0.0, np.pi])
    reading = task.proximity(sim.backend)[0]
    assert reading[0] == pytest.approx(0.25 - task.robot.proximity_offset, abs=1e-6)
    assert reading[1] == pytest.approx(0.3)  # nothing within 0.3 m: reads the max
    # a robot 0.15 m ahead, side-on: its near face is 0.029 m before its centre
    sim = _place(task, [[0.0, 0.0], [0.15, 0.0]], [0.0, np.pi / 2])
    near_face = 0.15 - task.robot.width / 2
    assert task.proximity(sim.backend)[0, 0] == pytest.approx(near_face - 0.04, abs=1e-6)
    # closer than 0.03 m is clamped
    sim = _place(task, [[0.0, 0.0], [0.085, 0.0]], [0.0, np.pi / 2])
    assert task.proximity(sim.backend)[0, 0] == pytest.approx(0.03)
