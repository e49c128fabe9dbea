"""A griffe extension (mkdocs.yml, mkdocstrings' python handler): the envs' ``raw_env`` classes.

A face module makes its ``raw_env`` at import (``raw_env = face_for(TaskClass)``: the class, its
docstring and its signature come from the task), so its source shows only an assignment. This
extension imports that face module alone and puts the class it made in place of the assignment,
with the signature the class declares (``__signature__``: the face's arguments, then the task's)
as its ``__init__``, and the first line of its docstring (``Title: summary``) as its docstring:
the env's page shows the whole spec above its API section. Forcing dynamic analysis of the whole
package instead (``force_inspection``) would import every module of ``swarm_envs``, torch and
stable-baselines3 included: some 20 s more per build.
"""

from __future__ import annotations

import inspect

import griffe


def _annotation(annotation) -> str | None:
    if annotation is inspect.Parameter.empty:
        return None
    return annotation if isinstance(annotation, str) else inspect.formatannotation(annotation)


def signature_init(cls, parent: griffe.Class) -> griffe.Function:
    """``__init__`` of griffe's class ``parent`` with the runtime signature of ``cls``."""
    parameters = [griffe.Parameter("self", kind=griffe.ParameterKind.positional_or_keyword)]
    for p in inspect.signature(cls).parameters.values():
        parameters.append(
            griffe.Parameter(
                p.name,
                annotation=_annotation(p.annotation),
                kind=griffe.ParameterKind(p.kind.description),
                default=None if p.default is inspect.Parameter.empty else repr(p.default),
            )
        )
    return griffe.Function("__init__", parameters=griffe.Parameters(*parameters), parent=parent)


class FaceEnvs(griffe.Extension):
    def on_module_members(self, *, mod: griffe.Module, agent, **kwargs) -> None:
        if isinstance(agent, griffe.Inspector):
            return
        member = mod.members.get("raw_env")
        if member is None or not member.is_attribute:
            return
        if not str(member.value or "").startswith("face_for("):
            return
        raw_env = griffe.inspect(mod.path).members["raw_env"]  # imports this module alone
        raw_env.parent = mod  # the class now lives in the statically loaded package
        runtime = griffe.dynamic_import(f"{mod.path}.raw_env")
        raw_env.set_member("__init__", signature_init(runtime, raw_env))
        summary = inspect.cleandoc(runtime.__doc__ or "").partition("\n")[0]
        raw_env.docstring = griffe.Docstring(summary, parent=raw_env)
        mod.set_member("raw_env", raw_env)
