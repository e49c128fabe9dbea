"""A fixed-topology MLP shared by every agent: the policy the evolution-strategy trainer
(``trainers.es``) searches, as one flat parameter vector per candidate.

Layers: ``n_inputs -> hidden[0] -> ... -> n_outputs``, tanh after every layer, the output too, so
a command u lies in (-1, 1) and drives the agent as ``task.unit_to_action(u)``, the mapping of
NEAT's outputs (there ``u = 2 o - 1`` of a sigmoid output o). The parameter vector holds, layer by
layer, the weight matrix (outputs x inputs, row-major) then the bias.

* :class:`MLPProgram`: one candidate (shape and parameters); what the lockstep pool sends to its
  workers, like a compiled NEAT genome; ``MLPProgram.batch(programs)`` runs B of them at once.
* :func:`mlp_spec`: the candidate as ``policy.json`` (the format of :mod:`trainers.policies.
  mlp_json`, with ``output_activation: tanh``), which ``trainers.evaluate`` runs with numpy alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trainers.policies.mlp_json import POLICY_FORMAT


@dataclass(frozen=True)
class MLPShape:
    """The topology: input, hidden and output widths."""

    n_inputs: int
    hidden: tuple
    n_outputs: int

    @property
    def widths(self) -> list[int]:
        return [self.n_inputs, *self.hidden, self.n_outputs]

    @property
    def n_params(self) -> int:
        widths = self.widths
        return sum((a + 1) * b for a, b in zip(widths[:-1], widths[1:], strict=True))

    def layers(self, theta: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """[(weight (out, in), bias (out,))] of one parameter vector."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.n_params,):
            raise ValueError(f"parameters must have shape ({self.n_params},), got {theta.shape}")
        layers, start = [], 0
        for a, b in zip(self.widths[:-1], self.widths[1:], strict=True):
            weight = theta[start : start + a * b].reshape(b, a)
            bias = theta[start + a * b : start + a * b + b]
            layers.append((weight, bias))
            start += a * b + b
        return layers


@dataclass
class MLPProgram:
    """One candidate network: what a lockstep job runs (outputs in [0, 1], as a NEAT program's)."""

    shape: MLPShape
    theta: np.ndarray

    @property
    def num_inputs(self) -> int:
        return self.shape.n_inputs

    @property
    def num_outputs(self) -> int:
        return self.shape.n_outputs

    @staticmethod
    def batch(programs) -> BatchMLP:
        return BatchMLP(programs)


class BatchMLP:
    """B candidates of one shape, one per world, evaluated in lockstep:
    (B, N, n_inputs) -> (B, N, n_outputs) outputs o = (u + 1) / 2 of the commands u."""

    def __init__(self, programs):
        programs = list(programs)
        if not programs or len({p.shape for p in programs}) != 1:
            raise ValueError("programs must be one or more MLPs of one shape")
        per_program = [p.shape.layers(p.theta) for p in programs]
        self.layers = [
            (
                np.stack([layers[i][0] for layers in per_program]),
                np.stack([layers[i][1] for layers in per_program]),
            )
            for i in range(len(per_program[0]))
        ]

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        x = np.asarray(inputs, dtype=np.float64)
        for weight, bias in self.layers:
            x = np.tanh(np.einsum("bni,boi->bno", x, weight) + bias[:, None, :])
        return (x + 1.0) * 0.5


def mlp_spec(shape: MLPShape, theta: np.ndarray, task, experiment: str) -> dict:
    """``policy.json`` of one candidate on ``task`` (no observation normalisation)."""
    return {
        "format": POLICY_FORMAT,
        "experiment": experiment,
        "obs_dim": int(task.obs_dim),
        "act_dim": int(task.act_dim),
        "activation": "tanh",
        "output_activation": "tanh",
        "layers": [
            {"weight": weight.tolist(), "bias": bias.tolist()}
            for weight, bias in shape.layers(theta)
        ],
        "obs_mean": None,
        "obs_var": None,
        "action_low": task.action_low.tolist(),
        "action_high": task.action_high.tolist(),
    }
