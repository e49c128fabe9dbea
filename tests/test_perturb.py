"""The reality-gap perturbations: off is today's simulator exactly; each one does what its spec
says, is deterministic per episode seed, reaches every face, and refuses bad levels by name."""

from __future__ import annotations

import hashlib

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import parallel_api_test

import swarm_envs  # noqa: F401  (registers the envs)
from swarm_envs.core.perturb import PerturbedControl, check_perturbations
from swarm_envs.core.sim import SwarmSim
from swarm_envs.tasks.area_coverage import AreaCoverageTask
from swarm_envs.tasks.surround_target import SurroundTargetTask
from trainers.experiments import designed_policies
from trainers.rollouts import evaluation_seeds, rollout

SEEDS = evaluation_seeds(0, 4)
DESIGNED = designed_policies()["area_coverage_blimp"]
LEVELS = [
    {"latency": 3},
    {"latency": (0, 4)},
    {"update_prob": 0.4},
    {"action_noise": 0.3},
    {"gain_spread": 0.5},
    {"dropout": 0.4},
    {"failure_fraction": 0.5},
    {"failure_fraction": 0.5, "failure_mode": "drift"},
]


def _episode(task, seed=3, steps=30):
    sim = SwarmSim(task, 2)
    observations = [sim.reset([seed, seed + 1])]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        observations.append(sim.step(rng.uniform(-1, 1, (2, task.n_agents, task.act_dim))))
    return np.stack(observations), sim.positions().copy()


def test_off_is_the_unperturbed_simulator_exactly():
    base = _episode(AreaCoverageTask())
    for off in (None, {}, {"latency": 0, "update_prob": 1.0, "failure_mode": "stop"}):
        same = _episode(AreaCoverageTask(perturbations=off))
        np.testing.assert_array_equal(base[0], same[0])
        np.testing.assert_array_equal(base[1], same[1])
    assert SwarmSim(AreaCoverageTask(), 1)._control is None


@pytest.mark.parametrize("levels", LEVELS, ids=str)
def test_each_perturbation_changes_the_episode_and_is_deterministic(levels):
    task = AreaCoverageTask(perturbations=levels, max_cycles=60)  # failures fall in 60 steps
    first = _episode(task, steps=59)
    again = _episode(AreaCoverageTask(perturbations=levels, max_cycles=60), steps=59)
    np.testing.assert_array_equal(first[0], again[0])  # the episode seed decides everything
    assert not np.array_equal(first[0], _episode(AreaCoverageTask(max_cycles=60), steps=59)[0])
    fitness = rollout(task, DESIGNED, SEEDS)
    np.testing.assert_array_equal(fitness, rollout(task, DESIGNED, SEEDS, n_worlds=1))


class _Task:  # what PerturbedControl reads of a task
    n_agents, act_dim, episode_steps = 3, 1, 100
    action_low, action_high = np.array([-1.0]), np.array([1.0])
    obs_dim, ktant_slice = 3, slice(1, 3)


def _control(**levels):
    return PerturbedControl(check_perturbations(levels), _Task(), seeds=[7])


def _commands(step):
    return np.full((1, 3, 1), 0.001 * (step + 1))  # inside the Box for 1,000 steps


def test_latency_applies_the_command_of_d_steps_ago():
    control = _control(latency=2)
    applied = [control.actions(_commands(t), t)[0, :, 0] for t in range(5)]
    np.testing.assert_array_equal(applied[0], 0.0)  # nothing has arrived yet: the zero command
    np.testing.assert_array_equal(applied[1], 0.0)
    for t in range(2, 5):
        np.testing.assert_allclose(applied[t], 0.001 * (t - 1))
    ranged = _control(latency=(0, 3))
    assert ranged.delay.min() >= 0 and ranged.delay.max() <= 3


def test_asynchronous_agents_hold_their_command_otherwise():
    control = _control(update_prob=0.5)
    taken = []
    for t in range(400):
        out = control.actions(_commands(t), t)[0, :, 0]
        taken.append(np.isclose(out, 0.001 * (t + 1)))
    assert 0.4 < np.mean(taken) < 0.6


def test_gain_scales_and_noise_perturbs_the_command():
    control = _control(gain_spread=0.5)
    assert np.all((control.gain >= 0.5) & (control.gain <= 1.5))
    np.testing.assert_allclose(control.actions(_commands(0), 0)[0, :, 0], 0.001 * control.gain[0])
    noisy = _control(action_noise=0.2)
    spread = np.std([noisy.actions(_commands(0) * 0, t)[0, :, 0] for t in range(300)])
    assert 0.15 < spread < 0.25  # a fraction 0.2 of the half-width 1


@pytest.mark.parametrize("mode", ["stop", "drift"])
def test_failed_agents_stop_or_drift(mode):
    control = _control(failure_fraction=0.67, failure_mode=mode)  # floor(0.67 * 3) = 2 fail
    failing = control.fail_step[0] < np.iinfo(np.int64).max
    assert failing.sum() == 2
    last = None
    for t in range(100):
        out = control.actions(_commands(t), t)[0, :, 0]
        after = control.fail_step[0] <= t
        if mode == "stop":
            np.testing.assert_array_equal(out[after], 0.0)
        elif last is not None:
            held = after & (control.fail_step[0] < t)
            np.testing.assert_array_equal(out[held], last[held])
        last = out.copy()


class _Pair:  # two action columns (one Box [0, 1]) and k-tant readings in columns 2..5
    n_agents, act_dim, episode_steps = 5, 2, 40
    action_low, action_high = np.array([0.0, -1.0]), np.array([1.0, 1.0])
    obs_dim, ktant_slice = 6, slice(2, None)


