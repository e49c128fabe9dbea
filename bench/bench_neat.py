"""NEAT evaluation speed: compiled numpy networks vs neat-python's FeedForwardNetwork.

    python bench/bench_neat.py                      # network and lockstep figures (~1 minute)
    python bench/bench_neat.py --paper area_coverage_blimp   # + wall time of one --preset paper run

Prints, for the same genomes and the same observations:
1. network only: agent-steps/s of ``BatchProgram`` (all worlds' agents at once) and of
   ``neat.nn.FeedForwardNetwork.activate`` called per agent, single process;
2. lockstep evaluation (physics + sensing + network, one process): episodes/s and agent-steps/s
   with either network;
3. with ``--paper``: the wall time of ``python -m trainers.neat --preset paper`` on all cores;
4. with ``--profile``: where the compiled lockstep's CPU time goes (cProfile on CPU time, the
   functions with the most time of their own).
Rates 1 and 2 are per CPU-second of this process (``time.process_time``), i.e. per core; a shared
machine still perturbs them (caches, frequency), so figures vary between runs.
"""

from __future__ import annotations

import argparse
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import neat
import numpy as np

from swarm_envs.core.sim import SwarmSim
from trainers.experiments import get_experiment
from trainers.lockstep import episode_seed, lockstep_fitness
from trainers.neat import load_neat_config
from trainers.policies.network import BatchProgram, compile_genome

ROOT = Path(__file__).resolve().parents[1]


def population(experiment, n_genomes, mutations, seed=0):
    """Genomes of the experiment's NEAT config, each mutated up to ``mutations`` times."""
    path = ROOT / "trainers" / "configs" / experiment.neat_config
    config = load_neat_config(path, n_genomes, experiment.make_task())
    pop = neat.Population(config, seed=seed)
    rng = random.Random(seed)
    genomes = list(pop.population.values())
    for g in genomes:
        for _ in range(rng.randint(0, mutations)):
            g.mutate(config.genome_config)
    return config, genomes


