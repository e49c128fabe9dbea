"""Anki Area Coverage speed: proximity rays cast by chipmunk (one query per ray) or by numpy.

    python bench/bench_anki.py                        # speed + identity (~3 minutes)
    python bench/bench_anki.py --substeps 5,4,3,2     # + what fewer physics substeps change
    python bench/bench_anki.py --paper --generations 5   # + a shortened --preset paper run, both ways

``PymunkWorlds.rays`` selects the caster: ``"chipmunk"`` is the old path (a Python loop over
``cpSpaceSegmentQueryFirst``), ``"numpy"`` the new one (:mod:`swarm_envs.core.raycast`). Prints:

1. speed, one process: 50 lockstep episodes of 60 s (600 steps, 10 robots) of the designed policy
   and of 50 generation-0 NEAT genomes of the paper config (a paper run on 2 workers evaluates
   its 300 genomes in chunks of 50 worlds), each
   way: episodes/s and agent-steps/s per CPU-second (``time.process_time``: a loaded machine
   perturbs it less than wall time; best of ``--repeats``), and where the time goes (rays,
   physics, the rest) from one instrumented run;
2. identity: every ray of those episodes cast both ways (count of differing rays, max |diff|), and
   the episode fitness of the designed policy and of ``--genomes`` random genomes on
   ``--identity-seeds`` seeds, both ways (count of differing episodes, max |diff|);
3. with ``--substeps``: fitness (designed, and the committed evolved genome) on the 60 evaluation
   seeds and CPU time per episode at each substep count (the physics changes: not bit-identical);
4. with ``--paper``: wall and CPU time of ``python -m trainers.neat --experiment
   area_coverage_anki --preset paper --workers W`` (``--generations`` to shorten it) with either
   caster, and whether their fitness.csv and evaluation.json agree. The old caster is selected in
   the child by setting ``PymunkWorlds.rays`` before the trainer starts; its workers inherit it
   because they are forked (Linux's default start method before Python 3.14).

The load average is printed with every figure: on a shared machine, read them as rough.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from swarm_envs.core.pymunk_backend import PymunkWorlds
from trainers.experiments import get_experiment
from trainers.lockstep import lockstep_fitness
from trainers.neat import load_neat_config, new_state
from trainers.policies.load import load_any_policy
from trainers.policies.network import compile_genome
from trainers.rollouts import evaluation_seeds, rollout, summary, welch_p

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT = "area_coverage_anki"
EVOLVED = ROOT / "results" / "paper" / "genomes" / f"{EXPERIMENT}.json"
CASTERS = ("chipmunk", "numpy")


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


class using:
    """``with using("numpy"):`` sets ``PymunkWorlds.rays`` for the block."""

    def __init__(self, rays: str):
        self.rays = rays

    def __enter__(self):
        self.old, PymunkWorlds.rays = PymunkWorlds.rays, self.rays

    def __exit__(self, *exc):
        PymunkWorlds.rays = self.old


def generation0(task, count, mutations=0, seed=0):
    """Compiled programs of the first ``count`` genomes of the paper config's generation 0."""
    experiment = get_experiment(EXPERIMENT)
    config = load_neat_config(ROOT / "trainers" / "configs" / experiment.neat_config, count, task)
    genomes = list(new_state(config, seed).population.values())[:count]
    rng = random.Random(seed)
    for genome in genomes:
        for _ in range(rng.randint(0, mutations)):
            genome.mutate(config.genome_config)
    return [compile_genome(g, config.genome_config) for g in genomes]


def network_policy(task, program):
    return lambda obs: task.unit_to_action(2.0 * program(obs) - 1.0)


def run_workload(task, workload, seeds):
    """(fitness, agent-steps) of one workload: "designed" or a list of programs."""
    if workload == "designed":
        fitness = rollout(task, get_experiment(EXPERIMENT).designed_policy(), seeds, len(seeds))
        return fitness, len(seeds) * task.episode_steps * task.n_agents
    fitness, steps = lockstep_fitness(task, workload, seeds, max_worlds=len(seeds))
    return fitness, int(steps.sum()) * task.n_agents


