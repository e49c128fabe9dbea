"""Parameter-shared PPO (stable-baselines3) on the swarm tasks: ``python -m trainers.rl``.

``train`` (the run, from one typed :class:`Args`) lives in :mod:`trainers.rl.trainer`, the learning
curve's SB3 callback in :mod:`trainers.rl.curve_callback`; the exported ``policy.json`` format is
:mod:`trainers.policies.mlp_json` (loading it needs neither torch nor SB3).
"""

from trainers.rl.trainer import (
    Args,
    check_args,
    export_policy,
    main,
    make_ppo,
    make_venv,
    parse_args,
    run_dir,
    train,
)

__all__ = [
    "Args",
    "check_args",
    "export_policy",
    "main",
    "make_ppo",
    "make_venv",
    "parse_args",
    "run_dir",
    "train",
]