def bench_network(task, config, genomes, repeats):
    n = task.n_agents
    obs = np.random.default_rng(0).uniform(0, 2, (len(genomes), n, task.obs_dim))
    batch = BatchProgram([compile_genome(g, config.genome_config) for g in genomes])
    batch(obs)
    t = time.process_time()
    for _ in range(repeats):
        batch(obs)
    ours = repeats * obs.shape[0] * n / (time.process_time() - t)
    nets = [neat.nn.FeedForwardNetwork.create(g, config) for g in genomes]
    t = time.process_time()
    for _ in range(max(1, repeats // 10)):
        for w, net in enumerate(nets):
            for row in obs[w]:
                net.activate(row.tolist())
    theirs = max(1, repeats // 10) * obs.shape[0] * n / (time.process_time() - t)
    return ours, theirs


def neat_python_lockstep(task, config, genomes, seeds):
    """The same lockstep episodes, each agent's action from FeedForwardNetwork.activate."""
    nets = [neat.nn.FeedForwardNetwork.create(g, config) for g in genomes]
    sim = SwarmSim(task, len(nets))
    obs = sim.reset(seeds)
    steps = 0
    while not sim.done.all():
        out = np.array(
            [[net.activate(row.tolist()) for row in obs[w]] for w, net in enumerate(nets)]
        )
        obs = sim.step(task.unit_to_action(2.0 * out - 1.0))
        steps += 1
    return sim.fitness(), steps


def bench_lockstep(task, config, genomes, repeats=3):
    """Rates of the compiled networks: best of ``repeats`` runs (the VM's speed swings); neat-python's
    networks: one run (they are the slow side)."""
    seeds = [episode_seed(0, 0, g.key, 0) for g in genomes]
    programs = [compile_genome(g, config.genome_config) for g in genomes]
    times = []
    for _ in range(repeats):
        t = time.process_time()
        ours_fitness, steps = lockstep_fitness(task, programs, seeds, max_worlds=len(programs))
        times.append(time.process_time() - t)
    ours = min(times)
    t = time.process_time()
    theirs_fitness, _ = neat_python_lockstep(task, config, genomes, seeds)
    theirs = time.process_time() - t
    agent_steps = steps.sum() * task.n_agents
    same = np.allclose(ours_fitness, theirs_fitness, atol=1e-6)
    return (
        len(genomes) / ours,
        agent_steps / ours,
        len(genomes) / theirs,
        agent_steps / theirs,
        same,
    )


def profile_lockstep(task, config, genomes, top=12):
    """The compiled lockstep episodes under cProfile (CPU time): each function's own share."""
    import cProfile
    import pstats

    seeds = [episode_seed(0, 0, g.key, 0) for g in genomes]
    programs = [compile_genome(g, config.genome_config) for g in genomes]
    profile = cProfile.Profile(time.process_time)
    profile.enable()
    lockstep_fitness(task, programs, seeds, max_worlds=len(programs))
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = sum(entry[2] for entry in stats.values())
    print(f"profile (cProfile adds overhead to Python calls; total {total:.2f} CPU-s):")
    ranked = sorted(stats.items(), key=lambda item: -item[1][2])[:top]
    for (path, line, name), entry in ranked:
        where = name if path == "~" else f"{Path(path).name}:{line}({name})"
        print(f"  {entry[2] / total:5.1%}  {entry[0]:>7} calls  {where}")


def bench_paper(name, workers):
    """Wall time and CPU time (all worker processes) of one --preset paper run."""
    out = Path(tempfile.mkdtemp(prefix=f"paper-{name}-"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    cmd = [
        sys.executable,
        "-m",
        "trainers.neat",
        "--experiment",
        name,
        "--preset",
        "paper",
        "--out",
        str(out),
        "--quiet",
        "--no-gif",
        "--workers",
        str(workers),
    ]
    t = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return wall, cpu, out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--experiment", default="area_coverage_blimp")
    parser.add_argument("--genomes", type=int, default=64)
    parser.add_argument("--mutations", type=int, default=10, help="structural growth per genome")
    parser.add_argument("--episode-seconds", type=float, default=10.0)
    parser.add_argument(
        "--paper", nargs="*", default=[], help="experiments for a --preset paper run"
    )
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--profile", action="store_true", help="profile the lockstep episodes")
    args = parser.parse_args()

    experiment = get_experiment(args.experiment)
    task = experiment.make_task(episode_seconds=args.episode_seconds)
    config, genomes = population(experiment, args.genomes, args.mutations)
    nodes = np.mean([len(g.nodes) for g in genomes])
    print(
        f"{experiment.name}: {len(genomes)} genomes (mean {nodes:.1f} nodes), "
        f"{task.n_agents} agents, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}"
    )
    ours, theirs = bench_network(task, config, genomes, repeats=50)
    print(
        f"network only        compiled {ours:12,.0f} agent-steps/s   "
        f"neat-python {theirs:10,.0f} agent-steps/s   ({ours / theirs:.0f}x)"
    )
    eps, steps, eps_neat, steps_neat, same = bench_lockstep(task, config, genomes)
    print(
        f"lockstep episodes   compiled {eps:8.2f} episodes/s {steps:10,.0f} agent-steps/s   "
        f"neat-python {eps_neat:6.2f} episodes/s {steps_neat:10,.0f} agent-steps/s   "
        f"(same fitness: {same})"
    )
    if args.profile:
        profile_lockstep(task, config, genomes)
    for name in args.paper:
        wall, cpu, out = bench_paper(name, args.workers)
        print(
            f"--preset paper {name}: {wall / 60:.1f} min wall, {cpu / 60:.1f} CPU-min "
            f"on {args.workers} workers, load {os.getloadavg()[0]:.1f} ({out})"
        )


if __name__ == "__main__":
    main()
