"""The SB3 VecEnv on the batch core and the parameter-shared PPO trainer (issue 5)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from swarm_envs.core.sim import SwarmSim  # noqa: E402
from swarm_envs.sb3_vec_env import SwarmVecEnv  # noqa: E402
from trainers import rl  # noqa: E402
from trainers.experiments import get_experiment  # noqa: E402
from trainers.policies.mlp_json import ExportedPolicy, load_policy  # noqa: E402
from trainers.rollouts import evaluation_seeds, rollout  # noqa: E402

SHORT = 30  # control steps per episode in these tests


def blimp_task(max_cycles=SHORT, **kwargs):
    return get_experiment("area_coverage_blimp").make_task(max_cycles=max_cycles, **kwargs)


def random_actions(env, rng):
    return rng.uniform(-1, 1, (env.num_envs, env.action_space.shape[0])).astype(np.float32)


def test_shapes_and_spaces():
    task = blimp_task()
    env = SwarmVecEnv(task, n_worlds=3, seed=0)
    assert env.num_envs == 3 * task.n_agents
    obs = env.reset()
    assert obs.shape == (env.num_envs, task.obs_dim) and obs.dtype == np.float32
    assert env.observation_space.shape == (task.obs_dim,)
    assert env.action_space.low.tolist() == [-1.0] * task.act_dim
    obs, rewards, dones, infos = env.step(random_actions(env, np.random.default_rng(0)))
    assert obs.shape == (env.num_envs, task.obs_dim)
    assert rewards.shape == dones.shape == (env.num_envs,) and len(infos) == env.num_envs
    assert not dones.any()


def test_rows_match_the_core_and_team_reward_is_the_fitness_difference():
    task = blimp_task()
    env = SwarmVecEnv(task, n_worlds=2, seed=5)
    sim = SwarmSim(task, 2)
    np.testing.assert_allclose(env.reset(), sim.reset([5, 6]).reshape(-1, task.obs_dim), rtol=1e-6)
    last = sim.current_fitness()
    rng = np.random.default_rng(1)
    for _ in range(5):
        unit = random_actions(env, rng)
        obs, rewards, _, _ = env.step(unit)
        expected = sim.step(
            task.unit_to_action(unit.astype(np.float64)).reshape(2, task.n_agents, -1)
        )
        np.testing.assert_allclose(obs, expected.reshape(-1, task.obs_dim), rtol=1e-6)
        now = sim.current_fitness()
        # every agent of a world gets the same (team) reward
        np.testing.assert_allclose(rewards, np.repeat(now - last, task.n_agents), atol=1e-6)
        last = now


def test_auto_reset_sets_terminal_observation_and_time_limit_truncated():
    task = blimp_task()
    env = SwarmVecEnv(task, n_worlds=2, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    returns = np.zeros(env.num_envs)
    for t in range(SHORT):
        obs, rewards, dones, infos = env.step(random_actions(env, rng))
        returns += rewards
        if t < SHORT - 1:
            assert not dones.any()
    assert dones.all()
    for row, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (task.obs_dim,)
        # the returned observation is already the next episode's first one
        assert not np.allclose(info["terminal_observation"], obs[row])
    # dense returns telescope to final minus spawn fitness
    first_fitness = SwarmSim(task, 2)
    first_fitness.reset([0, 1])
    final = np.array([f for _, f, _ in env.episodes])
    expected = np.repeat(final - first_fitness.current_fitness(), task.n_agents)
    np.testing.assert_allclose(returns, expected, atol=1e-4)
    # the next episodes use the next seeds (base + B * episode + world)
    assert [seed for _, _, seed in env.episodes] == [0, 1]
    fresh = SwarmSim(task, 2).reset([2, 3]).reshape(-1, task.obs_dim)
    np.testing.assert_allclose(obs, fresh, rtol=1e-6)


def test_sparse_reward_pays_the_fitness_at_the_end():
    task = blimp_task(max_cycles=5)
    env = SwarmVecEnv(task, n_worlds=2, reward_mode="sparse", seed=3)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(4):
        _, rewards, _, _ = env.step(random_actions(env, rng))
        assert not rewards.any()
    _, rewards, dones, infos = env.step(random_actions(env, rng))
    assert dones.all()
    fitness = np.array([info["episode_fitness"] for info in infos])
    np.testing.assert_allclose(rewards, fitness, rtol=1e-6)
    assert (fitness > 0).all()


def test_termination_is_not_truncation():
    class EndsAtStepThree(type(blimp_task())):
        def terminated(self, state):
            return np.full(len(state.positions), state.step >= 3)

    task = EndsAtStepThree(robot="blimp", max_cycles=SHORT)
    env = SwarmVecEnv(task, n_worlds=2, seed=0)
    assert len(env.sims) == 2  # early-ending tasks get one sim per world
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(2):
        assert not env.step(random_actions(env, rng))[2].any()
    _, _, dones, infos = env.step(random_actions(env, rng))
    assert dones.all()
    assert all(info["TimeLimit.truncated"] is False for info in infos)
    assert all("terminal_observation" in info for info in infos)


def test_same_seed_same_rollout_and_other_seed_differs():
    task = blimp_task()

    def run(seed):
        env = SwarmVecEnv(task, n_worlds=2)
        env.seed(seed)
        trace = [env.reset()]
        rng = np.random.default_rng(42)
        for _ in range(SHORT + 5):  # crosses an auto-reset
            obs, rewards, _, _ = env.step(random_actions(env, rng))
            trace += [obs, np.repeat(rewards[:, None], obs.shape[1], axis=1)]
        return np.concatenate(trace)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.allclose(run(7), run(8))


def test_bad_arguments_raise_value_errors():
    task = blimp_task()
    with pytest.raises(ValueError, match="reward_mode"):
        SwarmVecEnv(task, reward_mode="shaped")
    with pytest.raises(ValueError, match="n_worlds"):
        SwarmVecEnv(task, n_worlds=0)
    with pytest.raises(ValueError, match="task"):
        SwarmVecEnv("area_coverage", n_worlds=1)
    env = SwarmVecEnv(task, n_worlds=1)
    env.reset()
    with pytest.raises(ValueError, match="actions"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="steps"):
        rl.check_args(rl.Args(steps=0))
    with pytest.raises(ValueError, match="experiment"):
        rl.check_args(rl.Args(experiment="nope"))


def ppo_params_after_short_learn(seed):
    task = blimp_task(max_cycles=20)
    venv = VecNormalize(VecMonitor(SwarmVecEnv(task, n_worlds=2)))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=320, n_epochs=2, seed=seed, device="cpu")
    model.learn(total_timesteps=2 * 16 * venv.num_envs)
    return [p.detach().numpy().copy() for p in model.policy.parameters()], venv


def test_ppo_with_seed_is_reproducible_under_vecmonitor_and_vecnormalize():
    first, venv = ppo_params_after_short_learn(0)
    second, _ = ppo_params_after_short_learn(0)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    third, _ = ppo_params_after_short_learn(1)
    assert any(not np.array_equal(a, b) for a, b in zip(first, third, strict=True))
    # VecMonitor saw whole episodes of every row
    assert venv.venv.episode_count == 0 or venv.venv.episode_count >= venv.num_envs


def test_exported_policy_matches_sb3_predict():
    task = blimp_task(max_cycles=20)
    venv = VecNormalize(VecMonitor(SwarmVecEnv(task, n_worlds=2, seed=0)))
    model = PPO("MlpPolicy", venv, n_steps=20, batch_size=400, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=2 * 20 * venv.num_envs)
    policy = ExportedPolicy(json.loads(json.dumps(rl.export_policy(model, venv, task, "t"))))
    raw = SwarmSim(task, 1).reset([9])[0]
    unit, _ = model.predict(venv.normalize_obs(raw.astype(np.float32)), deterministic=True)
    np.testing.assert_allclose(policy(raw), task.unit_to_action(unit), atol=1e-5)


def test_short_ppo_run_improves_area_coverage(tmp_path):
    # 100-step episodes, 16k env steps, constant learning rate, log std 0. Measured for seeds
    # 0, 1, 2: the deterministic policy's fitness on 8 episodes went 1.346 -> 1.840,
    # 1.341 -> 1.854, 1.341 -> 1.711 (gain >= 0.37)
    args = rl.Args(
        steps=16_000,
        max_cycles=100,
        out=str(tmp_path),
        eval_every=4_000,
        curve_episodes=8,
        test_episodes=4,
        lr_decay=False,
        log_std_init=0.0,
        progress=False,
    )
    result = rl.train(args)
    lines = (tmp_path / "learning_curve.csv").read_text().splitlines()
    assert lines[0] == "env_steps,agent_steps,wall_seconds,episodes,mean_fitness,eval_fitness"
    evals = [float(line.split(",")[-1]) for line in lines[1:] if line.split(",")[-1]]
    assert evals[-1] > evals[0] + 0.25
    for name in ("model.zip", "vecnormalize.pkl", "policy.json", "learning_curve.png"):
        assert (tmp_path / name).is_file()
    # the exported policy evaluates through the shared harness like any other policy
    policy = load_policy(tmp_path)
    fitness = rollout(blimp_task(max_cycles=100), policy, evaluation_seeds(0, 4))
    np.testing.assert_allclose(fitness.mean(), result["ppo"]["mean"])


def test_box_actions_pass_through_when_unit_actions_is_off():
    task = blimp_task()
    env = SwarmVecEnv(task, n_worlds=1, unit_actions=False, seed=0)
    assert env.action_space.high.tolist() == task.action_high.tolist()
    sim = SwarmSim(task, 1)
    env.reset(), sim.reset([0])
    actions = np.full((env.num_envs, task.act_dim), 0.5 * task.action_high[0], dtype=np.float32)
    obs, _, _, _ = env.step(actions)
    expected = sim.step(actions.astype(np.float64).reshape(1, task.n_agents, -1))
    np.testing.assert_allclose(obs, expected.reshape(-1, task.obs_dim), rtol=1e-6)


def test_loading_an_exported_policy_needs_neither_torch_nor_sb3():
    import subprocess
    import sys

    code = (
        "import sys, trainers.rl; print(sorted({'torch', 'stable_baselines3'} & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
