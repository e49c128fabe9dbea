"""Wall Climb v1: fit the contact friction on one number of the paper, then check three held out.

    python bench/wall_climb_calibration.py [--fit-seeds 120] [--grid 0 0.05 ...] [--skip-sweep]

1. Sweep. For each friction mu on the grid, the designed policy with distance sensing runs on the
   fit seeds (10000, 10001, ...: disjoint from the evaluation seeds, checked). The fitted mu is
   where the mean crosses the paper's 12.13 (linear interpolation between the bracketing grid
   points), rounded to 0.005 (half the grid step near the crossing). Nothing else is looked at
   while fitting.
2. Validation, at the friction v1 uses by default (``WallClimbV1Task``), on the trainers' 60
   evaluation seeds (``evaluation_seeds(0, 60)``): the fitted row, and the three rows not fitted
   (designed count, the authors' evolved distance and count genomes), each with the paper's value
   and the Welch p of ours against the paper's summary (n = 60, std ddof 0). v0 is shown beside.

Saves everything to results/wall_climb_v1_calibration.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

from baselines.wall_climb import wall_climb
from swarm_envs.tasks.wall_climb import V1_FRICTION, WallClimbTask, WallClimbV1Task
from trainers.experiments import AUTHORS_GENOMES, get_experiment
from trainers.policies.genome_json import load_policy
from trainers.rollouts import evaluation_seeds, rollout, summary, welch_p_from_summaries

FIT_TARGET = 12.13  # the paper's designed policy, distance sensing (60 trials, mean)
FIT_SEED_START = 10_000
PAPER = {  # (mean, std ddof 0) of 60 trials
    ("designed", "distance"): (12.13, 3.78),
    ("designed", "count"): (15.33, 1.58),
    ("authors' genome", "distance"): (16.70, 1.12),
    ("authors' genome", "count"): (16.72, 1.32),
}
DEFAULT_GRID = [0.0, 0.05, 0.08, 0.1, 0.11, 0.12, 0.13, 0.14, 0.16, 0.18, 0.2, 0.25, 0.3]


def fit_friction(grid, means) -> float | None:
    """First crossing of FIT_TARGET by the sweep's means, linearly interpolated, to 0.005."""
    for i in range(len(grid) - 1):
        (mu0, m0), (mu1, m1) = (grid[i], means[i]), (grid[i + 1], means[i + 1])
        if (m0 - FIT_TARGET) * (m1 - FIT_TARGET) <= 0 and m0 != m1:
            crossing = mu0 + (FIT_TARGET - m0) * (mu1 - mu0) / (m1 - m0)
            return round(round(crossing / 0.005) * 0.005, 3)
    return None


def sweep(grid, seeds, workers_worlds: int) -> list[dict]:
    print(
        f"== sweep: designed policy, distance sensing, {len(seeds)} fit seeds "
        f"({seeds[0]}-{seeds[-1]}); target {FIT_TARGET} =="
    )
    rows = []
    for mu in grid:
        start = time.perf_counter()
        task = WallClimbV1Task(sensing="distance", friction=mu)
        fitness = rollout(task, wall_climb, seeds, n_worlds=workers_worlds)
        rows.append({"friction": mu, **summary(fitness), "seconds": time.perf_counter() - start})
        r = rows[-1]
        print(
            f"mu {mu:5.3f}  {r['mean']:6.2f} ± {r['std']:.2f}  [{r['min']:g}, {r['max']:g}]"
            f"  ({r['seconds']:.1f} s)",
            flush=True,
        )
    return rows


def policy_for(kind: str, sensing: str, task):
    if kind == "designed":
        return wall_climb
    return load_policy(
        AUTHORS_GENOMES / get_experiment(f"wall_climb_{sensing}").authors_genome, task
    )


def validate(seeds, friction: float, n_worlds: int) -> list[dict]:
    print(f"\n== validation on the {len(seeds)} evaluation seeds; v1 friction {friction:g} ==")
    print(f"{'row':38s} {'v0':>14s} {'v1 (ours)':>14s} {'paper':>14s} {'Welch p v1':>11s}")
    rows = []
    for (kind, sensing), paper in PAPER.items():
        out = {
            "policy": kind,
            "sensing": sensing,
            "fitted": (kind, sensing) == ("designed", "distance"),
        }
        for version, task in (
            ("v0", WallClimbTask(sensing=sensing)),
            ("v1", WallClimbV1Task(sensing=sensing, friction=friction)),
        ):
            fitness = rollout(task, policy_for(kind, sensing, task), seeds, n_worlds=n_worlds)
            out[version] = {**summary(fitness), "fitness": fitness.tolist()}
        paper_summary = {"mean": paper[0], "std": paper[1], "n": 60}
        out["paper"] = paper_summary
        out["welch_p_v0"] = welch_p_from_summaries(out["v0"], paper_summary)
        out["welch_p_v1"] = welch_p_from_summaries(out["v1"], paper_summary)
        rows.append(out)
        label = f"{kind}, {sensing}" + (" (fitted)" if out["fitted"] else " (held out)")
        print(
            f"{label:38s} {_ms(out['v0']):>14s} {_ms(out['v1']):>14s} {_ms(paper_summary):>14s}"
            f" {out['welch_p_v1']:>11.3g}",
            flush=True,
        )
    return rows


def _ms(s: dict) -> str:
    return f"{s['mean']:.2f} ± {s['std']:.2f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit-seeds", type=int, default=120, help="number of fit seeds")
    parser.add_argument("--grid", type=float, nargs="+", default=DEFAULT_GRID, help="frictions")
    parser.add_argument("--worlds", type=int, default=30, help="worlds stepped in lockstep")
    parser.add_argument("--skip-sweep", action="store_true", help="only the validation table")
    parser.add_argument("--skip-validation", action="store_true", help="only the sweep")
    parser.add_argument("--out", default="results/wall_climb_v1_calibration.json")
    args = parser.parse_args(argv)
    if not AUTHORS_GENOMES.is_dir():
        print(f"error: the authors' genomes are not at {AUTHORS_GENOMES}", file=sys.stderr)
        return 2
    fit_seeds = list(range(FIT_SEED_START, FIT_SEED_START + args.fit_seeds))
    eval_seeds = evaluation_seeds(0, 60)
    assert not set(fit_seeds) & set(eval_seeds), "fit and evaluation seeds overlap"

    record = {
        "what": "Wall Climb v1 friction: fit on the designed policy (distance), validate the rest",
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "fit_target": FIT_TARGET,
        "fit_seeds": [fit_seeds[0], fit_seeds[-1]],
        "v1_friction": V1_FRICTION,
    }
    if not args.skip_sweep:
        grid = sorted(args.grid)
        record["sweep"] = sweep(grid, fit_seeds, args.worlds)
        record["fitted_friction"] = fit_friction(grid, [r["mean"] for r in record["sweep"]])
        print(f"fitted friction: {record['fitted_friction']}  (v1 default: {V1_FRICTION})")
    if not args.skip_validation:
        record["validation"] = validate(eval_seeds, V1_FRICTION, args.worlds)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
