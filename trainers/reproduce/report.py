"""The report of ``python -m trainers.reproduce``: ``REPORT.md`` and ``results.json`` from what the
run directories hold.

:func:`build_report` takes the plan (:class:`trainers.reproduce.run.ExperimentPlan`, one per row group
of Table I: name, label, budget, seed, run directory, expected settings, stages) and
:func:`collect`s each finished experiment's evaluations, curves, genomes and snapshots; experiments
whose run directories are absent keep their rows from an earlier ``results.json`` of the same
budget and seed (:func:`kept_results`). ``REPORT.md`` is written one section at a time, each by
its own function (:data:`SECTIONS`). With several seeds, :mod:`trainers.reproduce.seeds_report` writes the
across-seed report instead (each seed's rows collected the same way).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import time
from pathlib import Path

from trainers import neat as neat_trainer
from trainers.cli import UsageError, read_json_object
from trainers.experiments import get_experiment
from trainers.machine import machine
from trainers.policies.genome_json import load_policy, write_json
from trainers.rollouts import evaluation_seeds, record_episode, welch_p, welch_p_from_summaries

PAPER_EPISODES = 60  # the paper's 60 trials per policy
SNAPSHOT_SIZE = (600, 400)  # max (width, height) of one rendered frame


def build_report(plans: list, command: str) -> dict:
    """REPORT.md and results.json of one seed's plans in their output directory: {"report": path, "results"
    (the first seed's, by experiment), "by_seed" ({seed: {experiment: result or None}})}."""
    first = plans[0]
    out, budget, seed = first.out, first.budget, first.seed
    kept = kept_results(out, budget, seed)
    results = {plan.name: collect(plan) or kept.get(plan.name) for plan in plans}
    labels = {plan.name: plan.label for plan in plans}
    report = write_report(out, budget, first.about, results, labels, command)
    data = {
        "budget": budget,
        "seed": seed,
        "command": command,
        "machine": machine(),
        "experiments": results,
        "sensing_comparison": sensing_comparison(results),
    }
    write_json(data, out / "results.json")
    return {"report": report, "results": results, "by_seed": {seed: results}}


def kept_results(out: Path, budget: str, seed: int) -> dict:
    """Experiments of an earlier report in ``out`` (same budget and seed), by name.

    Run directories are not committed, so re-running some experiments of a committed report
    (``--experiments``) keeps the others' rows, figures and genomes from its results.json.
    """
    return kept_seed_results(out, budget).get(seed, {})


def kept_seed_results(out: Path, budget: str) -> dict:
    """{seed: {experiment: result}} of an earlier results.json in ``out`` of the same budget: a
    single-seed one (``seed``, ``experiments``) or a multi-seed one (``per_seed``)."""
    path = out / "results.json"
    if not path.is_file():
        return {}
    earlier = json.loads(path.read_text())
    if not isinstance(earlier, dict) or earlier.get("budget") != budget:
        return {}
    if isinstance(earlier.get("per_seed"), dict):
        by_seed = {
            int(seed): entry.get("experiments")
            for seed, entry in earlier["per_seed"].items()
            if isinstance(entry, dict)
        }
    else:
        by_seed = {earlier.get("seed"): earlier.get("experiments")}
    return {
        seed: {k: v for k, v in experiments.items() if v}
        for seed, experiments in by_seed.items()
        if isinstance(experiments, dict)
    }


# ---------------------------------------------------------------------------------------- collect
def collect(plan) -> dict | None:
    """One experiment's results from its run directory (None when it has not finished)."""
    run_dir, name = plan.run_dir, plan.name
    if not (run_dir / "run.json").is_file():
        return None
    plan.check_run()
    settings = neat_trainer.read_run_settings(run_dir)
    if not plan.done():
        return None
    paper = get_experiment(name).paper_summaries()
    intermediate = plan.stages[:-1]
    final = read_evaluation(run_dir / "evaluation.json")
    evaluations = {"evolved": final}
    for label, _ in intermediate:
        evaluations[label] = read_evaluation(run_dir / f"evaluation_{label}.json")
    figures, genomes, stem = plan.out / "figures", plan.out / "genomes", plan.stem
    for directory in (figures, genomes, plan.curve_path.parent):
        directory.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run_dir / "fitness.png", figures / f"{stem}_fitness.png")
    shutil.copyfile(run_dir / "fitness.csv", plan.curve_path)
    shutil.copyfile(run_dir / "best_genome.json", genomes / f"{stem}.json")
    for label, _ in intermediate:
        shutil.copyfile(run_dir / f"best_genome_{label}.json", genomes / f"{stem}_{label}.json")
    snapshot_fitness = save_snapshots(plan, settings, figures / f"{stem}_snapshots.png")
    policies = [
        evolved_entry(label, generation, evaluations[label], paper)
        for label, generation in plan.stages
    ]
    policies.append(designed_entry(final, paper))
    rows = read_rows(run_dir / "fitness.csv")
    segments = plan.wall_record()
    return {
        "experiment": name,
        "label": plan.label,
        "settings": settings.to_json(),
        "policies": policies,
        "history": {
            "first": rows[0],
            "last": rows[-1],
            "generations": int(rows[-1]["generation"]),
        },
        "snapshot_fitness": snapshot_fitness,
        "wall_seconds": sum(s["wall_seconds"] for s in segments),
        "wall_segments": segments,
        "figures": {
            "fitness": f"figures/{stem}_fitness.png",
            "snapshots": f"figures/{stem}_snapshots.png",
        },
    }


