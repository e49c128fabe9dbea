"""``python -m trainers.reproduce`` at the tiny budget: a complete REPORT.md, resume, bad input;
several seeds (``--seeds``): the across-seed report, resume mid-seed, kept rows and curves."""

from __future__ import annotations

import json
import math
import re
import shutil

import pytest

from trainers import reproduce
from trainers.reproduce.report import paper_p

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "tiny"
    assert reproduce.main(["--budget", "tiny", "--out", str(out), "--workers", "1"]) == 0
    return out


def _table_rows(report: str) -> list[list[str]]:
    section = report.split("## Table I", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ")]
    return [[cell.strip() for cell in row.strip("|").split("|")] for row in rows[1:]]


def test_tiny_report_has_every_row_with_finite_numbers_beside_the_paper(tiny):
    report = (tiny / "REPORT.md").read_text()
    rows = _table_rows(report)
    labels = {(row[0], row[1]) for row in rows}
    for label in reproduce.TABLE_ROWS.values():
        assert (label, "designed") in labels
        assert any(row[0] == label and row[1].endswith("(final)") for row in rows), label
    # the GT-MAB row: gen "30" (here gen 1 of 2) and the final generation
    blimp = [row for row in rows if row[0] == reproduce.TABLE_ROWS["area_coverage_blimp"]]
    assert [row[1] for row in blimp] == ["evolved, gen 1", "evolved, gen 2 (final)", "designed"]
    number = r"-?\d+\.\d{3} ± \d+\.\d{3}"
    for row in rows:
        ours, paper = row[2], row[3]
        assert re.fullmatch(number, ours), row
        assert re.fullmatch(number, paper), row
        assert all(math.isfinite(float(x)) for x in ours.split(" ± "))
        assert row[5] not in ("nan", "-")  # p vs paper
    # the paper's own numbers sit beside ours
    assert "| 2.536 ± 0.101 |" in report and "| -1.236 ± 0.140 |" in report
    assert "| 16.700 ± 1.120 |" in report and "| 15.330 ± 1.580 |" in report

    data = json.loads((tiny / "results.json").read_text())
    assert data["budget"] == "tiny"
    for name in reproduce.TABLE_ROWS:
        result = data["experiments"][name]
        assert result is not None, name
        for entry in result["policies"]:
            assert entry["ours"]["n"] == 6
            assert math.isfinite(entry["ours"]["mean"]) and math.isfinite(entry["ours"]["std"])
            assert len(entry["fitness"]) == 6
            if entry["policy"] != "designed":
                assert math.isfinite(entry["welch_p_vs_designed"])
        assert result["wall_seconds"] > 0
        assert [s["completed"] for s in result["wall_segments"]] == [True] * (
            2 if name == "area_coverage_blimp" else 1
        )


def test_tiny_report_figures_and_footnote(tiny):
    report = (tiny / "REPORT.md").read_text()
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(figures) == 2 * len(reproduce.TABLE_ROWS)
    for figure in figures:
        path = tiny / figure
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", figure
        assert 5_000 < path.stat().st_size < 400_000, figure  # a real image, and small
    footnote = report.split("## Distance vs neighbour sensing", 1)[1].split("\n## ", 1)[0]
    evolved = next(line for line in footnote.splitlines() if line.startswith("| evolved"))
    cells = [c.strip() for c in evolved.strip("|").split("|")]
    assert math.isfinite(float(cells[3]))  # our p
    assert float(cells[6]) > 0.9  # the paper's footnote: p > .9
    assert "Total:" in report and "cores" in report
    for name in reproduce.TABLE_ROWS:
        assert (tiny / "genomes" / f"{name}.json").is_file()


def test_rerun_skips_finished_experiments(tiny, capsys):
    before = {
        name: (tiny / "runs" / name / "wall_time.json").read_text() for name in reproduce.TABLE_ROWS
    }
    assert reproduce.main(["--budget", "tiny", "--out", str(tiny)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("skipped") == len(reproduce.TABLE_ROWS)
    for name, text in before.items():  # no trainer call was made
        assert (tiny / "runs" / name / "wall_time.json").read_text() == text


def test_the_gen30_stage_leaves_the_run_as_one_uninterrupted_run(tiny, tmp_path):
    # GT-MAB stops at the intermediate generation, is evaluated, then resumes to the end
    from trainers import neat as neat_trainer

    budget = reproduce.BUDGETS["tiny"]
    argv = ["--experiment", "area_coverage_blimp", *budget["identity"], "--seed", "0"]
    argv += ["--out", str(tmp_path / "direct"), *budget["runtime"], "--quiet"]
    assert neat_trainer.main(argv) == 0
    staged = tiny / "runs" / "area_coverage_blimp"
    direct = tmp_path / "direct"
    assert (staged / "fitness.csv").read_text() == (direct / "fitness.csv").read_text()
    for name in ("evolved_fitness", "designed_fitness"):
        assert (
            json.loads((staged / "evaluation.json").read_text())[name]
            == json.loads((direct / "evaluation.json").read_text())[name]
        )


def test_an_interrupted_experiment_resumes_from_its_checkpoint(tiny, tmp_path):
    # a copy of a finished GT-MAB run whose final stage "died" before its evaluation
    out = tmp_path / "resume"
    shutil.copytree(tiny / "runs" / "area_coverage_blimp", out / "runs" / "area_coverage_blimp")
    run_dir = out / "runs" / "area_coverage_blimp"
    finished = json.loads((run_dir / "evaluation.json").read_text())
    (run_dir / "evaluation.json").unlink()
    (run_dir / "best_genome.json").unlink()
    argv = ["--budget", "tiny", "--out", str(out), "--experiments", "area_coverage_blimp"]
    assert reproduce.main(argv) == 0
    segments = json.loads((run_dir / "wall_time.json").read_text())
    assert len(segments) == 3 and segments[-1]["resumed"]
    resumed = json.loads((run_dir / "evaluation.json").read_text())
    assert resumed["evolved_fitness"] == finished["evolved_fitness"]  # same genome, same episodes
    report = (out / "REPORT.md").read_text()
    assert report.count("| not run |") == 2 * (len(reproduce.TABLE_ROWS) - 1)


def test_a_committed_report_keeps_the_rows_whose_run_directories_are_absent(tiny, tmp_path):
    # results/paper commits results.json but not runs/: rebuilding keeps the rows it holds
    out = tmp_path / "committed"
    out.mkdir()
    shutil.copyfile(tiny / "results.json", out / "results.json")
    assert reproduce.main(["--budget", "tiny", "--out", str(out), "--report-only"]) == 0
    assert "| not run |" not in (out / "REPORT.md").read_text()
    kept = json.loads((out / "results.json").read_text())["experiments"]
    original = json.loads((tiny / "results.json").read_text())["experiments"]
    assert kept == original
    # another budget's results are not mixed in
    assert reproduce.main(["--budget", "quick", "--out", str(out), "--report-only"]) == 0
    assert all(row[2] == "not run" for row in _table_rows((out / "REPORT.md").read_text()))


def test_report_only_on_an_empty_directory_lists_every_row_as_not_run(tmp_path):
    assert reproduce.main(["--budget", "tiny", "--out", str(tmp_path), "--report-only"]) == 0
    rows = _table_rows((tmp_path / "REPORT.md").read_text())
    assert len(rows) == 11  # 5 experiments x evolved/designed, plus GT-MAB's gen-30 row
    assert all(row[2] == "not run" for row in rows)
    assert not (tmp_path / "runs").exists()  # nothing was trained


def test_another_budget_in_the_same_out_is_refused(tiny, capsys):
    argv = ["--budget", "quick", "--out", str(tiny), "--experiments", "surround_target"]
    assert reproduce.main(argv) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, names",
    [
        (["--budget", "huge"], "--budget"),
        (["--experiments", "maze"], "--experiments"),
        (["--experiments", " , "], "--experiments"),
        (["--workers", "0"], "--workers"),
        (["--seed", "-1"], "--seed"),
        (["--seeds", "0,0"], "--seeds"),
        (["--seeds", "0,-1"], "--seeds"),
        (["--seeds", "0,x"], "--seeds"),
        (["--seed", "1", "--seeds", "0,1"], "--seeds"),
    ],
)
def test_bad_input_is_refused_with_the_argument_named(argv, names, capsys, tmp_path):
    assert reproduce.main([*argv, "--out", str(tmp_path / "bad")]) == 2
    assert names in capsys.readouterr().err
    with pytest.raises(ValueError, match="--experiments"):
        reproduce.parse_experiments("area_coverage_blimp,nope")


def test_stages_and_the_paper_footnote():
    assert reproduce.stages("area_coverage_blimp", 50) == [("evolved_gen30", 30), ("evolved", 50)]
    assert reproduce.stages("area_coverage_blimp", 12) == [("evolved_gen30", 7), ("evolved", 12)]
    assert reproduce.stages("area_coverage_blimp", 1) == [("evolved", 1)]
    assert reproduce.stages("wall_climb_count", 50) == [("evolved", 50)]
    assert reproduce.parse_experiments("surround_target,area_coverage_anki") == [
        "area_coverage_anki",
        "surround_target",
    ]
    distance, count = {"mean": 16.70, "std": 1.12}, {"mean": 16.72, "std": 1.32}
    assert paper_p(distance, count) > 0.9  # the footnote's "p > .9"


# ---------------------------------------------------------------------------------------- seeds
SINGLE_SEED_SECTIONS = [
    "Table I",
    "Distance vs neighbour sensing (the paper's footnote)",
    "Fitness across generations",
    "Behaviour snapshots",
    "Wall time and machine",
]


@pytest.fixture(scope="module")
def two_seeds(tiny, tmp_path_factory):
    """``--seeds 0,1``: seed 0's runs are the tiny fixture's (single-seed layout) adopted into
    runs/seed-0/ as a user would move them; seed 1 trains here."""
    out = tmp_path_factory.mktemp("seeds") / "two"
    for name in reproduce.TABLE_ROWS:
        shutil.copytree(tiny / "runs" / name, out / "runs" / "seed-0" / name)
    argv = ["--budget", "tiny", "--out", str(out), "--workers", "1", "--seeds", "0,1"]
    assert reproduce.main(argv) == 0
    return out


def _section(report: str, title: str) -> str:
    return report.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def _rows(section: str) -> list[list[str]]:
    rows = [line for line in section.splitlines() if line.startswith("| ")]
    return [[cell.strip() for cell in row.strip("|").split("|")] for row in rows[1:]]


def _numbers(data):
    """results.json without what differs between identical runs (times, hosts, commands)."""
    skip = {"wall_seconds", "wall_segments", "machine", "command"}
    if isinstance(data, dict):
        return {k: _numbers(v) for k, v in data.items() if k not in skip}
    return [_numbers(v) for v in data] if isinstance(data, list) else data


def test_two_seeds_train_every_experiment_once_per_seed(two_seeds):
    from trainers import neat as neat_trainer

    for name in reproduce.TABLE_ROWS:
        for seed in (0, 1):
            run_dir = two_seeds / "runs" / f"seed-{seed}" / name
            assert neat_trainer.read_run_settings(run_dir).seed == seed
            segments = json.loads((run_dir / "wall_time.json").read_text())
            assert all(s["completed"] for s in segments)
            assert (two_seeds / "curves" / f"{name}-seed{seed}.csv").read_text() == (
                run_dir / "fitness.csv"
            ).read_text()
        assert (two_seeds / "logs" / "seed-1" / f"{name}.log").is_file()
    data = json.loads((two_seeds / "results.json").read_text())
    assert data["seeds"] == [0, 1] and set(data["per_seed"]) == {"0", "1"}
    seed0, seed1 = (data["per_seed"][s]["experiments"] for s in ("0", "1"))
    assert all(seed0[name] and seed1[name] for name in reproduce.TABLE_ROWS)
    assert seed0["surround_target"]["policies"] != seed1["surround_target"]["policies"]


def test_two_seeds_report_has_the_across_seed_columns_and_the_orderings(two_seeds):
    report = (two_seeds / "REPORT.md").read_text()
    data = json.loads((two_seeds / "results.json").read_text())
    table = _section(report, "Table I across seeds")
    header = next(line for line in table.splitlines() if line.startswith("| Experiment"))
    for column in ("Seed 0", "Seed 1", "Mean of seeds", "Std across seeds", "Range", "Paper vs"):
        assert column in header
    rows = _rows(table)
    assert len(rows) == 11
    number = r"-?\d+\.\d{3} ± \d+\.\d{3}"
    for row in rows:
        assert re.fullmatch(number, row[2]) and re.fullmatch(number, row[3]), row
        means = [float(row[i].split(" ± ")[0]) for i in (2, 3)]
        assert float(row[4]) == pytest.approx(sum(means) / 2, abs=1e-3)
        assert float(row[5]) == pytest.approx(abs(means[0] - means[1]) / math.sqrt(2), abs=2e-3)
        assert re.fullmatch(r"-?\d+\.\d{3} \.\. -?\d+\.\d{3}", row[6]), row
        assert re.fullmatch(r"(inside|below|above) the range, [+-]\d+\.\d sd", row[8]), row
    orderings = _rows(_section(report, "The paper's orderings across seeds"))
    assert len(orderings) == 7
    for row, entry in zip(orderings, data["orderings"], strict=True):
        assert row[0] == entry["ordering"]
        assert re.fullmatch(r"[012] of 2", row[4]) and re.fullmatch(r"[012] of 2", row[5]), row
        holds = [entry["per_seed"][s]["holds"] for s in ("0", "1")]
        assert int(row[4][0]) == sum(holds)
    assert "Wall Climb, designed policy: neighbour sensing > distance sensing" in report
    footnote = _rows(_section(report, "Distance vs neighbour sensing (the paper's footnote)"))
    assert [r[0] for r in footnote] == ["0", "0", "1", "1", "paper", "paper"]
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    curves = [f for f in figures if f.endswith("_fitness_seeds.png")]
    assert len(curves) == len(reproduce.TABLE_ROWS)
    for figure in figures:
        path = two_seeds / figure
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", figure
        assert 5_000 < path.stat().st_size < 400_000, figure


def test_the_paper_orderings_hold_in_the_paper_numbers():
    from trainers.experiments import get_experiment
    from trainers.reproduce.seeds_report import ORDERINGS

    for _, (high_exp, high), (low_exp, low) in ORDERINGS:
        high_mean = get_experiment(high_exp).paper_summaries()[high]["mean"]
        assert high_mean > get_experiment(low_exp).paper_summaries()[low]["mean"]


def test_a_kill_mid_second_seed_resumes_to_the_same_result(two_seeds, tmp_path, capsys):
    out = tmp_path / "killed"
    shutil.copytree(two_seeds, out)
    run_dir = out / "runs" / "seed-1" / "wall_climb_count"
    (run_dir / "evaluation.json").unlink()  # died before its final evaluation
    (run_dir / "best_genome.json").unlink()
    capsys.readouterr()
    assert reproduce.main(["--budget", "tiny", "--out", str(out), "--seeds", "0,1"]) == 0
    assert capsys.readouterr().out.count("skipped") == 2 * len(reproduce.TABLE_ROWS) - 1
    segments = json.loads((run_dir / "wall_time.json").read_text())
    assert len(segments) == 2 and segments[-1]["resumed"]
    resumed = _numbers(json.loads((out / "results.json").read_text()))
    assert resumed == _numbers(json.loads((two_seeds / "results.json").read_text()))
    table = _section((out / "REPORT.md").read_text(), "Table I across seeds")
    assert table == _section((two_seeds / "REPORT.md").read_text(), "Table I across seeds")


def test_a_committed_multi_seed_report_keeps_every_seed_and_curve(two_seeds, tmp_path, capsys):
    # run directories are not committed: results.json and curves/ keep the rows and the curves
    out = tmp_path / "committed"
    out.mkdir()
    shutil.copyfile(two_seeds / "results.json", out / "results.json")
    shutil.copytree(two_seeds / "curves", out / "curves")
    argv = ["--budget", "tiny", "--out", str(out), "--seeds", "0,1", "--report-only"]
    assert reproduce.main(argv) == 0
    report = (out / "REPORT.md").read_text()
    assert "not run" not in _section(report, "Table I across seeds")
    assert _numbers(json.loads((out / "results.json").read_text())) == _numbers(
        json.loads((two_seeds / "results.json").read_text())
    )
    for name in reproduce.TABLE_ROWS:
        assert (out / "figures" / f"{name}_fitness_seeds.png").is_file()
    # rebuilding with fewer seeds would drop kept rows: refused
    capsys.readouterr()
    argv = ["--budget", "tiny", "--out", str(out), "--seeds", "1", "--report-only"]
    assert reproduce.main(argv) == 2
    assert "--seeds" in capsys.readouterr().err


def test_a_single_seed_report_is_kept_as_one_seed_of_several(tiny, tmp_path):
    # a committed single-seed results/<budget> (seed 0) grows into a multi-seed one
    out = tmp_path / "grown"
    out.mkdir()
    shutil.copyfile(tiny / "results.json", out / "results.json")
    argv = ["--budget", "tiny", "--out", str(out), "--seeds", "0,1", "--report-only"]
    assert reproduce.main(argv) == 0
    data = json.loads((out / "results.json").read_text())
    original = json.loads((tiny / "results.json").read_text())["experiments"]
    assert data["per_seed"]["0"]["experiments"] == original
    assert all(v is None for v in data["per_seed"]["1"]["experiments"].values())
    rows = _rows(_section((out / "REPORT.md").read_text(), "Table I across seeds"))
    assert all(row[3] == "not run" and row[5] == "-" for row in rows)  # one seed: no std
    assert "No curve for seed(s) 0" in (out / "REPORT.md").read_text()


def test_one_seed_keeps_todays_report_and_layout(tiny, capsys):
    # --seeds 0 is --seed 0: runs/<experiment>/, the single-seed report and results.json
    before = json.loads((tiny / "results.json").read_text())
    assert reproduce.main(["--budget", "tiny", "--out", str(tiny), "--seeds", "0"]) == 0
    assert capsys.readouterr().out.count("skipped") == len(reproduce.TABLE_ROWS)
    after = json.loads((tiny / "results.json").read_text())
    assert _numbers(after) == _numbers(before) and after["seed"] == 0 and "seeds" not in after
    report = (tiny / "REPORT.md").read_text()
    assert re.findall(r"^## (.*)$", report, flags=re.M) == SINGLE_SEED_SECTIONS
    assert "across seeds" not in report and "Seed 1" not in report
    assert not (tiny / "runs" / "seed-0").exists()
    for name in reproduce.TABLE_ROWS:
        assert (tiny / "curves" / f"{name}-seed0.csv").is_file()


def test_the_paper_budget_table_gains_the_evolution_strategies_rows(tmp_path, monkeypatch):
    from trainers.reproduce import seeds_report

    monkeypatch.setattr(seeds_report, "PAPER_BUDGET_STUDY", tmp_path)
    name = "area_coverage_blimp"
    for seed, fitness in ((0, [1.0, 1.2]), (1, [1.4, 1.6])):
        run = tmp_path / name / "runs" / "cmaes" / f"seed-{seed}"
        run.mkdir(parents=True)
        evolved = {"n": 2, "mean": sum(fitness) / 2, "std": 0.1}
        (run / "evaluation.json").write_text(
            json.dumps({"evolved": evolved, "evolved_fitness": fitness})
        )
    [row] = seeds_report.es_rows(name, [0, 1, 2])  # no PGPE or OpenAI-ES run: no row
    assert row["policy"] == "cmaes" and row["per_seed"]["2"] is None
    assert row["across_seeds"]["mean"] == pytest.approx(1.3) and row["across_seeds"]["n"] == 2
    designed = {"policy": "designed", "ours": {"mean": 2.0, "std": 0.1}, "fitness": [1.9, 2.1]}
    by_seed = {0: {name: {"policies": [designed]}}, 1: {name: None}, 2: {name: None}}
    labels = {name: "GT-MAB Area Coverage"}
    [ordering] = seeds_report.es_orderings(by_seed, labels, "paper")
    assert ordering["ordering"] == "GT-MAB Area Coverage: designed > CMA-ES MLP"
    assert (ordering["seeds_run"], ordering["holds_in"]) == (1, 1)
    assert ordering["per_seed"]["0"]["lower"] == pytest.approx(1.1)
    assert ordering["per_seed"]["1"] is None  # no Table I run of seed 1 to test against
    assert seeds_report.es_orderings(by_seed, labels, "tiny") == []  # another budget: none
    context = {"seeds": [0, 1, 2], "labels": labels, "across": {name: [row]}}
    table = "\n".join(seeds_report.table_section(context))
    assert (
        "| GT-MAB Area Coverage | CMA-ES MLP (trainers.es) | 1.100 ± 0.100 | 1.500 ± 0.100 | not run | 1.300 |"
        in table
    )
    assert seeds_report.ES_NOTE in table
    orderings = "\n".join(seeds_report.orderings_section({**context, "orderings": [ordering]}))
    assert "| GT-MAB Area Coverage: designed > CMA-ES MLP | - | +0.900 (" in orderings
