"""What a NEAT run leaves: fitness.csv and its plot, the best genome (pickle, JSON), its evaluation
beside the designed policy, its GIF, and the printed summary; :class:`Run` holds them."""

from __future__ import annotations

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
from trainers.rollouts import evaluation_seeds
from trainers.search_outputs import (
    evaluate_against_designed,
    plot_fitness,
    print_evaluation,
    print_summary,
    save_gif,
    task_description,
    write_rows_csv,
)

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
    seeds = evaluation_seeds(settings.seed, settings.eval_episodes)
    result = evaluate_against_designed(
        task, policy, settings.experiment, settings.env_kwargs, seeds, designed
    )
    write_json(
        genome_record(best, state, settings, task, run_dir, result), run_dir / "best_genome.json"
    )
    write_json(result, run_dir / "evaluation.json")
    designed_mean = result["designed"]["mean"] if "designed" in result else None
    title = f"{settings.experiment}: population {settings.pop_size}"
    plot_fitness(state.rows, title, run_dir / "fitness.png", designed_mean)
    if gif:
        seed = evaluation_seeds(settings.seed, 1)[0]
        save_gif(task, policy, seed, run_dir / "best_episode.gif")
    print_summary(settings.experiment, state.rows, train_seconds)
    print_evaluation(result)
    print(
        f"\nresults in {run_dir}/: fitness.csv, fitness.png, best_genome.json, best_genome.pkl, "
        f"evaluation.json{', best_episode.gif' if gif else ''}, checkpoints/"
    )
    return Run(run_dir, settings, best, policy, result, state.rows)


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
        task=task_description(task) if experiment is None else experiment.description,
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


def write_fitness_csv(rows, run_dir: Path) -> None:
    write_rows_csv(rows, run_dir / "fitness.csv", FITNESS_COLUMNS)