def evolved_entry(label: str, generation: int, evaluation: dict, paper: dict) -> dict:
    """A Table I row of an evolved genome (``label``: evolved, evolved_gen30)."""
    return {
        "policy": label,
        "generation": generation,
        "ours": evaluation["evolved"],
        "paper": paper.get(label),
        "welch_p_vs_designed": evaluation["welch_p"],
        "paper_p_vs_designed": (
            paper_p(paper[label], paper["designed"])
            if label in paper and "designed" in paper
            else None
        ),
        "fitness": evaluation["evolved_fitness"],
        "p_vs_paper": ours_vs_paper_p(evaluation["evolved"], paper.get(label)),
    }


def designed_entry(final: dict, paper: dict) -> dict:
    """The Table I row of the designed policy (from the final evaluation)."""
    return {
        "policy": "designed",
        "generation": None,
        "ours": final["designed"],
        "paper": paper.get("designed"),
        "welch_p_vs_designed": None,
        "paper_p_vs_designed": None,
        "fitness": final["designed_fitness"],
        "p_vs_paper": ours_vs_paper_p(final["designed"], paper.get("designed")),
    }


def read_evaluation(path: Path) -> dict:
    """A trainer's ``evaluation.json``, checked for what the report reads of it."""
    data = read_json_object(
        path,
        "evaluation",
        ("evolved", "designed", "welch_p", "evolved_fitness", "designed_fitness"),
    )
    for key in ("evolved", "designed"):
        stats = data[key]
        if not isinstance(stats, dict) or not all(
            isinstance(stats.get(k), (int, float)) for k in ("mean", "std", "n")
        ):
            raise UsageError(f"evaluation {str(path)!r}: {key} must hold mean, std and n")
    for key in ("evolved_fitness", "designed_fitness"):
        values = data[key]
        if not isinstance(values, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
        ):
            raise UsageError(f"evaluation {str(path)!r}: {key} must be a list of numbers")
    return data


def read_rows(path: Path) -> list[dict]:
    """``fitness.csv`` as numbers; UsageError when it is missing, empty or holds non-numbers."""
    if not path.is_file():
        raise UsageError(f"{str(path)!r} does not exist")
    try:
        with open(path, newline="") as f:
            rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    except (TypeError, ValueError, UnicodeDecodeError) as error:
        raise UsageError(f"{str(path)!r} is not a fitness.csv: {error}") from None
    if not rows or "generation" not in rows[0]:
        raise UsageError(f"{str(path)!r} is not a fitness.csv (no rows or no generation column)")
    return rows


