"""Wall Climb (3-D, MuJoCo): the ultrasound, the climbing mechanism, the PettingZoo face."""

import pickle
import subprocess
import sys

import numpy as np
import pettingzoo
import pytest

pytest.importorskip("mujoco")

from face_helpers import BoundFace
from pettingzoo.test import (  # noqa: E402
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)

import swarm_envs  # noqa: E402, F401  (registers the envs)
from baselines.wall_climb import wall_climb  # noqa: E402
from swarm_envs import wall_climb_v0, wall_climb_v1  # noqa: E402
from swarm_envs.core.sim import SwarmSim  # noqa: E402
from swarm_envs.tasks.wall_climb import WallClimbTask, WallClimbV1Task  # noqa: E402
from trainers.experiments import AUTHORS_GENOMES, designed_policies, get_experiment  # noqa: E402
from trainers.rollouts import rollout  # noqa: E402

SENSING = ["distance", "count"]
FACES = [wall_climb_v0, wall_climb_v1]
RADIUS, WALL_TOP, OFFSET = 0.32, 3.0, 0.24


def straight_at_the_wall(obs):
    return np.tile([-1.0, 0.0], (len(obs), 1))


# ---------------------------------------------------------------------------- ultrasound
def _readings(positions, noise=False):
    """Ultrasound readings of blimps placed by hand (one world)."""
    task = WallClimbTask(n_agents=len(positions), ultrasound_noise=noise)
    backend = task.make_backend(1)
    backend.reset(np.asarray(positions, dtype=float)[None], np.zeros((1, len(positions))))
    return backend.ultrasound[0]


def test_ultrasound_reads_floor_wall_top_and_nothing():
    floor = (5.0, 0.0, 1.0)
    over_wall_top = (0.0, 5.0, 3.8)
    high_up = (-5.0, -5.0, 6.0)  # the floor is 5.76 m below the sensor: out of range
    at_wall_face = (0.1 + RADIUS + 0.01, -5.0, 1.0)  # the narrow cone misses the wall face
    got = _readings([floor, over_wall_top, high_up, at_wall_face])
    expected = [1.0 - OFFSET, 3.8 - OFFSET - WALL_TOP, 5.0, 1.0 - OFFSET]
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_ultrasound_reads_a_blimp_underneath_as_floor():
    lower, upper = (5.0, 0.0, 1.0), (5.0, 0.0, 2.2)
    got = _readings([lower, upper])
    # the lower blimp reads the floor (it cannot see up), the upper one the lower one's top
    np.testing.assert_allclose(got, [1.0 - OFFSET, 2.2 - OFFSET - (1.0 + RADIUS)], atol=1e-9)
    # slightly off-centre, the cone's edge rays still see the lower blimp
    shifted = _readings([lower, (5.15, 0.0, 2.2)])[1]
    assert 0.64 < shifted < 1.0


def test_ultrasound_noise_has_the_reference_variance():
    task = WallClimbTask(n_agents=20)
    backend = task.make_backend(1)
    x = np.linspace(-10, 10, 20)
    positions = np.column_stack([x, np.zeros(20), np.full(20, 1.0)])[None]
    samples = []
    for shift in range(40):  # different starts give the noise generator different seeds
        backend.reset(positions + [0, 0.01 * shift, 0], np.zeros((1, 20)))
        samples.append(backend.ultrasound[0] - backend.ultrasound_clean[0])
    variance = np.var(np.concatenate(samples))
    assert 0.0003 * 0.8 < variance < 0.0003 * 1.2
    clean = WallClimbTask(n_agents=20, ultrasound_noise=False).make_backend(1)
    clean.reset(positions, np.zeros((1, 20)))
    np.testing.assert_array_equal(clean.ultrasound, clean.ultrasound_clean)


# ---------------------------------------------------------------------------- the mechanism
@pytest.mark.parametrize("task_class", [WallClimbTask, WallClimbV1Task])
def test_a_single_blimp_cannot_climb(task_class):
    task = task_class(n_agents=1)
    sim = SwarmSim(task, 4)
    sim.reset(range(4))
    full_speed = np.tile([-1.0, 0.0], (4, 1, 1))
    while not sim.done.all():
        sim.step(full_speed)
    x = sim.state.positions[:, 0, 0]
    assert (x > 0).all() and (x < 0.1 + RADIUS + 0.05).all()  # pressed against the wall
    assert (sim.backend.max_heights <= WALL_TOP + RADIUS).all()
    assert (sim.backend.max_heights < 1.5).all()  # it never even leaves its held band
    np.testing.assert_allclose(sim.fitness(), -x)