class Split:
    """Wraps PymunkWorlds.raycast and .step to add up their CPU time (and to check every ray)."""

    def __init__(self, check=False):
        self.rays = self.physics = 0.0
        self.check, self.ray_count, self.rays_differing, self.max_ray_diff = check, 0, 0, 0.0

    def __enter__(self):
        self.raycast, self.step = PymunkWorlds.raycast, PymunkWorlds.step
        split, raycast, step = self, self.raycast, self.step

        def timed_raycast(backend, starts, ends):
            t = time.process_time()
            out = raycast(backend, starts, ends)
            split.rays += time.process_time() - t
            if split.check:
                backend.rays = "chipmunk"  # this backend only, for one call
                reference = raycast(backend, starts, ends)
                del backend.rays
                split.ray_count += reference.size
                split.rays_differing += int((reference != out).sum())
                split.max_ray_diff = max(split.max_ray_diff, float(np.abs(reference - out).max()))
            return out

        def timed_step(backend, commands):
            t = time.process_time()
            step(backend, commands)
            split.physics += time.process_time() - t

        PymunkWorlds.raycast, PymunkWorlds.step = timed_raycast, timed_step
        return self

    def __exit__(self, *exc):
        PymunkWorlds.raycast, PymunkWorlds.step = self.raycast, self.step


def bench_speed(task, workloads, seeds, repeats):
    results = {}
    for name, workload in workloads.items():
        for rays in CASTERS:
            with using(rays):
                warm = workload if workload == "designed" else workload[:2]
                run_workload(task, warm, seeds[:2])  # warm up
                times = []
                for _ in range(repeats):
                    t = time.process_time()
                    _, agent_steps = run_workload(task, workload, seeds)
                    times.append(time.process_time() - t)
                with Split() as split:
                    t = time.process_time()
                    run_workload(task, workload, seeds)
                    total = time.process_time() - t
            cpu = min(times)
            row = {
                "cpu_seconds": cpu,
                "episodes_per_s": len(seeds) / cpu,
                "agent_steps_per_s": agent_steps / cpu,
                "split": {
                    "rays": split.rays / total,
                    "physics": split.physics / total,
                    "rest": 1 - (split.rays + split.physics) / total,
                },
                "load": os.getloadavg()[0],
            }
            results[f"{name}/{rays}"] = row
            s = row["split"]
            print(
                f"  {name:<12} {rays:<9} {row['episodes_per_s']:6.2f} episodes/s "
                f"{row['agent_steps_per_s']:9,.0f} agent-steps/s   time: rays {s['rays']:.0%}, "
                f"physics {s['physics']:.0%}, rest {s['rest']:.0%}   {load()}"
            )
        old, new = results[f"{name}/chipmunk"], results[f"{name}/numpy"]
        print(f"  {name:<12} numpy / chipmunk: {old['cpu_seconds'] / new['cpu_seconds']:.2f}x")
    return results


def bench_identity(task, workloads, seeds, policies, identity_seeds):
    """Every ray of the speed workloads cast both ways; episode fitness both ways."""
    with using("numpy"), Split(check=True) as split:
        for workload in workloads.values():
            run_workload(task, workload, seeds)
    print(
        f"  rays: {split.ray_count:,} cast both ways, {split.rays_differing} differ "
        f"(max |diff| {split.max_ray_diff:.3g})   {load()}"
    )
    episodes = differing = 0
    max_diff = 0.0
    for policy in policies:
        with using("chipmunk"):
            reference = rollout(task, policy, identity_seeds, len(identity_seeds))
        with using("numpy"):
            got = rollout(task, policy, identity_seeds, len(identity_seeds))
        episodes += len(got)
        differing += int((got != reference).sum())
        max_diff = max(max_diff, float(np.abs(got - reference).max()))
    print(
        f"  fitness: {len(policies)} policies x {len(identity_seeds)} seeds, {differing} of "
        f"{episodes} episodes differ (max |diff| {max_diff:.3g})   {load()}"
    )
    return {
        "rays": split.ray_count,
        "rays_differing": split.rays_differing,
        "max_ray_diff": split.max_ray_diff,
        "episodes": episodes,
        "episodes_differing": differing,
        "max_fitness_diff": max_diff,
    }


def bench_substeps(counts, episodes):
    """Fitness and CPU per episode with the physics at other substep counts (numpy rays)."""
    experiment = get_experiment(EXPERIMENT)
    seeds = evaluation_seeds(0, episodes)
    policies = {"designed": None}
    if EVOLVED.exists():
        policies["evolved"] = EVOLVED
    rows, baseline = {}, {}
    for k in counts:
        task = experiment.make_task()
        make_backend = task.make_backend

        def with_substeps(n_worlds, k=k, make_backend=make_backend):
            backend = make_backend(n_worlds)
            backend.substeps, backend.physics_dt = k, backend.control_dt / k
            return backend

        task.make_backend = with_substeps
        for name, source in policies.items():
            if source is None:
                policy = experiment.designed_policy()
            else:
                policy = load_any_policy(str(source), task)[0]
            with using("numpy"):
                t = time.process_time()
                fitness = rollout(task, policy, seeds, 64)
                cpu = time.process_time() - t
            stats = summary(fitness)
            baseline.setdefault(name, fitness)
            p = welch_p(fitness, baseline[name]) if k != counts[0] else 1.0
            rows[f"{name}/{k}"] = {**stats, "cpu_per_episode": cpu / episodes, "welch_p": p}
            print(
                f"  substeps {k}  {name:<9} {stats['mean']:.4f} ± {stats['std']:.4f}  "
                f"(p vs {counts[0]}: {p:.3g})  {cpu / episodes * 1e3:6.1f} ms CPU/episode   "
                f"{load()}"
            )
    return rows


