"""The evolution-strategy trainer: each library's wiring on a known function, tiny runs of every
algorithm through the API and the command line, resume and workers giving the same result, the
best policy loading without torch, bad flags."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cma")

from trainers.es import evolve  # noqa: E402
from trainers.es.algorithms import ALGOS, make_searcher  # noqa: E402
from trainers.es.command import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(generations=2, pop_size=8, eval_episodes=3, gif=False, progress=False)
TINY_ENV = {"episode_seconds": 3.0}


def _needs(algo):
    if algo != "cmaes":
        pytest.importorskip("evotorch")


def _elli(x):  # pycma's cma.ff.elli: condition 1e6
    x = np.asarray(x)
    return float(sum(1e6 ** (i / (len(x) - 1)) * x[i] ** 2 for i in range(len(x))))


def test_cmaes_solves_the_10d_ellipsoid_as_pycma_does():
    """Our ask/tell wiring (told minus the fitness; our seeded normals) reaches 1e-8 on the 10-D
    ellipsoid in about the evaluations pycma's own loop needs with its own random numbers."""
    import cma

    searcher, ours = make_searcher("cmaes", np.ones(10), 0.5, 10, 0.0, seed=1), 0
    while True:
        candidates = searcher.ask(seed=ours)
        values = [_elli(x) for x in candidates]
        searcher.tell(candidates, [-v for v in values])  # the searcher maximises
        ours += len(candidates)
        if min(values) < 1e-8 or ours > 20_000:
            break
    library = cma.CMAEvolutionStrategy(np.ones(10), 0.5, {"popsize": 10, "seed": 2, "verbose": -9})
    theirs = 0
    while theirs <= 20_000:
        candidates = library.ask()
        values = [_elli(x) for x in candidates]
        library.tell(candidates, values)
        theirs += len(candidates)
        if min(values) < 1e-8:
            break
    assert ours <= 20_000 and theirs <= 20_000
    assert 0.6 * theirs <= ours <= 1.6 * theirs, (ours, theirs)


@pytest.mark.parametrize("algo", ["pgpe", "openai-es"])
def test_the_evotorch_strategies_descend_the_sphere(algo):
    _needs(algo)
    searcher = make_searcher(algo, np.ones(10), 0.3, 20, 0.05, seed=0)
    for generation in range(300):
        candidates = searcher.ask(seed=generation)
        searcher.tell(candidates, -np.sum(candidates**2, axis=1))
    assert np.sum(searcher.center**2) < 0.01 * 10  # from |x|^2 = 10 to under 1 % of it


@pytest.mark.parametrize("algo", ALGOS)
def test_a_pickled_searcher_asks_for_the_same_candidates(algo):
    import pickle

    _needs(algo)
    searcher = make_searcher(algo, np.zeros(6), 0.5, 6, 0.1, seed=3)
    candidates = searcher.ask(seed=1)
    searcher.tell(candidates, -np.sum((candidates - 1) ** 2, axis=1))
    copy = pickle.loads(pickle.dumps(searcher))
    np.testing.assert_array_equal(searcher.ask(seed=2), copy.ask(seed=2))


@pytest.mark.parametrize("algo", ALGOS)
def test_a_tiny_run_of_each_algorithm_writes_every_output(algo, tmp_path):
    _needs(algo)
    run = evolve("area_coverage_blimp", algo, out=tmp_path, env_kwargs=TINY_ENV, workers=2, **TINY)
    for name in ("run.json", "fitness.csv", "fitness.png", "best_policy.json", "evaluation.json"):
        assert (tmp_path / name).is_file(), name
    assert len(run.rows) == 3 and run.rows[-1]["evaluations"] == 3 * 8
    assert run.evaluation["episodes"] == 3 and run.evaluation["algo"] == algo
    assert 0.0 <= run.timing["update_share"] <= 1.0
    assert len(list((tmp_path / "checkpoints").glob("gen-*.pkl.gz"))) == 3  # before gens 0, 1, 2


@pytest.mark.parametrize("algo", ["cmaes", "openai-es"])
def test_resume_and_worker_count_give_the_uninterrupted_result(algo, tmp_path):
    _needs(algo)
    straight = evolve(
        "surround_target", algo, out=tmp_path / "a", env_kwargs=TINY_ENV, workers=1, **TINY
    )
    first = {**TINY, "generations": 0}
    evolve("surround_target", algo, out=tmp_path / "b", env_kwargs=TINY_ENV, workers=2, **first)
    resumed = evolve(
        "surround_target",
        algo,
        out=tmp_path / "b",
        resume=True,
        workers=2,
        **{**TINY, "pop_size": None},
    )
    assert resumed.rows == straight.rows
    assert resumed.evaluation["evolved_fitness"] == straight.evaluation["evolved_fitness"]
    a, b = ((tmp_path / d / "best_policy.json").read_text() for d in "ab")
    assert a == b