def save_snapshots(plan, settings, path: Path) -> dict:
    """A 2 x 2 PNG: evolved and designed policies, first and last frame of the same episode
    (the first evaluation episode's start); their fitness in that episode."""
    # a Figure without pyplot: no backend switch for the caller (e.g. a notebook's inline one)
    from matplotlib.figure import Figure

    experiment = get_experiment(plan.name)
    task = experiment.make_task(**settings.env_kwargs)
    seed = evaluation_seeds(plan.seed, 1)[0]
    policies = {
        "evolved": load_policy(plan.run_dir / "best_genome.json", task),
        "designed": experiment.designed_policy(),
    }
    episodes = {
        key: record_episode(task, policy, seed, max_size=SNAPSHOT_SIZE)
        for key, policy in policies.items()
    }
    height, width = episodes["evolved"][0][0].shape[:2]
    fig = Figure(figsize=(2 * width / 100, 2 * height / 100 + 0.6), dpi=100)
    axes = fig.subplots(2, 2)
    for row, (key, (frames, _)) in enumerate(episodes.items()):
        for col, (frame, when) in enumerate(
            ((frames[0], "first frame"), (frames[-1], "last frame"))
        ):
            axes[row, col].imshow(frame)
            axes[row, col].set_axis_off()
            axes[row, col].set_title(f"{key}: {when}", fontsize=9)
    fig.suptitle(f"{plan.label}: the same start for both policies", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return {key: fitness for key, (_, fitness) in episodes.items()}


# ---------------------------------------------------------------------------------------- tests
def paper_p(a: dict, b: dict, n: int = PAPER_EPISODES) -> float:
    """Welch's p from the paper's (mean, std ddof 0) pairs, n episodes each (as its footnote)."""
    return welch_p_from_summaries({**a, "n": n}, {**b, "n": n})


def ours_vs_paper_p(ours: dict, paper: dict | None) -> float | None:
    """Welch's p of our sample against the paper's summary (n = 60, std ddof 0); None without
    the paper's."""
    return welch_p_from_summaries(ours, {**paper, "n": PAPER_EPISODES}) if paper else None


def sensing_comparison(results: dict) -> list[dict]:
    """The paper's footnote: Wall Climb evolved fitness, distance vs neighbour sensing (and the
    designed policy's, which the text discusses)."""
    distance, count = results.get("wall_climb_distance"), results.get("wall_climb_count")
    if distance is None or count is None:
        return []
    comparison = []
    for policy in ("evolved", "designed"):
        a = next(p for p in distance["policies"] if p["policy"] == policy)
        b = next(p for p in count["policies"] if p["policy"] == policy)
        comparison.append(
            {
                "policy": policy,
                "distance": a["ours"],
                "count": b["ours"],
                "welch_p": welch_p(a["fitness"], b["fitness"]),
                "paper_distance": a["paper"],
                "paper_count": b["paper"],
                "paper_p": paper_p(a["paper"], b["paper"]) if a["paper"] and b["paper"] else None,
            }
        )
    return comparison


# ---------------------------------------------------------------------------------------- REPORT.md
def pm(stats) -> str:
    return "-" if not stats else f"{stats['mean']:.3f} ± {stats['std']:.3f}"


def _p(value) -> str:
    if value is None:
        return "-"
    if not math.isfinite(value):
        return "nan"
    return f"{value:.2g}"


def _duration(seconds: float) -> str:
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes} min {secs:02d} s" if minutes else f"{secs} s"


def _finished(results: dict) -> list[dict]:
    return [r for r in results.values() if r is not None]


def write_report(out: Path, budget, about, results: dict, labels: dict, command: str) -> Path:
    """REPORT.md: every section of :data:`SECTIONS`, in order."""
    context = {"budget": budget, "about": about, "labels": labels, "command": command}
    lines = [line for section in SECTIONS for line in section(results, context)]
    path = out / "REPORT.md"
    path.write_text("\n".join(lines))
    return path


