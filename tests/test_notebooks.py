"""The notebooks are committed executed, with their outputs, and run top to bottom at the tiny
budget."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = ("quickstart.ipynb", "reproduce.ipynb", "custom_task.ipynb")
EXECUTE_HINT = "run `python docs/build.py --notebooks NAME` and commit the notebook"


@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_committed_executed_with_its_outputs(name):
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    nbformat.validate(notebook)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code, name
    assert all(cell.execution_count is not None for cell in code), EXECUTE_HINT
    counts = [cell.execution_count for cell in code]
    assert counts == sorted(counts), "executed top to bottom in one kernel"
    assert _outputs(notebook, "display_data"), "its plots are committed"


def _execute(name, monkeypatch, **env):
    monkeypatch.setenv("SWARM_NOTEBOOK_BUDGET", "tiny")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    for key, value in env.items():
        monkeypatch.setenv(key, str(value))
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()  # raises CellExecutionError with the failing cell's traceback
    return notebook


def _outputs(notebook, output_type):
    return [
        output
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == output_type
    ]


def _text(notebook) -> str:
    return "".join(output.get("text", "") for output in _outputs(notebook, "stream"))


def test_quickstart_runs_top_to_bottom(monkeypatch, tmp_path):
    notebook = _execute("quickstart.ipynb", monkeypatch, SWARM_NOTEBOOK_RUNS=tmp_path)
    text = _text(notebook)
    assert "designed policy: episode fitness" in text
    assert "evolved genome: episode fitness" in text
    assert "Welch's p" in text
    images = [o for o in _outputs(notebook, "display_data") if "image/png" in o.data]
    assert len(images) >= 3  # designed frames, the fitness plot, the evolved genome's frames
    assert (tmp_path / "quickstart-tiny" / "best_genome.json").is_file()


def test_reproduce_notebook_shows_a_tiny_two_seed_report(monkeypatch, tmp_path):
    out = tmp_path / "reproduce-tiny"
    notebook = _execute(
        "reproduce.ipynb", monkeypatch, SWARM_REPRODUCE_DIR=out, SWARM_REPRODUCE_SEEDS="0,1"
    )
    markdown = "".join(
        output.data.get("text/markdown", "") for output in _outputs(notebook, "display_data")
    )
    assert "## Table I across seeds" in markdown and "Surround Target" in markdown
    assert "| Seed 0 | Seed 1 | Mean of seeds | Std across seeds | Range |" in markdown
    assert "## The paper's orderings across seeds" in markdown and " of 2 |" in markdown
    assert "## Distance vs neighbour sensing" in markdown
    images = [o for o in _outputs(notebook, "display_data") if "image/png" in o.data]
    assert len(images) >= 1 + 2 * 5  # the bars, then two figures per experiment
    assert (out / "REPORT.md").is_file()


def test_custom_task_notebook_defines_evolves_and_shows_its_own_task(monkeypatch):
    notebook = _execute("custom_task.ipynb", monkeypatch)
    text = _text(notebook)
    assert "Passed Parallel API test" in text  # PettingZoo's own test on the notebook's task
    assert "designed policy, seed 0: fitness" in text
    assert "evolved genome, seed 0: fitness" in text
    assert "evolution.json" not in text and "best_genome.json" in text
    evolved = re.search(r"evolved : \{.*'mean': (-?[0-9.]+)", text)
    assert evolved and float(evolved.group(1)) < 0  # minus a distance: a real number came out
    images = [o for o in _outputs(notebook, "display_data") if "image/png" in o.data]
    assert len(images) >= 2  # the fitness curve, the evolved genome's frames