def test_the_ray_backend_gives_the_process_result(tmp_path):
    pytest.importorskip("ray")
    kwargs = dict(env_kwargs=TINY_ENV, **{**TINY, "generations": 1})
    process = evolve("area_coverage_blimp", "cmaes", out=tmp_path / "p", workers=2, **kwargs)
    ray = evolve(
        "area_coverage_blimp", "cmaes", out=tmp_path / "r", backend="ray", workers=2, **kwargs
    )
    assert ray.rows == process.rows


def test_the_best_policy_runs_in_trainers_evaluate_without_torch(tmp_path):
    evolve("area_coverage_blimp", "cmaes", out=tmp_path, env_kwargs=TINY_ENV, workers=1, **TINY)
    code = (
        "import sys, json\n"
        "from trainers.experiments import get_experiment\n"
        "from trainers.policies.load import load_any_policy\n"
        "from trainers.rollouts import evaluation_seeds, rollout\n"
        "task = get_experiment('area_coverage_blimp').make_task(episode_seconds=3.0)\n"
        f"policy, _, _ = load_any_policy({str(tmp_path / 'best_policy.json')!r}, task)\n"
        "print(json.dumps(rollout(task, policy, evaluation_seeds(0, 3)).tolist()))\n"
        "assert 'torch' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    recorded = json.loads((tmp_path / "evaluation.json").read_text())["evolved_fitness"]
    assert json.loads(done.stdout) == recorded  # the file is the policy that was evaluated


def test_it_trains_on_randomized_perturbations_from_the_command_line(tmp_path):
    """``--env perturbations={...}`` reaches every training episode (each draws its levels from
    the ranges) and the run records it; the same run without it scores otherwise."""
    argv = ["--generations", "1", "--pop-size", "6", "--episode-seconds", "3", "--eval-episodes"]
    argv += ["2", "--workers", "2", "--no-gif", "--quiet", "--seed", "4"]
    ranges = "perturbations={'dropout': (0.2, 0.6), 'latency': (1, 3), 'action_noise': (0, 0.5)}"
    assert main([*argv, "--out", str(tmp_path / "plain")]) == 0
    assert main([*argv, "--out", str(tmp_path / "randomized"), "--env", ranges]) == 0
    run = json.loads((tmp_path / "randomized" / "run.json").read_text())
    assert run["env_kwargs"]["perturbations"] == {
        "dropout": [0.2, 0.6], "latency": [1, 3], "action_noise": [0, 0.5]
    }  # fmt: skip
    plain, randomized = (
        (tmp_path / d / "fitness.csv").read_text() for d in ("plain", "randomized")
    )
    assert plain.splitlines()[0] == randomized.splitlines()[0]
    assert plain != randomized  # the same seed and candidates, perturbed episodes


def test_importing_the_es_trainer_imports_no_torch():
    code = "import sys, trainers.es\nassert 'torch' not in sys.modules, 'torch'"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_the_command_line_trains_and_resumes(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["--generations", "1", "--pop-size", "6", "--episode-seconds", "3", "--eval-episodes"]
    argv += ["2", "--workers", "1", "--no-gif", "--quiet", "--hidden", "4,4"]
    assert main([*argv, "--out", str(out)]) == 0
    assert json.loads((out / "run.json").read_text())["hidden"] == [4, 4]
    assert main(["--resume", str(out), "--generations", "2", "--quiet", "--no-gif"]) == 0
    assert len((out / "fitness.csv").read_text().splitlines()) == 1 + 3
    assert "the library's update" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags, name",
    [
        (["--algo", "sgd"], "--algo"),
        (["--algo", "pgpe", "--pop-size", "7"], "pop_size must be even"),
        (["--hidden", "a,b"], "--hidden"),
        (["--hidden", "-3"], "--hidden"),
        (["--sigma", "-1"], "sigma"),
        (["--sigma", "nan"], "sigma"),
        (["--generations", "-1"], "generations"),
        (["--experiment", "nowhere"], "unknown experiment"),
        (["--workers", "0"], "--workers"),
        (["--resume", "/nonexistent/run"], "--resume"),
        (["--env", "n_agents=0"], "n_agents"),
    ],
)
def test_bad_flags_give_one_error_line_and_write_nothing(flags, name, tmp_path):
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "trainers.es", *flags, "--quiet"]
    if "--resume" not in flags:
        argv += ["--out", str(out)]
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and name in lines[0], done.stderr
    assert not out.exists()
