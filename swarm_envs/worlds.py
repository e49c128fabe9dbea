"""B worlds of one task as simulators, and their episode seeds: what the array adapters share
(:mod:`swarm_envs.sb3_vec_env`, :mod:`swarm_envs.torchrl_env`).

* Simulators: worlds of a task that never ends early step in lockstep in one ``SwarmSim`` (every
  episode has ``episode_steps`` steps, so all of them end and reset together); a task that
  overrides ``Task.terminated`` (Maze) gets one single-world sim per world, so that each world
  can reset on its own. ``groups`` lists (sim, span of worlds).
* Seeds: with base seed ``s``, episode ``e`` of world ``w`` starts from ``s + e * B + w``, so a
  run's episodes get the distinct seeds s, s + 1, s + 2, ... and world ``w``'s first episode is
  the core's ``SwarmSim.reset(s + w)``.
"""

from __future__ import annotations

import numpy as np

from swarm_envs.core.rewards import REWARD_MODES
from swarm_envs.core.sim import SwarmSim, Task
from swarm_envs.core.validation import check_choice, check_int


def check_adapter_args(task, n_worlds, reward_mode, fitness_fn) -> tuple[int, str]:
    """The array adapters' own arguments, checked alike: (n_worlds, reward_mode), or a
    ValueError naming the argument and what it may be."""
    if not isinstance(task, Task):
        raise ValueError(f"task must be a swarm_envs Task, got {type(task).__name__}")
    n_worlds = check_int("n_worlds", n_worlds)
    reward_mode = check_choice("reward_mode", reward_mode, REWARD_MODES)
    if fitness_fn is not None and not callable(fitness_fn):
        raise ValueError(f"fitness_fn must be callable(SwarmState) -> (B,), got {fitness_fn!r}")
    return n_worlds, reward_mode


def draw_seed() -> int:
    """A fresh base seed from the OS's entropy (when the user gives none)."""
    return int(np.random.SeedSequence().generate_state(1)[0])


class WorldGroups:
    """The simulators of ``n_worlds`` worlds of ``task`` and the seed of each world's next episode.

    Args:
        task: the Task.
        n_worlds: B.
        fitness_fn: optional callable(SwarmState) -> (B,), replacing ``task.fitness``.
        seed: the base seed (an int, checked by the caller); None draws one.
    """

    def __init__(self, task: Task, n_worlds: int, fitness_fn=None, seed: int | None = None):
        self.task, self.n_worlds = task, n_worlds
        # lockstep worlds need a common episode end; early-ending tasks get a sim per world
        self.ends_early = type(task).terminated is not Task.terminated
        sizes = [1] * n_worlds if self.ends_early else [n_worlds]
        firsts = np.cumsum([0] + sizes[:-1])
        self.groups = [
            (SwarmSim(task, size, fitness_fn=fitness_fn), slice(int(first), int(first) + size))
            for first, size in zip(firsts, sizes, strict=True)
        ]
        self.episode_index = np.zeros(n_worlds, dtype=np.int64)
        self.base_seed = draw_seed() if seed is None else seed

    def set_seed(self, seed: int | None) -> None:
        """Base seed of the next episodes (None: drawn); episode counts start again from 0."""
        self.base_seed = draw_seed() if seed is None else seed
        self.episode_index[:] = 0

    def world_seed(self, world: int) -> int:
        """The seed world ``world``'s next episode starts from."""
        return self.base_seed + int(self.episode_index[world]) * self.n_worlds + world

    def reset(self, sim: SwarmSim, span: slice) -> tuple[list[int], np.ndarray]:
        """Start the next episode of the worlds in ``span`` (one sim's): (their seeds, obs)."""
        seeds = [self.world_seed(w) for w in range(span.start, span.stop)]
        obs = sim.reset(seeds)
        self.episode_index[span] += 1
        return seeds, obs

    def step(self, sim: SwarmSim, actions: np.ndarray):
        """One control step of ``sim``: (obs, fitness, done, truncated) per world. ``truncated``
        is the time limit; ending on the last step for the task's own reason is a termination."""
        obs = sim.step(actions)
        fitness, done = sim.fitness(), sim.done
        truncated = done & sim.truncated
        if self.ends_early and sim.truncated:
            early = self.task.terminated(sim.state)
            if early is not None:
                truncated = truncated & ~np.asarray(early, dtype=bool)
        return obs, fitness, done, truncated

    def close(self) -> None:
        self.groups = []