def settings_lines(finished: list, budget: str, run_seed: bool = True) -> list[str]:
    """The first finished result's resolved settings (and its run seed), and a warning when the
    budget is not the paper's."""
    lines = []
    if finished:
        settings = finished[0]["settings"]
        env = settings["env_kwargs"] or "none"
        lines.append(
            f"Resolved: population {settings['pop_size']}, generations 0..{settings['generations']}, "
            f"{settings['episodes']} episode(s) per genome per generation, env overrides {env}; "
            f"final evaluation {finished[0]['policies'][-1]['ours']['n']} episodes per policy"
            + (f", run seed {settings['seed']}." if run_seed else ".")
        )
    if budget != "paper":
        lines += [
            "",
            "**This is not the paper's budget**: the numbers below show that the pipeline runs, "
            "not what NEAT reaches at the paper's budget (`--preset paper`).",
        ]
    return lines


# the paper's two GT-MAB numbers, below Table I
GT_MAB_NOTE = (
    "The paper's GT-MAB row in Table I (2.53 ± 0.10) is the best genome of generation 30; its "
    "generation-50 genome scored 2.238 ± 0.215 (the authors' data, "
    "`shared/reference/original-implementation.md`). Both are evaluated here."
)


def header_section(results: dict, context: dict) -> list[str]:
    """Title, command, budget and the resolved settings; how to read the numbers."""
    lines = [
        "# Table I of the paper, reproduced",
        "",
        f"Made by `{context['command']}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        f"Budget `{context['budget']}`: {context['about']}.",
    ]
    lines += settings_lines(_finished(results), context["budget"])
    return [
        *lines,
        "",
        "Each experiment: NEAT trains (the NEAT trainer, `python -m trainers.neat`), then the best "
        "genome of the final generation and the designed policy run on the same evaluation "
        "episodes (the same starts). Mean ± std with ddof 0, as the paper. p-values: Welch's "
        "two-sided t-test; *paper p* is computed from the paper's means and stds with n = 60 "
        "(as its footnote does); *p vs paper* tests our sample against the paper's summary.",
        "",
    ]


