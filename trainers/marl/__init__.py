"""Multi-agent PPO on the TorchRL env: ``python -m trainers.marl --algo mappo|ippo``.

The run (one typed :class:`Args`, ``train``) lives in :mod:`trainers.marl.trainer`; it shares the
PPO setting checks (:mod:`trainers.ppo_settings`), the learning-curve file (:mod:`trainers.curves`)
and the ``policy.json`` format (:mod:`trainers.policies.mlp_json`) with ``trainers.rl``, and
imports nothing from it.
"""

from trainers.marl.trainer import ALGOS, Args, check_args, main, parse_args, run_dir, train

__all__ = ["ALGOS", "Args", "check_args", "main", "parse_args", "run_dir", "train"]
