"""Robot dynamics, walls and the pymunk.batch row mapping."""

import numpy as np
import pytest

from swarm_envs.core.pymunk_backend import PymunkWorlds, box_walls
from swarm_envs.core.robots import AnkiVector, Blimp
from swarm_envs.core.sim import SwarmSim
from swarm_envs.tasks.area_coverage import AreaCoverageTask


def _single(robot, heading=0.0, bounds=(-5, 5, -5, 5)):
    worlds = PymunkWorlds(1, 1, robot, box_walls(bounds), 0.1)
    worlds.reset(np.zeros((1, 1, 2)), np.full((1, 1), heading))
    return worlds


def test_blimp_reaches_commanded_speed_and_never_exceeds_terminal_speed():
    worlds = _single(Blimp(), bounds=(-50, 50, -50, 50))
    speeds = []
    for _ in range(300):
        worlds.step(np.array([[[1.0, 0.0]]]))
        speeds.append(np.linalg.norm(worlds.velocities[0, 0]))
    # a P controller settles where thrust m (v_cmd - v) balances drag c v^2 (0.865 m/s for 1 m/s)
    blimp = Blimp()
    m, c = blimp.mass, blimp.drag_coefficient
    steady = (-m + np.sqrt(m * m + 4 * c * m * 1.0)) / (2 * c)
    assert speeds[-1] == pytest.approx(steady, abs=1e-3)
    assert max(speeds) <= blimp.terminal_speed


def test_blimp_force_is_clamped_and_drag_balances_at_terminal_speed():
    blimp = Blimp()
    force = blimp.force(np.array([[[1.0, -1.0]]]), np.zeros((1, 1, 2)))
    assert np.allclose(np.abs(force), blimp.max_force)
    at_terminal = blimp.force(np.array([[[10.0, 0.0]]]), np.array([[[1.75, 0.0]]]))
    assert at_terminal[0, 0, 0] == pytest.approx(0.0, abs=1e-12)


def test_anki_equal_wheels_drive_straight():
    heading = 0.7
    worlds = _single(AnkiVector(), heading=heading)
    for _ in range(20):  # 2 s at 0.2 m/s
        worlds.step(np.array([[[0.2, 0.2]]]))
    direction = np.array([np.cos(heading), np.sin(heading)])
    moved = worlds.positions[0, 0]
    # the body needs one physics substep to reach the wheel speed from rest
    assert np.linalg.norm(moved) == pytest.approx(0.4 - 0.2 * worlds.physics_dt, abs=1e-6)
    assert abs(moved[0] * direction[1] - moved[1] * direction[0]) < 1e-9  # on the heading line
    assert worlds.headings[0, 0] == pytest.approx(heading, abs=1e-6)


def test_anki_opposite_wheels_spin_in_place():
    robot = AnkiVector()
    worlds = _single(robot)
    for _ in range(10):  # 1 s
        worlds.step(np.array([[[-0.1, 0.1]]]))
    assert np.allclose(worlds.positions[0, 0], 0.0, atol=1e-6)
    # the first physics substep brings the body from rest to the commanded spin
    omega = 0.2 / robot.track
    assert worlds.headings[0, 0] == pytest.approx(omega * (1.0 - worlds.physics_dt), rel=1e-9)


@pytest.mark.parametrize("robot", ["blimp", "anki"])
def test_random_stress_run_stays_inside_walls_and_finite(robot):
    task = AreaCoverageTask(robot=robot, max_cycles=400, spawn_region=None)
    sim = SwarmSim(task, 8)
    sim.reset(list(range(8)))
    rng = np.random.default_rng(0)
    xmin, xmax, ymin, ymax = task.arena_bounds
    high = task.action_high
    # bang-bang random actions held for a while push robots hard into walls and into each other
    while not sim.done.all():
        actions = rng.choice([-1.0, 1.0], size=(8, task.n_agents, 2)) * high
        for _ in range(10):
            if sim.done.all():
                break
            obs = sim.step(actions)
            assert np.isfinite(obs).all()
            xy = sim.backend.positions
            assert (xy[..., 0] > xmin).all() and (xy[..., 0] < xmax).all()
            assert (xy[..., 1] > ymin).all() and (xy[..., 1] < ymax).all()
    speed = np.linalg.norm(sim.backend.velocities, axis=-1)
    assert speed.max() <= task.robot.max_speed * 1.5 + 1e-9


def test_batch_rows_map_to_the_right_bodies():
    task = AreaCoverageTask(max_cycles=30)
    sim = SwarmSim(task, 3)
    sim.reset([0, 1, 2])
    for _ in range(30):
        sim.step(np.random.default_rng(0).uniform(-1, 1, (3, 20, 2)))
    for w, space in enumerate(sim.backend.spaces):
        dynamic = [b for b in space.bodies if b.body_type == b.DYNAMIC]
        # bodies are created in agent order; each keeps its own group filter i + 1
        by_agent = sorted(dynamic, key=lambda b: next(iter(b.shapes)).filter.group)
        expected = np.array([tuple(b.position) for b in by_agent])
        assert np.array_equal(sim.backend.positions[w], expected)


