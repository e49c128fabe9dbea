"""The README is the user's manual: at most 12 KB, and its quick start is exactly the two commands
(install and train; install and test), the second of which is what ``.ci/run`` runs."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
MAX_BYTES = 12 * 1024


def _quick_start_commands() -> list[str]:
    section = README.split("## Quick start", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [line for line in block.splitlines() if line.strip()]


def test_the_readme_is_at_most_12_kb():
    assert len(README.encode()) <= MAX_BYTES


def test_the_quick_start_is_the_two_commands():
    train, test = _quick_start_commands()
    assert train.startswith("pip install") and train.endswith("python -m trainers.neat")
    assert test.startswith("pip install torch==2.13.0") and test.endswith("python -m pytest")


def test_ci_runs_the_readmes_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    steps = [step.strip() for step in _quick_start_commands()[1].split("&&")]
    for step in steps:  # each step of the README's command, in .ci/run's own lines
        assert step in ci, step


def test_every_local_link_of_the_readme_exists():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README)
    local = [link for link in links if not link.startswith(("http://", "https://"))]
    assert local, "the README links to its docs pages"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert missing == []
