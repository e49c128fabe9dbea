"""JSON genomes: export round-trips, the loader needs no neat-python, the authors' genomes run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from trainers.experiments import AUTHORS_GENOMES, EXPERIMENTS, get_experiment
from trainers.policies.genome_json import graph_from_json, load_policy, load_program, semantics_of

ROOT = Path(__file__).resolve().parents[1]
AUTHORS = AUTHORS_GENOMES
# each authors' genome file and its experiment (the Wall Climb genomes run on v1), and GT-MAB's
# generation-30 genome (the paper's Table I row)
AUTHORS_EXPERIMENT = {
    e.authors_genome: e.name
    for e in EXPERIMENTS.values()
    if e.authors_genome is not None and not e.name.endswith("_v0")
}
AUTHORS_EXPERIMENT["20_blimp_0_obstacle_area_coverage_wall_sense_gen30.json"] = (
    "area_coverage_blimp"
)


def test_exported_genome_gives_identical_actions():
    neat = pytest.importorskip("neat")
    from tests.test_neat_network import _random_genomes
    from trainers.policies.genome_json import NetworkPolicy, genome_to_json
    from trainers.policies.network import compile_genome

    config, genomes = _random_genomes(False, 20, 30, seed=11)
    task = get_experiment("area_coverage_blimp").make_task()
    obs = np.random.default_rng(2).uniform(0, 4, (200, 8))
    for genome in genomes:
        data = json.loads(json.dumps(genome_to_json(genome, config.genome_config)))
        assert semantics_of(data) == "neat-python-2"
        original = NetworkPolicy(compile_genome(genome, config.genome_config), task)
        assert np.array_equal(load_policy(data, task)(obs), original(obs))
        # and the outputs are neat-python's
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        expected = np.array([net.activate(list(row)) for row in obs])
        np.testing.assert_allclose(load_program(data)(obs), expected, atol=1e-9)


def test_loader_does_not_import_neat_python(tmp_path):
    code = (
        "import sys; from trainers.policies.genome_json import load_policy; "
        "from trainers.evaluate import evaluate; assert 'neat' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def test_malformed_json_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="not a genome JSON"):
        graph_from_json({"num_inputs": 8})
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_program(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_program(tmp_path / "missing.json")
    blimp = get_experiment("area_coverage_blimp").make_task()
    anki_genome = {"num_inputs": 9, "num_outputs": 2, "nodes": [], "connections": []}
    anki_genome["nodes"] = [{"key": k, "bias": 0.0} for k in (0, 1)]
    with pytest.raises(ValueError, match="9 inputs"):
        load_policy(anki_genome, blimp)


@pytest.mark.skipif(
    not AUTHORS.is_dir(),
    reason="the authors' genomes are not distributed (docs/results/index.md, 'The authors' evolved genomes')",
)
@pytest.mark.parametrize("name", sorted(AUTHORS_EXPERIMENT))
def test_authors_genomes_load_and_run(name):
    from trainers.rollouts import rollout

    data = json.loads((AUTHORS / name).read_text())
    assert semantics_of(data) == "neat-python-0.92"
    experiment = get_experiment(AUTHORS_EXPERIMENT[name])
    task = experiment.make_task(episode_seconds=2.0)
    policy = load_policy(data, task)
    obs = np.random.default_rng(0).uniform(0, 3, (50, task.obs_dim))
    actions = policy(obs)
    assert actions.shape == (50, task.act_dim)
    assert np.all(actions >= task.action_low) and np.all(actions <= task.action_high)
    assert np.isfinite(rollout(task, policy, [1, 2])).all()


@pytest.mark.skipif(
    not AUTHORS.is_dir(),
    reason="the authors' genomes are not distributed (docs/results/index.md, 'The authors' evolved genomes')",
)
def test_authors_unevaluated_output_reads_zero():
    # README: both wall-climb genomes have o0 = 0 (vx = -1 m/s) whatever the inputs
    task = get_experiment("wall_climb_count").make_task()
    for name in [
        "20_blimp_height_0_8_to_1_2_wall_climb_neighbor_rng_5_0.json",
        "20_blimp_height_0_8_to_1_2_wall_climb_neighbor_dist_sensing.json",
    ]:
        program = load_program(AUTHORS / name)
        out = program(np.random.default_rng(1).uniform(0, 5, (100, 8)))
        assert np.all(out[:, 0] == 0.0)
        assert np.all(load_policy(AUTHORS / name, task)(np.ones((3, 8)))[:, 0] == -1.0)
