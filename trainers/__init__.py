"""Trainers: NEAT (``python -m trainers.neat``), evaluation, and the RL comparison.

Modules here use absolute imports only: ``trainers.neat`` must not shadow the ``neat`` package
(neat-python) inside this package.
"""
