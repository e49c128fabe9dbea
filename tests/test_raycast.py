"""The numpy ray caster (swarm_envs.core.raycast) against chipmunk's own segment queries.

``PymunkWorlds.rays = "chipmunk"`` casts one ``cpSpaceSegmentQueryFirst`` per ray (the path the
numpy caster replaces); every comparison here is exact (bit for bit), not approximate.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_envs.core.pymunk_backend import PymunkWorlds
from swarm_envs.core.raycast import NEAR_ZERO_DIVISOR, BoxRayCaster
from swarm_envs.core.sim import SwarmSim
from swarm_envs.tasks.area_coverage import AreaCoverageTask


def _backend(positions, headings):
    positions, headings = np.asarray(positions, float), np.asarray(headings, float)
    task = AreaCoverageTask(robot="anki", n_agents=positions.shape[1])
    backend = task.make_backend(positions.shape[0])
    backend.reset(positions, headings)
    return task, backend


def _both(backend, starts, ends):
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    backend.rays = "chipmunk"
    reference = backend.raycast(starts, ends)
    backend.rays = "numpy"
    assert backend._numpy_rays() is not None
    got = backend.raycast(starts, ends)
    return reference, got


def _assert_same(reference, got):
    differ = np.argwhere(reference != got)
    assert len(differ) == 0, (
        f"{len(differ)} of {reference.size} rays differ, e.g. {differ[:3].tolist()}: "
        f"chipmunk {reference[tuple(differ[0])]!r}, numpy {got[tuple(differ[0])]!r}"
    )


def _proximity_rays(task, backend):
    r = task.robot
    heading = backend.headings
    forward = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    origin = backend.positions + r.proximity_offset * forward
    angle = heading[..., None] + np.linspace(-r.proximity_cone / 2, r.proximity_cone / 2, 5)
    ends = origin[:, :, None] + r.proximity_range * np.stack([np.cos(angle), np.sin(angle)], -1)
    return np.broadcast_to(origin[:, :, None], ends.shape), ends


@pytest.mark.parametrize("spread", [0.6, 0.15, 0.05], ids=["spread", "crowded", "piled"])
def test_random_configurations_match_chipmunk(spread):
    """Random robots (overlapping when crowded or piled, some in or beyond the walls), with
    random and snapped headings; proximity rays and arbitrary segments."""
    rng = np.random.default_rng(int(spread * 1000))
    b, n = 24, 10
    task = AreaCoverageTask(robot="anki", n_agents=n)
    xmin, xmax, ymin, ymax = task.arena_bounds
    centre = rng.uniform([xmin - 0.05, ymin - 0.05], [xmax + 0.05, ymax + 0.05], (b, 1, 2))
    positions = centre + rng.uniform(-spread, spread, (b, n, 2))
    headings = rng.uniform(-4 * np.pi, 4 * np.pi, (b, n))
    snap = rng.random((b, n)) < 0.3
    headings[snap] = rng.integers(-4, 5, snap.sum()) * (np.pi / 2)
    headings[:, 0] = 0.0
    _, backend = _backend(positions, headings)
    _assert_same(*_both(backend, *_proximity_rays(task, backend)))
    # arbitrary segments: starts anywhere near the swarm (inside boxes, walls, outside the arena)
    starts = positions[:, :, None] + rng.uniform(-0.12, 0.12, (b, n, 7, 2))
    ends = starts + rng.uniform(-0.5, 0.5, (b, n, 7, 2)) * rng.choice(
        [1e-9, 0.1, 1.0], (b, n, 7, 1)
    )
    ends[:, :, 0] = starts[:, :, 0]  # zero-length rays
    _assert_same(*_both(backend, starts, ends))


def _vertices(backend):
    caster = backend._numpy_rays()
    vx, vy, _, _ = caster.box_geometry(backend.positions, backend.headings)
    return np.stack([vx, vy], axis=-1)  # (B, N, 4, 2): chipmunk's world vertices, bit for bit


def test_touching_boxes_faces_edges_and_vertices():
    """Axis-aligned boxes sharing a face or a corner; rays from, along and through faces and
    vertices (starts exactly on a boundary count as inside: fraction 0)."""
    positions = [[[0.0, 0.0], [0.08, 0.0], [0.0, 0.058], [0.08, 0.058], [0.2, 0.2]]]
    headings = [[0.0, 0.0, 0.0, np.pi, np.pi / 2]]
    _, backend = _backend(positions, headings)
    verts = _vertices(backend)[0]
    points = np.concatenate([verts.reshape(-1, 2), [[0.04, 0.0], [0.04, 0.029], [0.0, 0.029]]])
    directions = np.array(
        [[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [-1, 1], [1, -1e-9], [0.3, 1e-5], [1, 3e-5]]
    )
    starts, ends = [], []
    for p in points:
        for d in directions:
            for length in (0.3, 1e-3):
                u = d / np.hypot(*d) * length
                starts += [p, p - u]  # from the point, and through it
                ends += [p + u, p + u]
    starts, ends = np.array(starts), np.array(ends)
    m = len(starts)
    s = np.broadcast_to(starts[None, None], (1, 5, m, 2))
    e = np.broadcast_to(ends[None, None], (1, 5, m, 2))
    reference, got = _both(backend, s, e)
    _assert_same(reference, got)
    assert (
        (reference == 0).any()
        and (reference == 1).any()
        and ((reference > 0) & (reference < 1)).any()
    )


def test_nearly_parallel_faces_are_skipped_as_chipmunk_skips_them():
    """A ray at a shallow angle to a face: chipmunk skips faces with |a.n - b.n| < 1e-5."""
    _, backend = _backend([[[0.0, 0.0], [0.3, 0.3]]], [[0.0, 0.0]])
    length = 0.3
    starts, ends = [], []
    for k in np.linspace(0.5, 2.0, 31):
        slope = k * NEAR_ZERO_DIVISOR / length  # a.n - b.n = length * sin(angle) around 1e-5
        for y0 in (0.0289, 0.029, 0.0291):
            a = np.array([-0.1, y0 + 0.1 * slope])
            starts.append(a)
            ends.append(a + length * np.array([np.cos(slope), -np.sin(slope)]))
    s = np.array(starts)[None, None].repeat(2, axis=1)
    e = np.array(ends)[None, None].repeat(2, axis=1)
    _assert_same(*_both(backend, s, e))


def test_walls_inside_on_and_beyond_and_their_rounded_corners():
    task = AreaCoverageTask(robot="anki", n_agents=2)
    xmin, xmax, ymin, ymax = task.arena_bounds
    _, backend = _backend([[[0.0, 0.0], [0.1, 0.1]]], [[0.0, 1.0]])
    rng = np.random.default_rng(7)
    thickness = 0.02 * max(xmax - xmin, ymax - ymin)
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    starts = np.concatenate(
        [
            corners + rng.uniform(-2 * thickness, 2 * thickness, (4, 2)),
            corners,
            rng.uniform([xmin - 0.05, ymin - 0.05], [xmax + 0.05, ymax + 0.05], (200, 2)),
            np.column_stack([np.full(20, xmin), rng.uniform(ymin, ymax, 20)]),  # on a face
            np.column_stack([rng.uniform(xmin, xmax, 20), np.full(20, ymax + thickness / 2)]),
        ]
    )
    angle = rng.uniform(0, 2 * np.pi, len(starts))
    angle[:40] = rng.integers(0, 8, 40) * (np.pi / 4)  # along and across the walls
    ends = starts + rng.choice([0.05, 0.3, 2.0], (len(starts), 1)) * np.column_stack(
        [np.cos(angle), np.sin(angle)]
    )
    s = np.broadcast_to(starts[None, None], (1, 2, len(starts), 2))
    e = np.broadcast_to(ends[None, None], (1, 2, len(starts), 2))
    reference, got = _both(backend, s, e)
    _assert_same(reference, got)
    assert (reference == 0).any()  # some start inside a wall


def test_a_zero_length_wall_is_a_disc():
    """Chipmunk's closest-point clamp turns 0/0 into 1: a start inside a degenerate segment's
    radius is inside it."""
    from swarm_envs.core.robots import ROBOTS

    dot = ((0.3, 0.3), (0.3, 0.3), 0.05)
    backend = PymunkWorlds(1, 2, ROBOTS["anki"], [dot], 0.1)
    backend.reset(np.array([[[0.0, 0.0], [-0.3, 0.0]]]), np.zeros((1, 2)))
    rng = np.random.default_rng(5)
    starts = np.array([0.3, 0.3]) + rng.uniform(-0.1, 0.1, (1, 2, 40, 2))
    ends = starts + rng.uniform(-0.3, 0.3, (1, 2, 40, 2))
    reference, got = _both(backend, starts, ends)
    _assert_same(reference, got)
    assert (reference == 0).any() and ((reference > 0) & (reference < 1)).any()


def test_a_ray_never_sees_its_own_robot():
    _, backend = _backend([[[0.0, 0.0], [0.2, 0.0]]], [[0.0, 0.0]])
    starts = np.zeros((1, 2, 1, 2))
    starts[0, 1, 0] = [0.2, 0.0]
    ends = starts + [0.1, 0.0]
    reference, got = _both(backend, starts, ends)
    _assert_same(reference, got)
    assert got[0, 0, 0] == 1.0 and got[0, 1, 0] == 1.0  # from inside its own box: nothing


def _random_actions_run(b, steps, seed):
    task = AreaCoverageTask(robot="anki")
    sim = SwarmSim(task, b)
    sim.reset(list(range(seed, seed + b)))
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        yield task, sim.backend
        # persistent drives pile the robots against each other and the walls
        sim.step(rng.choice([-1.0, 1.0], (b, task.n_agents, 2)) * task.robot.max_wheel_speed)


def test_during_episodes_of_piling_robots():
    for step, (task, backend) in enumerate(_random_actions_run(8, 120, seed=3)):
        if step % 4 == 0:
            _assert_same(*_both(backend, *_proximity_rays(task, backend)))


def _fitness(policy, seeds, rays, episode_seconds):
    from trainers.rollouts import rollout

    old = PymunkWorlds.rays
    PymunkWorlds.rays = rays
    try:
        task = AreaCoverageTask(robot="anki", episode_seconds=episode_seconds)
        return rollout(task, policy, seeds, n_worlds=len(seeds))
    finally:
        PymunkWorlds.rays = old


def _random_genome_policies(count):
    """Mutated generation-0 genomes of the paper's NEAT config, as policies."""
    pytest.importorskip("neat")
    import random
    from pathlib import Path

    from trainers.experiments import get_experiment
    from trainers.neat import load_neat_config, new_state
    from trainers.policies.network import compile_genome

    experiment = get_experiment("area_coverage_anki")
    task = experiment.make_task()
    path = Path(__file__).resolve().parents[1] / "trainers" / "configs" / experiment.neat_config
    config = load_neat_config(path, count, task)
    genomes = list(new_state(config, 11).population.values())
    rng = random.Random(11)
    policies = []
    for genome in genomes[:count]:
        for _ in range(rng.randint(5, 15)):
            genome.mutate(config.genome_config)
        program = compile_genome(genome, config.genome_config)
        policies.append(lambda obs, p=program: task.unit_to_action(2.0 * p(obs) - 1.0))
    return policies


