"""python -m trainers.neat: reproducible across backends and workers, resumable, fault tolerant,
and it learns."""

from __future__ import annotations

import gzip
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("neat")

from trainers import lockstep  # noqa: E402
from trainers import neat as trainer  # noqa: E402
from trainers.experiments import CONFIG_DIR  # noqa: E402
from trainers.neat import checkpoints  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# a small run: 12 genomes, generations 0..3, 5 s episodes
SMALL = [
    "--quiet",
    "--no-gif",
    "--pop-size",
    "12",
    "--generations",
    "3",
    "--episode-seconds",
    "5",
    "--eval-episodes",
    "3",
    "--seed",
    "7",
]


def _run(tmp_path, name, *extra):
    out = tmp_path / name
    assert trainer.main([*SMALL, "--out", str(out), *extra]) == 0
    return out


def _genome(run_dir):
    data = json.loads((run_dir / "best_genome.json").read_text())
    return {k: data[k] for k in ("genome_key", "stored_fitness", "nodes", "connections")}


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("neat"), "serial", "--backend", "serial")


def test_run_directory_holds_every_output(reference_run):
    for name in [
        "run.json",
        "neat_config.ini",
        "fitness.csv",
        "fitness.png",
        "best_genome.json",
        "best_genome.pkl",
        "evaluation.json",
        "checkpoints/gen-0003.pkl.gz",
    ]:
        assert (reference_run / name).is_file(), name
    lines = (reference_run / "fitness.csv").read_text().splitlines()
    assert lines[0] == "generation,best,mean,std,min,species,evaluations,env_steps"
    assert len(lines) == 1 + 4
    last = lines[-1].split(",")
    assert last[6] == str(4 * 12) and last[7] == str(4 * 12 * 50)  # episodes, 50 steps each
    evaluation = json.loads((reference_run / "evaluation.json").read_text())
    assert evaluation["episodes"] == 3 and set(evaluation) >= {"evolved", "designed", "welch_p"}


@pytest.mark.parametrize("backend,workers", [("process", "1"), ("process", "2")])
def test_same_seed_same_results_on_any_backend_and_worker_count(
    reference_run, tmp_path, backend, workers
):
    run = _run(tmp_path, backend + workers, "--backend", backend, "--workers", workers)
    assert (run / "fitness.csv").read_text() == (reference_run / "fitness.csv").read_text()
    assert _genome(run) == _genome(reference_run)


def test_ray_backend_matches(reference_run, tmp_path):
    pytest.importorskip("ray")
    run = _run(tmp_path, "ray", "--backend", "ray", "--workers", "2")
    assert (run / "fitness.csv").read_text() == (reference_run / "fitness.csv").read_text()
    assert _genome(run) == _genome(reference_run)


def _cli(*args):
    return [sys.executable, "-m", "trainers.neat", *SMALL, "--backend", "serial", *args]


def _default_sigint():
    # a test session started in the background (nohup, `&`) ignores SIGINT, and the trainer would
    # inherit that and never see Ctrl-C: give the child the default disposition
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(path, process, timeout=120):
    deadline = time.time() + timeout
    while not path.exists():
        assert process.poll() is None, "the run ended before it could be interrupted"
        assert time.time() < deadline
        time.sleep(0.02)


