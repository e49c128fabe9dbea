"""How the trainers hang together: what importing them pulls in, the designed policies declared once
(by the experiments), the RL flags generated from ``rl.Args``, and the import graph: no circles, no
trainer importing another, layers that only look down (core <- tasks <- adapters <- baselines <-
trainers)."""

from __future__ import annotations

import ast
import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from trainers import rl
from trainers.experiments import EXPERIMENTS, designed_policies, get_experiment

ROOT = Path(__file__).resolve().parents[1]


def _modules_after(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_importing_the_neat_trainer_imports_neither_torch_nor_the_rl_trainer():
    pytest.importorskip("neat")
    code = (
        "import sys, trainers.neat\n"
        "assert 'torch' not in sys.modules and 'trainers.rl' not in sys.modules, "
        "sorted(m for m in sys.modules if m.startswith(('torch', 'trainers')))\n"
    )
    _modules_after(code)


def test_the_designed_policies_import_nothing_from_trainers():
    code = "import sys, baselines, baselines.wall_climb\nprint(sorted(m for m in sys.modules if m.startswith('trainers')))"
    assert _modules_after(code).strip() == "[]"


def test_every_built_in_experiment_has_a_designed_policy():
    designed = designed_policies()
    assert set(designed) == set(EXPERIMENTS)
    assert designed == {name: get_experiment(name).designed_policy() for name in EXPERIMENTS}


# ------------------------------------------------------------------------------ the import graph
PACKAGES = ("swarm_envs", "baselines", "trainers")
TRAINERS = ("trainers.neat", "trainers.rl", "trainers.marl")  # each trains; none imports another
# layer of a module (by prefix, longest first): a module may import only its own layer and below
LAYERS = {
    "swarm_envs.core": 0,
    "swarm_envs.tasks": 1,
    "swarm_envs": 2,  # the adapters (PettingZoo faces, TorchRL, SB3) and the registry
    "baselines": 3,
    "trainers": 4,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_checking_nodes(tree) -> set:
    """The nodes under ``if TYPE_CHECKING:`` (annotations only: never imported at run time)."""
    return {
        inner
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for statement in node.body
        for inner in ast.walk(statement)
    }


def import_graph() -> dict[str, set[str]]:
    """{module: the project modules it imports}, every import counted (also those inside
    functions: an import hidden in a function is still an edge), ``if TYPE_CHECKING`` ones not."""
    modules = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}

    def resolve(name: str) -> str | None:
        while name not in modules and "." in name:
            name = name.rsplit(".", 1)[0]
        return name if name in modules else None

    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        annotations_only = _type_checking_nodes(tree)
        targets = set()
        for node in ast.walk(tree):
            if node in annotations_only:
                continue
            if isinstance(node, ast.Import):
                targets |= {resolve(alias.name) for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:  # `from package import module` names the module
                    full = f"{node.module}.{alias.name}"
                    targets.add(full if full in modules else resolve(node.module))
        graph[name] = targets - {None, name}
    return graph


def _cycles(graph: dict) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(module):
        state[module] = "open"
        stack.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == "open":
                found.append([*stack[stack.index(target) :], target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module)
    return found


def _prefix(module: str, prefixes) -> str | None:
    return next((p for p in prefixes if module == p or module.startswith(p + ".")), None)


def test_no_import_circles():
    assert _cycles(import_graph()) == []


def test_no_trainer_imports_another_trainer():
    bad = [
        (module, target)
        for module, targets in import_graph().items()
        for target in targets
        if _prefix(module, TRAINERS)
        and _prefix(target, TRAINERS) not in (None, _prefix(module, TRAINERS))
    ]
    assert bad == []


def test_layers_only_look_down():
    order = sorted(LAYERS, key=len, reverse=True)
    bad = [
        (module, target)
        for module, targets in import_graph().items()
        for target in targets
        if LAYERS[_prefix(target, order)] > LAYERS[_prefix(module, order)]
    ]
    assert bad == []


def test_the_graph_sees_imports_inside_functions():
    graph = import_graph()
    # trainers.rl.trainer imports the SB3 adapter inside a function (to stay torch-free on import)
    assert "swarm_envs.sb3_vec_env" in graph["trainers.rl.trainer"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]


def test_the_rl_flags_are_the_fields_of_args():
    assert rl.parse_args([]) == rl.Args()
    parsed = rl.parse_args(
        ["--no-lr-decay", "--n-worlds", "3", "--target-kl", "0.02", "--out", "x", "--no-progress"]
    )
    assert parsed == rl.Args(lr_decay=False, n_worlds=3, target_kl=0.02, out="x", progress=False)
    with pytest.raises(ValueError, match="invalid choice"):
        rl.parse_args(["--reward", "shaped"])
    flags = {f.name for f in dataclasses.fields(rl.Args)}
    assert set(vars(rl.parse_args([]))) == set(dataclasses.asdict(rl.Args())) == flags
