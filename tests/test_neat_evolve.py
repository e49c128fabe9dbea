"""Bring your own task to the NEAT trainer: ``trainers.neat.evolve`` on a task defined here (no
designed policy), and ``python -m trainers.neat --experiment package.module:Factory`` with
``--resume``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("neat")

from swarm_envs.tasks.area_coverage import AreaCoverageTask  # noqa: E402
from trainers import neat as trainer  # noqa: E402
from trainers.cli import UsageError  # noqa: E402
from trainers.policies.genome_json import load_policy  # noqa: E402
from trainers.rollouts import evaluation_seeds, rollout  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
QUIET = {"backend": "serial", "gif": False, "progress": False}


class HuddleTask(AreaCoverageTask):
    """Huddle: Area Coverage's blimps, rewarded for staying close to the first blimp."""

    name = "huddle_v0"

    def fitness(self, state):
        offset = state.xy[:, 1:] - state.xy[:, :1]
        return -np.hypot(offset[..., 0], offset[..., 1]).mean(axis=1)


SMALL = {"n_agents": 5, "max_cycles": 12}


def _small_run(out, task=None, **settings):
    task = HuddleTask(**SMALL) if task is None else task
    defaults = {"generations": 2, "pop_size": 6, "seed": 3, "eval_episodes": 3, **QUIET}
    return trainer.evolve(task, out=out, **{**defaults, **settings})


@pytest.fixture(scope="module")
def huddle(tmp_path_factory):
    return _small_run(tmp_path_factory.mktemp("evolve") / "huddle")


def test_evolve_makes_a_run_directory_for_a_task_of_ones_own(huddle):
    run_dir = huddle.run_dir
    for name in ("run.json", "neat_config.ini", "fitness.csv", "fitness.png", "best_genome.json",
                 "best_genome.pkl", "evaluation.json", "checkpoints/gen-0002.pkl.gz"):  # fmt: skip
        assert (run_dir / name).is_file(), name
    settings = json.loads((run_dir / "run.json").read_text())
    assert settings["experiment"] == f"instance of {__name__}:HuddleTask"
    assert settings["neat_config"] == "default.ini" and settings["env_kwargs"] == {}
    config = (run_dir / "neat_config.ini").read_text()
    task = HuddleTask(**SMALL)
    assert f"num_inputs            = {task.obs_dim}\n" in config
    assert f"num_outputs           = {task.act_dim}\n" in config
    lines = (run_dir / "fitness.csv").read_text().splitlines()
    assert len(lines) == 1 + 3 and lines[-1].split(",")[-2:] == [str(3 * 6), str(3 * 6 * 12)]
    assert [row["generation"] for row in huddle.rows] == [0, 1, 2]


def test_without_a_designed_policy_the_evaluation_reports_the_evolved_policy_alone(huddle):
    evaluation = json.loads((huddle.run_dir / "evaluation.json").read_text())
    assert evaluation == huddle.evaluation
    assert "designed" not in evaluation and "welch_p" not in evaluation
    assert evaluation["evolved"]["n"] == 3 and evaluation["paper"] == {}
    genome = json.loads((huddle.run_dir / "best_genome.json").read_text())
    assert genome["task"].startswith("Huddle:")
    assert set(genome["recorded_results_60_trials"]) == {"evolved"}
    # the saved genome is the policy that was evaluated, on the same episodes
    task = HuddleTask(**SMALL)
    policy = load_policy(huddle.run_dir / "best_genome.json", task)
    fitness = rollout(task, policy, evaluation_seeds(3, 3))
    assert fitness.tolist() == evaluation["evolved_fitness"]
    assert rollout(task, huddle.policy, evaluation_seeds(3, 3)).tolist() == fitness.tolist()


def test_a_factory_on_worker_processes_and_a_designed_policy(huddle, tmp_path):
    def designed(obs):
        return np.zeros((len(obs), 2))

    run = _small_run(
        tmp_path / "factory", HuddleTask, env_kwargs=SMALL, designed=designed, backend="process",
        workers=2,
    )  # fmt: skip
    assert (run.run_dir / "fitness.csv").read_text() == (huddle.run_dir / "fitness.csv").read_text()
    assert run.settings.experiment == f"{__name__}:HuddleTask"
    assert run.evaluation["evolved_fitness"] == huddle.evaluation["evolved_fitness"]
    assert run.evaluation["designed"]["n"] == 3 and 0.0 <= run.evaluation["welch_p"] <= 1.0


