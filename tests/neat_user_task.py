"""A task of one's own for the NEAT trainer's command line (``tests/test_neat_evolve.py``):

    python -m trainers.neat --experiment tests.neat_user_task:make_gather --env n_agents=5

Gather: Area Coverage's blimps in its cage, rewarded for gathering instead of spreading.
"""

from __future__ import annotations

import numpy as np

from swarm_envs.tasks.area_coverage import AreaCoverageTask


class GatherTask(AreaCoverageTask):
    """Gather: the blimps must gather; fitness = minus their mean distance to the centroid (m)."""

    name = "gather_v0"

    def fitness(self, state):
        offset = state.xy - state.xy.mean(axis=1, keepdims=True)
        return -np.hypot(offset[..., 0], offset[..., 1]).mean(axis=1)


def make_gather(n_agents: int = 6, max_cycles: int = 15) -> GatherTask:
    """The factory the command line names: a small, short Gather task."""
    return GatherTask(n_agents=n_agents, max_cycles=max_cycles)


class BrokenSensorTask(GatherTask):
    """A task whose sensing raises: what a bug in one's own task looks like to the worker pool."""

    name = "broken_sensor_v0"

    def observe(self, sim):
        raise RuntimeError("broken sensor")


def make_broken(n_agents: int = 4, max_cycles: int = 5) -> BrokenSensorTask:
    return BrokenSensorTask(n_agents=n_agents, max_cycles=max_cycles)
