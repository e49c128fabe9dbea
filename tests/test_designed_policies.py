"""The designed Area Coverage policies spread the swarm well above its spawn entropy.

Measured on this implementation (30 seeds, 60 s): blimp 1.34 at spawn -> 2.63 +- 0.08 (paper
2.62 +- 0.12); Anki 1.35 -> 1.96 +- 0.08 (paper 1.87 +- 0.20). The margins below leave room for
seed-to-seed spread over 12 episodes.
"""

import numpy as np
import pytest

from swarm_envs.core.sim import SwarmSim
from swarm_envs.tasks.area_coverage import AreaCoverageTask
from trainers.experiments import designed_policies
from trainers.rollouts import rollout


@pytest.mark.parametrize("robot,margin", [("blimp", 1.0), ("anki", 0.4)])
def test_designed_policy_spreads_the_swarm(robot, margin):
    task = AreaCoverageTask(robot=robot)
    seeds = list(range(100, 112))
    sim = SwarmSim(task, len(seeds))
    sim.reset(seeds)
    spawn = sim.current_fitness().mean()
    final = rollout(task, designed_policies()[f"area_coverage_{robot}"], seeds, n_worlds=12)
    assert final.mean() > spawn + margin
    assert np.all(final > spawn)


def test_designed_policy_beats_random():
    task = AreaCoverageTask(robot="blimp", max_cycles=300)
    seeds = list(range(8))
    rng = np.random.default_rng(0)
    random_policy = lambda obs: rng.uniform(-1, 1, (len(obs), 2))
    designed = rollout(task, designed_policies()["area_coverage_blimp"], seeds)
    random = rollout(task, random_policy, seeds)
    assert designed.mean() > random.mean() + 0.8
