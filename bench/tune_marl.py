"""The same small search for MAPPO and IPPO, on a tuning seed outside the study's seeds.

    python bench/tune_marl.py [--seed 100] [--steps 300000] [--jobs 2] [--out runs/tune_marl]

Grid, identical for both algorithms and both study tasks (Area Coverage with blimps, Wall Climb
with distance sensing): learning rate {3e-4, 1e-3} x batch {32 worlds x 64 steps in minibatches
of 512 world-steps, 8 worlds x 64 steps in minibatches of 128} (both 16 gradient steps per batch;
the second is SB3 PPO's structure, 20 gradient steps per 512 env steps); everything else is
``trainers.marl``'s default (4 epochs, log std -1, lr falling linearly to 0, dense reward). Each run is ``python -m trainers.marl`` for ``--steps``
env steps with ``--seed`` (default 100; the study uses seeds 0, 1, 2, whose training and test
seeds it never meets), with 5 curve evaluations, and is scored by its 60-episode test on ``evaluation_seeds(seed, 60)``.

Runs are subprocesses, ``--jobs`` at a time; a finished run (its ``evaluation.json``) is skipped,
so a killed search resumes. Prints one table per task and writes ``--summary`` (default
``results/marl_tuning.json``) with every run's score and the chosen setting per (task, algo):
the best test mean.
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import tuning  # noqa: E402  (bench/tuning.py, beside this script)

TASKS = ("area_coverage_blimp", "wall_climb_distance")
ALGOS = ("mappo", "ippo")
# learning rate x batch: 32 worlds (2048 world-steps per batch, 4 minibatches of 512) or 8 worlds
# (512 per batch, 4 of 128: SB3 PPO's batch structure, 4x fresher data per env step)
GRID = {
    "learning_rate": (3e-4, 1e-3),
    "batch": ({"n_worlds": 32, "minibatch": 512}, {"n_worlds": 8, "minibatch": 128}),
}


def settings():
    """Every point of the grid, as a dict of trainers.marl fields."""
    return [
        {"learning_rate": lr, **batch}
        for lr, batch in itertools.product(GRID["learning_rate"], GRID["batch"])
    ]


def run_name(algo: str, setting: dict) -> str:
    return f"{algo}_lr{setting['learning_rate']:g}_worlds{setting['n_worlds']}"


def command(task: str, algo: str, setting: dict, args, run_dir: Path) -> list[str]:
    flags = [f"--{key.replace('_', '-')}={value}" for key, value in setting.items()]
    return [
        sys.executable, "-m", "trainers.marl", "--algo", algo, "--experiment", task,
        "--steps", str(args.steps), "--seed", str(args.seed), "--out", str(run_dir),
        "--eval-every", str(max(1, args.steps // 5)), "--no-progress", *flags,
    ]  # fmt: skip


def run_one(job) -> dict:
    task, algo, setting, args = job
    run_dir = Path(args.out) / task / run_name(algo, setting)
    error = tuning.run_once(command(task, algo, setting, args, run_dir), run_dir)
    if error is not None:
        return {"task": task, "algo": algo, **setting, "error": error}
    result = json.loads((run_dir / "evaluation.json").read_text())
    test = result[algo]
    return {
        "task": task, "algo": algo, **setting, "test_mean": test["mean"],
        "test_std": test["std"], "designed_mean": result["designed"]["mean"],
        "train_seconds": result["train_seconds"], "run": str(run_dir),
    }  # fmt: skip


def main() -> int:
    args = tuning.parse_args(__doc__.split("\n")[0], "runs/tune_marl", "results/marl_tuning.json")
    jobs = [(t, a, s, args) for t in TASKS for a in ALGOS for s in settings()]
    rows = tuning.run_all(run_one, jobs, args.jobs)
    columns = ["algo", "learning rate", "worlds x steps / minibatch", "60-episode test"]
    columns += ["designed", "train s"]
    chosen = {}
    for task in TASKS:
        tuning.print_table(
            f"{task}, seed {args.seed}, {args.steps} env steps",
            columns,
            [r for r in rows if r["task"] == task],
            lambda r: [r["algo"], f"{r['learning_rate']:g}", f"{r['n_worlds']} x 64 / {r['minibatch']}"],
            lambda r: [f"{r['test_mean']:.3f} +- {r['test_std']:.3f}", f"{r['designed_mean']:.3f}",
                       f"{r['train_seconds']:.0f}"],
        )  # fmt: skip
        for algo in ALGOS:
            own = [r for r in rows if r["task"] == task and r["algo"] == algo]
            best = tuning.best_setting(own, settings()[0])
            if best is not None:
                chosen[f"{task}/{algo}"] = best
    tuning.write_summary(args, GRID, rows, chosen)
    return 0


if __name__ == "__main__":
    sys.exit(main())
