"""What the evolution-strategy libraries cost at the paper's budget: the share of a generation spent
in the library's ask and tell, against evaluating the candidates' episodes.

    python bench/bench_es.py [--generations 1] [--experiment area_coverage_blimp] [--json OUT]

Runs ``python -m trainers.es --preset paper`` (300 candidates, 60 s episodes, one episode each)
for generations 0..``--generations`` with each algorithm on one worker, and prints each run's
``timing.json``: the seconds in the library (ask, tell) and in the whole generations, and the
share (the issue's bound: at most 5 %). The machine and its load are printed beside the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trainers.es.algorithms import ALGOS  # noqa: E402


def bench(algo: str, args, out: Path) -> dict:
    command = [
        sys.executable, "-m", "trainers.es", "--algo", algo, "--experiment", args.experiment,
        "--preset", "paper", "--generations", str(args.generations), "--eval-episodes", "1",
        "--workers", "1", "--no-gif", "--quiet", "--out", str(out),
    ]  # fmt: skip
    load = os.getloadavg()[0]
    subprocess.run(command, check=True, capture_output=True, text=True)
    timing = json.loads((out / "timing.json").read_text())
    return {"algo": algo, **timing, "load_average": [load, os.getloadavg()[0]]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--generations", type=int, default=1)
    parser.add_argument("--experiment", default="area_coverage_blimp")
    parser.add_argument("--json", help="also write the rows to this file")
    args = parser.parse_args()
    cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}")
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for algo in ALGOS:
            rows.append(bench(algo, args, Path(folder) / algo))
    print(f"\n{args.experiment}, paper preset (300 candidates x 60 s episodes), "
          f"generations 0..{args.generations}, one worker:")  # fmt: skip
    print("| algorithm | library s (ask + tell) | generations s | share | load |")
    print("|---|---|---|---|---|")
    for row in rows:
        load = "-".join(f"{x:.1f}" for x in row["load_average"])
        print(f"| {row['algo']} | {row['update_seconds']:.3f} | {row['generation_seconds']:.1f} | "
              f"{100 * row['update_share']:.2f} % | {load} |")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": cpu, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
