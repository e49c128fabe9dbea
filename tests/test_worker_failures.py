"""A task the worker processes cannot receive, or one that fails in them, ends a NEAT run with one
clear message and never hangs (each run is a subprocess under a timeout, so a hang fails)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("neat")

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 120  # seconds; a run here takes a few


def _run(args, tmp_path):
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT
    )


def test_a_task_class_defined_in_a_function_runs_in_this_process_with_one_warning(tmp_path):
    script = tmp_path / "local_task.py"
    script.write_text(
        textwrap.dedent(
            f"""
            from swarm_envs.tasks.area_coverage import AreaCoverageTask
            from trainers.neat import evolve

            def main():
                class Local(AreaCoverageTask):  # not importable by name: cannot be pickled
                    pass

                run = evolve(Local, generations=1, pop_size=12, out={str(tmp_path / "run")!r},
                             workers=2, gif=False, progress=False, eval_episodes=2,
                             env_kwargs={{"episode_seconds": 2.0}})
                print("best", run.rows[-1]["best"])

            if __name__ == "__main__":
                main()
            """
        )
    )
    done = _run([str(script)], tmp_path)
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if "RuntimeWarning" in line]
    assert len(warnings) == 1 and "cannot be sent to worker processes" in warnings[0]
    assert "module level" in warnings[0] and "Traceback" not in done.stderr
    assert done.stdout.splitlines()[-1].startswith("best ")


def test_an_exception_in_a_worker_ends_the_run_with_one_error_line(tmp_path):
    argv = ["-m", "trainers.neat", "--experiment", "tests.neat_user_task:make_broken"]
    argv += ["--workers", "2", "--generations", "0", "--pop-size", "4", "--quiet", "--no-gif"]
    done = _run([*argv, "--out", str(tmp_path / "run")], tmp_path)
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("error: evaluating the task in a worker failed: RuntimeError: broken")
    assert "--backend serial" in last


def test_the_api_raises_the_worker_error_as_a_command_error(tmp_path):
    code = textwrap.dedent(
        f"""
        from tests.neat_user_task import make_broken
        from trainers.cli import CommandError
        from trainers.neat import evolve
        try:
            evolve(make_broken, generations=0, pop_size=4, out={str(tmp_path / "api")!r},
                   workers=2, gif=False, progress=False)
        except CommandError as error:
            print("CommandError:", error)
        """
    )
    done = _run(["-c", code], tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("CommandError: evaluating the task in a worker failed")
