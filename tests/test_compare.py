"""The NEAT-vs-PPO sample-efficiency command, end to end at a tiny budget (issue 5)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
pytest.importorskip("neat")

from trainers import compare  # noqa: E402


def test_compare_runs_end_to_end_and_writes_plot_and_table(tmp_path):
    out, runs = tmp_path / "out", tmp_path / "runs"
    result = compare.main(
        [
            "area_coverage_blimp",
            "--steps", "1200",
            "--max-cycles", "20",
            "--pop-size", "10",
            "--test-episodes", "4",
            "--out", str(out),
            "--runs", str(runs),
        ]
    )  # fmt: skip
    for name in (
        "curves.png",
        "steps_to_fraction.csv",
        "steps_to_fraction.md",
        "neat_fitness.csv",
        "ppo_learning_curve.csv",
        "summary.json",
    ):
        assert (out / name).is_file(), name
    assert (out / "curves.png").stat().st_size > 10_000
    with open(out / "steps_to_fraction.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [row["curve"] for row in table] == [
        "NEAT best of generation",
        "NEAT population mean",
        "PPO training episodes",
        "PPO deterministic (8 episodes)",
    ]
    assert list(table[0]) == ["curve", "0.8", "0.9", "0.95", "1", "final"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(json.dumps(result))
    # the same budget: 1200 // (10 genomes x 20 steps) = 6 generations (0..5); PPO whole rollouts
    assert summary["neat"]["generations"] == "0..5"
    assert summary["neat"]["env_steps"] == 1200
    assert 0 < summary["ppo"]["env_steps"] <= 1200
    assert summary["designed"]["n"] == 4 and np.isfinite(summary["designed"]["mean"])
    # a reached fraction's step lies inside the budget and on the curve's own grid
    neat_steps = {int(r["env_steps"]) for r in csv.DictReader(open(out / "neat_fitness.csv"))}
    for value in table[0].values():
        if value.isdigit():
            assert int(value) in neat_steps
    # --reuse redraws from the finished runs without training: same curves, same table
    (out / "curves.png").unlink()
    again = compare.main(
        ["area_coverage_blimp", "--steps", "1200", "--max-cycles", "20", "--pop-size", "10",
         "--test-episodes", "4", "--out", str(out), "--runs", str(runs), "--reuse"]
    )  # fmt: skip
    assert again == result
    assert (out / "curves.png").is_file()
    with pytest.raises(ValueError, match="reuse needs finished runs"):
        compare.main(["area_coverage_blimp", "--steps", "1200", "--max-cycles", "20",
                      "--pop-size", "10", "--out", str(out), "--runs", str(tmp_path / "none"),
                      "--reuse"])  # fmt: skip


def test_compare_rejects_bad_budgets_and_fractions():
    with pytest.raises(ValueError, match="steps must pay for at least one NEAT generation"):
        compare.neat_generations(100, pop_size=10, episode_steps=20)
    assert compare.neat_generations(400, pop_size=10, episode_steps=20) == 1
    with pytest.raises(ValueError, match="fractions"):
        compare.parse_fractions("0.9,abc")
    with pytest.raises(ValueError, match="fractions"):
        compare.parse_fractions("0")
    assert compare.parse_fractions("1,0.5") == [0.5, 1.0]
