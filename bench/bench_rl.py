"""RL throughput on the batch core, in one run: the envs' raw agent-steps/s and the training
throughput of SB3 PPO, MAPPO and IPPO.

    python bench/bench_rl.py [--experiment area_coverage_blimp] [--env-steps 200]
                             [--train-steps 16384] [--marl-worlds 32,8] [--threads 1]

1. Random actions, no learning: the bare core (``SwarmSim.step`` + ``fitness()``, what every face
   pays) and the TorchRL env's ``rand_action`` + ``step_and_maybe_reset`` loop (what a collector
   calls: TensorDicts and auto-reset included) and ``rollout()`` (which also keeps and stacks
   every step), with B = the first ``--marl-worlds``; the SB3 ``SwarmVecEnv`` with ``trainers.rl``'s
   8 worlds.
2. Training, ``--train-steps`` env steps each, no curve or test evaluations: ``trainers.rl``'s SB3
   PPO with its defaults (8 worlds x 64 steps per update), then ``trainers.marl``'s MAPPO and IPPO
   with their defaults at each ``--marl-worlds`` (minibatch scaled to keep 4 minibatches per
   epoch), and MAPPO / SB3 PPO.

Agent-steps = env steps x N agents. torch, numpy's BLAS and the physics use ``--threads``
threads. Each training line gives the share of its time spent in the PPO updates (the rest is
collection, with the setup and, for MAPPO / IPPO, the normalisation rollout). The machine may be
shared: each line carries the 1-minute load average at its end; the ratios between lines of one run
are the useful part.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import numpy as np


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def bench_core_and_torchrl(task, worlds: int, steps: int) -> dict:
    """Agent-steps/s with random actions: the core, the TorchRL env's step loop, its rollout()."""
    import torch

    from swarm_envs.core.sim import SwarmSim
    from swarm_envs.torchrl_env import SwarmTorchRLEnv

    agent_steps = steps * worlds * task.n_agents
    rates = {}
    sim = SwarmSim(task, worlds)
    rng = np.random.default_rng(0)
    shape = (steps, worlds, task.n_agents, task.act_dim)
    actions = rng.uniform(task.action_low, task.action_high, shape)
    sim.reset(0)
    start = time.perf_counter()
    for t in range(steps):
        if sim.done.all():
            sim.reset(t)
        sim.step(actions[t])
        sim.fitness()  # the team reward's fitness, as every face computes it
    rates[f"core SwarmSim.step + fitness, B = {worlds}"] = agent_steps / (
        time.perf_counter() - start
    )
    env = SwarmTorchRLEnv(task, worlds, seed=0)
    torch.manual_seed(0)
    td = env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        td = env.rand_action(td)  # uniform over the action spec
        _, td = env.step_and_maybe_reset(td)  # what collectors call: step, auto-reset
    rates[f"TorchRL env step loop, B = {worlds}"] = agent_steps / (time.perf_counter() - start)
    start = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)  # the same, keeping and stacking every step
    rates[f"TorchRL env rollout(), B = {worlds}"] = agent_steps / (time.perf_counter() - start)
    return rates


def bench_vec_env(task, steps: int) -> tuple[int, float]:
    """(B, agent-steps/s) of trainers.rl's SwarmVecEnv with its default worlds, random actions."""
    from swarm_envs.sb3_vec_env import SwarmVecEnv
    from trainers.rl import Args

    worlds = Args().n_worlds
    env = SwarmVecEnv(task, worlds, seed=0)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (env.num_envs, task.act_dim))
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions.astype(np.float32))
    return worlds, steps * worlds * task.n_agents / (time.perf_counter() - start)


