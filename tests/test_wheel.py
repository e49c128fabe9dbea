"""The package as a user installs it: build the wheel, install it into a fresh virtualenv and use it
from a directory outside the checkout (catches missing package data such as trainers/configs).

The virtualenv sees the running environment's site-packages (a virtualenv, a conda env or the global
interpreter alike) through a ``.pth`` file of plain paths, so the dependencies are not downloaded
again, and the wheel goes in with ``--no-deps``. A plain path in a ``.pth`` file does not run the
``.pth`` files of the directory it names, so the checkout's editable install (its finder is one of
those) stays out; imports are checked to come from the venv. About half a minute on 2 cores
(``-m "not wheel"`` skips it).
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# what a source checkout holds besides the package (not needed to build the wheel)
SKIP = {".git", "runs", "results", "notebooks", "build", "dist", "bench", "notes", "tests"}

pytestmark = pytest.mark.wheel


def _run(command, cwd, env=None, timeout=300):
    done = subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode == 0, (
        f"{command} failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    )
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv python, environment, work directory outside the checkout) with the wheel installed."""
    pytest.importorskip("build")
    base = tmp_path_factory.mktemp("wheel")
    source = base / "source"  # a copy: building writes build/ and *.egg-info into the tree
    shutil.copytree(
        ROOT,
        source,
        ignore=lambda d, names: [
            n
            for n in names
            if (Path(d) == ROOT and n in SKIP)
            or n in ("__pycache__", ".pytest_cache", ".ruff_cache")
            or n.endswith(".egg-info")
        ],
    )
    dist = base / "dist"
    # no isolation: the installed setuptools builds it, so the test needs no network
    _run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist)], source
    )
    (wheel,) = dist.glob("swarm_envs-*.whl")
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], base)
    python = venv / "bin" / "python"
    own = _run([str(python), "-c", "import site; print(site.getsitepackages()[0])"], base)
    # --system-site-packages would give the *base* interpreter's packages, not a virtualenv's
    Path(own.stdout.strip(), "running-environment.pth").write_text(
        "".join(f"{path}\n" for path in site.getsitepackages())
    )
    _run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", str(wheel)], base)
    work = base / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.update(SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy", MPLBACKEND="Agg")
    return python, env, work, wheel


def test_wheel_holds_the_packages_configs_and_license(installed):
    *_, wheel = installed
    names = zipfile.ZipFile(wheel).namelist()
    for package in ("swarm_envs", "trainers", "baselines"):
        assert f"{package}/__init__.py" in names
    configs = {n for n in names if n.startswith("trainers/configs/") and n.endswith(".ini")}
    assert {
        f"trainers/configs/{p.name}" for p in (ROOT / "trainers" / "configs").glob("*.ini")
    } == (configs)
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(metadata).decode()
    assert "License-Expression: MIT" in text
    for pin in ("pymunk<7.5,>=7.4", "neat-python<2.1,>=2.0", "mujoco<4.1,>=4.0.1"):
        assert pin in text.replace(" ", ""), pin


def test_every_registered_env_runs_from_the_wheel(installed):
    python, env, work, _ = installed
    code = """
import importlib, json, numpy as np, swarm_envs, trainers
out = {"swarm_envs": swarm_envs.__file__, "trainers": trainers.__file__, "envs": {}}
for env_id, module in swarm_envs.ENVIRONMENTS.items():
    e = importlib.import_module(module).parallel_env(max_cycles=3)
    obs, _ = e.reset(seed=0)
    obs, rewards, term, trunc, infos = e.step({a: e.action_space(a).sample() for a in e.agents})
    out["envs"][env_id] = sorted(rewards) == sorted(obs) and all(np.isfinite(list(rewards.values())))
print(json.dumps(out))
"""
    done = _run([str(python), "-c", code], work, env)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    venv = str(python.parent.parent)
    assert result["swarm_envs"].startswith(venv) and result["trainers"].startswith(venv), result
    import swarm_envs

    assert set(result["envs"]) == set(swarm_envs.ENVIRONMENTS)
    assert all(result["envs"].values()), result["envs"]


def test_trainer_help_and_a_tiny_run_from_the_wheel(installed):
    python, env, work, _ = installed
    done = _run([str(python), "-m", "trainers.neat", "--help"], work, env)
    assert "--generations" in done.stdout and "(default: None)" not in done.stdout
    out = work / "run"
    tiny = ["--generations", "1", "--pop-size", "6", "--episode-seconds", "2"]
    tiny += ["--eval-episodes", "2", "--backend", "serial", "--no-gif", "--quiet"]
    _run([str(python), "-m", "trainers.neat", *tiny, "--out", str(out)], work, env)
    for name in ("run.json", "neat_config.ini", "best_genome.json", "evaluation.json"):
        assert (out / name).is_file(), name
    evaluate = [str(python), "-m", "trainers.evaluate", "--experiment", "area_coverage_blimp"]
    evaluate += ["--policy", str(out / "best_genome.json"), "--episodes", "2"]
    done = _run([*evaluate, "--env", "max_cycles=5"], work, env)
    assert "area_coverage_blimp" in done.stdout
    # a bad flag from the installed command: one line, exit status 2
    bad = subprocess.run(
        [str(python), "-m", "trainers.neat", "--workers", "0", "--out", str(work / "bad")],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.strip().startswith("error: --workers")
    assert not (work / "bad").exists()
