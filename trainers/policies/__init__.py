"""Every saved-policy format and its loader; loading needs neither torch nor neat-python.

* :mod:`trainers.policies.network`: a NEAT genome compiled into a batched numpy program;
* :mod:`trainers.policies.genome_json`: the genome JSON schema (``best_genome.json``);
* :mod:`trainers.policies.mlp_json`: an exported MLP (``policy.json``, the PPO trainers');
* :mod:`trainers.policies.load`: :func:`load_any_policy`, any of them (or ``designed``) by path.
"""

from trainers.policies.genome_json import NetworkPolicy, load_policy
from trainers.policies.load import load_any_policy
from trainers.policies.mlp_json import ExportedPolicy

__all__ = ["ExportedPolicy", "NetworkPolicy", "load_any_policy", "load_policy"]