def bench_sb3(experiment: str, steps: int) -> tuple[float, float]:
    """trainers.rl's PPO (its defaults) learning for about ``steps`` env steps: (agent-steps/s,
    the share of the time in its PPO updates)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from swarm_envs.sb3_vec_env import SwarmVecEnv
    from trainers.experiments import get_experiment
    from trainers.rl import Args, make_ppo

    defaults = Args()
    task = get_experiment(experiment).make_task()
    venv = VecNormalize(VecMonitor(SwarmVecEnv(task, defaults.n_worlds, seed=0)), gamma=0.99)
    batch = defaults.rollout_steps * venv.num_envs
    model = make_ppo(venv, defaults, seed=0)
    rows = max(1, steps * task.n_agents // batch) * batch
    update_seconds, train = 0.0, model.train

    def timed_train():  # PPO.learn alternates collect_rollouts and train (the update)
        nonlocal update_seconds
        update_start = time.perf_counter()
        train()
        update_seconds += time.perf_counter() - update_start

    model.train = timed_train
    start = time.perf_counter()
    model.learn(total_timesteps=rows)
    seconds = time.perf_counter() - start
    return rows / seconds, update_seconds / seconds


def bench_marl(algo: str, experiment: str, steps: int, worlds: int, threads: int) -> dict:
    """trainers.marl's defaults at ``worlds`` worlds (4 minibatches per epoch), no evaluations."""
    from trainers.marl import trainer as marl

    defaults = marl.Args()
    minibatch = defaults.minibatch * worlds // defaults.n_worlds
    with tempfile.TemporaryDirectory() as out:
        args = marl.Args(
            algo=algo,
            experiment=experiment,
            steps=steps,
            out=out,
            n_worlds=worlds,
            minibatch=minibatch,
            curve_episodes=0,
            test_episodes=0,
            threads=threads,
            progress=False,
        )
        return marl.train(args)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--experiment", default="area_coverage_blimp")
    parser.add_argument("--env-steps", type=int, default=200, help="control steps, part 1")
    parser.add_argument("--train-steps", type=int, default=16_384, help="env steps per trainer")
    parser.add_argument("--marl-worlds", default="32,8", help="worlds of the MAPPO/IPPO runs")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()

    import torch
    import torchrl

    from trainers.marl import trainer as marl

    torch.set_num_threads(args.threads)
    marl_worlds = [int(w) for w in args.marl_worlds.split(",")]
    # the trainers' task: physics threads = --threads where the task takes them (Wall Climb)
    task = marl.task_from_args(marl.Args(experiment=args.experiment, threads=args.threads))
    print(f"{args.experiment}: N = {task.n_agents} agents, {task.episode_steps}-step episodes")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"torch {torch.__version__}, torchrl {torchrl.__version__} ({args.threads} thread(s)), "
        f"{load()} at the start"
    )
    with marl.blas_threads(args.threads):  # numpy's BLAS too, as the trainers
        print(f"1. random actions, {args.env_steps} control steps:")
        for what, rate in bench_core_and_torchrl(task, marl_worlds[0], args.env_steps).items():
            print(f"  {what:<42} {rate:>9.0f} agent-steps/s   {load()}")
        worlds, rate = bench_vec_env(task, args.env_steps)
        print(f"  {f'SB3 SwarmVecEnv, B = {worlds}':<42} {rate:>9.0f} agent-steps/s   {load()}")
        print(f"2. training, {args.train_steps} env steps each:")
        sb3, share = bench_sb3(args.experiment, args.train_steps)
        what = "SB3 PPO (trainers.rl defaults)"
        print(f"  {what:<42} {sb3:>9.0f} agent-steps/s   {load()}   updates {share:.0%}")
        for worlds in marl_worlds:
            for algo in ("mappo", "ippo"):
                result = bench_marl(algo, args.experiment, args.train_steps, worlds, args.threads)
                rate = result["agent_steps_per_second"]
                share = result["update_seconds"] / result["train_seconds"]
                what = f"{algo.upper()}, {worlds} worlds"
                ratio = f", {rate / sb3:.2f}x SB3 PPO" if algo == "mappo" else ""
                print(
                    f"  {what:<42} {rate:>9.0f} agent-steps/s   {load()}   updates {share:.0%}{ratio}"
                )


if __name__ == "__main__":
    main()
