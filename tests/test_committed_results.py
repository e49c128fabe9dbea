"""What the committed reports are built from must be committable: no path they read is ignored by git.

(``results/compare/*/runs/`` was ignored by a bare ``runs/`` rule, so a clean clone had the reports but
not the archived runs they are rebuilt from.)
"""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("neat", "ppo", "mappo", "mappo-sparse", "ippo")
ARCHIVED = ("curve.csv", "evaluation.json", "timing.json", "best_genome.json", "policy.json")


def _ignored(paths):
    done = subprocess.run(
        ["git", "check-ignore", "--no-index", "--stdin"],
        cwd=ROOT,
        input="\n".join(str(p.relative_to(ROOT)) for p in paths),
        capture_output=True,
        text=True,
    )
    if done.returncode not in (0, 1):  # 1: nothing ignored
        pytest.skip(f"git check-ignore failed: {done.stderr.strip()}")
    return done.stdout.split()


def _studies():
    return sorted(p.parent for p in (ROOT / "results" / "compare").rglob("summary.json"))


@pytest.fixture(autouse=True)
def _in_a_checkout():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")


def test_the_compare_archives_are_not_ignored():
    studies = _studies()
    assert studies, "no committed compare study"
    paths = [
        study / "runs" / method / f"seed-{seed}" / name
        for study in studies
        for method in METHODS
        for seed in (0, 1, 2)
        for name in ARCHIVED
    ]
    assert _ignored(paths) == []


def test_what_the_table_i_report_reads_is_not_ignored():
    paper = ROOT / "results" / "paper"
    paths = [paper / "results.json", paper / "REPORT.md"]
    paths += sorted((paper / "curves").glob("*")) + sorted((paper / "genomes").glob("*"))
    assert len(paths) > 2 and _ignored(paths) == []


def test_scratch_run_directories_stay_ignored():
    assert _ignored(
        [ROOT / "runs" / "x" / "fitness.csv", ROOT / "results" / "paper" / "runs" / "x"]
    )
