"""The hyperparameter searches (bench/tune_marl.py, bench/tune_es.py on bench/tuning.py): a finished
run is not run again, and the choice from the committed runs is the committed choice."""

import argparse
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
    done = _choose_again("tune_marl.py", committed, tmp_path)
    assert "| mappo | 0.001 | 8 x 64 / 128 |" in done.stdout


def _choose_again(script: str, committed: dict, tmp_path: Path, *extra: str):
    """Run the search over the committed runs' files (written under tmp_path/runs): it must train
    nothing and choose what was committed."""
    argv = [sys.executable, str(ROOT / "bench" / script), "--seed", str(committed["seed"])]
    argv += ["--steps", str(committed["steps"]), "--out", str(tmp_path / "runs")]
    argv += ["--summary", str(tmp_path / "summary.json"), *extra]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["chosen"] == committed["chosen"]  # and nothing was trained: no logs
    assert not list((tmp_path / "runs").glob("**/*.log"))
    return done


def test_the_es_search_chooses_the_committed_settings_from_its_runs(tmp_path):
    committed = json.loads((ROOT / "results" / "es_tuning.json").read_text())
    tasks = {row["task"] for row in committed["runs"]}
    assert len(committed["runs"]) == 36 * len(tasks)  # 3 algorithms x 12 settings, all finished
    assert "error" not in json.dumps(committed["runs"])
    for row in committed["runs"]:  # each run's evaluation.json and timing.json as trainers.es wrote
        run = tmp_path / "runs" / row["task"] / Path(row["run"]).name
        run.mkdir(parents=True)
        evaluation = {"evolved": {"mean": row["test_mean"], "std": row["test_std"]}}
        evaluation["designed"] = {"mean": row["designed_mean"]}
        (run / "evaluation.json").write_text(json.dumps(evaluation))
        timing = {k: row[k] for k in ("train_seconds", "update_share")}
        (run / "timing.json").write_text(json.dumps(timing))
    _choose_again("tune_es.py", committed, tmp_path, "--tasks", ",".join(sorted(tasks)))


def test_a_study_seed_is_refused_as_the_tuning_seed():
    for script in ("tune_marl.py", "tune_es.py"):
        argv = [sys.executable, str(ROOT / "bench" / script), "--seed", "1"]
        done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and "must not be one of the study's seeds" in done.stderr


def test_a_run_killed_before_its_end_starts_again(tmp_path):
    sys.path.insert(0, str(ROOT / "bench"))
    import tuning

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "fitness.csv").write_text("generation\n0\n")  # what a killed trainer leaves
    command = [sys.executable, "-c", f"import pathlib; pathlib.Path({str(run_dir)!r}).mkdir()"]
    assert tuning.run_once(command, run_dir) is None  # mkdir would fail on the old directory
    assert not (run_dir / "fitness.csv").exists()


def test_tuning_one_task_keeps_the_other_tasks_rows_and_choice(tmp_path):
    sys.path.insert(0, str(ROOT / "bench"))
    import tuning

    args = argparse.Namespace(seed=100, steps=10, summary=str(tmp_path / "summary.json"))
    grid = {"pop_size": (20, 50)}
    tuning.write_summary(args, grid, [{"task": "a", "test_mean": 1.0}], {"a/x": {"pop_size": 20}})
    tuning.write_summary(args, grid, [{"task": "b", "test_mean": 2.0}], {"b/x": {"pop_size": 50}})
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [row["task"] for row in summary["runs"]] == ["a", "b"]
    assert summary["chosen"] == {"a/x": {"pop_size": 20}, "b/x": {"pop_size": 50}}
    tuning.write_summary(args, grid, [{"task": "b", "test_mean": 3.0}], {"b/x": {"pop_size": 20}})
    summary = json.loads(
        (tmp_path / "summary.json").read_text()
    )  # a task run again replaces itself
    assert [row["test_mean"] for row in summary["runs"]] == [1.0, 3.0]
    assert summary["chosen"]["b/x"] == {"pop_size": 20}
    other = argparse.Namespace(seed=101, steps=10, summary=args.summary)
    tuning.write_summary(other, grid, [{"task": "b", "test_mean": 4.0}], {})
    assert len(json.loads((tmp_path / "summary.json").read_text())["runs"]) == 1  # another search
