"""The trainers' behaviour fingerprint: the same seeds must give the same files before and after a
refactoring of ``trainers/``.

    python bench/trainer_identity.py run /tmp/before --src /path/to/old/checkout
    python bench/trainer_identity.py run /tmp/after                 # this checkout
    python bench/trainer_identity.py compare /tmp/before /tmp/after

``run PREFIX`` runs, from ``--src`` (its own packages first on the path), three NEAT runs
(area_coverage_blimp, surround_target, wall_climb_count: generations 0..3, population 20, 10 s
episodes, one worker), a run stopped at generation 1 and resumed to 3, ``trainers.evaluate`` of the
first run's genome at two swarm sizes, a short PPO run, ``trainers.compare`` at its test budget and
``trainers.reproduce --budget tiny``, into ``PREFIX_<name>``. ``compare A B`` compares their
fitness.csv, evaluation.json, best_genome.json, run.json, learning curves, summaries and
results.json, leaving out wall times, load averages, the machine and the output paths; it also
checks that the resumed run equals the uninterrupted one on each side.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

NEAT_RUNS = ("area_coverage_blimp", "surround_target", "wall_climb_count")
SMALL = ["--generations", "3", "--pop-size", "20", "--episode-seconds", "10", "--workers", "1"]
TABLE = ("area_coverage_blimp", "area_coverage_anki", "wall_climb_distance", "wall_climb_count")
TABLE += ("surround_target",)
# what varies from run to run without being behaviour
TIME_KEYS = {
    "wall_seconds",
    "train_seconds",
    "update_seconds",
    "agent_steps_per_second",
    "cpu_seconds",
    "start_unix",
    "load_average_start",
    "load_average_end",
    "started_utc",
    "load_average_before",
    "load_average_after",
    "load_average",
    "host",
    "machine",
    "wall_segments",
    "command",
    "commands",
}


def commands(prefix: str) -> dict[str, list[str]]:
    neat = ["-m", "trainers.neat", "--quiet"]
    runs = {e: [*neat, "--experiment", e, *SMALL, "--out", f"{prefix}_{e}"] for e in NEAT_RUNS}
    resume, short = f"{prefix}_resume", ["--generations", "1", *SMALL[2:]]
    runs["resume (0..1)"] = [*neat, "--experiment", "area_coverage_blimp", *short, "--no-gif"]
    runs["resume (0..1)"] += ["--out", resume]
    runs["resume (to 3)"] = [*neat, "--resume", resume, "--generations", "3", "--workers", "1"]
    runs["resume (to 3)"].append("--no-gif")
    runs["evaluate"] = [
        *("-m", "trainers.evaluate", "--experiment", "area_coverage_blimp", "--vs-designed"),
        *("--policy", f"{prefix}_area_coverage_blimp/best_genome.json", "--episodes", "8"),
        *("--n-agents", "10,20", "--json", f"{prefix}_evaluate.json"),
    ]
    runs["rl"] = [
        *("-m", "trainers.rl", "--experiment", "area_coverage_blimp", "--steps", "2000"),
        *("--max-cycles", "40", "--n-worlds", "4", "--rollout-steps", "16", "--test-episodes"),
        *("4", "--curve-episodes", "2", "--no-progress", "--out", f"{prefix}_rl"),
    ]
    runs["compare"] = [
        *("-m", "trainers.compare", "area_coverage_blimp", "--steps", "1200", "--max-cycles"),
        *("20", "--pop-size", "10", "--test-episodes", "4", "--out", f"{prefix}_compare"),
        *("--runs", f"{prefix}_compare_runs", "--methods", "neat,ppo,mappo"),
        *("--trainer-arg=mappo=--n-worlds=4", "--trainer-arg=mappo=--norm-steps=5"),
    ]
    runs["reproduce tiny"] = [
        *("-m", "trainers.reproduce", "--budget", "tiny", "--out", f"{prefix}_tiny"),
        *("--workers", "1"),
    ]
    return runs


def run(prefix: str, src: Path) -> None:
    env = {**os.environ, "PYTHONHASHSEED": "0", "PYTHONPATH": str(src)}
    for name, argv in commands(prefix).items():
        print(f"{name}: python {' '.join(argv)}", flush=True)
        log = Path(f"{prefix}_{name.split()[0]}.log")
        with open(log, "a") as f:
            done = subprocess.run([sys.executable, *argv], cwd=src, env=env, stdout=f, stderr=f)
        if done.returncode != 0:
            sys.exit(f"{name} failed (exit {done.returncode}); see {log}")


def files() -> list[str]:
    names = []
    for run_name in (*NEAT_RUNS, "resume"):
        names += [f"_{run_name}/{f}" for f in ("fitness.csv", "evaluation.json")]
        names += [f"_{run_name}/{f}" for f in ("best_genome.json", "run.json")]
    names += ["_evaluate.json", "_rl/learning_curve.csv", "_rl/evaluation.json"]
    names += [f"_compare/{f}" for f in ("summary.json", "steps_to_fraction.csv")]
    names += [f"_compare/runs/{m}/seed-0/curve.csv" for m in ("neat", "ppo", "mappo")]
    names += ["_tiny/results.json"]
    for name in TABLE:
        for f in ("fitness.csv", "evaluation.json", "run.json", "best_genome.json"):
            names.append(f"_tiny/runs/{name}/{f}")
    return [*names, "_tiny/runs/area_coverage_blimp/evaluation_evolved_gen30.json"]


def _normal(value, prefix: str):
    if isinstance(value, dict):
        return {k: _normal(v, prefix) for k, v in value.items() if k not in TIME_KEYS}
    if isinstance(value, list):
        return [_normal(v, prefix) for v in value]
    return value.replace(prefix, "PREFIX") if isinstance(value, str) else value


def _load(path: Path, prefix: str):
    if path.suffix == ".json":
        return _normal(json.loads(path.read_text()), prefix)
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in TIME_KEYS} for row in csv.DictReader(f)]


def compare(a: str, b: str) -> int:
    same = 0
    for name in files():
        left, right = Path(a + name), Path(b + name)
        if not (left.is_file() and right.is_file()):
            print(f"MISSING    {name}")
        elif _load(left, a) == _load(right, b):
            same += 1
            print(f"identical  {name}")
        else:
            print(f"DIFFERENT  {name}")
    resumed_ok = True
    for side in (a, b):
        straight, resumed = Path(f"{side}_area_coverage_blimp"), Path(f"{side}_resume")
        ok = all(
            _load(straight / f, side) == _load(resumed / f, side)
            for f in ("fitness.csv", "evaluation.json")
        )
        resumed_ok &= ok
        print(
            f"{'identical' if ok else 'DIFFERENT'}  {side}: resumed 0..1 -> 3 == uninterrupted 0..3"
        )
    print(f"{same} of {len(files())} files identical")
    return 0 if same == len(files()) and resumed_ok else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_parser = sub.add_parser("run", help="run the commands into PREFIX_<name>")
    run_parser.add_argument("prefix")
    run_parser.add_argument("--src", default=str(Path(__file__).resolve().parents[1]))
    compare_parser = sub.add_parser("compare", help="compare two prefixes")
    compare_parser.add_argument("a")
    compare_parser.add_argument("b")
    args = parser.parse_args()
    if args.command == "run":
        run(args.prefix, Path(args.src).resolve())
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