def test_a_run_extended_by_resume_equals_a_longer_run(tmp_path):
    straight = _small_run(tmp_path / "straight", HuddleTask, env_kwargs=SMALL, generations=4)
    _small_run(tmp_path / "extended", HuddleTask, env_kwargs=SMALL)
    extended = trainer.evolve(
        HuddleTask, generations=4, out=tmp_path / "extended", resume=True, **QUIET
    )
    assert extended.rows == straight.rows
    assert extended.evaluation == straight.evaluation
    with pytest.raises(UsageError, match="seed 4 differs"):
        trainer.evolve(HuddleTask, seed=4, out=tmp_path / "extended", resume=True, **QUIET)
    with pytest.raises(UsageError, match="already holds a run"):
        _small_run(tmp_path / "extended", HuddleTask, env_kwargs=SMALL)


def test_bad_settings_are_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "bad"
    with pytest.raises(UsageError, match="need a task factory"):
        _small_run(out, env_kwargs={"n_agents": 3})  # an instance takes no env arguments
    with pytest.raises(UsageError, match="bad env argument"):
        _small_run(out, HuddleTask, env_kwargs={"n_agent": 3})
    with pytest.raises(UsageError, match="pop_size"):
        _small_run(out, pop_size=1)
    with pytest.raises(UsageError, match="not a swarm_envs Task"):
        _small_run(out, lambda: "not a task")
    assert not out.exists()


# ---------------------------------------------------------------------------------------- CLI
FACTORY = ["--experiment", "tests.neat_user_task:make_gather"]
CLI_SMALL = ["--pop-size", "6", "--eval-episodes", "2", "--seed", "5", "--quiet", "--no-gif"]


def _cli(*args):
    done = subprocess.run(
        [sys.executable, "-m", "trainers.neat", *args], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done


def test_the_command_line_trains_and_resumes_a_users_factory(tmp_path):
    resumed = tmp_path / "resumed"
    _cli(*FACTORY, *CLI_SMALL, "--generations", "1", "--workers", "2", "--out", str(resumed))
    settings = json.loads((resumed / "run.json").read_text())
    assert settings["experiment"] == "tests.neat_user_task:make_gather"
    assert settings["env_kwargs"] == {}  # the quick preset's 30 s episodes are the built-ins'
    _cli("--resume", str(resumed), "--generations", "3", "--quiet", "--no-gif", "--workers", "2")
    straight = tmp_path / "straight"
    argv = [*FACTORY, *CLI_SMALL, "--generations", "3", "--backend", "serial", "--out", straight]
    assert trainer.main([str(a) for a in argv]) == 0
    assert (resumed / "fitness.csv").read_text() == (straight / "fitness.csv").read_text()
    evaluation = json.loads((resumed / "evaluation.json").read_text())
    assert evaluation == json.loads((straight / "evaluation.json").read_text())
    assert "designed" not in evaluation and len(evaluation["evolved_fitness"]) == 2


def test_the_command_line_takes_a_task_subclass_with_env_overrides(tmp_path, capsys):
    out = tmp_path / "subclass"
    argv = ["--experiment", "tests.neat_user_task:GatherTask", "--env", "n_agents=4",
            "--env", "max_cycles=8", *CLI_SMALL, "--generations", "0", "--backend", "serial",
            "--out", str(out)]  # fmt: skip
    assert trainer.main(argv) == 0
    assert json.loads((out / "run.json").read_text())["env_kwargs"] == {
        "n_agents": 4,
        "max_cycles": 8,
    }
    lines = (out / "fitness.csv").read_text().splitlines()
    assert lines[-1].split(",")[-1] == str(6 * 8)  # 6 episodes of 8 steps
    for bad, message in (
        ("tests.neat_user_task:nothing", "has no 'nothing'"),
        ("no_such_module:make", "cannot import"),
        ("tests.neat_user_task:np", "not a callable"),
    ):
        assert trainer.main(["--experiment", bad, "--out", str(tmp_path / "x"), "--quiet"]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_an_instance_run_cannot_be_resumed_from_the_command_line(huddle, tmp_path, capsys):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(huddle.run_dir, copy)
    assert trainer.main(["--resume", str(copy), "--quiet"]) == 2
    assert "only the Python API" in capsys.readouterr().err
