"""The across-seed report of ``python -m trainers.reproduce --seeds 0,1,2``.

Each (experiment, seed) run is collected as in a single-seed report (:func:`trainers.reproduce.report.collect`;
absent run directories keep their rows from an earlier ``results.json`` of the same budget,
single- or multi-seed, :func:`trainers.reproduce.report.kept_seed_results`). ``REPORT.md`` then shows, for
every row of Table I, each seed's score, the mean, std and range of the per-seed means, where the
paper's value falls against that spread, in how many seeds each of the paper's orderings holds,
and the fitness curves of all seeds on one figure per experiment (from ``curves/``, which keeps
every run's ``fitness.csv``). Each section is its own function (:data:`SECTIONS`).
"""

from __future__ import annotations

import json
import math
import statistics
import time
from pathlib import Path

from trainers.experiments import get_experiment
from trainers.machine import machine
from trainers.policies.genome_json import write_json
from trainers.policies.load import ROOT
from trainers.reproduce.report import (
    GT_MAB_NOTE,
    _p,
    collect,
    kept_seed_results,
    pm,
    read_rows,
    sensing_comparison,
    settings_lines,
    wall_time_section,
)
from trainers.rollouts import spread, welch_p, welch_p_from_summaries

SIGNIFICANCE = 0.05
# The paper's orderings: (what the paper says, (experiment, policy) higher, (experiment, policy)
# lower). GT-MAB's is checked for its generation-30 genome (the paper's Table I row) and its final
# one; Wall Climb's designed policy scores higher with neighbour-count sensing than with distance.
ORDERINGS = (
    ("GT-MAB Area Coverage: designed > evolved (gen 30)", ("area_coverage_blimp", "designed"),
     ("area_coverage_blimp", "evolved_gen30")),
    ("GT-MAB Area Coverage: designed > evolved (final)", ("area_coverage_blimp", "designed"),
     ("area_coverage_blimp", "evolved")),
    ("Anki Area Coverage: evolved > designed", ("area_coverage_anki", "evolved"),
     ("area_coverage_anki", "designed")),
    ("Wall Climb (distance sensing): evolved > designed", ("wall_climb_distance", "evolved"),
     ("wall_climb_distance", "designed")),
    ("Wall Climb (neighbour sensing): evolved > designed", ("wall_climb_count", "evolved"),
     ("wall_climb_count", "designed")),
    ("Surround Target: designed > evolved", ("surround_target", "designed"),
     ("surround_target", "evolved")),
    ("Wall Climb, designed policy: neighbour sensing > distance sensing",
     ("wall_climb_count", "designed"), ("wall_climb_distance", "designed")),
)  # fmt: skip


# Table I's rows of the evolution strategies: a fixed MLP searched whole with NEAT's budget, from
# the archives of the paper-budget compare study (``trainers.compare EXP --steps 9180000``), which
# tests each seed on the same 60 episodes as the seed's Table I row
ES_METHODS = {"cmaes": "CMA-ES", "pgpe": "PGPE", "openai-es": "OpenAI-ES"}
PAPER_BUDGET_STUDY = ROOT / "results" / "compare" / "paper_budget"


def build_seeds_report(plans: list, seeds: list[int], command: str) -> dict:
    """REPORT.md and results.json of several seeds; as :func:`trainers.reproduce.report.build_report`."""
    first = plans[0]
    out, budget = first.out, first.budget
    kept = kept_seed_results(out, budget)
    by_seed = {seed: {} for seed in seeds}
    labels = {}
    for plan in plans:
        labels[plan.name] = plan.label
        by_seed[plan.seed][plan.name] = collect(plan) or kept.get(plan.seed, {}).get(plan.name)
    across = {name: across_seeds(name, by_seed) for name in labels}
    if budget == "paper":
        for name in labels:
            across[name] += es_rows(name, seeds)
    orderings = ordering_counts(by_seed) + es_orderings(by_seed, labels, budget)
    curves = {name: curve_figure(out, name, labels[name], by_seed) for name in labels}
    context = {
        "budget": budget,
        "about": first.about,
        "labels": labels,
        "command": command,
        "seeds": seeds,
        "by_seed": by_seed,
        "across": across,
        "orderings": orderings,
        "curves": curves,
    }
    lines = [line for section in SECTIONS for line in section(context)]
    report = out / "REPORT.md"
    report.write_text("\n".join(lines))
    data = {
        "budget": budget,
        "seeds": seeds,
        "command": command,
        "machine": machine(),
        "per_seed": {
            str(seed): {"experiments": results, "sensing_comparison": sensing_comparison(results)}
            for seed, results in by_seed.items()
        },
        "across_seeds": across,
        "orderings": orderings,
        "curve_figures": curves,
    }
    write_json(data, out / "results.json")
    return {"report": report, "results": by_seed[seeds[0]], "by_seed": by_seed}