def bench_paper(rays, generations, workers):
    """Wall and CPU time of one (shortened) --preset paper run with ``rays``; its run directory."""
    out = Path(tempfile.mkdtemp(prefix=f"anki-paper-{rays}-"))
    args = ["--experiment", EXPERIMENT, "--preset", "paper", "--workers", str(workers)]
    if generations is not None:
        args += ["--generations", str(generations)]
    args += ["--out", str(out), "--quiet", "--no-gif"]
    code = (
        "import runpy, sys\n"
        "from swarm_envs.core.pymunk_backend import PymunkWorlds\n"
        f"PymunkWorlds.rays = {rays!r}\n"
        f"sys.argv = ['trainers.neat', *{args!r}]\n"
        "runpy.run_module('trainers.neat', run_name='__main__')\n"
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load_before = os.getloadavg()
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "load_before": load_before,
        "load_after": os.getloadavg(),
        "out": str(out),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--episodes",
        type=int,
        default=50,
        help="lockstep episodes per run (50: the chunk of a paper run on 2 workers)",
    )
    parser.add_argument("--repeats", type=int, default=2, help="speed runs per figure (best)")
    parser.add_argument("--genomes", type=int, default=3, help="random genomes for the identity")
    parser.add_argument("--identity-seeds", type=int, default=20)
    parser.add_argument("--substeps", help="comma-separated substep counts, the first the baseline")
    parser.add_argument("--substep-episodes", type=int, default=60)
    parser.add_argument("--paper", action="store_true", help="time a --preset paper run both ways")
    parser.add_argument("--generations", type=int, help="shorten the --paper run")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="write every figure to this file")
    args = parser.parse_args(argv)

    task = get_experiment(EXPERIMENT).make_task()
    seeds = list(range(args.episodes))
    workloads = {"designed": "designed", "neat-gen0": generation0(task, args.episodes)}
    print(
        f"{EXPERIMENT}: {task.n_agents} robots, {task.episode_steps} steps/episode, "
        f"{args.episodes} lockstep episodes, {task.make_backend(1).substeps} substeps, "
        f"{os.cpu_count()} cores, {load()}"
    )
    report = {"episodes": args.episodes, "cores": os.cpu_count()}
    print("speed (per CPU-second of one process):")
    report["speed"] = bench_speed(task, workloads, seeds, args.repeats)
    print("identity (numpy vs chipmunk):")
    programs = generation0(task, args.genomes, mutations=10, seed=1)
    policies = [get_experiment(EXPERIMENT).designed_policy()]
    policies += [network_policy(task, p) for p in programs]
    report["identity"] = bench_identity(
        task, workloads, seeds, policies, list(range(args.identity_seeds))
    )
    if args.substeps:
        counts = [int(k) for k in args.substeps.split(",")]
        print(f"substeps (fitness over {args.substep_episodes} evaluation seeds, mean ± std):")
        report["substeps"] = bench_substeps(counts, args.substep_episodes)
    if args.paper:
        report["paper"] = {}
        for rays in CASTERS:
            row = report["paper"][rays] = bench_paper(rays, args.generations, args.workers)
            print(
                f"  --preset paper ({args.generations or 'all'} generations), rays={rays}: "
                f"{row['wall_seconds']:.1f} s wall, {row['cpu_seconds']:.1f} CPU-s on "
                f"{args.workers} workers, load {row['load_before'][0]:.2f} -> "
                f"{row['load_after'][0]:.2f} ({row['out']})"
            )
        old, new = (Path(report["paper"][r]["out"]) for r in CASTERS)
        same = all(
            (old / name).read_bytes() == (new / name).read_bytes()
            for name in ("fitness.csv", "evaluation.json")
        )
        report["paper"]["identical_results"] = same
        print(f"  fitness.csv and evaluation.json identical: {same}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
