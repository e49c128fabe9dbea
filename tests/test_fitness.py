"""Deployment entropy, dense/sparse rewards and user-defined fitness."""

import numpy as np
import pytest

from swarm_envs import area_coverage_v0
from swarm_envs.core.fitness import deployment_entropy, grid_cells

BLIMP_BOUNDS = (-12.5, 12.5, -12.5, 12.5)


def _cell_centres(bounds, split):
    xmin, xmax, ymin, ymax = bounds
    xs = xmin + (np.arange(split) + 0.5) * (xmax - xmin) / split
    ys = ymin + (np.arange(split) + 0.5) * (ymax - ymin) / split
    return np.array([(x, y) for x in xs for y in ys])


def test_best_arrangement_20_agents_16_cells():
    centres = _cell_centres(BLIMP_BOUNDS, 4)
    xy = np.concatenate([centres, centres[:4]])  # 12 cells with one agent, 4 with two
    assert deployment_entropy(xy[None], BLIMP_BOUNDS, 4)[0] == pytest.approx(2.718, abs=5e-4)
    # the closed form, and nothing beats it
    best = 12 * (1 / 20) * np.log(20) + 4 * (2 / 20) * np.log(10)
    assert deployment_entropy(xy[None], BLIMP_BOUNDS, 4)[0] == pytest.approx(best)


def test_best_arrangement_10_agents_9_cells():
    bounds = (-0.45, 0.6, -0.5, 0.5)
    centres = _cell_centres(bounds, 3)
    xy = np.concatenate([centres, centres[:1]])
    assert deployment_entropy(xy[None], bounds, 3)[0] == pytest.approx(2.164, abs=5e-4)


def test_all_in_one_cell_is_zero():
    xy = np.full((1, 20, 2), 3.0)
    assert deployment_entropy(xy, BLIMP_BOUNDS, 4)[0] == 0.0


def test_outside_agents_count_in_nearest_edge_cell():
    xy = np.array([[[-50.0, -50.0], [50.0, 50.0], [-12.4, -12.4], [12.4, 12.4]]])
    cells = grid_cells(xy, BLIMP_BOUNDS, 4)[0]
    assert cells.tolist() == [0, 15, 0, 15]
    assert deployment_entropy(xy, BLIMP_BOUNDS, 4)[0] == pytest.approx(np.log(2))


def test_batched_entropy_matches_per_world():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-14, 14, (6, 20, 2))
    batched = deployment_entropy(xy, BLIMP_BOUNDS, 4)
    single = [deployment_entropy(xy[w : w + 1], BLIMP_BOUNDS, 4)[0] for w in range(6)]
    assert np.allclose(batched, single)


def _run(env, seed=0):
    obs, _ = env.reset(seed=seed)
    total, rewards = 0.0, []
    rng = np.random.default_rng(1)
    while env.agents:
        obs, r, term, trunc, infos = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        rewards.append(r["blimp_0"])
        total += r["blimp_0"]
    return np.array(rewards), infos, trunc, term


def test_dense_rewards_sum_to_final_minus_initial():
    env = area_coverage_v0.parallel_env(max_cycles=80)
    env.reset(seed=4)
    start = float(env.sim.current_fitness()[0])
    rewards, infos, trunc, term = _run(env, seed=4)
    final = infos["blimp_0"]["fitness"]
    assert rewards.sum() == pytest.approx(final - start, abs=1e-9)
    assert all(trunc.values()) and not any(term.values())
    assert all(info["fitness"] == final for info in infos.values())
    assert final == pytest.approx(float(env.sim.current_fitness()[0]))


def test_sparse_reward_only_at_the_end():
    env = area_coverage_v0.parallel_env(max_cycles=30, reward_mode="sparse")
    rewards, infos, _, _ = _run(env)
    assert np.all(rewards[:-1] == 0.0)
    assert rewards[-1] == infos["blimp_0"]["fitness"]


def test_user_fitness_fn_with_trajectory():
    def mean_travel(state):
        traj = state.trajectory  # (T + 1, B, N, 3)
        return np.linalg.norm(traj[-1, ..., :2] - traj[0, ..., :2], axis=-1).mean(axis=-1)

    env = area_coverage_v0.parallel_env(
        max_cycles=40, fitness_fn=mean_travel, record_trajectory=True
    )
    _, infos, _, _ = _run(env)
    traj = env.sim.state.trajectory
    assert traj.shape == (41, 1, 20, 3)
    expected = np.linalg.norm(traj[-1, 0, :, :2] - traj[0, 0, :, :2], axis=-1).mean()
    assert infos["blimp_0"]["fitness"] == pytest.approx(expected)
    assert expected > 0.1


def test_bad_fitness_fn_output_is_reported():
    env = area_coverage_v0.parallel_env(max_cycles=5, fitness_fn=lambda s: np.zeros(3))
    with pytest.raises(ValueError, match="fitness_fn must return one value per world"):
        env.reset(seed=0)
