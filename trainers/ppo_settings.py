"""The PPO settings ``trainers.rl`` and ``trainers.marl`` share: their limits and checks."""

from __future__ import annotations

from trainers import cli
from trainers.cli import UsageError
from trainers.experiments import get_experiment

# upper bounds of the sizes a run may ask for (memory and sanity, far above any useful value)
LIMITS = {
    "steps": 10**12,
    "n_worlds": 4096,
    "rollout_steps": 10**6,
    "epochs": 10_000,
    "minibatch": 10**8,
    "hidden": 4096,
    "threads": 1024,
    "curve_episodes": 10**5,
    "test_episodes": 10**6,
    "eval_every": 10**12,
    "max_cycles": 10**7,
}


# sizes that may be 0; every other size in LIMITS must be at least 1
MAY_BE_ZERO = ("norm_steps", "curve_episodes", "test_episodes", "eval_every")


def check_ppo_args(args, limits: dict = LIMITS) -> None:
    """The checks ``trainers.rl`` and ``trainers.marl`` share: the experiment, every size in
    ``limits`` (an integer from 1, or 0 for :data:`MAY_BE_ZERO`, up to its limit; None passes:
    an unset flag), the seed, the reward mode and the PPO coefficients. UsageError names the
    setting."""
    get_experiment(args.experiment)
    for name, limit in limits.items():
        cli.check_int(name, getattr(args, name), 0 if name in MAY_BE_ZERO else 1, limit)
    cli.check_int("seed", args.seed, 0)
    if args.reward not in ("dense", "sparse"):
        raise UsageError(f"reward must be 'dense' or 'sparse', got {args.reward!r}")
    cli.check_float("learning_rate", args.learning_rate, above=0.0)
    cli.check_float("gamma", args.gamma, above=0.0, maximum=1.0)
    cli.check_float("gae_lambda", args.gae_lambda, minimum=0.0, maximum=1.0)
    cli.check_float("clip_range", args.clip_range, above=0.0)
    cli.check_float("ent_coef", args.ent_coef, minimum=0.0)
    cli.check_float("log_std_init", args.log_std_init, minimum=-20.0, maximum=2.0)
