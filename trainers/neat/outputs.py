"""What a NEAT run leaves: fitness.csv and its plot, the best genome (pickle, JSON), its evaluation
beside the designed policy, its GIF, and the printed summary; :class:`Run` holds them."""

from __future__ import annotations

import csv
import pickle
from dataclasses import dataclass
from pathlib import Path

import neat
import numpy as np

from trainers.experiments import EXPERIMENTS
from trainers.neat.checkpoints import EvolutionState
from trainers.neat.settings import Settings
from trainers.policies.genome_json import NetworkPolicy, genome_to_json, write_json
from trainers.policies.network import compile_genome
from trainers.rollouts import evaluation_seeds, record_episode, rollout, summary, welch_p

FITNESS_COLUMNS = [
    "generation",
    "best",
    "mean",
    "std",
    "min",
    "species",
    "evaluations",
    "env_steps",
]


@dataclass
class Run:
    """What :func:`evolve` made: the run directory, and the final generation's best genome."""

    run_dir: Path
    settings: Settings  # run.json
    best_genome: neat.DefaultGenome
    policy: NetworkPolicy  # the best genome as a policy for the task
    evaluation: dict  # evaluation.json
    rows: list  # fitness.csv, one dict per generation


def finish_run(settings, run_dir, task, state, designed, train_seconds, gif=True) -> Run:
    """The final generation's best genome: pickled, evaluated, saved as JSON, its fitness plot and
    episode GIF; the summary printed."""
    best = max(state.population.values(), key=lambda g: g.fitness)
    with open(run_dir / "best_genome.pkl", "wb") as f:
        pickle.dump(best, f)
    policy = NetworkPolicy(compile_genome(best, state.config.genome_config), task)
    result = evaluate_best(task, policy, settings, designed)
    write_json(
        genome_record(best, state, settings, task, run_dir, result), run_dir / "best_genome.json"
    )
    write_json(result, run_dir / "evaluation.json")
    designed_mean = result["designed"]["mean"] if "designed" in result else None
    plot_fitness(state.rows, settings, run_dir, designed_mean)
    if gif:
        seed = evaluation_seeds(settings.seed, 1)[0]
        save_gif(task, policy, seed, run_dir / "best_episode.gif")
    print_summary(settings, state.rows, train_seconds)
    print_evaluation(result)
    print(
        f"\nresults in {run_dir}/: fitness.csv, fitness.png, best_genome.json, best_genome.pkl, "
        f"evaluation.json{', best_episode.gif' if gif else ''}, checkpoints/"
    )
    return Run(run_dir, settings, best, policy, result, state.rows)


def evaluate_best(task, policy, settings: Settings, designed=None) -> dict:
    """evaluation.json: the policy (and ``designed``, on the same episodes) over the evaluation
    episodes, beside the paper's numbers for a registered experiment."""
    experiment = EXPERIMENTS.get(settings.experiment)
    seeds = evaluation_seeds(settings.seed, settings.eval_episodes)
    evolved = rollout(task, policy, seeds)
    baseline = None if designed is None else rollout(task, designed, seeds)
    result = {
        "experiment": settings.experiment,
        "env_kwargs": settings.env_kwargs,
        "episodes": len(seeds),
        "evolved": summary(evolved),
    }
    if baseline is not None:
        result.update(designed=summary(baseline), welch_p=welch_p(evolved, baseline))
    result["paper"] = {} if experiment is None else experiment.paper_summaries()
    result["evolved_fitness"] = evolved.tolist()
    if baseline is not None:
        result["designed_fitness"] = baseline.tolist()
    return result


