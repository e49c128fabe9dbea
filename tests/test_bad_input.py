"""Bad input gets a clear error naming the argument; finite out-of-range actions are clipped."""

import numpy as np
import pytest

from swarm_envs import area_coverage_v0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"n_agents": 0}, "n_agents"),
        ({"n_agents": 2.5}, "n_agents"),
        ({"k": 0}, "k must"),
        ({"robot": "drone"}, "robot must be one of"),
        ({"sensing": "lidar"}, "sensing must be one of"),
        ({"arena_size": -3}, "arena_size"),
        ({"arena_size": (10, 0)}, "arena_size"),
        ({"sensor_noise": -0.1}, "sensor_noise"),
        ({"sensing_range": 0}, "sensing_range"),
        ({"episode_seconds": 0}, "episode_seconds"),
        ({"control_dt": float("nan")}, "control_dt"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"grid_size": 0}, "grid_size"),
        ({"n_agents": 500}, "spawn_region"),  # 500 blimps do not fit in [-3, 3]^2
        ({"spawn_region": (-20, 20, -1, 1)}, "spawn_region"),  # outside the arena
        ({"spawn_region": (1, -1, 0, 1)}, "spawn_region"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"reward_mode": "shaped"}, "reward_mode"),
        ({"fitness_fn": 3}, "fitness_fn"),
        ({"render_ktant_agent": 20}, "render_ktant_agent"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        area_coverage_v0.parallel_env(**kwargs)


@pytest.fixture
def env():
    e = area_coverage_v0.parallel_env(max_cycles=3)
    e.reset(seed=0)
    return e


def _actions(env, value=0.0):
    return {a: np.full(2, value) for a in env.agents}


def test_missing_and_unknown_agents(env):
    actions = _actions(env)
    del actions["blimp_3"]
    with pytest.raises(ValueError, match="missing \\['blimp_3'\\]"):
        env.step(actions)
    actions = _actions(env)
    actions["blimp_99"] = np.zeros(2)
    with pytest.raises(ValueError, match="unknown \\['blimp_99'\\]"):
        env.step(actions)


def test_wrong_shapes_and_non_finite(env):
    actions = _actions(env)
    actions["blimp_0"] = np.zeros(3)
    with pytest.raises(ValueError, match="blimp_0 must have shape \\(2,\\)"):
        env.step(actions)
    actions["blimp_0"] = "fast"
    with pytest.raises(ValueError, match="blimp_0"):
        env.step(actions)
    actions["blimp_0"] = np.array([np.nan, 0.0])
    with pytest.raises(ValueError, match="finite"):
        env.step(actions)
    with pytest.raises(ValueError, match="dict"):
        env.step([np.zeros(2)] * 20)


def test_out_of_range_actions_are_clipped(env):
    clone = area_coverage_v0.parallel_env(max_cycles=3)
    clone.reset(seed=0)
    a, *_ = env.step(_actions(env, 50.0))
    b, *_ = clone.step(_actions(clone, 1.0))
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_agents_in_any_order(env):
    clone = area_coverage_v0.parallel_env(max_cycles=3)
    clone.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = {a: rng.uniform(-1, 1, 2) for a in env.agents}
    reordered = dict(reversed(list(actions.items())))
    a, *_ = env.step(actions)
    b, *_ = clone.step(reordered)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_step_after_the_end_raises(env):
    for _ in range(3):
        env.step(_actions(env))
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        area_coverage_v0.parallel_env().step({})
