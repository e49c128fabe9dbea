"""The dependency assumptions that could otherwise break us silently, probed and pinned.

- pymunk.batch (experimental upstream) packs body records [angle, x, y, vx, vy, w] from 7.4 on
  ([x, y, angle, ...] before): ``swarm_envs.core.pymunk_backend.probe_body_io``;
- the ultrasound calls MuJoCo's private ``Batch._b.ray`` binding:
  ``swarm_envs.core.mujoco_backend.probe_batch_ray``;
- NEAT checkpoints rely on neat-python's ``DefaultGenomeConfig`` node counter pickling and on
  ``repr(itertools.count)``: ``trainers.neat.checkpoints.neat_internals_problems``.

Each probe must pass on the installed versions, which must satisfy pyproject.toml's pins, and must
catch a simulated break: wrong numbers are refused or avoided, never returned.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from swarm_envs.core import pymunk_backend as pb

ROOT = Path(__file__).resolve().parents[1]


def _pins() -> dict:
    tomllib = pytest.importorskip("tomllib")
    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    requirements = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        requirements += extra
    pins = {}
    for text in requirements:
        requirement = Requirement(text)
        pins.setdefault(requirement.name, set()).add(str(requirement.specifier))
    return pins


# ---------------------------------------------------------------------------------------- pins
def test_pyproject_pins_what_the_probes_verify_and_the_installed_versions_satisfy_them():
    from importlib.metadata import version

    from packaging.specifiers import SpecifierSet

    import trainers.neat.checkpoints as checkpoints
    from swarm_envs.core import mujoco_backend as mb

    pins = _pins()
    for name, verified in (
        ("pymunk", pb.PYMUNK_VERIFIED),
        ("mujoco", mb.MUJOCO_VERIFIED),
        ("neat-python", checkpoints.NEAT_PYTHON_VERIFIED),
    ):
        # every mention of the package (core and extras) carries the same upper-bounded pin
        assert {str(SpecifierSet(s)) for s in pins[name]} == {str(SpecifierSet(verified))}, name
        assert any(spec.operator == "<" for spec in SpecifierSet(verified)), name
        assert version(name) in SpecifierSet(verified), (name, version(name), verified)


# ---------------------------------------------------------------------------------------- pymunk
def test_pymunk_probes_pass_on_the_installed_pymunk():
    assert pb.probe_body_io(fast=False) is None
    assert pb.probe_body_io(fast=True) is None
    assert pb.probe_segment_query() is None
    assert pb._FAST_IO_OK and pb._FAST_QUERY_OK  # the fast paths are in use


def _seven_three_layout(monkeypatch, fast_too: bool):
    """Make _BodyIO read records as pymunk 7.0-7.3 packs them: [x, y, angle, ...]."""

    def permute(view):
        view[:, :3] = view[:, [1, 2, 0]].copy()

    public = pb._BodyIO._fetch_public

    def fetch_public(self, w, space):
        public(self, w, space)
        permute(self.get_views[w])

    monkeypatch.setattr(pb._BodyIO, "_fetch_public", fetch_public)
    if fast_too:
        fetch = pb._BodyIO.fetch

        def fetch_fast(self):
            fetch(self)
            if self.fast:
                for view in self.get_views:
                    permute(view)

        monkeypatch.setattr(pb._BodyIO, "fetch", fetch_fast)


def test_a_pymunk_73_record_layout_fails_the_import_with_the_verified_versions(monkeypatch):
    _seven_three_layout(monkeypatch, fast_too=True)
    problem = pb.probe_body_io(fast=False)
    assert problem is not None and "reads as [1.5, -2.5, 0.25" in problem
    assert pb.probe_body_io(fast=True) is not None
    with pytest.raises(ImportError, match=r"pymunk .*pymunk>=7\.4,<7\.5"):
        pb._check_pymunk()


def test_a_broken_fast_path_falls_back_to_the_public_api_with_a_warning(monkeypatch):
    monkeypatch.setattr(pb, "_FAST_IO_OK", True)
    monkeypatch.setattr(pb, "_FAST_QUERY_OK", True)
    real = pb.probe_body_io
    monkeypatch.setattr(pb, "probe_body_io", lambda fast: "broken" if fast else real(fast))
    with pytest.warns(RuntimeWarning, match="using the public API"):
        pb._check_pymunk()
    assert pb._FAST_IO_OK is False
    # the public path then serves every world, with the fast path's numbers
    from swarm_envs.core.robots import Blimp

    positions = np.array([[[1.0, 2.0], [3.0, -1.0]]])
    records = []
    for fast_ok in (False, True):
        monkeypatch.setattr(pb, "_FAST_IO_OK", fast_ok)
        worlds = pb.PymunkWorlds(1, 2, Blimp(), pb.box_walls((-5, 5, -5, 5)), 0.1)
        worlds.reset(positions, np.zeros((1, 2)))
        assert worlds._body_io.fast is fast_ok
        worlds.step(np.full((1, 2, 2), 0.5))
        records.append(worlds._records.copy())
    assert np.array_equal(records[0], records[1])
    np.testing.assert_allclose(records[0][0, :, 1:3], positions[0], atol=0.2)


def test_a_wrong_segment_query_is_caught(monkeypatch):
    if pb._CFFI is None:
        pytest.skip("this pymunk build has no cffi handles")
    monkeypatch.setattr(pb, "_FAST_QUERY_OK", True)
    real = pb.first_hit_query

    def off_by_a_bit(space):
        query = real(space)
        return lambda *args: None if query(*args) is None else query(*args) + 0.01

    monkeypatch.setattr(pb, "first_hit_query", off_by_a_bit)
    assert "direct query gives" in pb.probe_segment_query()


# ---------------------------------------------------------------------------------------- MuJoCo
@pytest.fixture
def mb():
    pytest.importorskip("mujoco")
    from swarm_envs.core import mujoco_backend

    return mujoco_backend


def test_mujoco_probe_passes_on_the_installed_mujoco(mb):
    assert mb.probe_batch_ray(fast=True) is None
    assert mb.probe_batch_ray(fast=False) is None
    assert mb._FAST_RAY_OK is True


def _patched_binding(mb, monkeypatch, ray):
    """Batch objects whose private binding's ray is replaced by ``ray(real_ray, *args)``."""

    class Proxy:
        def __init__(self, inner):
            self._inner = inner

        def __getattr__(self, name):
            return getattr(self._inner, name)

        def ray(self, *args):
            return ray(self._inner.ray, *args)

    class Batch(mb.mj_batch.Batch):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._b = Proxy(self._b)

        def ray(self, *args, **kwargs):  # the public wrapper keeps up with its own binding
            proxy, self._b = self._b, self._b._inner
            try:
                return super().ray(*args, **kwargs)
            finally:
                self._b = proxy

    monkeypatch.setattr(mb.mj_batch, "Batch", Batch)