def genome_record(best, state: EvolutionState, settings: Settings, task, run_dir, result) -> dict:
    """best_genome.json: the genome (the authors' schema) with where it comes from and how it
    fared."""
    experiment = EXPERIMENTS.get(settings.experiment)
    population = [g.fitness for g in state.population.values()]
    recorded = {"evolved": _stats(result["evolved"])}
    if "designed" in result:
        recorded["designed_policy"] = _stats(result["designed"])
    return genome_to_json(
        best,
        state.config.genome_config,
        source={
            "repo": "swarm-envs",
            "path": str(run_dir),
            "generation": state.rows[-1]["generation"],
        },
        task=_description(task) if experiment is None else experiment.description,
        experiment=settings.experiment,
        env_kwargs=settings.env_kwargs,
        species_id=state.species.get_species_id(best.key),
        selection="genome with the highest fitness in the final generation (first on ties)",
        population_size=len(population),
        population_mean_fitness=float(np.mean(population)),
        population_std_fitness=float(np.std(population)),
        output_meaning=[f"command {i} = 2*o{i} - 1 (scaled)" for i in range(task.act_dim)],
        history=[
            {
                "generation": r["generation"],
                "best_fitness": r["best"],
                "mean_fitness": r["mean"],
                "std_fitness": r["std"],
                "population_size": len(population),
            }
            for r in state.rows
        ],
        recorded_results_60_trials=recorded,
    )


def _stats(summary_: dict) -> dict:
    return {k: summary_[k] for k in ("n", "mean", "std", "min", "max")}


def _description(task) -> str:
    """A task's one-line description: its class docstring's first line, or its name."""
    doc = (type(task).__doc__ or "").strip()
    return doc.splitlines()[0] if doc else task.name


def write_fitness_csv(rows, run_dir: Path) -> None:
    with open(run_dir / "fitness.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FITNESS_COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def plot_fitness(rows, settings, run_dir: Path, designed_mean=None) -> Path:
    """Population fitness across generations (min-max, mean ± std, best), like the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gen = np.array([r["generation"] for r in rows])
    best, mean, std, low = (np.array([r[k] for r in rows]) for k in ("best", "mean", "std", "min"))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.fill_between(gen, low, best, color="C0", alpha=0.12, label="population min-max")
    ax.fill_between(
        gen, mean - std, mean + std, color="C0", alpha=0.3, label="population mean ± std"
    )
    ax.plot(gen, mean, color="C0", label="population mean")
    ax.plot(gen, best, color="C1", label="best genome")
    if designed_mean is not None:
        ax.axhline(designed_mean, color="grey", ls="--", label="designed policy (evaluation)")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_title(f"{settings.experiment}: population {settings.pop_size}")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path = run_dir / "fitness.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def save_gif(task, policy, seed: int, path: Path, every: int = 5) -> None:
    """The policy's episode in one world, every ``every``-th control step."""
    import imageio.v2 as imageio

    frames, _ = record_episode(task, policy, seed, every=every, max_size=(480, 480))
    imageio.mimsave(path, frames, duration=every * task.control_dt, loop=0)


def print_summary(settings: Settings, rows: list, train_seconds: float) -> None:
    first, last = rows[0], rows[-1]
    print(
        f"\n{settings.experiment}: generations 0..{last['generation']}, "
        f"{last['evaluations']} episodes, {last['env_steps']} env steps in {train_seconds:.1f} s"
    )
    print(
        f"  best fitness {first['best']:.3f} (gen 0) -> {last['best']:.3f} (gen {last['generation']}); "
        f"mean {first['mean']:.3f} -> {last['mean']:.3f}"
    )


def print_evaluation(result) -> None:
    print(f"\nEvaluation over {result['episodes']} episodes (mean ± std, ddof 0):")
    print(f"  {'policy':<16}{'ours':>20}{'paper':>20}")
    for name in ("evolved", "designed"):
        ours = result.get(name)
        if ours is None:
            continue
        paper = result["paper"].get(name)
        paper_text = f"{paper['mean']:.3f} ± {paper['std']:.3f}" if paper else "-"
        print(f"  {name:<16}{ours['mean']:>11.3f} ± {ours['std']:.3f}{paper_text:>20}")
    if "welch_p" in result:
        print(f"  Welch's t-test p = {result['welch_p']:.3g}")
