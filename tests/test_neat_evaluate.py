"""python -m trainers.evaluate: designed or saved policies, other swarm sizes, JSON output."""

from __future__ import annotations

import json

import pytest

from trainers import evaluate

SHORT = ["--episodes", "3", "--env", "episode_seconds=2.0"]


def test_designed_policy_at_several_swarm_sizes(tmp_path, capsys):
    out = tmp_path / "designed.json"
    args = ["--experiment", "area_coverage_blimp", "--policy", "designed", "--n-agents", "5,10"]
    assert evaluate.main([*args, *SHORT, "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert [row["n_agents"] for row in result["rows"]] == [5, 10]
    assert all(row["policy"]["n"] == 3 for row in result["rows"])
    assert "paper" in capsys.readouterr().out


def test_json_policy_against_designed_uses_the_same_seeds(tmp_path):
    pytest.importorskip("neat")
    from tests.test_neat_network import _random_genomes
    from trainers.policies.genome_json import genome_to_json, write_json

    config, genomes = _random_genomes(False, 1, 5, seed=4)
    path = tmp_path / "genome.json"
    write_json(genome_to_json(genomes[0], config.genome_config), path)
    first = evaluate.evaluate(
        "area_coverage_blimp", str(path), 3, [None], 0, True, ["episode_seconds=2.0"]
    )
    again = evaluate.evaluate(
        "area_coverage_blimp", "designed", 3, [None], 0, False, ["episode_seconds=2.0"]
    )
    row = first["rows"][0]
    assert set(row) >= {"policy", "designed", "welch_p"}
    assert row["designed"] == again["rows"][0]["policy"]  # the same episodes


@pytest.mark.parametrize(
    "args,message",
    [
        (["--experiment", "nope", "--policy", "designed"], "unknown experiment"),
        (["--experiment", "area_coverage_blimp", "--policy", "x.txt"], ".json or .pkl"),
        (["--experiment", "area_coverage_blimp", "--policy", "gone.json"], "does not exist"),
        (
            ["--experiment", "area_coverage_blimp", "--policy", "designed", "--n-agents", "a"],
            "--n-agents",
        ),
        (
            ["--experiment", "area_coverage_blimp", "--policy", "designed", "--episodes", "0"],
            "episodes",
        ),
    ],
)
def test_bad_input(args, message, capsys):
    assert evaluate.main(args) == 2
    assert message in capsys.readouterr().err
