"""Wall Climb: the designed policy's fitness over 60 seeds for both sensing modes, beside the paper.

Also runs "every blimp flies straight at the wall" (the no-aggregation baseline). Prints a table
and saves it to results/wall_climb_designed.json.

    python bench/wall_climb_designed.py [--seeds 60] [--physics-dt 0.05 0.02] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from baselines.wall_climb import wall_climb
from trainers.evaluation import rollout, summary
from trainers.experiments import get_experiment


def straight_at_the_wall(obs: np.ndarray) -> np.ndarray:
    return np.tile([-1.0, 0.0], (len(obs), 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=60)
    parser.add_argument("--physics-dt", type=float, nargs="+", default=[None])
    parser.add_argument("--worlds", type=int, default=30, help="worlds stepped in lockstep")
    parser.add_argument("--out", default="results/wall_climb_designed.json")
    args = parser.parse_args()
    seeds = list(range(args.seeds))

    rows = []
    for physics_dt in args.physics_dt:
        dt_kwargs = {} if physics_dt is None else {"physics_dt": physics_dt}
        for sensing in ("distance", "count"):
            experiment = get_experiment(f"wall_climb_{sensing}")
            task = experiment.make_task(**dt_kwargs)
            for policy_name, policy in (
                ("designed", wall_climb),
                ("straight", straight_at_the_wall),
            ):
                if policy_name == "straight" and sensing == "count":
                    continue  # it ignores its observations: one sensing mode is enough
                start = time.perf_counter()
                fitness = rollout(task, policy, seeds, n_worlds=args.worlds)
                seconds = time.perf_counter() - start
                stats = summary(fitness)
                paper = experiment.paper.get("designed") if policy_name == "designed" else None
                row = {
                    "sensing": sensing,
                    "policy": policy_name,
                    "physics_dt": task.physics_dt,
                    **stats,
                    "paper": paper,
                    "welch_p_vs_paper_designed": None,
                    "fitness": fitness.tolist(),
                    "seeds": [seeds[0], seeds[-1]],
                    "wall_seconds": round(seconds, 2),
                }
                if paper is not None:
                    row["welch_p_vs_paper_designed"] = welch_p_from_stats(stats, paper, n_paper=60)
                rows.append(row)
                paper_text = "" if paper is None else f"   paper {paper[0]:.2f} +- {paper[1]:.2f}"
                print(
                    f"dt {task.physics_dt:<5g} {sensing:8s} {policy_name:8s} "
                    f"{stats['mean']:6.2f} +- {stats['std']:.2f}  [{stats['min']:g}, "
                    f"{stats['max']:g}]{paper_text}   ({seconds:.1f} s)",
                    flush=True,
                )

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "what": "Wall Climb designed policy, 60 s episodes, 20 blimps; mean/std ddof 0",
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "rows": rows,
    }
    out.write_text(json.dumps(record, indent=1))
    print(f"saved {out}")


def welch_p_from_stats(stats: dict, paper, n_paper: int) -> float:
    """Two-sided Welch p-value against the paper's (mean, std ddof 0) of n_paper trials."""
    from scipy.stats import ttest_ind_from_stats

    n = stats["n"]
    ours_std = stats["std"] * np.sqrt(n / (n - 1))  # ddof 0 -> ddof 1
    paper_std = paper[1] * np.sqrt(n_paper / (n_paper - 1))
    result = ttest_ind_from_stats(
        stats["mean"], ours_std, n, paper[0], paper_std, n_paper, equal_var=False
    )
    return float(result.pvalue)


if __name__ == "__main__":
    main()