# ---------------------------------------------------------------------------------------- numbers
def policy_entry(result, policy: str):
    """The policy's Table I entry of one seed's result (None if not run or not evaluated)."""
    if result is None:
        return None
    return next((p for p in result["policies"] if p["policy"] == policy), None)


def paper_position(paper, stats) -> dict | None:
    """Where the paper's mean falls against the seeds: inside/below/above their range, and how
    many across-seed stds from their mean."""
    if not paper or not stats:
        return None
    value = paper["mean"]
    where = "inside" if stats["min"] <= value <= stats["max"] else "below"
    if value > stats["max"]:
        where = "above"
    std = stats["std"]
    away = (value - stats["mean"]) / std if std else None
    return {"where": where, "stds_from_mean": away}


def across_seeds(name: str, by_seed: dict) -> list[dict]:
    """Every Table I row of the experiment: each seed's score and their spread."""
    results = [r[name] for r in by_seed.values() if r.get(name) is not None]
    paper = get_experiment(name).paper_summaries()
    if results:
        rows = [(p["policy"], p["generation"]) for p in results[0]["policies"]]
    else:
        rows = [(policy, None) for policy in paper]
    table = []
    for policy, generation in rows:
        per_seed = {
            str(seed): (entry["ours"] if entry else None)
            for seed, r in by_seed.items()
            for entry in [policy_entry(r.get(name), policy)]
        }
        stats = spread([s["mean"] for s in per_seed.values() if s])
        table.append(
            {
                "policy": policy,
                "generation": generation,
                "per_seed": per_seed,
                "across_seeds": stats,
                "paper": paper.get(policy),
                "paper_position": paper_position(paper.get(policy), stats),
            }
        )
    return table


def es_evaluation(name: str, method: str, seed) -> dict | None:
    """One seed's evaluation.json of an evolution strategy's paper-budget run (None if not run)."""
    path = PAPER_BUDGET_STUDY / name / "runs" / method / f"seed-{seed}" / "evaluation.json"
    return json.loads(path.read_text()) if path.is_file() else None


def es_rows(name: str, seeds: list[int]) -> list[dict]:
    """The Table I rows of the evolution strategies that ran on this experiment at the paper's
    budget: each seed's 60-episode test and their spread (the paper has no such row)."""
    rows = []
    for method in ES_METHODS:
        per_seed = {}
        for seed in seeds:
            evaluation = es_evaluation(name, method, seed)
            per_seed[str(seed)] = evaluation["evolved"] if evaluation else None
        if any(per_seed.values()):
            stats = spread([s["mean"] for s in per_seed.values() if s])
            rows.append(
                {"policy": method, "generation": None, "per_seed": per_seed,
                 "across_seeds": stats, "paper": None, "paper_position": None}
            )  # fmt: skip
    return rows


def es_orderings(by_seed: dict, labels: dict, budget: str) -> list[dict]:
    """Per experiment and evolution strategy that ran: designed > the strategy's MLP, per seed
    (our designed policy's episodes against the strategy's, Welch's p); no paper value."""
    rows = []
    for name, label in labels.items() if budget == "paper" else ():
        for method, algo in ES_METHODS.items():
            per_seed = {}
            for seed, results in by_seed.items():
                designed = policy_entry(results.get(name), "designed")
                evaluation = es_evaluation(name, method, seed)
                per_seed[str(seed)] = (
                    None if designed is None or evaluation is None
                    else _ordering_cell(designed, evaluation["evolved"], evaluation["evolved_fitness"])
                )  # fmt: skip
            run = [s for s in per_seed.values() if s]
            if run:
                rows.append(
                    {"ordering": f"{label}: designed > {algo} MLP", "higher": [name, "designed"],
                     "lower": [name, method], "paper": None, "per_seed": per_seed,
                     "seeds_run": len(run), "holds_in": sum(s["holds"] for s in run),
                     "significant_in": sum(s["significant"] for s in run)}
                )  # fmt: skip
    return rows


