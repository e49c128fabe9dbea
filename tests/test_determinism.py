"""Multi-step determinism (pettingzoo's parallel_seed_test compares one step only)."""

import numpy as np
import pytest

from swarm_envs import area_coverage_v0


def _episode(robot, seed, action_seed=0, steps=None):
    env = area_coverage_v0.parallel_env(robot=robot, sensor_noise=0.01)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    trace = [np.stack([obs[a] for a in env.possible_agents])]
    while env.agents and (steps is None or len(trace) <= steps):
        high = env.action_space(env.agents[0]).high
        actions = {a: rng.uniform(-high, high) for a in env.agents}
        obs, rewards, _, _, infos = env.step(actions)
        trace.append(np.stack([obs[a] for a in env.possible_agents]))
    return np.stack(trace)


@pytest.mark.parametrize("robot", ["blimp", "anki"])
def test_same_seed_same_whole_episode(robot):
    first, second = _episode(robot, 7), _episode(robot, 7)
    assert first.shape[0] == 601
    assert np.array_equal(first, second)


@pytest.mark.parametrize("robot", ["blimp", "anki"])
def test_different_seeds_differ(robot):
    a, b = _episode(robot, 1, steps=20), _episode(robot, 2, steps=20)
    assert not np.array_equal(a[0], b[0])
    assert not np.array_equal(a[-1], b[-1])


def test_reset_history_does_not_leak():
    env = area_coverage_v0.parallel_env(max_cycles=50)
    env.reset(seed=3)
    for _ in range(50):
        env.step({a: np.ones(2) for a in env.agents})
    obs_after_history, _ = env.reset(seed=11)
    fresh, _ = area_coverage_v0.parallel_env(max_cycles=50).reset(seed=11)
    assert all(np.array_equal(obs_after_history[a], fresh[a]) for a in fresh)
