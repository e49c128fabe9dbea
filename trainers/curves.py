"""The learning-curve file (``learning_curve.csv``) of the RL trainers and its plot.

``trainers.rl`` and ``trainers.marl`` write the same columns (:data:`CURVE_FIELDS`), evaluate
their deterministic policy on the same fixed episodes (seeds ``CURVE_SEED + i``), and plot with
:func:`plot_curve`; ``trainers.compare`` reads the files back.
"""

from __future__ import annotations

from pathlib import Path

CURVE_SEED = 2_000_000_000  # the learning curve's deterministic evaluations
# the columns of learning_curve.csv (trainers.rl_curve writes them for PPO, trainers.marl its own)
CURVE_FIELDS = [
    "env_steps",
    "agent_steps",
    "wall_seconds",
    "episodes",
    "mean_fitness",
    "eval_fitness",
]


def plot_curve(
    rows: list[dict], path: Path, title: str, designed: float | None = None, method: str = "PPO"
) -> None:
    """learning_curve.png: training episodes and deterministic evaluations against env steps (the
    legend names ``method``: "PPO" here; trainers.marl's curves have the same rows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    train = [r for r in rows if r["mean_fitness"] != ""]
    evals = [r for r in rows if r["eval_fitness"] != ""]
    ax.plot(
        [r["env_steps"] for r in train],
        [r["mean_fitness"] for r in train],
        alpha=0.6,
        label=f"{method} training episodes (stochastic)".strip(),
    )
    ax.plot(
        [r["env_steps"] for r in evals],
        [r["eval_fitness"] for r in evals],
        "o-",
        label=f"{method} deterministic policy".strip(),
    )
    if designed is not None:
        ax.axhline(designed, color="k", ls="--", label="designed policy")
    ax.set_xlabel("environment steps (world control steps)")
    ax.set_ylabel("episode fitness")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
