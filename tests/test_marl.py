"""``python -m trainers.marl`` (MAPPO / IPPO on TorchRL) at tiny budgets (issue 13)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from torchrl.envs.utils import ExplorationType, set_exploration_type  # noqa: E402

from swarm_envs.torchrl_env import SwarmTorchRLEnv  # noqa: E402
from trainers import evaluate  # noqa: E402
from trainers.marl import trainer as marl  # noqa: E402
from trainers.policies.mlp_json import ExportedPolicy, load_policy  # noqa: E402

# 16-step episodes, 4 worlds x 16 steps per batch: about 10 PPO updates in a few seconds
TINY = (
    "--steps 700 --max-cycles 16 --n-worlds 4 --rollout-steps 16 --norm-steps 4 --minibatch 32 "
    "--curve-episodes 2 --eval-every 256 --test-episodes 3 --no-progress"
).split()


def run(tmp_path, name, *flags):
    out = tmp_path / name
    assert marl.main([*TINY, "--out", str(out), *flags]) == 0
    return out


def curve(out):
    with open(out / "learning_curve.csv") as f:
        return [{k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(f)]


def test_mappo_runs_and_its_policy_loads_through_evaluate(tmp_path, capsys):
    out = run(tmp_path, "mappo", "--algo", "mappo", "--seed", "3")
    for name in ("policy.json", "model.pt", "learning_curve.csv", "learning_curve.png"):
        assert (out / name).is_file()
    result = json.loads((out / "evaluation.json").read_text())
    assert result["algo"] == "mappo" and result["mappo"]["n"] == 3 and result["designed"]["n"] == 3
    rows = curve(out)
    assert int(rows[-1]["env_steps"]) == result["env_steps"] <= 700
    assert result["env_steps"] == 4 * 4 + 10 * 64  # the norm rollout, then 10 whole batches
    assert 0 < result["update_seconds"] < result["train_seconds"]  # the updates are a part
    assert rows[-1]["eval_fitness"] and any(row["mean_fitness"] for row in rows)
    evaluated = [int(row["env_steps"]) for row in rows if row["eval_fitness"]]
    assert len(rows) == 10 and evaluated == [80, 336, 592, 656]  # every 256 steps, and the last
    # trainers.evaluate loads the numpy policy (no change to it needed) and scores it the same
    capsys.readouterr()
    status = evaluate.main(
        [
            "--experiment",
            "area_coverage_blimp",
            "--policy",
            str(out / "policy.json"),
            "--episodes",
            "3",
            "--seed",
            "3",
            "--env",
            "max_cycles=16",
        ]
    )
    assert status == 0
    assert f"{result['mappo']['mean']:.3f}" in capsys.readouterr().out


def test_exported_policy_is_the_actors_deterministic_action():
    args = marl.Args(max_cycles=8)
    task = marl.task_from_args(args)
    env = SwarmTorchRLEnv(task, 2, seed=0)
    stats = marl.normalisation_stats(env, 4)
    actor = marl.make_actor(env, stats, args)
    torch.manual_seed(0)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(0.5 * torch.randn_like(p))  # away from the initial near-zero outputs
    td = env.rollout(3)[:, -1]
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        expected = actor(td)["agents", "action"].double().numpy()
    policy = ExportedPolicy(marl.export_policy(actor, task, args))
    obs = td["agents", "observation"].double().numpy().reshape(-1, task.obs_dim)
    actions = policy(obs).reshape(expected.shape)
    np.testing.assert_allclose(actions, expected, atol=1e-5)
    assert np.abs(expected).max() > 0.1


def test_same_seed_same_curve_and_ippo_sparse_runs(tmp_path):
    a = run(tmp_path, "a", "--algo", "mappo", "--seed", "1")
    b = run(tmp_path, "b", "--algo", "mappo", "--seed", "1")
    assert curve(a) == curve(b)
    assert (a / "policy.json").read_text() == (b / "policy.json").read_text()
    c = run(tmp_path, "c", "--algo", "ippo", "--seed", "1", "--reward", "sparse")
    assert curve(c) != curve(a)
    assert json.loads((c / "evaluation.json").read_text())["ippo"]["n"] == 3
    assert load_policy(c).obs_dim == marl.task_from_args(marl.Args()).obs_dim


def test_wall_climb_trains(tmp_path):
    out = tmp_path / "wall"
    flags = [
        "--experiment",
        "wall_climb_distance",
        "--algo",
        "ippo",
        "--steps",
        "64",
        "--max-cycles",
        "8",
        "--n-worlds",
        "2",
        "--rollout-steps",
        "8",
        "--norm-steps",
        "0",
        "--curve-episodes",
        "1",
        "--test-episodes",
        "1",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert marl.main(flags) == 0
    assert json.loads((out / "evaluation.json").read_text())["env_steps"] == 64


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--algo", "qmix"], "--algo"),
        (["--steps", "0"], "steps"),
        (["--reward", "dens"], "--reward"),
        (["--gamma", "1.5"], "gamma"),
        (["--minibatch", "-1"], "minibatch"),
        (["--experiment", "nope"], "--experiment"),
        (["--max-cycles", "0"], "max_cycles"),
    ],
)
def test_bad_flags_give_one_error_line_and_write_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "run"
    assert marl.main([*flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0]
    assert not out.exists()