# v1 margins, measured over seeds 1000-1119 (notes/wall_climb.md, "v1 test margins"): straight at the
# wall -0.41 ± 0.13, max 1; designed distance 12.38 ± 2.16, min 6; count 14.91 ± 2.08, min 9. Over 30
# seeds the mean's standard error is ~0.4, so the bounds below sit 4-5 standard errors inside.
SEEDS = range(1000, 1030)


def test_flying_straight_at_the_wall_gets_few_over():
    over = rollout(WallClimbV1Task(), straight_at_the_wall, SEEDS, n_worlds=len(SEEDS))
    assert over.mean() <= 0.5 and over.max() <= 2


@pytest.mark.parametrize("sensing,mean,minimum", [("distance", 10.5, 4), ("count", 13.0, 7)])
def test_the_designed_policy_gets_a_majority_over(sensing, mean, minimum):
    over = rollout(WallClimbV1Task(sensing=sensing), wall_climb, SEEDS, n_worlds=len(SEEDS))
    assert over.mean() >= mean and over.min() >= minimum


# v0 (frictionless) stays as it was released: fitness per seed from results/wall_climb_designed_v0.json
# (made before v1 existed, physics_dt 0.05, distance sensing, seeds 0-9 and 0-2)
V0_DESIGNED = [14.0, 14.0, 16.0, 16.0, 18.0, 16.0, 16.0, 16.0, 18.0, 16.0]
V0_STRAIGHT = [-0.41953931402428973, -0.41953931402344674, -0.41953931402832245]


def test_v0_is_unchanged():
    task = WallClimbTask(sensing="distance")
    np.testing.assert_array_equal(rollout(task, wall_climb, range(10), n_worlds=10), V0_DESIGNED)
    straight = rollout(task, straight_at_the_wall, range(3), n_worlds=3)
    np.testing.assert_array_equal(straight, V0_STRAIGHT)


def test_friction_slows_a_blimp_sliding_along_the_wall():
    """Pressed into the wall at full thrust while commanded along it at 1 m/s, a blimp's mean
    speed solves m (1 - v) = c v^2 + mu N, N the pressing thrust (Coulomb friction, 3 values)."""
    speeds = []
    for friction in (0.0, 0.115, 0.3):
        task = WallClimbV1Task(n_agents=1, friction=friction, ultrasound_noise=False)
        backend = task.make_backend(1)
        backend.reset(np.array([[[0.1 + RADIUS, -11.0, 1.0]]]), np.zeros((1, 1)))
        along = []
        for _ in range(200):
            backend.step(np.array([[[-1.0, 1.0]]]))
            along.append(backend.velocities[0, 0, 1])
        robot = task.robot
        c, m, pressing = robot.drag_coefficient, robot.mass, robot.max_force
        # positive root of c v^2 + m v + (mu N - m) = 0
        expected = (-m + np.sqrt(m * m - 4 * c * (friction * pressing - m))) / (2 * c)
        speeds.append(np.mean(along[60:]))  # after 6 s: at steady speed, before the far corner
        assert speeds[-1] == pytest.approx(expected, abs=0.01)
    assert speeds[0] > speeds[1] > speeds[2]


def _stack_levels(trajectory):
    """(T, B) deepest chain of blimps one above another on the near side of the wall.

    b is "on" a when their centres are within half a metre horizontally and b is 0.8-1.8 m higher
    (it floats over a's top at its held height, reading a as floor).
    """
    near = (trajectory[..., 0] > 0) & (trajectory[..., 0] < 3.0)
    xy, z = trajectory[..., :2], trajectory[..., 2]
    horizontal = np.linalg.norm(xy[:, :, :, None] - xy[:, :, None, :], axis=-1)
    rise = z[:, :, :, None] - z[:, :, None, :]  # [t, b, i, j] = z_i - z_j
    on = (horizontal < 0.5) & (rise > 0.8) & (rise < 1.8)
    on &= near[:, :, :, None] & near[:, :, None, :]
    on = on.astype(np.int64)
    two = on.any(axis=(2, 3))
    three = np.einsum("tbij,tbjk->tbik", on, on).any(axis=(2, 3))
    return 1 + two.astype(int) + three.astype(int)