def table_section(results: dict, context: dict) -> list[str]:
    """Table I: ours beside the paper's, a row per policy (not run: the paper's alone)."""
    lines = [
        "## Table I",
        "",
        "| Experiment | Behaviour | Ours | Paper | Ours − paper | p vs paper "
        "| p evolved vs designed, ours | p evolved vs designed, paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, label in context["labels"].items():
        result = results.get(name)
        if result is None:
            for policy, paper in get_experiment(name).paper_summaries().items():
                lines.append(f"| {label} | {policy} | not run | {pm(paper)} | | | | |")
            continue
        for entry in result["policies"]:
            behaviour = entry["policy"]
            if behaviour != "designed":
                behaviour = f"evolved, gen {entry['generation']}"
                if entry["policy"] == "evolved":
                    behaviour += " (final)"
            paper = entry["paper"]
            diff = "-" if not paper else f"{entry['ours']['mean'] - paper['mean']:+.3f}"
            lines.append(
                f"| {label} | {behaviour} | {pm(entry['ours'])} | {pm(paper)} | {diff} "
                f"| {_p(entry['p_vs_paper'])} | {_p(entry['welch_p_vs_designed'])} "
                f"| {_p(entry['paper_p_vs_designed'])} |"
            )
    return [*lines, "", GT_MAB_NOTE, ""]


def footnote_section(results: dict, context: dict) -> list[str]:
    """The paper's footnote: Wall Climb with distance against neighbour-count sensing."""
    lines = ["## Distance vs neighbour sensing (the paper's footnote)", ""]
    comparison = sensing_comparison(results)
    if not comparison:
        return [*lines, "Not available: both Wall Climb experiments must have run."]
    lines += [
        "Wall Climb fitness with distance k-tants against neighbour-count k-tants, Welch's t-test "
        "(the footnote tests the evolved genomes; the designed policy's is added because the "
        "text discusses it).",
        "",
        "| Policy | Distance (ours) | Count (ours) | p (ours) | Distance (paper) | Count (paper) "
        "| p (paper) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in comparison:
        lines.append(
            f"| {c['policy']} | {pm(c['distance'])} | {pm(c['count'])} | {_p(c['welch_p'])} "
            f"| {pm(c['paper_distance'])} | {pm(c['paper_count'])} | {_p(c['paper_p'])} |"
        )
    return lines


def fitness_section(results: dict, context: dict) -> list[str]:
    """Each experiment's fitness across generations: first and last, and the plot."""

    def text(result):
        first, last = result["history"]["first"], result["history"]["last"]
        return (
            f"Best genome {first['best']:.3f} (gen 0) -> {last['best']:.3f} "
            f"(gen {result['history']['generations']}); population mean {first['mean']:.3f} -> "
            f"{last['mean']:.3f}; {int(last['evaluations'])} training episodes, "
            f"{int(last['env_steps'])} env steps."
        )

    lines = ["", "## Fitness across generations", ""]
    return lines + _subsections(results, text, "fitness")


def snapshot_section(results: dict, context: dict) -> list[str]:
    """First and last frames of one episode of each experiment's evolved and designed policy."""

    def text(result):
        shot = result["snapshot_fitness"]
        return f"Episode fitness: evolved {shot['evolved']:.3f}, designed {shot['designed']:.3f}."

    lines = [
        "## Behaviour snapshots",
        "",
        "First and last frame of one episode (the first evaluation start) of the evolved genome "
        "(final generation) and of the designed policy.",
        "",
    ]
    return lines + _subsections(results, text, "snapshots")


def _subsections(results: dict, text, figure: str) -> list[str]:
    """A subsection per finished experiment: its label, ``text(result)`` and its ``figure``."""
    lines = []
    for name, result in results.items():
        if result is not None:
            lines += [f"### {result['label']}", "", text(result), ""]
            lines += [f"![{name} {figure}]({result['figures'][figure]})", ""]
    return lines


def wall_time_section(results: dict, context: dict) -> list[str]:
    """Wall time of each experiment's trainer calls, and the machine."""
    lines = [
        "## Wall time and machine",
        "",
        "Wall time of the trainer calls (training, the final evaluations and the GIF); "
        "interrupted calls count too. The machine may have been shared with other work, so "
        "times are indicative.",
        "",
        "| Experiment | Generations | Training episodes | Env steps | Wall time | Trainer calls "
        "| Load average (1 min) at start | Host |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for result in _finished(results):
        segments, last = result["wall_segments"], result["history"]["last"]
        loads = ", ".join(
            f"{s['load_average_before'][0]:.1f}" for s in segments if s["load_average_before"]
        )
        hosts = ", ".join(sorted({s["host"] for s in segments}))
        lines.append(
            f"| {result['label']} | 0..{result['history']['generations']} "
            f"| {int(last['evaluations'])} | {int(last['env_steps'])} "
            f"| {_duration(result['wall_seconds'])} | {len(segments)} | {loads or '-'} "
            f"| {hosts or '-'} |"
        )
    total = sum(r["wall_seconds"] for r in _finished(results))
    info = machine()
    return [
        *lines,
        "",
        f"Total: {_duration(total)}.",
        "",
        f"Report machine: {info['cpu']}, {info['cores']} cores, {info['memory_gib']} GiB, "
        f"{info['platform']}, Python {info['python']}; load average {info['load_average']} "
        "when the report was written.",
        "",
    ]


def files_section(results: dict, context: dict) -> list[str]:
    """Where the data behind the report is."""
    return [
        "Files: `results.json` (all of the above as data), `figures/`, `genomes/` (evaluated "
        "genomes as JSON: `python -m trainers.evaluate --experiment NAME --policy "
        "genomes/NAME.json --vs-designed`), `runs/<experiment>/` (the trainer's run directories).",
        "",
    ]


SECTIONS = (
    header_section,
    table_section,
    footnote_section,
    fitness_section,
    snapshot_section,
    wall_time_section,
    files_section,
)
