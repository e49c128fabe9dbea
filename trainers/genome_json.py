"""Genomes as library-agnostic JSON (the schema of ``shared/reference/authors_genomes/``).

The JSON is plain numbers: loading it runs no code, unlike a neat-python pickle. :func:`load_policy`
turns such a file into a policy (``(M, obs_dim) -> (M, act_dim)`` in the task's action units)
without importing neat-python, so the RL trainer and ``trainers.evaluate`` can use it anywhere.

Fields written (as the authors' files, plus ``experiment``/``env_kwargs``/``evaluation_semantics``):
``source``, ``task``, ``experiment``, ``env_kwargs``, ``genome_key``, ``species_id``,
``stored_fitness``, ``population_size``, ``population_mean_fitness``, ``population_std_fitness``,
``neat_python_version``, ``evaluation_semantics``, ``num_inputs``, ``num_outputs``, ``input_keys``,
``output_keys``, ``output_meaning``, ``activation_note``, ``evaluation_note``, ``nodes``,
``connections``, ``history``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from trainers.network import SEMANTICS, BatchProgram, GenomeGraph, compile_graph

EVALUATION_NOTES = {
    "neat-python-2": (
        "neat-python 2 FeedForwardNetwork: input key -(i+1) holds input i; only enabled connections "
        "are used; a node's value is activation(bias + response * aggregation(weight * value(in))); "
        "nodes are evaluated in layers; a node that feeds an output but has no enabled incoming "
        "connection is evaluated as activation(bias + response * aggregation([])) (bias neuron)."
    ),
    "neat-python-0.92": (
        "neat-python 0.92 FeedForwardNetwork: as 2.x, except that a node with no enabled incoming "
        "connection is never evaluated (nor anything that depends on it); such an output reads 0.0."
    ),
}
ACTIVATION_NOTE = (
    "neat-python sigmoid = 1/(1+exp(-clamp(5*z,-60,60))); outputs o in [0, 1] are mapped to commands "
    "as 2*o-1, then scaled to the action box (task.unit_to_action)"
)


def semantics_of(data: dict) -> str:
    """Which neat-python evaluation rules a JSON genome follows (0.x files: the authors')."""
    if "evaluation_semantics" in data:
        semantics = data["evaluation_semantics"]
        if semantics not in SEMANTICS:
            raise ValueError(f"evaluation_semantics must be one of {SEMANTICS}, got {semantics!r}")
        return semantics
    version = str(data.get("neat_python_version", "2"))
    return "neat-python-0.92" if version.startswith("0.") else "neat-python-2"


def graph_from_json(data: dict) -> GenomeGraph:
    """The :class:`GenomeGraph` of a JSON genome (dict), with clear errors for malformed files."""
    try:
        num_inputs, num_outputs = int(data["num_inputs"]), int(data["num_outputs"])
        nodes = {
            int(n["key"]): (
                float(n["bias"]),
                float(n.get("response", 1.0)),
                str(n.get("activation", "sigmoid")),
                str(n.get("aggregation", "sum")),
            )
            for n in data["nodes"]
        }
        connections = [
            (int(c["in"]), int(c["out"]), float(c["weight"]), bool(c["enabled"]))
            for c in data["connections"]
        ]
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(
            f"not a genome JSON (needs num_inputs, num_outputs, nodes, connections): {error!r}"
        ) from None
    if data.get("input_keys", [-i - 1 for i in range(num_inputs)]) != [
        -i - 1 for i in range(num_inputs)
    ]:
        raise ValueError("input_keys must be -1, -2, ... (input i is key -(i+1))")
    return GenomeGraph(num_inputs, num_outputs, nodes, connections)


def read_json(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy file {str(path)!r} does not exist")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"policy file {str(path)!r} is not valid JSON: {error}") from None


def load_program(source):
    """A compiled network (outputs in [0, 1]) from a JSON path or an already-parsed dict."""
    data = source if isinstance(source, dict) else read_json(source)
    return compile_graph(graph_from_json(data), semantics_of(data))


class NetworkPolicy:
    """A shared policy: every agent runs the same network; outputs o -> unit_to_action(2 o - 1)."""

    def __init__(self, program, task):
        if program.num_inputs != task.obs_dim or program.num_outputs != task.act_dim:
            raise ValueError(
                f"the genome has {program.num_inputs} inputs and {program.num_outputs} outputs, "
                f"but the task observes {task.obs_dim} values and takes {task.act_dim} actions"
            )
        self.program = program
        self.batch = BatchProgram([program])
        self.task = task

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        outputs = self.batch(np.asarray(obs, dtype=np.float64)[None])[0]
        return self.task.unit_to_action(2.0 * outputs - 1.0)


def load_policy(source, task) -> NetworkPolicy:
    """A JSON genome (path or dict) as a policy on ``task`` (no neat-python needed)."""
    return NetworkPolicy(load_program(source), task)


def _clean(value):
    # plain JSON numbers (numpy floats and NaN would not round-trip)
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def genome_to_json(genome, genome_config, **metadata) -> dict:
    """A neat-python genome as a JSON-ready dict; ``metadata`` adds fields (source, task, ...)."""
    import neat  # only exporting needs neat-python

    num_inputs, num_outputs = genome_config.num_inputs, genome_config.num_outputs
    data = {
        "genome_key": int(genome.key),
        "stored_fitness": genome.fitness,
        **metadata,
        "neat_python_version": getattr(neat, "__version__", "2"),
        "evaluation_semantics": "neat-python-2",
        "num_inputs": num_inputs,
        "num_outputs": num_outputs,
        "input_keys": [-i - 1 for i in range(num_inputs)],
        "output_keys": list(range(num_outputs)),
        "activation_note": ACTIVATION_NOTE,
        "evaluation_note": EVALUATION_NOTES["neat-python-2"],
        "nodes": [
            {
                "key": int(key),
                "bias": float(node.bias),
                "response": float(node.response),
                "activation": node.activation,
                "aggregation": node.aggregation,
            }
            for key, node in genome.nodes.items()
        ],
        # the genome's own order: neat-python sums a node's inputs in this order
        "connections": [
            {"in": int(a), "out": int(b), "weight": float(c.weight), "enabled": bool(c.enabled)}
            for (a, b), c in genome.connections.items()
        ],
    }
    return _clean(data)


def write_json(data: dict, path) -> None:
    Path(path).write_text(json.dumps(_clean(data), indent=1) + "\n")