@pytest.mark.parametrize("how", ["SIGKILL", "SIGINT"])
def test_killed_run_resumes_to_the_uninterrupted_result(reference_run, tmp_path, how):
    run = tmp_path / "killed"
    # a run far longer than the reference, so that the signal always lands before it ends (with
    # the reference's length it sometimes finished first on a loaded machine); resuming it to the
    # reference's last generation must give the reference's result
    longer = _cli("--out", str(run), "--generations", "200")
    process = subprocess.Popen(
        longer, cwd=ROOT, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint
    )
    # signal at the first checkpoint: two generations of slack before the reference's last one
    # (waiting for the second one, a loaded machine once let the run pass generation 3 first)
    _wait_for(run / "checkpoints" / "gen-0001.pkl.gz", process)
    process.send_signal(getattr(signal, how))
    _, stderr = process.communicate(timeout=60)
    if how == "SIGINT":  # Ctrl-C: a clean exit that says how to resume
        assert process.returncode == 130, stderr
        assert "--resume" in stderr
    assert not (run / "best_genome.json").exists()
    latest = max(int(p.name[4:8]) for p in (run / "checkpoints").glob("gen-*.pkl.gz"))
    assert latest <= 3, "the run got past the reference's last generation before the signal"
    resume = [*_cli("--resume", str(run)), "--generations", "3"]
    resumed = subprocess.run(resume, cwd=ROOT, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert (run / "fitness.csv").read_text() == (reference_run / "fitness.csv").read_text()
    assert _genome(run) == _genome(reference_run)


def _crash_once(*args):
    # a module-level function, so the pool can pickle it; forked workers see the patch
    marker = Path(os.environ["NEAT_TEST_CRASH_MARKER"])
    if not marker.exists():
        marker.write_text("x")
        os._exit(1)  # the worker dies mid-generation
    return _ORIGINAL_CHUNK(*args)


_ORIGINAL_CHUNK = lockstep._run_chunk


def test_crashed_worker_is_re_evaluated(reference_run, tmp_path, monkeypatch):
    marker = tmp_path / "crashed-once"
    monkeypatch.setenv("NEAT_TEST_CRASH_MARKER", str(marker))
    monkeypatch.setattr(lockstep, "_run_chunk", _crash_once)
    with pytest.warns(RuntimeWarning, match="worker process died"):
        run = _run(tmp_path, "crash", "--backend", "process", "--workers", "2")
    assert marker.exists()
    assert (run / "fitness.csv").read_text() == (reference_run / "fitness.csv").read_text()


def _always_crash(*args):
    os._exit(1)


def test_worker_that_always_crashes_raises(monkeypatch):
    monkeypatch.setattr(lockstep, "_run_chunk", _always_crash)
    pool = lockstep.LockstepPool(lockstep.TaskSpec("area_coverage_blimp"), "process", 2)
    with pytest.warns(RuntimeWarning), pytest.raises(RuntimeError, match="kept crashing"):
        pool.run(*_one_job())
    pool.close()


def _one_job():
    from tests.test_neat_network import _random_genomes
    from trainers.policies.network import compile_genome

    config, genomes = _random_genomes(False, 2, 0, 0)
    return [compile_genome(g, config.genome_config) for g in genomes], [1, 2]


def test_corrupt_and_mismatched_checkpoints_give_clear_errors(reference_run, tmp_path, capsys):
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(reference_run, run)
    # another run's settings
    assert trainer.main(["--resume", str(run), "--seed", "8", "--quiet"]) == 2
    assert "differs" in capsys.readouterr().err
    # a truncated checkpoint
    last = run / "checkpoints" / "gen-0003.pkl.gz"
    last.write_bytes(last.read_bytes()[:100])
    assert trainer.main(["--resume", str(run), "--quiet", "--no-gif"]) == 2
    assert "corrupt" in capsys.readouterr().err
    # a gzip pickle that is not ours
    with gzip.open(last, "wb") as f:
        f.write(b"\x80\x04K\x01.")  # pickle of the int 1
    assert trainer.main(["--resume", str(run), "--quiet"]) == 2
    assert "not a" in capsys.readouterr().err
    assert trainer.main(["--resume", str(tmp_path / "nowhere"), "--quiet"]) == 2


@pytest.mark.parametrize(
    "args,message",
    [
        (["--experiment", "area_coverage_bimp"], "unknown experiment"),
        (["--pop-size", "0"], "pop_size"),
        (["--generations", "-1"], "generations"),
        (["--env", "n_agent=5"], "bad env argument"),
        (["--env", "sensing=sonar"], "sensing"),
        (["--env", "nonsense"], "KEY=VALUE"),
        (["--seed", "-3"], "seed"),
    ],
)
def test_bad_input_is_rejected_with_a_clear_message(tmp_path, capsys, args, message):
    assert trainer.main([*args, "--out", str(tmp_path / "bad"), "--quiet"]) == 2
    assert message in capsys.readouterr().err


def test_invalid_neat_config_is_rejected(tmp_path):
    broken = tmp_path / "broken.ini"
    text = (ROOT / "trainers" / "configs" / "area_coverage_blimp.ini").read_text()
    broken.write_text(text.replace("compatibility_threshold = 3.0\n", ""))
    task = trainer.build_task(trainer.resolve_settings(trainer.parse_args([])))
    with pytest.raises(ValueError, match="invalid NEAT config"):
        trainer.load_neat_config(broken, 10, task)
    anki = trainer.build_task(
        trainer.resolve_settings(trainer.parse_args(["--experiment", "area_coverage_anki"]))
    )
    with pytest.raises(ValueError, match="9 values"):
        trainer.load_neat_config(ROOT / "trainers/configs/area_coverage_blimp.ini", 10, anki)


def test_a_short_run_learns(tmp_path):
    # measured (seed 3, this config): best 1.846 -> 2.389, population mean 0.582 -> 1.071
    out = tmp_path / "learn"
    args = [
        "--quiet",
        "--no-gif",
        "--pop-size",
        "30",
        "--generations",
        "5",
        "--episode-seconds",
        "20",
        "--eval-episodes",
        "2",
        "--seed",
        "3",
        "--backend",
        "process",
        "--out",
        str(out),
    ]
    assert trainer.main(args) == 0
    rows = np.genfromtxt(out / "fitness.csv", delimiter=",", names=True)
    assert rows["best"][-1] > rows["best"][0] + 0.3
    assert rows["mean"][-1] > rows["mean"][0] + 0.3


def test_a_checkpoint_does_not_draw_node_keys(tmp_path):
    # neat-python's DefaultGenomeConfig.__getstate__ draws next(node_indexer); the checkpoint must
    # leave the running counter where a run resumed from it will start
    settings = trainer.resolve_settings(trainer.parse_args([*SMALL, "--out", str(tmp_path)]))
    task = trainer.build_task(settings)
    config = trainer.load_neat_config(CONFIG_DIR / settings.neat_config, settings.pop_size, task)
    state = checkpoints.new_state(config, seed=0)
    nodes = next(iter(state.population.values())).nodes
    first = config.genome_config.get_new_node_key(nodes)  # the counter now exists
    path = checkpoints.save_checkpoint(state, settings, tmp_path)
    restored = checkpoints.load_checkpoint(path, settings).config.genome_config
    assert config.genome_config.get_new_node_key(nodes) == first + 1
    assert restored.get_new_node_key(nodes) == first + 1


def test_a_finished_run_extended_by_resume_equals_a_longer_run(tmp_path):
    # 8 generations of 30 genomes add hidden nodes on both sides of the resume point
    longer = ["--pop-size", "30", "--episode-seconds", "3", "--eval-episodes", "2"]
    straight = _run(tmp_path, "straight", *longer, "--generations", "8")
    extended = _run(tmp_path, "extended", *longer, "--generations", "4")
    args = ["--quiet", "--no-gif", "--resume", str(extended), "--generations", "8"]
    assert trainer.main(args) == 0
    assert (extended / "fitness.csv").read_text() == (straight / "fitness.csv").read_text()
    assert _genome(extended) == _genome(straight)
    for generation in (4, 8):  # hidden nodes were added before and after the resume point
        checkpoint = extended / "checkpoints" / f"gen-{generation:04d}.pkl.gz"
        state = checkpoints.load_checkpoint(checkpoint, trainer.read_run_settings(extended))
        assert max(len(g.nodes) for g in state.population.values()) > 2  # 2 outputs
