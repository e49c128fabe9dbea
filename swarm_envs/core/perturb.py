"""The reality gap as env arguments: latency, asynchrony, actuator noise and gain, sensor dropout,
robot failures. Every one is off by default, and with all of them off the simulator takes the
same code path as without this module (no draw, no copy), so episodes stay bit-identical.

A task takes ``perturbations={...}`` (any of the keys below; a dict, so the PettingZoo faces, the
array adapters and every trainer's ``--env perturbations={...}`` pass it through), and
:class:`~swarm_envs.core.sim.SwarmSim` applies it on every control step:

* ``latency``: a command takes effect after ``d`` control steps; an int, or ``(lo, hi)`` to draw
  each agent's ``d`` per episode from lo..hi (inclusive). Before its first command arrives an
  agent holds the zero command (clipped into the action Box).
* ``update_prob``: asynchronous control: each agent takes its new command at a step with this
  probability and holds the one it has otherwise (1: every step).
* ``action_noise``: Gaussian noise on the command, its std a fraction of the Box's half-width.
* ``gain_spread``: motor mismatch: each agent's command is scaled by a gain drawn per episode
  from U[1 - g, 1 + g].
* ``dropout``: each k-tant reading (the task's ``ktant_slice``) reads empty (0) with this
  probability, per agent, sector and step.
* ``failure_fraction``: this fraction of the agents (rounded down) fails, each at a step drawn
  uniformly over the episode. ``failure_mode``: ``"stop"`` (the zero command from then on: it
  stays put, an obstacle the others sense) or ``"drift"`` (its last command held). The fitness
  still counts failed agents, as a real swarm's would.

**Randomized training**: every real-valued level may be a range ``(lo, hi)`` instead (and
``latency`` a range of steps, drawn per agent): each episode of each world then draws its level
uniformly from it, so a trainer given ``--env "perturbations={'dropout': (0, 0.3)}"`` trains on
episodes that differ in how perturbed they are.

Order on a step: the new commands, asynchrony (hold), latency (the commands of ``d`` steps ago),
gain, noise, failures, then the Box clip the core always applies. Every draw comes from a
generator seeded from the episode's seed alone (its own stream, so the task's generator draws
what it always drew): a perturbed episode is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from swarm_envs.core.validation import check_choice, check_float, check_int

FAILURE_MODES = ("stop", "drift")
PERTURB_STREAM = 0x5EED_0FF  # the perturbations' generator: SeedSequence([episode seed, this])
MAX_LATENCY = 1000


@dataclass(frozen=True)
class Perturbations:
    """The levels of every perturbation (defaults: all off). See the module docstring."""

    latency: int | tuple = 0
    update_prob: float | tuple = 1.0
    action_noise: float | tuple = 0.0
    gain_spread: float | tuple = 0.0
    dropout: float | tuple = 0.0
    failure_fraction: float | tuple = 0.0
    failure_mode: str = "stop"

    @property
    def off(self) -> bool:
        return self == NO_PERTURBATIONS

    @property
    def latency_range(self) -> tuple[int, int]:
        return (self.latency, self.latency) if isinstance(self.latency, int) else self.latency


NO_PERTURBATIONS = Perturbations()
KEYS = tuple(f.name for f in fields(Perturbations))


# the real-valued levels: (default, minimum, maximum); each may also be a range (lo, hi)
REAL_LEVELS = {
    "update_prob": (1.0, 0.0, 1.0),
    "action_noise": (0.0, 0.0, 100.0),
    "gain_spread": (0.0, 0.0, 1.0),
    "dropout": (0.0, 0.0, 1.0),
    "failure_fraction": (0.0, 0.0, 1.0),
}


def _level(key: str, value, minimum: float, maximum: float):
    """A real level, or a range ``(lo, hi)`` from which each episode draws its level."""
    name = f"perturbations: {key}"
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a number or a range (lo, hi), got {value!r}")
        lo = check_float(f"{name} lo", value[0], minimum=minimum, maximum=maximum)
        hi = check_float(f"{name} hi", value[1], minimum=lo, maximum=maximum)
        level = (lo, hi)
    else:
        level = check_float(name, value, minimum=minimum, maximum=maximum)
    if key == "update_prob" and min(np.atleast_1d(level)) <= 0.0:
        raise ValueError(f"{name} must be > 0 (0: no agent ever takes a command), got {value!r}")
    return level


def check_perturbations(value) -> Perturbations:
    """``None``, a :class:`Perturbations` or a dict of its keys, checked: ValueError naming the
    key and what is allowed."""
    if value is None:
        return NO_PERTURBATIONS
    if isinstance(value, Perturbations):
        value = {f.name: getattr(value, f.name) for f in fields(value)}
    if not isinstance(value, dict):
        raise ValueError(
            f"perturbations must be None or a dict with keys from {list(KEYS)}, "
            f"got {type(value).__name__}"
        )
    unknown = sorted(set(value) - set(KEYS), key=str)
    if unknown:
        raise ValueError(f"perturbations: unknown key(s) {unknown}; allowed: {list(KEYS)}")
    latency = value.get("latency", 0)
    if isinstance(latency, (tuple, list)):
        if len(latency) != 2:
            raise ValueError(f"perturbations: latency must be an int or (lo, hi), got {latency!r}")
        lo = check_int("perturbations: latency lo", latency[0], 0, MAX_LATENCY)
        hi = check_int("perturbations: latency hi", latency[1], lo, MAX_LATENCY)
        latency = (lo, hi)
    else:
        latency = check_int("perturbations: latency", latency, 0, MAX_LATENCY)
    reals = {
        key: _level(key, value.get(key, default), minimum, maximum)
        for key, (default, minimum, maximum) in REAL_LEVELS.items()
    }
    mode = check_choice(
        "perturbations: failure_mode", value.get("failure_mode", "stop"), FAILURE_MODES
    )
    return Perturbations(latency=latency, failure_mode=mode, **reals)


def _draw(rngs, level) -> np.ndarray:
    """(B,) levels of an episode: the level itself, or one draw per world from its range."""
    if isinstance(level, tuple):
        return np.array([rng.uniform(*level) for rng in rngs])
    return np.full(len(rngs), float(level))


class PerturbedControl:
    """One episode's perturbation state for B worlds of N agents (made at each reset)."""

    def __init__(self, levels: Perturbations, task, seeds: list[int]):
        self.levels, self.task = levels, task
        b, n, a = len(seeds), task.n_agents, task.act_dim
        self.rngs = [
            np.random.default_rng(np.random.SeedSequence([s, PERTURB_STREAM])) for s in seeds
        ]
        # this episode's levels, one per world (a range draws one; a level is the level)
        self.update_prob = _draw(self.rngs, levels.update_prob)
        self.action_noise = _draw(self.rngs, levels.action_noise)
        self.dropout = _draw(self.rngs, levels.dropout)
        spread = _draw(self.rngs, levels.gain_spread)
        failing = (_draw(self.rngs, levels.failure_fraction) * n).astype(int)  # rounded down
        lo, hi = levels.latency_range
        self.delay = np.stack([rng.integers(lo, hi + 1, n) for rng in self.rngs])  # (B, N)
        self.gain = np.stack(
            [rng.uniform(1 - g, 1 + g, n) for rng, g in zip(self.rngs, spread, strict=True)]
        )
        self.fail_step = np.full((b, n), np.iinfo(np.int64).max)
        for w, rng in enumerate(self.rngs):
            who = rng.choice(n, failing[w], replace=False)
            self.fail_step[w, who] = rng.integers(0, task.episode_steps, failing[w])
        zero = np.clip(np.zeros(a), task.action_low, task.action_high)
        self.zero = np.broadcast_to(zero, (b, n, a))
        self.held = self.zero.copy()  # each agent's current (asynchronous) command
        # the commands of the last hi steps, a ring: newest at self.newest, d steps ago at newest - d
        self.history = np.zeros((hi + 1, b, n, a)) + self.zero
        self.newest = 0
        self.worlds, self.agents = np.arange(b)[:, None], np.arange(n)[None, :]
        self.applied = self.zero.copy()  # what the motors did last step (drift holds it)
        self.half_width = 0.5 * (task.action_high - task.action_low)
        # which steps of the pipeline this episode needs (the others cost nothing)
        self.asynchronous = bool((self.update_prob < 1.0).any())
        self.delayed = hi > 0
        self.mismatched = bool((spread > 0.0).any())
        self.noisy = bool((self.action_noise > 0.0).any())
        self.failing = bool(failing.any())
        self.dropping = bool((self.dropout > 0.0).any())
        self._prepare_steps(b, n, a, lo, hi)

    def _prepare_steps(self, b: int, n: int, a: int, lo: int, hi: int) -> None:
        """What every step reuses: the levels shaped for broadcasting, the one delay when every
        agent has it, the first failure's step (no failure check before it), and the draw
        buffers with their fillers (one generator call per world and stage: most of the cost)."""
        self._update_prob = self.update_prob[:, None]
        self._noise_level = self.action_noise[:, None, None]
        self._dropout = self.dropout[:, None, None]
        self._gain = self.gain[..., None]
        self.fixed_delay = lo if lo == hi else None
        self.first_failure = int(self.fail_step.min())
        self._noise = np.empty((b, n, a))
        self._noise_fill = self._fillers("standard_normal", self._noise)
        if self.dropping:
            # dropout at step t and asynchrony at t + 1 draw one after the other from each
            # world's generator (nothing draws between them): one call per world draws both
            width = len(range(*self.task.ktant_slice.indices(self.task.obs_dim)))
            both = np.empty((b, n * width + (n if self.asynchronous else 0)))
            self._lost, self._take = both[:, : n * width].reshape(b, n, width), both[:, n * width :]
            self._lost_fill = self._fillers("random", both)
        else:
            self._take = np.empty((b, n))
        self._take_fill = self._fillers("random", self._take)
        self._take_drawn = False  # the observation drew the next step's asynchrony

    def _fillers(self, kind: str, buffer: np.ndarray) -> list:
        """Per world, its generator's ``kind`` method and the row of ``buffer`` it fills in
        place (the values of ``np.stack([rng.random(shape) ...])``, without the copies)."""
        return [(getattr(rng, kind), row) for rng, row in zip(self.rngs, buffer, strict=True)]

    @staticmethod
    def _fill(fillers: list) -> None:
        for draw, row in fillers:
            draw(out=row)

    def actions(self, commands: np.ndarray, step: int) -> np.ndarray:
        """The actions the motors apply at control step ``step`` (0-based) for ``commands``
        (already clipped into the Box, so a command only moved by holding, delay or failure
        needs no clip again). A new array each step."""
        own = False  # is ``out`` an array of this step's, free to change in place?
        if self.asynchronous:
            if not self._take_drawn:
                self._fill(self._take_fill)
            self._take_drawn = False
            take = self._take < self._update_prob
            np.copyto(self.held, commands, where=take[..., None])
        else:
            self.held = commands
        out = self.held
        if self.delayed:
            self.newest = (self.newest + 1) % len(self.history)
            self.history[self.newest] = self.held
            if self.fixed_delay is not None:  # every agent's command of d steps ago: a view
                out = self.history[(self.newest - self.fixed_delay) % len(self.history)]
            else:
                ago = (self.newest - self.delay) % len(self.history)  # agent i: delay[i] ago
                out, own = self.history[ago, self.worlds, self.agents], True
        if self.mismatched:
            if own:
                out *= self._gain
            else:
                out, own = out * self._gain, True
        if self.noisy:
            self._fill(self._noise_fill)
            noise = self._noise * self._noise_level  # rng.normal(0, s) draws s * N(0, 1)
            noise += 0.0  # rng.normal's loc + scale * z, to the last bit (a -0.0 becomes 0.0)
            noise *= self.half_width
            noise += out
            out, own = noise, True
        if own:  # gain or noise moved it: back into the Box
            np.maximum(out, self.task.action_low, out=out)
            np.minimum(out, self.task.action_high, out=out)
        if self.failing and step >= self.first_failure:
            failed = (self.fail_step <= step)[..., None]
            stuck = self.zero if self.levels.failure_mode == "stop" else self.applied
            out, own = np.where(failed, stuck, out), True
        # held, the ring's slot and the caller's commands change later; drift holds this
        self.applied = out if own else out.copy()
        return self.applied

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """Sensor dropout on the task's k-tant columns."""
        if not self.dropping:
            return obs
        self._fill(self._lost_fill)
        self._take_drawn = self.asynchronous
        obs = obs.copy()
        np.copyto(obs[..., self.task.ktant_slice], 0.0, where=self._lost < self._dropout)
        return obs
