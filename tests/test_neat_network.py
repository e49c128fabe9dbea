"""The compiled numpy program equals neat-python's FeedForwardNetwork on random genomes."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

neat = pytest.importorskip("neat")

from trainers.policies.network import (  # noqa: E402
    ACTIVATIONS,
    AGGREGATIONS,
    BatchProgram,
    GenomeGraph,
    compile_genome,
    compile_graph,
)

CONFIG = Path(__file__).resolve().parents[1] / "trainers" / "configs" / "area_coverage_blimp.ini"


def _config(all_functions: bool):
    config = neat.Config(
        neat.DefaultGenome,
        neat.DefaultReproduction,
        neat.DefaultSpeciesSet,
        neat.DefaultStagnation,
        str(CONFIG),
    )
    genome_config = config.genome_config
    if all_functions:
        # every built-in activation and aggregation, changed often, with free responses
        genome_config.activation_options = sorted(ACTIVATIONS)
        genome_config.activation_mutate_rate = 0.5
        genome_config.aggregation_options = list(AGGREGATIONS)
        genome_config.aggregation_mutate_rate = 0.5
        genome_config.response_mutate_rate = 0.5
        genome_config.response_mutate_power = 0.5
        genome_config.enabled_mutate_rate = 0.2
    return config


def _random_genomes(all_functions: bool, count: int, mutations: int, seed: int):
    random.seed(seed)
    config = _config(all_functions)
    population = neat.Population(config, seed=seed)  # sets up the innovation tracker
    genomes = list(population.population.values())[:count]
    for genome in genomes:
        for _ in range(random.randint(0, mutations)):
            genome.mutate(config.genome_config)
    return config, genomes


def _neat_outputs(genome, config, inputs):
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    return np.array([net.activate(list(row)) for row in inputs])


@pytest.mark.parametrize("all_functions", [False, True], ids=["sigmoid-sum", "all-functions"])
def test_compiled_network_matches_neat_python(all_functions):
    config, genomes = _random_genomes(all_functions, count=40, mutations=30, seed=3)
    rng = np.random.default_rng(0)
    hidden = [len(g.nodes) - 2 for g in genomes]
    assert max(hidden) >= 3, "the mutations should have added hidden nodes"
    inputs = rng.normal(0.0, 1.0, (64, 8)) * rng.choice([0.1, 1.0, 5.0], (64, 1))
    for genome in genomes:
        ours = compile_genome(genome, config.genome_config)(inputs)
        np.testing.assert_allclose(ours, _neat_outputs(genome, config, inputs), rtol=0, atol=1e-9)


def test_batch_of_different_genomes_matches_each_alone():
    config, genomes = _random_genomes(False, count=12, mutations=30, seed=5)
    programs = [compile_genome(g, config.genome_config) for g in genomes]
    rng = np.random.default_rng(1)
    obs = rng.uniform(0, 3, (len(programs), 20, 8))
    batched = BatchProgram(programs)(obs)
    for w, genome in enumerate(genomes):
        # bit-identical: a world's arithmetic does not depend on its batch-mates
        assert np.array_equal(batched[w], programs[w](obs[w]))
        np.testing.assert_allclose(batched[w], _neat_outputs(genome, config, obs[w]), atol=1e-9)


def test_bias_neuron_semantics_differ_between_neat_versions():
    # output 0 has no enabled input: neat-python 2 reads sigmoid(bias), 0.92 reads 0.0
    graph = GenomeGraph(
        num_inputs=1,
        num_outputs=2,
        nodes={0: (0.3, 1.0, "sigmoid", "sum"), 1: (0.0, 1.0, "sigmoid", "sum")},
        connections=[(-1, 0, 2.0, False), (-1, 1, 1.0, True)],
    )
    x = np.array([[0.5]])
    new = compile_graph(graph, "neat-python-2")(x)
    old = compile_graph(graph, "neat-python-0.92")(x)
    assert new[0, 0] == pytest.approx(1 / (1 + np.exp(-1.5)))
    assert old[0, 0] == 0.0
    assert new[0, 1] == old[0, 1] == pytest.approx(1 / (1 + np.exp(-2.5)))


def test_bad_semantics_and_functions_are_rejected():
    graph = GenomeGraph(1, 1, {0: (0.0, 1.0, "swish", "sum")}, [(-1, 0, 1.0, True)])
    with pytest.raises(ValueError, match="activation 'swish'"):
        compile_graph(graph)
    with pytest.raises(ValueError, match="semantics"):
        compile_graph(graph, "neat-1.0")