@pytest.mark.parametrize(
    "ray, message",
    [
        (lambda real, *args: real(*args[:-1]), "raised TypeError"),  # a changed signature
        (lambda real, *args: (real(*args), args[6].fill(0.0))[0], "straight-down ranges"),
        (lambda real, *args: (real(*args), args[6].__imul__(1.001))[0], "ranges"),
    ],
)
def test_a_changed_private_ray_binding_falls_back_to_the_public_one(mb, monkeypatch, ray, message):
    monkeypatch.setattr(mb, "_FAST_RAY_OK", True)
    _patched_binding(mb, monkeypatch, ray)
    assert message in mb.probe_batch_ray(fast=True)
    assert mb.probe_batch_ray(fast=False) is None  # the public Batch.ray wraps the real one
    with pytest.warns(RuntimeWarning, match="using the public Batch.ray"):
        mb._check_mujoco()
    assert mb._FAST_RAY_OK is False
    assert mb.probe_batch_ray(fast=False) is None


def test_a_ray_casting_that_measures_wrong_fails_the_import(mb, monkeypatch):
    monkeypatch.setattr(mb, "_FAST_RAY_OK", True)
    real = mb.mj_batch.Batch.ray

    def wrong(self, *args, **kwargs):
        dist, geom = real(self, *args, **kwargs)
        return dist * 2.0, geom

    monkeypatch.setattr(mb.mj_batch.Batch, "ray", wrong)
    _patched_binding(mb, monkeypatch, lambda real_ray, *args: real_ray(*args[:-1]))
    with pytest.raises(ImportError, match=r"mujoco>=4\.0\.1,<4\.1"):
        mb._check_mujoco()


# ---------------------------------------------------------------------------------------- neat
@pytest.fixture
def trainer():
    pytest.importorskip("neat")
    import trainers.neat.checkpoints

    return trainers.neat.checkpoints


def test_neat_internals_hold_on_the_installed_neat_python(trainer):
    assert trainer.neat_internals_problems() == []
    counter = itertools.count(12)
    next(counter)
    assert trainer._peek(counter) == 13 and next(counter) == 13
    assert trainer._peek(itertools.count(2**80)) == 2**80


def test_the_neat_probe_leaves_the_global_random_state_alone(trainer):
    import random

    random.seed(5)
    state = random.getstate()
    trainer.neat_internals_problems()
    assert random.getstate() == state


@pytest.mark.parametrize(
    "break_it, message",
    [
        (
            lambda neat, mp: mp.setattr(
                neat.genome.DefaultGenomeConfig,
                "get_new_node_key",
                lambda self, nodes: max(nodes) + 1,
            ),
            "get_new_node_key drew 2",
        ),
        (
            lambda neat, mp: mp.setattr(
                neat.genome.DefaultGenomeConfig,
                "__setstate__",
                lambda self, state: self.__dict__.update(state, node_indexer=itertools.count(0)),
            ),
            "gets one back",
        ),
        (
            lambda neat, mp: mp.setattr(
                neat.DefaultReproduction,
                "__init__",
                lambda self, *a: setattr(self, "genome_indexer", iter(range(1, 10**6))),
            ),
            "genome_indexer is not an itertools.count",
        ),
    ],
)
def test_changed_neat_internals_are_reported(trainer, monkeypatch, break_it, message):
    import neat

    break_it(neat, monkeypatch)
    problems = trainer.neat_internals_problems()
    assert any(message in p for p in problems), problems


def test_a_changed_repr_of_itertools_count_is_reported(trainer, monkeypatch):
    class Counter:
        def __init__(self, start):
            self.value = start

        def __next__(self):
            self.value += 1
            return self.value - 1

        def __repr__(self):
            return f"counter<{self.value}>"

    with pytest.raises(trainer.CommandError, match="counter<3>"):
        trainer._peek(Counter(3))


def test_a_run_refuses_to_start_when_neat_internals_changed(trainer, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(trainer, "_NEAT_CHECKED", [["DefaultGenomeConfig has no node_indexer"]])
    import trainers.neat

    out = tmp_path / "run"
    assert trainers.neat.main(["--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: neat-python") and "neat-python>=2.0,<2.1" in err
    assert len(err.splitlines()) == 1
    assert not out.exists()