ALL_AT_ONCE = {"latency": 3, "update_prob": 0.5, "action_noise": 0.3, "gain_spread": 0.5}
ALL_AT_ONCE |= {"dropout": 0.3, "failure_fraction": 0.4}
RANGES = {"latency": (0, 3), "update_prob": (0.5, 1.0), "action_noise": (0.0, 0.3)}
RANGES |= {"gain_spread": (0.0, 0.5), "dropout": (0.0, 0.3), "failure_fraction": (0.0, 0.4)}


@pytest.mark.parametrize(
    "levels, digest",
    [
        (ALL_AT_ONCE, "ba12c0d1e41db15a"),
        ({**ALL_AT_ONCE, "failure_mode": "drift"}, "90c0cc12c331f499"),
        (RANGES, "f238d5f0a30f86ac"),
    ],
    ids=["all-at-once", "drift", "ranges"],
)
def test_the_draws_are_those_the_committed_reports_were_made_with(levels, digest):
    """The committed robustness reports and randomized genomes rest on these exact draws (the
    digests of 9afcc0d's per-step code): a faster pipeline must keep every bit."""
    control = PerturbedControl(check_perturbations(levels), _Pair(), seeds=[0, 1, 2, 3])
    rng, hashed = np.random.default_rng(0), hashlib.sha256()
    for step in range(_Pair.episode_steps):
        hashed.update(control.observe(rng.uniform(0, 1, (4, 5, 6))).tobytes())
        commands = np.clip(rng.uniform(-1.5, 1.5, (4, 5, 2)), _Pair.action_low, _Pair.action_high)
        hashed.update(control.actions(commands, step).tobytes())
    assert hashed.hexdigest()[:16] == digest


def test_dropout_empties_only_the_ktant_readings():
    task = AreaCoverageTask(robot="anki", perturbations={"dropout": 0.5})
    obs, _ = _episode(task, steps=40)
    proximity, ktants = obs[..., 0], obs[..., task.ktant_slice]
    clean, _ = _episode(AreaCoverageTask(robot="anki"), steps=40)
    np.testing.assert_array_equal(proximity, clean[..., 0])  # random actions: the same motion
    lost = (ktants == 0) & (clean[..., task.ktant_slice] != 0)
    assert 0.3 < lost.sum() / (clean[..., task.ktant_slice] != 0).sum() < 0.6


def test_every_face_takes_the_perturbations():
    env = pettingzoo.make("parallel", "swarm/SurroundTarget-v0", perturbations={"latency": 2})
    parallel_api_test(env, num_cycles=20)
    task = SurroundTargetTask(perturbations={"dropout": 0.3})
    assert task.perturbations.dropout == 0.3


@pytest.mark.parametrize(
    "levels, name",
    [
        ({"latency": -1}, "latency"),
        ({"latency": (3, 1)}, "latency hi"),
        ({"latency": 1.5}, "latency"),
        ({"update_prob": 0}, "update_prob"),
        ({"update_prob": 1.5}, "update_prob"),
        ({"dropout": -0.1}, "dropout"),
        ({"failure_fraction": 2}, "failure_fraction"),
        ({"failure_mode": "explode"}, "failure_mode"),
        ({"action_noise": float("nan")}, "action_noise"),
        ({"laggy": True}, "unknown key"),
        ("latency=2", "must be None or a dict"),
    ],
)
def test_bad_levels_are_refused_by_name(levels, name):
    with pytest.raises(ValueError, match=name):
        AreaCoverageTask(perturbations=levels)


def test_a_range_draws_each_episodes_level_for_randomized_training():
    levels = check_perturbations(
        {"dropout": (0.1, 0.5), "update_prob": (0.2, 1.0), "failure_fraction": (0, 0.5)}
    )
    control = PerturbedControl(levels, _Task(), seeds=list(range(200)))
    for drawn, (lo, hi) in ((control.dropout, (0.1, 0.5)), (control.update_prob, (0.2, 1.0))):
        assert drawn.min() >= lo and drawn.max() <= hi and drawn.std() > 0.05  # per world
    again = PerturbedControl(levels, _Task(), seeds=list(range(200)))
    np.testing.assert_array_equal(control.dropout, again.dropout)  # from the episode seeds
    task = AreaCoverageTask(perturbations={"action_noise": (0.0, 0.5)}, max_cycles=30)
    np.testing.assert_array_equal(
        rollout(task, DESIGNED, SEEDS), rollout(task, DESIGNED, SEEDS, n_worlds=1)
    )
    with pytest.raises(ValueError, match="dropout hi"):
        check_perturbations({"dropout": (0.5, 0.1)})
    with pytest.raises(ValueError, match="update_prob"):
        check_perturbations({"update_prob": (0.0, 0.5)})


def test_the_trainers_train_on_randomized_perturbations(tmp_path):
    pytest.importorskip("neat")
    import json

    from trainers import neat

    out = tmp_path / "run"
    argv = ["--experiment", "surround_target", "--generations", "1", "--pop-size", "6", "--quiet"]
    argv += ["--episode-seconds", "2", "--eval-episodes", "2", "--workers", "1", "--no-gif"]
    argv += ["--env", "perturbations={'dropout': (0.0, 0.3), 'latency': (0, 2)}", "--out", str(out)]
    assert neat.main(argv) == 0
    saved = json.loads((out / "run.json").read_text())["env_kwargs"]["perturbations"]
    assert saved == {"dropout": [0.0, 0.3], "latency": [0, 2]}
    assert neat.main(["--resume", str(out), "--generations", "2", "--quiet", "--no-gif"]) == 0