@pytest.mark.parametrize("sensing", SENSING)
def test_stacking_emerges_at_the_wall(sensing):
    task = WallClimbV1Task(sensing=sensing, episode_seconds=30)
    sim = SwarmSim(task, 3, record_trajectory=True)
    obs = sim.reset([7, 8, 9])
    while not sim.done.all():
        obs = sim.step(wall_climb(obs.reshape(-1, task.k)).reshape(3, task.n_agents, 2))
    trajectory = sim.state.trajectory
    levels = _stack_levels(trajectory)
    assert (levels.max(axis=0) == 3).all()  # three levels at the wall in every world
    # and the first crossing comes after a three-level stack formed
    for w in range(3):
        crossed = np.flatnonzero((trajectory[:, w, :, 0] < 0).any(axis=1))
        assert len(crossed) and (levels[: crossed[0], w] == 3).any()
    assert (sim.backend.max_heights.max(axis=1) > WALL_TOP + RADIUS).all()


def test_designed_policy_registered():
    assert designed_policies()["wall_climb_distance"] is wall_climb
    assert designed_policies()["wall_climb_count"] is wall_climb
    v = wall_climb(np.eye(8)[[0, 4]] * 3.0)
    assert np.all(np.linalg.norm(v, axis=1) <= 1.0 + 1e-12)
    assert (v[:, 0] < 0).all()  # always pulled towards the wall


# ---------------------------------------------------------------------------- face
@pytest.mark.parametrize("sensing", SENSING)
@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_parallel_api(face, sensing):
    parallel_api_test(face.parallel_env(sensing=sensing, max_cycles=60), num_cycles=100)


@pytest.mark.parametrize("sensing", SENSING)
@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_aec_api(face, sensing):
    api_test(face.env(sensing=sensing, max_cycles=20), num_cycles=40)


@pytest.mark.parametrize("sensing", SENSING)
@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_seed(face, sensing):
    seed_test(lambda: face.env(sensing=sensing, max_cycles=20), num_cycles=30)
    parallel_seed_test(lambda: face.parallel_env(sensing=sensing), num_cycles=30)


@pytest.mark.parametrize("sensing", SENSING)
@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_multi_step_determinism(face, sensing):
    """Whole episodes repeat exactly for a seed (parallel_seed_test compares one step only)."""

    def episode(seed):
        env = face.parallel_env(sensing=sensing, max_cycles=150, sensor_noise=0.05)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        trace = []
        while env.agents:
            actions = {a: rng.uniform(-1, 1, 2) for a in env.agents}
            obs, rewards, _, _, infos = env.step(actions)
            trace.append(np.stack(list(obs.values())))
        return np.stack(trace), env.state_arrays.positions.copy(), infos

    a, pos_a, info_a = episode(3)
    b, pos_b, info_b = episode(3)
    c, _, _ = episode(4)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(pos_a, pos_b)
    assert info_a["blimp_0"]["fitness"] == info_b["blimp_0"]["fitness"]
    assert not np.array_equal(a, c)


def test_world_independent_of_batch_size_and_threads():
    task = WallClimbTask(max_cycles=80)
    alone = SwarmSim(WallClimbTask(max_cycles=80, physics_threads=1), 1)
    batch = SwarmSim(task, 3)
    obs_alone, obs_batch = alone.reset([11]), batch.reset([5, 11, 6])
    for _ in range(80):
        obs_alone = alone.step(wall_climb(obs_alone.reshape(-1, 8)).reshape(1, 20, 2))
        obs_batch = batch.step(wall_climb(obs_batch.reshape(-1, 8)).reshape(3, 20, 2))
    np.testing.assert_array_equal(alone.state.positions[0], batch.state.positions[1])


@pytest.mark.parametrize("sensing", SENSING)
@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_max_cycles(face, sensing):
    max_cycles_test(BoundFace(wall_climb_v0, sensing=sensing))


def test_infos_at_the_end_and_dense_reward():
    env = wall_climb_v1.parallel_env(max_cycles=30)
    env.reset(seed=1)
    start = env.sim.current_fitness()[0]
    total = 0.0
    while env.agents:
        _, rewards, terms, truncs, infos = env.step({a: np.array([-1.0, 0.0]) for a in env.agents})
        total += rewards["blimp_0"]
    info = infos["blimp_5"]
    assert truncs["blimp_5"] and not terms["blimp_5"]
    assert set(info) >= {"fitness", "over_wall", "position", "height", "max_height", "ultrasound"}
    assert info["over_wall"] is False and info["height"] == pytest.approx(info["position"][2])
    assert info["max_height"] >= info["height"] - 1e-12
    assert total == pytest.approx(info["fitness"] - start)


