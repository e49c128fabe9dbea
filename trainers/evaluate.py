"""Evaluate a saved policy on an experiment: ``python -m trainers.evaluate``.

    python -m trainers.evaluate --experiment area_coverage_blimp --policy runs/.../best_genome.json
    python -m trainers.evaluate --experiment area_coverage_blimp --policy designed --n-agents 10,20,40
    python -m trainers.evaluate --experiment area_coverage_anki \\
        --policy ../shared/reference/authors_genomes/10_anki_area_coverage.json --vs-designed

``--policy`` is a JSON genome (ours or the authors'; safe: plain numbers), a neat-python genome
pickle (``best_genome.pkl``; pickles run code when loaded, open only your own) or ``designed``.
Episodes use seeds derived from ``--seed`` (the same seeds as the trainer's final evaluation), so
two policies evaluated with the same seed meet the same starts. ``--n-agents`` runs the same local
policy at other swarm sizes. Prints a table (mean ± std with ddof 0, as the paper) beside the
paper's numbers and, with ``--json``, saves it.
"""

from __future__ import annotations

import argparse
import ast
import pickle
import sys
import warnings
from pathlib import Path

from trainers.evaluation import rollout, summary, welch_p
from trainers.experiments import EXPERIMENTS, get_experiment
from trainers.genome_json import NetworkPolicy, load_program, read_json, write_json
from trainers.parallel import evaluation_seeds
from trainers.rl import POLICY_FORMAT, ExportedPolicy


def parse_args(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m trainers.evaluate", description="Evaluate a policy on an experiment."
    )
    parser.add_argument("--experiment", required=True, help=f"one of {sorted(EXPERIMENTS)}")
    parser.add_argument(
        "--policy", required=True, help="genome JSON, PPO policy.json, genome .pkl or 'designed'"
    )
    parser.add_argument("--episodes", type=int, default=60, help="episodes per swarm size")
    parser.add_argument("--n-agents", help="comma-separated swarm sizes (default: the task's)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed")
    parser.add_argument("--vs-designed", action="store_true", help="also run the designed policy")
    parser.add_argument(
        "--env", action="append", default=[], metavar="KEY=VALUE", help="env override, repeatable"
    )
    parser.add_argument("--json", help="write the results to this JSON file")
    return parser.parse_args(argv)


def parse_env_overrides(items) -> dict:
    overrides = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--env expects KEY=VALUE, got {item!r}")
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            value = text  # a bare word such as robot=anki
        overrides[key.strip()] = value
    return overrides


def load_any_policy(source: str, task):
    """(policy, description, recorded results or None) for a genome JSON, a PPO ``policy.json``, a
    genome pickle or 'designed'."""
    if source == "designed":
        return None, "designed", None
    path = Path(source)
    if path.suffix == ".pkl":
        warnings.warn(f"loading pickle {source}: pickles run code; use the JSON", stacklevel=2)
        if not path.is_file():
            raise ValueError(f"policy file {source!r} does not exist")
        from trainers.network import compile_genome

        with open(path, "rb") as f:
            genome = pickle.load(f)

        class _Keys:  # what compile_genome reads of a genome_config
            num_inputs, num_outputs = task.obs_dim, task.act_dim

        return NetworkPolicy(compile_genome(genome, _Keys), task), str(path), None
    if path.suffix != ".json":
        raise ValueError(f"--policy must be a .json or .pkl file or 'designed', got {source!r}")
    data = read_json(path)
    if data.get("format") == POLICY_FORMAT:
        # exported by trainers.rl: a numpy MLP already in the env's action units (no torch needed)
        policy = ExportedPolicy(data)
        if policy.obs_dim != task.obs_dim:
            raise ValueError(
                f"policy {source!r} takes {policy.obs_dim} inputs, the task gives {task.obs_dim}"
            )
        return policy, str(path), None
    return (
        NetworkPolicy(load_program(data), task),
        str(path),
        data.get("recorded_results_60_trials"),
    )


def parse_sizes(text):
    if text is None:
        return [None]
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--n-agents must be comma-separated integers, got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise ValueError(f"--n-agents must list positive swarm sizes, got {text!r}")
    return sizes


def evaluate(
    experiment_name,
    policy_source,
    episodes=60,
    sizes=(None,),
    seed=0,
    vs_designed=False,
    env_kwargs=None,
):
    """Results dict: one row per swarm size, each with the policy's (and designed) summary."""
    experiment = get_experiment(experiment_name)
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    overrides = parse_env_overrides(env_kwargs or [])
    seeds = evaluation_seeds(seed, episodes)
    rows = []
    recorded = None
    for n_agents in sizes:
        kwargs = dict(overrides)
        if n_agents is not None:
            kwargs["n_agents"] = n_agents
        try:
            task = experiment.make_task(**kwargs)
        except TypeError as error:
            raise ValueError(f"bad env argument for {experiment.name}: {error}") from None
        policy, description, recorded = load_any_policy(policy_source, task)
        designed = experiment.designed_policy()
        values = rollout(task, designed if policy is None else policy, seeds)
        row = {"n_agents": task.n_agents, "policy": summary(values), "fitness": values.tolist()}
        if vs_designed and policy is not None:
            baseline = rollout(task, designed, seeds)
            row["designed"] = summary(baseline)
            row["welch_p"] = welch_p(values, baseline)
        rows.append(row)
    return {
        "experiment": experiment.name,
        "policy": description,
        "episodes": episodes,
        "seed": seed,
        "env_kwargs": overrides,
        "rows": rows,
        "paper": {k: {"mean": v[0], "std": v[1]} for k, v in experiment.paper.items()},
        "recorded_in_file": recorded,
    }


def print_table(result) -> None:
    print(
        f"{result['experiment']}: {result['policy']}, {result['episodes']} episodes "
        "(mean ± std, ddof 0)"
    )
    print(f"  {'agents':>6}  {'policy':>16}  {'designed':>16}  {'Welch p':>9}")
    for row in result["rows"]:
        p = row["policy"]
        d = row.get("designed")
        designed = f"{d['mean']:.3f} ± {d['std']:.3f}" if d else "-"
        pval = f"{row['welch_p']:.3g}" if "welch_p" in row else "-"
        print(
            f"  {row['n_agents']:>6}  {p['mean']:>8.3f} ± {p['std']:.3f}  {designed:>16}  {pval:>9}"
        )
    if result["paper"]:
        paper = ", ".join(
            f"{k} {v['mean']:.3f} ± {v['std']:.3f}" for k, v in result["paper"].items()
        )
        print(f"  paper (60 trials, default swarm): {paper}")
    recorded = result.get("recorded_in_file")
    if recorded:
        text = ", ".join(
            f"{k} {v['mean']:.3f} ± {v.get('std_ddof0', v.get('std', float('nan'))):.3f}"
            for k, v in recorded.items()
            if isinstance(v, dict) and "mean" in v
        )
        print(f"  recorded in the file: {text}")


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        result = evaluate(
            args.experiment,
            args.policy,
            args.episodes,
            parse_sizes(args.n_agents),
            args.seed,
            args.vs_designed,
            args.env,
        )
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print_table(result)
    if args.json:
        write_json(result, args.json)
        print(f"saved {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
