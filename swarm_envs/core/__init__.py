"""Batch-first simulation core: B worlds x N agents, physics backends, robots, sensors, fitness."""

from swarm_envs.core.sim import SwarmSim, SwarmState, Task

__all__ = ["SwarmSim", "SwarmState", "Task"]