def test_fitness_rule():
    task = WallClimbTask(n_agents=3)
    from swarm_envs.core.sim import SwarmState

    def fitness(xs):
        positions = np.zeros((len(xs), 3, 3))
        positions[..., 0] = xs
        return task.fitness(SwarmState(positions, positions * 0, np.zeros((len(xs), 3)), 0, 0.0))

    np.testing.assert_allclose(fitness([[-1.0, 2.0, -0.5], [0.5, 2.0, 3.0]]), [2.0, -0.5])


def test_render_top_and_side_views():
    render_test(lambda render_mode=None: wall_climb_v1.env(render_mode=render_mode, max_cycles=5))
    env = wall_climb_v1.parallel_env(
        render_mode="rgb_array", render_ktant_agent=0, render_ultrasound=True
    )
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (520, 1200, 3) and frame.dtype == np.uint8
    left, right = frame[:, :480], frame[:, 500:]
    assert len(np.unique(left.reshape(-1, 3), axis=0)) > 5
    assert len(np.unique(right.reshape(-1, 3), axis=0)) > 5
    env.close()


def test_rendering_does_not_change_the_episode():
    def positions(render_mode):
        env = wall_climb_v1.parallel_env(
            render_mode=render_mode, max_cycles=8, sensor_noise=0.1, render_ktant_agent=2
        )
        env.reset(seed=2)
        while env.agents:
            env.step({a: np.array([-1.0, 0.3]) for a in env.agents})  # "human" renders here
            if render_mode == "rgb_array":
                env.render()
        env.close()
        return env.state_arrays.positions.copy()

    np.testing.assert_array_equal(positions(None), positions("rgb_array"))
    np.testing.assert_array_equal(positions(None), positions("human"))  # dummy SDL driver


def test_registered_spaces_and_pickle():
    env = pettingzoo.make("parallel", "swarm/WallClimb-v1", sensing="count")
    assert env.possible_agents[0] == "blimp_0" and len(env.possible_agents) == 20
    space = env.observation_space("blimp_0")
    assert space.shape == (8,) and space.high[0] == 19 and space.dtype == np.float32
    assert np.allclose(env.action_space("blimp_0").high, 1.0)
    assert wall_climb_v1.parallel_env().observation_space("blimp_0").high[0] == 100
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=5)
    b, _ = clone.reset(seed=5)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_import_does_not_load_mujoco_until_a_3d_env_is_made():
    code = (
        "import sys, swarm_envs, pettingzoo\n"
        "env = pettingzoo.make('parallel', 'swarm/AreaCoverage-v0')\n"
        "assert 'mujoco' not in sys.modules\n"
        "env = pettingzoo.make('parallel', 'swarm/WallClimb-v1')\n"
        "assert 'mujoco' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"sensing": "lidar"}, "sensing must be one of"),
        ({"n_agents": 0}, "n_agents"),
        ({"n_agents": 2.5}, "n_agents"),
        ({"n_agents": 400}, "n_agents"),  # 400 blimps do not fit in the spawn region
        ({"k": 0}, "k must"),
        ({"sensing_range": 0}, "sensing_range"),
        ({"sensor_noise": -0.1}, "sensor_noise"),
        ({"ultrasound_noise": "yes"}, "ultrasound_noise"),
        ({"episode_seconds": 0}, "episode_seconds"),
        ({"control_dt": float("nan")}, "control_dt"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"physics_dt": 0.03}, "physics_dt"),
        ({"physics_dt": -0.01}, "physics_dt"),
        ({"physics_threads": 0}, "physics_threads"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"reward_mode": "shaped"}, "reward_mode"),
        ({"fitness_fn": 3}, "fitness_fn"),
        ({"render_ktant_agent": 20}, "render_ktant_agent"),
    ],
)
@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_bad_constructor_arguments(face, kwargs, match):
    with pytest.raises(ValueError, match=match):
        face.parallel_env(**kwargs)


