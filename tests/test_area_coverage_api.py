"""PettingZoo conformance of the Area Coverage face, for both robots."""

import pickle
import subprocess
import sys

import numpy as np
import pettingzoo
import pytest
from face_helpers import BoundFace
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)

import swarm_envs  # noqa: F401  (registers the envs)
from swarm_envs import area_coverage_v0

ROBOTS = ["blimp", "anki"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_parallel_api(robot):
    parallel_api_test(area_coverage_v0.parallel_env(robot=robot), num_cycles=1000)


@pytest.mark.parametrize("robot", ROBOTS)
def test_aec_api(robot):
    api_test(area_coverage_v0.env(robot=robot, max_cycles=100), num_cycles=200)


@pytest.mark.parametrize("robot", ROBOTS)
def test_seed(robot):
    seed_test(lambda: area_coverage_v0.env(robot=robot, max_cycles=60), num_cycles=100)
    parallel_seed_test(lambda: area_coverage_v0.parallel_env(robot=robot), num_cycles=100)


@pytest.mark.parametrize("robot", ROBOTS)
def test_max_cycles(robot):
    max_cycles_test(BoundFace(area_coverage_v0, robot=robot))


@pytest.mark.parametrize("robot", ROBOTS)
def test_render(robot):
    render_test(lambda render_mode=None: area_coverage_v0.env(robot=robot, render_mode=render_mode))
    env = area_coverage_v0.parallel_env(robot=robot, render_mode="rgb_array", render_ktant_agent=0)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5  # something was drawn


def test_registered_with_pettingzoo():
    par = pettingzoo.make("parallel", "swarm/AreaCoverage-v0", robot="anki")
    aec = pettingzoo.make("aec", "swarm/AreaCoverage-v0")
    assert par.possible_agents[0] == "anki_0" and len(par.possible_agents) == 10
    assert aec.possible_agents[0] == "blimp_0" and len(aec.possible_agents) == 20


@pytest.mark.parametrize("robot", ROBOTS)
def test_spaces_metadata_and_pickle(robot):
    env = area_coverage_v0.parallel_env(robot=robot)
    meta = env.metadata
    assert meta["name"] == "area_coverage_v0" and meta["is_parallelizable"]
    assert meta["render_modes"] == ["human", "rgb_array"] and meta["render_fps"] > 0
    agent = env.possible_agents[0]
    assert env.observation_space(agent) is env.observation_space(agent)
    obs_space, act_space = env.observation_space(agent), env.action_space(agent)
    assert obs_space.dtype == np.float32 and act_space.dtype == np.float32
    assert np.isfinite(obs_space.high).all()
    if robot == "blimp":
        assert obs_space.shape == (8,) and np.allclose(act_space.high, 1.0)
    else:
        assert obs_space.shape == (9,) and np.allclose(act_space.high, 0.22)
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=5)
    b, _ = clone.reset(seed=5)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_import_does_not_pull_trainer_dependencies():
    code = (
        "import sys, swarm_envs, pettingzoo\n"
        "env = pettingzoo.make('parallel', 'swarm/AreaCoverage-v0')\n"
        "env.reset(seed=0)\n"
        "env.step({a: env.action_space(a).sample() for a in env.agents})\n"
        "heavy = [m for m in ('torch', 'neat', 'mujoco', 'stable_baselines3') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