def test_episode_fitness_is_identical_with_either_caster():
    from trainers.experiments import designed_policies

    seeds = list(range(20))
    for policy in [designed_policies()["area_coverage_anki"], *_random_genome_policies(2)]:
        numpy_fitness = _fitness(policy, seeds, "numpy", 15.0)
        assert np.array_equal(numpy_fitness, _fitness(policy, seeds, "chipmunk", 15.0))


def test_auto_casts_with_numpy_from_numpy_rays_from_rays(monkeypatch):
    calls = []
    cast = BoxRayCaster.cast
    monkeypatch.setattr(BoxRayCaster, "cast", lambda self, *a: calls.append(1) or cast(self, *a))
    task = AreaCoverageTask(robot="anki")  # 10 robots x 5 rays per world
    assert PymunkWorlds.rays == "auto" and PymunkWorlds.numpy_rays_from == 256
    for worlds, numpy in ((1, False), (5, False), (6, True)):
        sim = SwarmSim(task, worlds)
        sim.reset(0)
        calls.clear()
        task.proximity(sim.backend)
        assert bool(calls) == numpy, worlds


def test_other_shapes_fall_back_to_chipmunk_and_bad_settings_are_refused():
    from swarm_envs.core.robots import Blimp

    blimps = PymunkWorlds(1, 2, Blimp(), [], 0.1)
    blimps.reset(np.array([[[0.0, 0.0], [1.0, 0.0]]]), np.zeros((1, 2)))
    assert blimps._numpy_rays() is None
    hit = blimps.raycast(np.zeros((1, 2, 1, 2)), np.full((1, 2, 1, 2), [2.0, 0.0]))
    assert hit[0, 0, 0] == pytest.approx((1.0 - 0.32) / 2.0)
    _, backend = _backend([[[0.0, 0.0], [0.2, 0.0]]], [[0.0, 0.0]])
    backend.rays = "fast"
    with pytest.raises(ValueError, match="rays must be"):
        backend.raycast(np.zeros((1, 2, 1, 2)), np.ones((1, 2, 1, 2)))


def test_the_caster_models_the_shapes_the_backend_builds():
    """Robots are radius-0 boxes with chipmunk's vertex order and the walls are the shared
    segments: if the backend ever builds other shapes (a bevel, other walls), this fails."""
    import pymunk

    _, backend = _backend([[[0.0, 0.0], [0.2, 0.0]]], [[0.0, 0.3]])
    caster = backend._numpy_rays()
    space = backend.spaces[0]
    boxes = [s for s in space.shapes if isinstance(s, pymunk.Poly)]
    walls = [s for s in space.shapes if isinstance(s, pymunk.Segment)]
    assert len(boxes) == 2 and len(walls) == len(caster.walls) == len(space.shapes) - 2
    for box in boxes:
        assert box.radius == 0.0
        assert [tuple(v) for v in box.get_vertices()] == [tuple(v) for v in caster.verts]
    got = sorted((tuple(w.a), tuple(w.b), w.radius) for w in walls)
    ours = sorted(
        (tuple(a), tuple(b), r)
        for a, b, r in zip(caster.walls.ta, caster.walls.tb, caster.walls.radius, strict=True)
    )
    assert got == ours
