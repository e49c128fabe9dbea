"""Reproduce the paper's Table I with one command: ``python -m trainers.reproduce``.

:mod:`trainers.reproduce.run` is the plan (each experiment's run directory, expected settings and
stages) and the runner, which trains every experiment through ``python -m trainers.neat`` (one
subprocess each); :mod:`trainers.reproduce.report` writes one seed's ``REPORT.md`` and
``results.json`` from what the run directories hold, :mod:`trainers.reproduce.seeds_report` the
across-seed report.
"""

from trainers.reproduce.run import (
    BUDGETS,
    TABLE_ROWS,
    ExperimentPlan,
    main,
    parse_args,
    parse_experiments,
    stages,
)

__all__ = [
    "BUDGETS",
    "TABLE_ROWS",
    "ExperimentPlan",
    "main",
    "parse_args",
    "parse_experiments",
    "stages",
]
