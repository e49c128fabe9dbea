"""Feed-forward NEAT networks compiled to numpy programs, evaluated for all agents of all worlds.

A genome (a neat-python genome or the library-agnostic JSON of ``trainers.policies.genome_json``) becomes a
:class:`GenomeGraph`, then a :class:`Program` (its layers, with each node's incoming links in the
genome's connection order). :class:`BatchProgram` stacks one program per world and evaluates
(B worlds, N agents, inputs) -> (B, N, outputs) at once, every agent of world b running program b.

Semantics are neat-python's ``FeedForwardNetwork`` exactly:

- only enabled connections are used; input i is key -(i + 1), outputs are keys 0, 1, ...;
- a node's value is ``activation(bias + response * aggregation(weight * value(in)))`` with the
  built-in activations by name (``sigmoid`` is ``1 / (1 + exp(-clamp(5 z, -60, 60)))``, 5x gain);
- nodes are evaluated in neat-python's layers, and each node sums its links in the genome's
  connection order, as neat-python's ``sum`` does, so results agree to rounding of ``exp``;
- nodes that feed an output but have no enabled incoming connection: neat-python 2 evaluates them as
  ``activation(bias + response * aggregation([]))`` ("bias neurons"); neat-python 0.92 (the authors')
  never evaluates them nor anything downstream, and such an output reads 0.0. ``semantics`` picks.

Accumulating link by link (not with a matrix product) keeps every world's arithmetic independent of
how many other worlds, and which genomes, share its batch: results do not depend on the batching.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

SEMANTICS = ("neat-python-2", "neat-python-0.92")

_LAMBDA = 1.0507009873554804934193349852946
_ALPHA = 1.6732632423543772848170429916717


def _inv(z):
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        out = 1.0 / z
    # neat-python returns 0.0 where the division raises (z = 0)
    return np.where((z == 0) | ~np.isfinite(out), 0.0, out)


# numpy versions of neat-python's built-in activations (neat/activations.py), by name
ACTIVATIONS = {
    "sigmoid": lambda z: 1.0 / (1.0 + np.exp(-np.clip(5.0 * z, -60.0, 60.0))),
    "tanh": lambda z: np.tanh(np.clip(2.5 * z, -60.0, 60.0)),
    "sin": lambda z: np.sin(np.clip(5.0 * z, -60.0, 60.0)),
    "gauss": lambda z: np.exp(-5.0 * np.clip(z, -3.4, 3.4) ** 2),
    "relu": lambda z: np.where(z > 0.0, z, 0.0),
    "elu": lambda z: np.where(z > 0.0, z, np.exp(np.minimum(z, 0.0)) - 1),
    "lelu": lambda z: np.where(z > 0.0, z, 0.005 * z),
    "selu": lambda z: np.where(
        z > 0.0, _LAMBDA * z, _LAMBDA * _ALPHA * (np.exp(np.minimum(z, 0.0)) - 1)
    ),
    "softplus": lambda z: 0.2 * np.log(1 + np.exp(np.clip(5.0 * z, -60.0, 60.0))),
    "identity": lambda z: z,
    "clamped": lambda z: np.clip(z, -1.0, 1.0),
    "inv": _inv,
    "log": lambda z: np.log(np.maximum(1e-7, z)),
    "exp": lambda z: np.exp(np.clip(z, -60.0, 60.0)),
    "abs": np.abs,
    "hat": lambda z: np.maximum(0.0, 1 - np.abs(z)),
    "square": lambda z: z**2,
    "cube": lambda z: z**3,
}
AGGREGATIONS = ("sum", "mean", "product", "max", "min", "maxabs", "median")


@dataclass
class GenomeGraph:
    """A genome as plain data: what both neat-python genomes and the JSON files reduce to.

    ``nodes``: key -> (bias, response, activation, aggregation) for output and hidden nodes.
    ``connections``: (in, out, weight, enabled) in the genome's order.
    """

    num_inputs: int
    num_outputs: int
    nodes: dict
    connections: list

    @classmethod
    def from_neat(cls, genome, num_inputs: int, num_outputs: int) -> GenomeGraph:
        nodes = {
            k: (float(n.bias), float(n.response), n.activation, n.aggregation)
            for k, n in genome.nodes.items()
        }
        connections = [
            (int(c.key[0]), int(c.key[1]), float(c.weight), bool(c.enabled))
            for c in genome.connections.values()
        ]
        return cls(num_inputs, num_outputs, nodes, connections)

    @property
    def input_keys(self) -> list[int]:
        return [-i - 1 for i in range(self.num_inputs)]

    @property
    def output_keys(self) -> list[int]:
        return list(range(self.num_outputs))


@dataclass
class Program:
    """One compiled genome: ``layers`` of (node key, activation, aggregation, bias, response,
    [(source key, weight), ...]) in neat-python's evaluation order."""

    num_inputs: int
    num_outputs: int
    layers: list = field(default_factory=list)

    @property
    def n_nodes(self) -> int:
        return sum(len(layer) for layer in self.layers)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(M, num_inputs) -> (M, num_outputs), outputs for every row."""
        inputs = np.asarray(inputs, dtype=np.float64)
        return BatchProgram([self])(inputs[None])[0]


def _required_for_output(inputs, outputs, connections) -> set:
    # neat.graphs.required_for_output: nodes from which an output can be reached
    required, reached = set(outputs), set(outputs)
    while True:
        sources = {a for a, b in connections if b in reached and a not in reached}
        if not sources:
            break
        hidden = {x for x in sources if x not in inputs}
        if not hidden:
            break
        required |= hidden
        reached |= sources
    return required


def _layers(inputs, outputs, connections, semantics: str) -> list[list[int]]:
    # neat.graphs.feed_forward_layers (2.x), or its 0.92 form without bias neurons
    required = _required_for_output(inputs, outputs, connections)
    ready = set(inputs)
    layers = []
    if semantics == "neat-python-2":
        bias_neurons = required - {b for _, b in connections}
        if bias_neurons:
            layers.append(sorted(bias_neurons))
            ready |= bias_neurons
    while True:
        candidates = {b for a, b in connections if a in ready and b not in ready}
        layer = [
            n
            for n in sorted(candidates)
            if n in required and all(a in ready for a, b in connections if b == n)
        ]
        if not layer:
            return layers
        layers.append(layer)
        ready |= set(layer)


def compile_graph(graph: GenomeGraph, semantics: str = "neat-python-2") -> Program:
    """The evaluation program of ``graph`` under neat-python 2 or 0.92 semantics."""
    if semantics not in SEMANTICS:
        raise ValueError(f"semantics must be one of {SEMANTICS}, got {semantics!r}")
    enabled = [(a, b, w) for a, b, w, on in graph.connections if on]
    keys = [(a, b) for a, b, _ in enabled]
    inputs, outputs = graph.input_keys, graph.output_keys
    for key in outputs:
        if key not in graph.nodes:
            raise ValueError(f"genome has no node for output {key}")
    layers = []
    for layer in _layers(inputs, outputs, keys, semantics):
        compiled = []
        for node in layer:
            if node not in graph.nodes:
                raise ValueError(f"genome has a connection into node {node}, which it lacks")
            bias, response, activation, aggregation = graph.nodes[node]
            if activation not in ACTIVATIONS:
                raise ValueError(
                    f"node {node}: activation {activation!r} is not a neat-python built-in; "
                    f"supported: {sorted(ACTIVATIONS)}"
                )
            if aggregation not in AGGREGATIONS:
                raise ValueError(
                    f"node {node}: aggregation {aggregation!r} is not supported; "
                    f"supported: {list(AGGREGATIONS)}"
                )
            links = [(a, w) for a, b, w in enabled if b == node]
            compiled.append((node, activation, aggregation, bias, response, links))
        layers.append(compiled)
    return Program(graph.num_inputs, graph.num_outputs, layers)


def compile_genome(genome, genome_config, semantics: str = "neat-python-2") -> Program:
    """A neat-python genome (with its ``config.genome_config``) as a :class:`Program`."""
    graph = GenomeGraph.from_neat(genome, genome_config.num_inputs, genome_config.num_outputs)
    return compile_graph(graph, semantics)


class BatchProgram:
    """B programs (one per world, same input and output counts) evaluated in lockstep.

    Value slots per world: inputs, then that program's nodes, then a constant-0 slot (unevaluated
    outputs and padding read it) and a scratch slot (padding writes go there).
    """

    def __init__(self, programs):
        programs = list(programs)
        if not programs:
            raise ValueError("programs must hold at least one program")
        self.num_inputs = programs[0].num_inputs
        self.num_outputs = programs[0].num_outputs
        for p in programs:
            if (p.num_inputs, p.num_outputs) != (self.num_inputs, self.num_outputs):
                raise ValueError("all programs must have the same numbers of inputs and outputs")
        b = len(programs)
        max_nodes = max(p.n_nodes for p in programs)
        self.n_slots = self.num_inputs + max_nodes + 2
        zero, scratch = self.n_slots - 2, self.n_slots - 1
        depth = max(len(p.layers) for p in programs)

        self.output_slots = np.full((b, self.num_outputs), zero, dtype=np.intp)
        self.steps = []
        slot_maps = []
        for w, p in enumerate(programs):
            slot_of = {-i - 1: i for i in range(self.num_inputs)}
            for layer in p.layers:
                for node, *_ in layer:
                    slot_of[node] = len(slot_of)
            slot_maps.append(slot_of)
            for o in range(self.num_outputs):
                if o in slot_of:
                    self.output_slots[w, o] = slot_of[o]
        for d in range(depth):
            width = max((len(p.layers[d]) if d < len(p.layers) else 0) for p in programs)
            fan_in = max(
                (len(n[5]) for p in programs if d < len(p.layers) for n in p.layers[d]),
                default=0,
            )
            targets = np.full((b, width), scratch, dtype=np.intp)
            sources = np.full((b, width, fan_in), zero, dtype=np.intp)
            weights = np.zeros((b, width, fan_in))
            n_links = np.zeros((b, width), dtype=np.intp)
            bias = np.zeros((b, width))
            response = np.ones((b, width))
            # Padding entries (worlds with fewer nodes at this depth) write to the scratch slot, so
            # their function does not matter: they take the layer's most common ones, which keeps
            # the usual all-sigmoid, all-sum layer on the single-function path.
            real = [n for p in programs if d < len(p.layers) for n in p.layers[d]]
            activation = np.empty((b, width), dtype=object)
            aggregation = np.empty((b, width), dtype=object)
            activation[:] = _most_common([n[1] for n in real], "identity")
            aggregation[:] = _most_common([n[2] for n in real], "sum")
            for w, p in enumerate(programs):
                if d >= len(p.layers):
                    continue
                slot_of = slot_maps[w]
                for j, (node, act, agg, bi, resp, links) in enumerate(p.layers[d]):
                    targets[w, j] = slot_of[node]
                    bias[w, j], response[w, j] = bi, resp
                    activation[w, j], aggregation[w, j] = act, agg
                    n_links[w, j] = len(links)
                    for k, (src, weight) in enumerate(links):
                        sources[w, j, k] = slot_of[src]
                        weights[w, j, k] = weight
            activations = sorted(set(activation.ravel()))
            aggregations = sorted(set(aggregation.ravel()))
            # rows of the (B * slots, N) value table: one np.take per link index gathers every
            # world's sources at once (faster than indexing with (world, slot) pairs)
            world_base = (np.arange(b) * self.n_slots)[:, None]
            self.steps.append(
                dict(
                    flat_targets=(world_base + targets).ravel(),
                    flat_sources=[(world_base + sources[:, :, k]).ravel() for k in range(fan_in)],
                    link_weights=[weights[:, :, k, None].copy() for k in range(fan_in)],
                    weights=weights,
                    n_links=n_links,
                    bias=bias,
                    response=response,
                    activation_masks={
                        a: activation == a for a in activations
                    },  # (B, width) per activation present
                    aggregation_masks={a: aggregation == a for a in aggregations},
                )
            )

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(B, N, num_inputs) -> (B, N, num_outputs)."""
        inputs = np.asarray(inputs, dtype=np.float64)
        b, n, d = inputs.shape
        if d != self.num_inputs or b != len(self.output_slots):
            raise ValueError(
                f"inputs must have shape ({len(self.output_slots)}, N, {self.num_inputs}), "
                f"got {inputs.shape}"
            )
        # slots-major layout (B, S, N): a gather copies whole contiguous rows of N agents
        values = np.zeros((b, self.n_slots, n))
        values[:, :d, :] = inputs.transpose(0, 2, 1)
        world = np.arange(b)[:, None]
        table = values.reshape(b * self.n_slots, n)  # a view: writes land in values
        for step in self.steps:
            pre = self._aggregate(values, table, step)
            pre = step["bias"][..., None] + step["response"][..., None] * pre
            masks = step["activation_masks"]
            if len(masks) == 1:
                out = ACTIVATIONS[next(iter(masks))](pre)
            else:
                out = np.zeros_like(pre)
                for name, mask in masks.items():
                    out = np.where(mask[..., None], ACTIVATIONS[name](pre), out)
            table[step["flat_targets"]] = out.reshape(-1, n)
        return values[world, self.output_slots, :].transpose(0, 2, 1)

    @staticmethod
    def _aggregate(values, table, step):
        # per-node arrays are (B, width, N); link k of node j of world b reads sources[b, j, k]
        weights, n_links = step["weights"], step["n_links"]
        b, _, n = values.shape
        width, fan_in = weights.shape[1:]
        masks = step["aggregation_masks"]
        flat_sources, link_weights = step["flat_sources"], step["link_weights"]

        def term(k):
            gathered = np.take(table, flat_sources[k], axis=0).reshape(b, width, n)
            gathered *= link_weights[k]
            return gathered

        if set(masks) <= {"sum", "mean"}:
            # running sum in link order; padding adds weight 0 x the constant-0 slot, exactly 0
            total = np.zeros((b, width, n))
            for k in range(fan_in):
                total += term(k)
            if "mean" in masks:
                count = np.maximum(n_links, 1)[..., None]
                mean = np.where(n_links[..., None] > 0, total / count, 0.0)
                total = np.where(masks["mean"][..., None], mean, total)
            return total
        terms = [term(k) for k in range(fan_in)]
        valid = [np.broadcast_to((k < n_links)[..., None], (b, width, n)) for k in range(fan_in)]
        has_links = n_links[..., None] > 0
        result = np.zeros((b, width, n))
        for name, mask in masks.items():
            if name in ("sum", "mean"):
                agg = np.zeros((b, width, n))
                for t, v in zip(terms, valid, strict=True):
                    agg = agg + np.where(v, t, 0.0)
                if name == "mean":
                    agg = np.where(has_links, agg / np.maximum(n_links, 1)[..., None], 0.0)
            elif name == "product":
                agg = np.ones((b, width, n))
                for t, v in zip(terms, valid, strict=True):
                    agg = agg * np.where(v, t, 1.0)
            elif name == "max":
                agg = np.full((b, width, n), -np.inf)
                for t, v in zip(terms, valid, strict=True):
                    agg = np.where(v, np.maximum(agg, t), agg)
                agg = np.where(has_links, agg, 0.0)
            elif name == "min":
                agg = np.full((b, width, n), np.inf)
                for t, v in zip(terms, valid, strict=True):
                    agg = np.where(v, np.minimum(agg, t), agg)
                agg = np.where(has_links, agg, 0.0)
            elif name == "maxabs":
                # the first term of largest magnitude, like max(x, key=abs)
                agg = np.zeros((b, width, n))
                best = np.full((b, width, n), -1.0)
                for t, v in zip(terms, valid, strict=True):
                    better = v & (np.abs(t) > best)
                    agg, best = np.where(better, t, agg), np.where(better, np.abs(t), best)
            else:  # median: mean of the two middle terms for even counts (neat's median2)
                if fan_in:
                    agg = _median(np.stack(terms, -1), np.stack(valid, -1))
                    agg = np.where(has_links, agg, 0.0)
                else:
                    agg = np.zeros((b, width, n))
            result = np.where(mask[..., None], agg, result)
        return result


def _most_common(names, default):
    """The most frequent name (``default`` wins ties and stands in for no names)."""
    counts = Counter(names)
    if not counts:
        return default
    return max(counts, key=lambda name: (counts[name], name == default))


def _median(terms, valid):
    ordered = np.sort(np.where(valid, terms, np.inf), axis=-1)
    count = valid.sum(axis=-1)
    upper = np.take_along_axis(ordered, np.maximum(count // 2, 0)[..., None], -1)[..., 0]
    lower = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[..., None], -1)[..., 0]
    return np.where(count % 2 == 1, upper, (lower + upper) / 2.0)