def test_worlds_are_independent_of_batch_size():
    task = AreaCoverageTask(max_cycles=50)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, (50, 4, 20, 2))
    big = SwarmSim(task, 4)
    big.reset([10, 11, 12, 13])
    for t in range(50):
        big.step(actions[t])
    for w in range(4):
        one = SwarmSim(task, 1)
        one.reset([10 + w])
        for t in range(50):
            one.step(actions[t, w : w + 1])
        assert np.array_equal(one.backend.positions[0], big.backend.positions[w])
        assert one.fitness()[0] == big.fitness()[w]


def test_first_hit_query_matches_pymunk_public_api():
    import pymunk

    from swarm_envs.core.pymunk_backend import first_hit_query

    task = AreaCoverageTask(robot="anki")
    sim = SwarmSim(task, 1)
    sim.reset([4])
    space = sim.backend.spaces[0]
    query = first_hit_query(space)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(300):
        a, b = (tuple(p) for p in rng.uniform(-0.6, 0.7, (2, 2)))
        shape_filter = pymunk.ShapeFilter(group=int(rng.integers(0, 11)))
        public = space.segment_query_first(a, b, 0.0, shape_filter)
        fast = query(a, b, shape_filter)
        assert (public is None) == (fast is None)
        if public is not None:
            hits += 1
            assert fast == public.alpha
    assert hits > 50


def _episode_records(task, fast_io, steps=120):
    sim = SwarmSim(task, 3)
    sim.backend.fast_io = fast_io  # read when reset builds the body I/O
    sim.reset([7, 8, 9])
    rng = np.random.default_rng(3)
    for _ in range(steps):
        sim.step(rng.uniform(task.action_low, task.action_high, (3, task.n_agents, 2)))
    return sim.backend._records.copy(), sim.last_observation


@pytest.mark.parametrize("robot", ["blimp", "anki"])
def test_direct_body_io_is_bit_identical_to_the_public_batch_api(robot):
    task = AreaCoverageTask(robot=robot, max_cycles=120)
    fast_records, fast_obs = _episode_records(task, fast_io=True)
    public_records, public_obs = _episode_records(task, fast_io=False)
    assert np.array_equal(fast_records, public_records)
    assert np.array_equal(fast_obs, public_obs)


def _spaces_with_different_layouts():
    """Two spaces of two robots each; the second also holds a kinematic body, so rows differ."""
    import pymunk
    from pymunk.batch import BodyFields, Buffer, get_space_bodies

    spaces, rows, counts, robots = [], [], [], []
    for w in range(2):
        space = pymunk.Space()
        if w == 1:
            space.add(pymunk.Body(body_type=pymunk.Body.KINEMATIC))
        bodies = []
        for i in range(2):
            body = pymunk.Body(1.0, 1.0)
            body.position = (3.0 * i + w, 0.0)
            space.add(body, pymunk.Circle(body, 0.5))
            bodies.append(body)
        ids = Buffer()
        get_space_bodies(space, BodyFields.BODY_ID, ids)
        row_of = {b: r for r, b in enumerate(memoryview(ids.int_buf()).cast("P"))}
        spaces.append(space)
        rows.append(np.array([row_of[b.id] for b in bodies]))
        counts.append(len(row_of))
        robots.append(bodies)
    return spaces, rows, counts, robots


@pytest.mark.parametrize("fast", [True, False])
def test_body_io_maps_rows_when_worlds_differ_in_layout(fast):
    from pymunk.batch import BodyFields

    from swarm_envs.core.pymunk_backend import _BodyIO

    spaces, rows, counts, robots = _spaces_with_different_layouts()
    assert counts == [2, 3]  # the kinematic body is a row too
    io = _BodyIO(spaces, counts, rows, BodyFields.FORCE, fast=fast)
    assert not io.same_layout
    records = np.zeros((2, 2, 6))
    force = np.array([[[1.0, 0.0], [0.0, 2.0]], [[-1.0, 0.0], [0.0, -2.0]]])
    for _ in range(5):
        io.write(force)
        io.step(0.05)
    io.read(records)
    for w in range(2):
        for i, body in enumerate(robots[w]):
            assert records[w, i, 1:3].tolist() == list(body.position)
            assert records[w, i, 3:5].tolist() == list(body.velocity)
    # force (1, 0) on a 1 kg body for 0.25 s: vx = 0.25 m/s
    assert records[0, 0, 3] == pytest.approx(0.25)
    assert records[1, 1, 4] == pytest.approx(-0.5)


def test_body_io_refuses_bodies_added_after_reset():
    import pymunk
    from pymunk.batch import BodyFields

    from swarm_envs.core.pymunk_backend import _BodyIO

    spaces, rows, counts, _ = _spaces_with_different_layouts()
    io = _BodyIO(spaces, counts, rows, BodyFields.FORCE, fast=True)
    for _ in range(5):  # more records than the buffers have room for
        spaces[0].add(pymunk.Body(1.0, 1.0))
    with pytest.raises(RuntimeError, match="must not be added to or removed"):
        io.fetch()
    with pytest.raises(RuntimeError, match="must not be added to or removed"):
        io.check_bodies()  # what PymunkWorlds.step runs before its substeps
