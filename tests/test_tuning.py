"""The hyperparameter searches (bench/tune_marl.py, bench/tune_es.py on bench/tuning.py): a finished
run is not run again, and the choice from the committed runs is the committed choice."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_marl_search_chooses_the_committed_settings_from_its_runs(tmp_path):
    committed = json.loads((ROOT / "results" / "marl_tuning.json").read_text())
    for row in committed["runs"]:  # each run's evaluation.json as the trainer wrote it
        run = tmp_path / "runs" / row["task"] / Path(row["run"]).name
        run.mkdir(parents=True)
        test = {"mean": row["test_mean"], "std": row["test_std"]}
        evaluation = {row["algo"]: test, "designed": {"mean": row["designed_mean"]}}
        evaluation["train_seconds"] = row["train_seconds"]
        (run / "evaluation.json").write_text(json.dumps(evaluation))
    argv = [sys.executable, str(ROOT / "bench" / "tune_marl.py"), "--seed", str(committed["seed"])]
    argv += ["--steps", str(committed["steps"]), "--out", str(tmp_path / "runs")]
    argv += ["--summary", str(tmp_path / "summary.json")]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["chosen"] == committed["chosen"]  # and nothing was trained: no logs
    assert not list((tmp_path / "runs").glob("**/*.log"))
    assert "| mappo | 0.001 | 8 x 64 / 128 |" in done.stdout


def test_a_study_seed_is_refused_as_the_tuning_seed():
    for script in ("tune_marl.py", "tune_es.py"):
        argv = [sys.executable, str(ROOT / "bench" / script), "--seed", "1"]
        done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and "must not be one of the study's seeds" in done.stderr
