"""The same small search for every evolution strategy, on a tuning seed outside the study's seeds.

    python bench/tune_es.py [--seed 100] [--steps 300000] [--jobs 2] [--out runs/tune_es]

Grid, identical for CMA-ES, PGPE and OpenAI-ES and both study tasks (Area Coverage with blimps,
Wall Climb v1 with distance sensing): population {20, 50} x initial step size {0.5, 1, 2} times
the algorithm's default (``trainers.es.evolve.SIGMA``; the centre's learning rate of PGPE and
OpenAI-ES scales with it) x hidden width {8, 16} (one tanh layer). Everything else is the study's:
``python -m trainers.es --preset paper`` (60 s episodes, one per candidate) for as many
generations as ``--steps`` env steps pay for, run seed ``--seed`` (default 100; the study uses
seeds 0, 1, 2), scored by its 60-episode test on ``evaluation_seeds(seed, 60)``, as
``bench/tune_marl.py`` scores MAPPO and IPPO.

Runs are subprocesses, ``--jobs`` at a time; a finished run (its ``evaluation.json``) is skipped,
so a killed search resumes. Prints one table per task and writes ``--summary`` (default
``results/es_tuning.json``) with every run's score and the chosen setting per (task, algo): the
best test mean.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trainers import cli  # noqa: E402
from trainers.compare.run import neat_generations  # noqa: E402
from trainers.es.evolve import LEARNING_RATE, SIGMA  # noqa: E402
from trainers.experiments import get_experiment  # noqa: E402

TASKS = ("area_coverage_blimp", "wall_climb_distance")
ALGOS = ("cmaes", "pgpe", "openai-es")
GRID = {"pop_size": (20, 50), "step_scale": (0.5, 1.0, 2.0), "hidden": (8, 16)}


def settings(algo: str) -> list[dict]:
    """Every point of the grid as trainers.es settings of ``algo``."""
    return [
        {
            "pop_size": pop,
            "sigma": SIGMA[algo] * scale,
            "learning_rate": LEARNING_RATE[algo] * scale,
            "hidden": hidden,
            "step_scale": scale,
        }
        for pop, scale, hidden in itertools.product(*GRID.values())
    ]


def run_name(algo: str, setting: dict) -> str:
    return f"{algo}_pop{setting['pop_size']}_x{setting['step_scale']:g}_h{setting['hidden']}"


def command(task: str, algo: str, setting: dict, args, run_dir: Path) -> list[str]:
    episode_steps = get_experiment(task).make_task().episode_steps
    generations = neat_generations(args.steps, setting["pop_size"], episode_steps)
    return [
        sys.executable, "-m", "trainers.es", "--algo", algo, "--experiment", task,
        "--preset", "paper", "--pop-size", str(setting["pop_size"]), "--generations",
        str(generations), "--sigma", repr(setting["sigma"]), "--hidden", str(setting["hidden"]),
        "--seed", str(args.seed), "--out", str(run_dir), "--workers", "1", "--no-gif", "--quiet",
        *([] if algo == "cmaes" else ["--learning-rate", repr(setting["learning_rate"])]),
    ]  # fmt: skip


def run_one(job) -> dict:
    task, algo, setting, args = job
    run_dir = Path(args.out) / task / run_name(algo, setting)
    result_file = run_dir / "evaluation.json"
    if not result_file.is_file():
        status = cli.run_logged(command(task, algo, setting, args, run_dir), f"{run_dir}.log")
        if status != 0:
            return {"task": task, "algo": algo, **setting, "error": f"exit {status}"}
    result = json.loads(result_file.read_text())
    timing = json.loads((run_dir / "timing.json").read_text())
    return {
        "task": task, "algo": algo, **setting, "test_mean": result["evolved"]["mean"],
        "test_std": result["evolved"]["std"], "designed_mean": result["designed"]["mean"],
        "train_seconds": timing["train_seconds"], "update_share": timing["update_share"],
        "run": str(run_dir),
    }  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--out", default="runs/tune_es")
    parser.add_argument("--summary", default="results/es_tuning.json")
    args = parser.parse_args()
    if args.seed in (0, 1, 2):
        parser.error("--seed must not be one of the study's seeds 0, 1, 2")
    tasks = [t for t in args.tasks.split(",") if t]
    jobs = [(t, a, s, args) for t in tasks for a in ALGOS for s in settings(a)]
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(run_one, jobs))
    chosen = {}
    for task in tasks:
        print(f"\n{task}, seed {args.seed}, {args.steps} env steps (load {os.getloadavg()[0]:.1f})")
        print(
            "| algo | population | step x default | hidden | 60-episode test | designed | train s |"
        )
        print("|---|---|---|---|---|---|---|")
        for row in (r for r in rows if r["task"] == task):
            head = (
                f"| {row['algo']} | {row['pop_size']} | {row['step_scale']:g} | {row['hidden']} |"
            )
            if "error" in row:
                print(f"{head} {row['error']} | | |")
                continue
            print(f"{head} {row['test_mean']:.3f} +- {row['test_std']:.3f} | "
                  f"{row['designed_mean']:.3f} | {row['train_seconds']:.0f} |")  # fmt: skip
        for algo in ALGOS:
            done = [r for r in rows if r["task"] == task and r["algo"] == algo and "error" not in r]
            if done:
                best = max(done, key=lambda r: r["test_mean"])
                keys = ("pop_size", "sigma", "learning_rate", "hidden")
                chosen[f"{task}/{algo}"] = {k: best[k] for k in keys}
                chosen[f"{task}/{algo}"]["test_mean"] = best["test_mean"]
    summary = {"seed": args.seed, "steps": args.steps, "grid": GRID, "runs": rows,
               "chosen": chosen}  # fmt: skip
    Path(args.summary).parent.mkdir(parents=True, exist_ok=True)
    Path(args.summary).write_text(json.dumps(summary, indent=1) + "\n")
    print(f"\nchosen: {json.dumps(chosen)}\nwrote {args.summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
