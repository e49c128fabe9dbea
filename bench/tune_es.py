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

import itertools
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import tuning  # noqa: E402  (bench/tuning.py, beside this script)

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
    error = tuning.run_once(command(task, algo, setting, args, run_dir), run_dir)
    if error is not None:
        return {"task": task, "algo": algo, **setting, "error": error}
    result = json.loads((run_dir / "evaluation.json").read_text())
    timing = json.loads((run_dir / "timing.json").read_text())
    return {
        "task": task, "algo": algo, **setting, "test_mean": result["evolved"]["mean"],
        "test_std": result["evolved"]["std"], "designed_mean": result["designed"]["mean"],
        "train_seconds": timing["train_seconds"], "update_share": timing["update_share"],
        "run": str(run_dir),
    }  # fmt: skip


def main() -> int:
    args = tuning.parse_args(
        __doc__.split("\n")[0], "runs/tune_es", "results/es_tuning.json", tasks=TASKS
    )
    tasks = [t for t in args.tasks.split(",") if t]
    jobs = [(t, a, s, args) for t in tasks for a in ALGOS for s in settings(a)]
    rows = tuning.run_all(run_one, jobs, args.jobs)
    columns = ["algo", "population", "step x default", "hidden", "60-episode test", "designed"]
    columns += ["train s"]
    chosen = {}
    for task in tasks:
        tuning.print_table(
            f"{task}, seed {args.seed}, {args.steps} env steps",
            columns,
            [r for r in rows if r["task"] == task],
            lambda r: [r["algo"], str(r["pop_size"]), f"{r['step_scale']:g}", str(r["hidden"])],
            lambda r: [f"{r['test_mean']:.3f} +- {r['test_std']:.3f}", f"{r['designed_mean']:.3f}",
                       f"{r['train_seconds']:.0f}"],
        )  # fmt: skip
        for algo in ALGOS:
            own = [r for r in rows if r["task"] == task and r["algo"] == algo]
            keys = ("pop_size", "sigma", "hidden") + (() if algo == "cmaes" else ("learning_rate",))
            best = tuning.best_setting(own, keys)  # CMA-ES has no learning rate to choose
            if best is not None:
                test = max(r["test_mean"] for r in own if "error" not in r)
                chosen[f"{task}/{algo}"] = {**best, "test_mean": test}
    tuning.write_summary(args, GRID, rows, chosen)
    return 0


if __name__ == "__main__":
    sys.exit(main())