def _ordering_cell(higher: dict, lower: dict, lower_fitness: list[float]) -> dict:
    """One seed's cell of an ordering: the higher policy's entry against the lower's summary and
    episodes; both means, does it hold, Welch's p, significant."""
    p = welch_p(higher["fitness"], lower_fitness)
    holds = higher["ours"]["mean"] > lower["mean"]
    return {
        "higher": higher["ours"]["mean"],
        "lower": lower["mean"],
        "holds": holds,
        "welch_p": p,
        "significant": bool(holds and math.isfinite(p) and p < SIGNIFICANCE),
    }


def ordering_counts(by_seed: dict) -> list[dict]:
    """Each of the paper's orderings: does it hold (our means), and significantly, per seed."""
    rows = []
    for what, (high_exp, high), (low_exp, low) in ORDERINGS:
        paper_high = get_experiment(high_exp).paper_summaries()[high]
        paper_low = get_experiment(low_exp).paper_summaries()[low]
        per_seed = {}
        for seed, results in by_seed.items():
            a = policy_entry(results.get(high_exp), high)
            b = policy_entry(results.get(low_exp), low)
            if a is None or b is None:
                per_seed[str(seed)] = None
                continue
            per_seed[str(seed)] = _ordering_cell(a, b["ours"], b["fitness"])
        run = [s for s in per_seed.values() if s]
        rows.append(
            {
                "ordering": what,
                "higher": [high_exp, high],
                "lower": [low_exp, low],
                "paper": {
                    "higher": paper_high["mean"],
                    "lower": paper_low["mean"],
                    "welch_p": welch_p_from_summaries(
                        {**paper_high, "n": 60}, {**paper_low, "n": 60}
                    ),
                },
                "per_seed": per_seed,
                "seeds_run": len(run),
                "holds_in": sum(s["holds"] for s in run),
                "significant_in": sum(s["significant"] for s in run),
            }
        )
    return rows


def curve_figure(out: Path, name: str, label: str, by_seed: dict) -> dict:
    """figures/<name>_fitness_seeds.png: best-of-generation and population mean of every seed
    (from curves/), their across-seed mean and a ±1 std band; {"figure", "seeds", "missing"}."""
    from matplotlib.figure import Figure

    curves, missing = {}, []
    for seed, results in by_seed.items():
        if results.get(name) is None:
            continue
        path = out / "curves" / f"{name}-seed{seed}.csv"
        if path.is_file():
            curves[seed] = read_rows(path)
        else:
            missing.append(seed)
    if not curves:
        return {"figure": None, "seeds": [], "missing": missing}
    fig = Figure(figsize=(6.4, 3.6), dpi=80)
    ax = fig.subplots()
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for index, (seed, rows) in enumerate(curves.items()):
        colour = colours[index % len(colours)]
        gens = [r["generation"] for r in rows]
        ax.plot(gens, [r["best"] for r in rows], color=colour, lw=1, label=f"seed {seed} best")
        ax.plot(gens, [r["mean"] for r in rows], color=colour, lw=1, ls="--", alpha=0.7)
    length = min(len(rows) for rows in curves.values())
    if len(curves) > 1:
        gens = [r["generation"] for r in next(iter(curves.values()))[:length]]
        for key, style in (("best", "-"), ("mean", "--")):
            values = [[rows[i][key] for rows in curves.values()] for i in range(length)]
            centre = [statistics.fmean(v) for v in values]
            std = [statistics.stdev(v) for v in values]
            ax.plot(gens, centre, color="black", lw=2, ls=style, label=f"across-seed {key}")
            ax.fill_between(
                gens,
                [c - s for c, s in zip(centre, std, strict=True)],
                [c + s for c, s in zip(centre, std, strict=True)],
                color="grey",
                alpha=0.25,
                lw=0,
            )
    ax.set_xlabel("generation")
    ax.set_ylabel("training fitness")
    ax.set_title(f"{label}: best (solid), population mean (dashed); band ±1 std", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = out / "figures" / f"{name}_fitness_seeds.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    return {
        "figure": f"figures/{name}_fitness_seeds.png",
        "seeds": list(curves),
        "missing": missing,
    }


