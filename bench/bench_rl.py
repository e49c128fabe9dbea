"""PPO throughput on the batch core: agent-steps per second, for the README's speed table.

    python bench/bench_rl.py [--experiment area_coverage_blimp] [--steps 20000] [--worlds 4,8,16]

For each number of worlds B it times (1) the bare SwarmVecEnv with random actions (what the env
costs) and (2) ``PPO.learn`` with the trainer's default settings (env + policy + updates), and
prints env steps/s and agent-steps/s (= env steps x N agents). The machine may be shared: run it a
few times and read the figures as rough.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--experiment", default="area_coverage_blimp")
    parser.add_argument("--steps", type=int, default=20_000, help="env steps per PPO measurement")
    parser.add_argument("--worlds", default="4,8,16")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()

    import torch
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from trainers.experiments import get_experiment
    from trainers.rl import Args, make_ppo
    from trainers.vec_env import SwarmVecEnv

    torch.set_num_threads(args.threads)
    defaults = Args()
    task = get_experiment(args.experiment).make_task()
    n = task.n_agents
    print(f"{args.experiment}: N = {n} agents, {task.episode_steps}-step episodes")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"torch {torch.__version__} ({args.threads} thread(s)), load {os.getloadavg()[0]:.1f}"
    )
    print(f"{'B':>4} {'what':<14} {'env steps/s':>12} {'agent-steps/s':>14}")
    for b in [int(w) for w in args.worlds.split(",")]:
        env = SwarmVecEnv(task, b, seed=0)
        env.reset()
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, (env.num_envs, task.act_dim)).astype(np.float32)
        n_steps = max(1, args.steps // b)
        start = time.perf_counter()
        for _ in range(n_steps):
            env.step(actions)
        rate = n_steps * b / (time.perf_counter() - start)
        print(f"{b:>4} {'VecEnv only':<14} {rate:>12.0f} {rate * n:>14.0f}")

        venv = VecNormalize(VecMonitor(SwarmVecEnv(task, b, seed=0)), gamma=defaults.gamma)
        batch = defaults.rollout_steps * venv.num_envs
        model = make_ppo(venv, defaults, seed=0)  # the trainer's own PPO settings
        rows = max(1, args.steps * n // batch) * batch
        start = time.perf_counter()
        model.learn(total_timesteps=rows)
        seconds = time.perf_counter() - start
        print(f"{b:>4} {'PPO.learn':<14} {rows / n / seconds:>12.0f} {rows / seconds:>14.0f}")


if __name__ == "__main__":
    main()
