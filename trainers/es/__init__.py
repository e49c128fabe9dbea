"""Evolution strategies beside NEAT: ``python -m trainers.es --algo cmaes|pgpe|openai-es``.

A fixed-topology MLP (``--hidden``, default one layer of 16 tanh units; tanh outputs mapped onto
the action Box as NEAT's are) is shared by every agent and searched as one parameter vector,
trained on the episode fitness alone, with the NEAT trainer's budgets, lockstep evaluator,
episode seeds and outputs. The algorithms come from maintained libraries
(:mod:`trainers.es.algorithms`: pycma's CMA-ES; EvoTorch's PGPE, and OpenAI-ES as its fixed-sigma
variant); the loop, checkpoints and resume are :mod:`trainers.es.evolve`; the command line
:mod:`trainers.es.command`.

The run directory gets ``run.json``, ``fitness.csv`` (generation, best, mean, std, min,
evaluations, env_steps) and ``fitness.png``, ``checkpoints/gen-XXXX.pkl.gz`` (one per generation;
``--resume RUN_DIR`` continues to the same result), ``best_policy.json`` (the final generation's
best candidate as a ``policy.json`` that ``trainers.evaluate`` runs with numpy alone),
``evaluation.json`` (it and the designed policy on 60 evaluation episodes), ``best_episode.gif``
and ``timing.json`` (the library's update against the whole generation). Bad flags: one ``error:``
line, exit status 2.
"""

from trainers.es.algorithms import ALGOS
from trainers.es.command import check_runtime, main, parse_args, resolve_settings
from trainers.es.evolve import Run, Settings, evolve, read_run_settings

__all__ = [
    "ALGOS",
    "check_runtime",
    "Run",
    "Settings",
    "evolve",
    "main",
    "parse_args",
    "read_run_settings",
    "resolve_settings",
]
