"""trainers.evaluate loads a PPO policy.json exported by trainers.rl (numpy only)."""

import json

import numpy as np

from trainers import evaluate
from trainers.experiments import get_experiment
from trainers.policies.load import load_any_policy
from trainers.policies.mlp_json import POLICY_FORMAT, ExportedPolicy
from trainers.rollouts import evaluation_seeds, rollout


def _random_export(obs_dim, act_dim, low, high, seed=0):
    rng = np.random.default_rng(seed)
    sizes = [obs_dim, 16, act_dim]
    layers = [
        {"weight": rng.normal(0, 0.5, (o, i)).tolist(), "bias": rng.normal(0, 0.1, o).tolist()}
        for i, o in zip(sizes[:-1], sizes[1:], strict=True)
    ]
    return {
        "format": POLICY_FORMAT,
        "activation": "tanh",
        "obs_dim": obs_dim,
        "layers": layers,
        "obs_mean": rng.normal(0, 1, obs_dim).tolist(),
        "obs_var": rng.uniform(0.5, 2, obs_dim).tolist(),
        "obs_epsilon": 1e-8,
        "obs_clip": 10.0,
        "action_low": list(low),
        "action_high": list(high),
    }


def test_evaluate_command_runs_an_exported_ppo_policy(tmp_path, capsys):
    experiment = get_experiment("area_coverage_anki")
    task = experiment.make_task(max_cycles=40)
    spec = _random_export(task.obs_dim, task.act_dim, task.action_low, task.action_high)
    path = tmp_path / "policy.json"
    path.write_text(json.dumps(spec))
    policy, description, _ = load_any_policy(str(path), task)
    assert isinstance(policy, ExportedPolicy) and description == str(path)
    out = tmp_path / "result.json"
    argv = ["--experiment", "area_coverage_anki", "--policy", str(path), "--episodes", "4"]
    evaluate.main([*argv, "--env", "max_cycles=40", "--json", str(out)])
    saved = json.loads(out.read_text())
    expected = rollout(task, ExportedPolicy(spec), evaluation_seeds(0, 4))
    assert np.array_equal(saved["rows"][0]["fitness"], expected)
    assert f"{expected.mean():.3f}" in capsys.readouterr().out


def test_ppo_policy_with_the_wrong_input_size_is_refused(tmp_path):
    import pytest

    task = get_experiment("area_coverage_blimp").make_task()
    path = tmp_path / "policy.json"
    path.write_text(json.dumps(_random_export(9, 2, [-1, -1], [1, 1])))
    with pytest.raises(ValueError, match="takes 9 inputs, the task gives 8"):
        load_any_policy(str(path), task)