# ---------------------------------------------------------------------------------------- REPORT.md
def _number(value, digits=3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _behaviour(policy: str, generation) -> str:
    if policy == "designed":
        return "designed"
    if policy in ES_METHODS:
        return f"{ES_METHODS[policy]} MLP (trainers.es)"
    return f"evolved, gen {generation}" + (" (final)" if policy == "evolved" else "")


def _position(position) -> str:
    if not position:
        return "-"
    text = f"{position['where']} the range"
    if position["stds_from_mean"] is not None:
        text += f", {position['stds_from_mean']:+.1f} sd"
    return text


def _seeds_table(title: str, intro: list[str], left, seeds, right) -> list[str]:
    """A section's title, its intro and the head of its table: ``left``, a column per seed,
    ``right``."""
    columns = [*left, *(f"Seed {s}" for s in seeds), *right]
    return [
        f"## {title}",
        "",
        *intro,
        "| " + " | ".join(columns) + " |",
        "|---" * len(columns) + "|",
    ]


def header_section(context: dict) -> list[str]:
    """Title, command, budget, seeds and the resolved settings; how to read the numbers."""
    seeds = ", ".join(str(s) for s in context["seeds"])
    lines = [
        "# Table I of the paper, reproduced across seeds",
        "",
        f"Made by `{context['command']}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        f"Budget `{context['budget']}`: {context['about']}. Run seeds: {seeds} (each experiment "
        "trained once per seed; each seed's evaluation episodes follow from its seed).",
    ]
    finished = [r for results in context["by_seed"].values() for r in results.values() if r]
    lines += settings_lines(finished, context["budget"], run_seed=False)
    return [
        *lines,
        "",
        "Each seed's score: mean ± std (ddof 0, as the paper) of its evaluation episodes. Across "
        "seeds: the mean and the std (ddof 1, a sample of seeds) of the per-seed means, and their "
        "range. *Paper vs seeds*: whether the paper's mean lies inside, below or above that range, "
        "and how many across-seed stds it is from the seeds' mean (with few seeds the std is "
        "itself rough).",
        "",
    ]


def table_section(context: dict) -> list[str]:
    """Table I: each seed's score, the spread across seeds and the paper's value against it."""
    seeds = context["seeds"]
    right = ("Mean of seeds", "Std across seeds", "Range", "Paper", "Paper vs seeds")
    lines = _seeds_table("Table I across seeds", [], ("Experiment", "Behaviour"), seeds, right)
    for name, label in context["labels"].items():
        for row in context["across"][name]:
            cells = [
                pm(row["per_seed"][str(s)]) if row["per_seed"][str(s)] else "not run" for s in seeds
            ]
            stats = row["across_seeds"] or {}
            span = f"{stats['min']:.3f} .. {stats['max']:.3f}" if stats else "-"
            lines.append(
                f"| {label} | {_behaviour(row['policy'], row['generation'])} | "
                + " | ".join(cells)
                + f" | {_number(stats.get('mean'))} | {_number(stats.get('std'))} | {span} "
                f"| {pm(row['paper'])} | {_position(row['paper_position'])} |"
            )
    if any(row["policy"] in ES_METHODS for rows in context["across"].values() for row in rows):
        lines += ["", ES_NOTE]
    return [*lines, "", GT_MAB_NOTE, ""]


ES_NOTE = (
    "The *MLP (trainers.es)* rows are not in the paper: one tanh layer shared by every agent, its "
    "weights searched whole by the named evolution strategy with its tuned setting, for the same "
    "9.18M environment steps as NEAT (`python -m trainers.compare EXPERIMENT --steps 9180000`, the "
    "archives of `results/compare/paper_budget/`), tested on each seed's 60 evaluation episodes. "
    "They were trained on another CPU than this table's NEAT runs (each archive names it), where a "
    "NEAT run of the same seed is a new draw; that study compares the two on one machine."
)


def orderings_section(context: dict) -> list[str]:
    """In how many seeds each of the paper's orderings holds (our means), and significantly."""
    seeds = context["seeds"]
    intro = [
        "An ordering holds in a seed when our mean of the higher policy exceeds the lower one's; "
        f"*significant*: it holds and Welch's p < {SIGNIFICANCE}. Cells: higher − lower (p).",
        "",
    ]
    left, right = ("Ordering", "Paper (p)"), ("Holds in", "Significant in")
    lines = _seeds_table("The paper's orderings across seeds", intro, left, seeds, right)
    for row in context["orderings"]:
        paper = row["paper"]
        cells = []
        for seed in seeds:
            cell = row["per_seed"][str(seed)]
            cells.append(
                "not run"
                if cell is None
                else f"{cell['higher'] - cell['lower']:+.3f} ({_p(cell['welch_p'])})"
                + ("" if cell["holds"] else " reversed")
            )
        paper_cell = (
            "-" if paper is None
            else f"{paper['higher'] - paper['lower']:+.3f} ({_p(paper['welch_p'])})"
        )  # fmt: skip
        lines.append(
            f"| {row['ordering']} | {paper_cell} | "
            + " | ".join(cells)
            + f" | {row['holds_in']} of {row['seeds_run']} | {row['significant_in']} of "
            f"{row['seeds_run']} |"
        )
    return [*lines, ""]


def footnote_section(context: dict) -> list[str]:
    """The paper's footnote, per seed: Wall Climb with distance against neighbour-count sensing."""
    lines = [
        "## Distance vs neighbour sensing (the paper's footnote)",
        "",
        "Wall Climb fitness with distance k-tants against neighbour-count k-tants, Welch's t-test, "
        "per seed (the footnote tests the evolved genomes; the designed policy's is added because "
        "the text discusses it).",
        "",
        "| Seed | Policy | Distance | Count | p |",
        "|---|---|---|---|---|",
    ]
    paper_rows = []
    for seed, results in context["by_seed"].items():
        for c in sensing_comparison(results):
            lines.append(
                f"| {seed} | {c['policy']} | {pm(c['distance'])} | {pm(c['count'])} "
                f"| {_p(c['welch_p'])} |"
            )
            paper_rows.append(c)
    if not paper_rows:
        return [*lines[:2], "Not available: both Wall Climb experiments must have run.", ""]
    for policy in ("evolved", "designed"):
        c = next(c for c in paper_rows if c["policy"] == policy)
        lines.append(
            f"| paper | {policy} | {pm(c['paper_distance'])} | {pm(c['paper_count'])} "
            f"| {_p(c['paper_p'])} |"
        )
    return [*lines, ""]


def fitness_section(context: dict) -> list[str]:
    """One figure per experiment: every seed's training curves, their mean and band."""
    lines = ["## Fitness across generations", ""]
    for name, label in context["labels"].items():
        curve = context["curves"][name]
        finals = [
            f"seed {seed} {r[name]['history']['last']['best']:.3f}"
            for seed, r in context["by_seed"].items()
            if r.get(name)
        ]
        if not finals:
            continue
        lines += [
            f"### {label}",
            "",
            "Best genome of the final generation: " + ", ".join(finals) + ".",
        ]
        if curve["missing"]:
            lines.append(
                "No curve for seed(s) "
                + ", ".join(str(s) for s in curve["missing"])
                + " (kept rows without `curves/` files)."
            )
        lines.append("")
        if curve["figure"]:
            lines += [f"![{name} fitness across seeds]({curve['figure']})", ""]
    return lines


def snapshot_section(context: dict) -> list[str]:
    """First and last frames of one episode, of each experiment's first seed that ran."""
    lines = [
        "## Behaviour snapshots",
        "",
        "First and last frame of one episode (the first evaluation start) of the evolved genome "
        "(final generation) and of the designed policy, for the first seed that ran; the other "
        "seeds' are in `figures/`.",
        "",
    ]
    for name, label in context["labels"].items():
        seed, result = next(
            ((s, r[name]) for s, r in context["by_seed"].items() if r.get(name)), (None, None)
        )
        if result is None:
            continue
        shot = result["snapshot_fitness"]
        lines += [
            f"### {label} (seed {seed})",
            "",
            f"Episode fitness: evolved {shot['evolved']:.3f}, designed {shot['designed']:.3f}.",
            "",
            f"![{name} snapshots]({result['figures']['snapshots']})",
            "",
        ]
    return lines


def wall_times_section(context: dict) -> list[str]:
    """Wall time of every (experiment, seed) run's trainer calls, and the machine."""
    rows = {
        f"{name}-seed{seed}": {**result, "label": f"{result['label']}, seed {seed}"}
        for seed, results in context["by_seed"].items()
        for name, result in results.items()
        if result
    }
    return wall_time_section(rows, context)


def files_section(context: dict) -> list[str]:
    """Where the data behind the report is."""
    return [
        "Files: `results.json` (all of the above as data: `per_seed`, `across_seeds`, "
        "`orderings`), `curves/<experiment>-seed<S>.csv` (each run's training curve), `figures/`, "
        "`genomes/<experiment>-seed<S>.json` (evaluated genomes: `python -m trainers.evaluate "
        "--experiment NAME --policy genomes/NAME-seedS.json --vs-designed`), "
        "`runs/seed-<S>/<experiment>/` (the trainer's run directories).",
        "",
    ]


SECTIONS = (
    header_section,
    table_section,
    orderings_section,
    footnote_section,
    fitness_section,
    snapshot_section,
    wall_times_section,
    files_section,
)