@pytest.mark.parametrize("face", FACES, ids=["v0", "v1"])
def test_bad_actions(face):
    env = face.parallel_env(max_cycles=3)
    env.reset(seed=0)
    actions = {a: np.zeros(2) for a in env.agents}
    del actions["blimp_3"]
    with pytest.raises(ValueError, match="missing \\['blimp_3'\\]"):
        env.step(actions)
    actions = {a: np.zeros(2) for a in env.agents}
    actions["blimp_0"] = np.array([np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        env.step(actions)
    actions["blimp_0"] = np.zeros(3)
    with pytest.raises(ValueError, match="blimp_0"):
        env.step(actions)
    actions = {a: np.zeros(2) for a in env.agents}
    actions["blimp_99"] = np.zeros(2)
    with pytest.raises(ValueError, match="unknown \\['blimp_99'\\]"):
        env.step(actions)
    with pytest.raises(ValueError, match="dict"):
        env.step([np.zeros(2)] * 20)
    clipped = face.parallel_env(max_cycles=3)
    clipped.reset(seed=0)
    a, *_ = env.step({a: np.full(2, 50.0) for a in env.agents})
    b, *_ = clipped.step({a: np.full(2, 1.0) for a in clipped.agents})
    assert all(np.array_equal(a[k], b[k]) for k in a)
    for _ in range(2):
        env.step({a: np.zeros(2) for a in env.agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_agents_in_any_order_and_step_before_reset():
    env, clone = wall_climb_v1.parallel_env(max_cycles=3), wall_climb_v1.parallel_env(max_cycles=3)
    env.reset(seed=0)
    clone.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = {a: rng.uniform(-1, 1, 2) for a in env.agents}
    a, *_ = env.step(actions)
    b, *_ = clone.step(dict(reversed(list(actions.items()))))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    with pytest.raises(RuntimeError, match="reset"):
        wall_climb_v1.parallel_env().step({})


@pytest.mark.parametrize("friction", [-0.1, 10.5, float("nan"), "0.1", True, None])
def test_bad_friction(friction):
    with pytest.raises(ValueError, match="friction"):
        wall_climb_v1.parallel_env(friction=friction)
    with pytest.raises(
        (TypeError, ValueError)
    ):  # v0 is frictionless and takes no friction argument
        wall_climb_v0.parallel_env(friction=0.1)


def test_v1_is_the_default_everywhere():
    from trainers.experiments import get_experiment

    for sensing in SENSING:
        task = get_experiment(f"wall_climb_{sensing}").make_task()
        assert isinstance(task, WallClimbV1Task) and task.friction == 0.115
        assert type(get_experiment(f"wall_climb_{sensing}_v0").make_task()) is WallClimbTask
    assert wall_climb_v1.parallel_env().metadata["name"] == "wall_climb_v1"


AUTHORS = AUTHORS_GENOMES
AUTHORS_SCORES = {"distance": (16.25, 1.12), "count": (16.32, 1.30)}  # v1, 60 evaluation seeds


@pytest.mark.skipif(
    not AUTHORS.is_dir(),
    reason="the authors' genomes are not distributed (docs/results/index.md, 'The authors' evolved genomes')",
)
@pytest.mark.parametrize("sensing", SENSING)
def test_the_authors_genomes_score_near_the_paper_on_v1(sensing):
    """v1 validation (docs/results/calibration.md): 16.25 ± 1.12 / 16.32 ± 1.30 over the 60 evaluation seeds (paper 16.70 /
    16.72). Over the first 30 of them the mean stays within 4 standard errors of that, below the
    practical maximum of 18 in every episode (v0 gave 18.00 ± 0.00 with the distance genome)."""
    from trainers.policies.genome_json import load_policy
    from trainers.rollouts import evaluation_seeds

    name, (mean, std) = (
        get_experiment(f"wall_climb_{sensing}").authors_genome,
        AUTHORS_SCORES[sensing],
    )
    task = WallClimbV1Task(sensing=sensing)
    over = rollout(task, load_policy(AUTHORS / name, task), evaluation_seeds(0, 30), n_worlds=30)
    margin = 4 * std / np.sqrt(30)
    assert mean - margin <= over.mean() <= mean + margin
    assert over.min() < 18


@pytest.mark.parametrize("name", ["wall_climb_distance", "wall_climb_count"])
def test_a_worker_process_gives_the_v1_physics_one_thread(name):
    """The trainers' worker processes already use every core: MuJoCo must not add threads."""
    from trainers.experiments import TaskSpec

    task = TaskSpec(name, {}).make_task(in_worker=True)
    assert isinstance(task, WallClimbV1Task) and task.physics_threads == 1
    assert TaskSpec(name, {}).make_task().physics_threads is None
