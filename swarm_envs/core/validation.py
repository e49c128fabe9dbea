"""Argument checks that raise ValueError naming the argument and what is allowed."""

from __future__ import annotations

import math
import numbers


def check_int(name: str, value, minimum: int = 1, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        allowed = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ValueError(f"{name} must be an integer {allowed}, got {value!r}")
    return int(value)


def check_float(
    name: str, value, minimum: float | None = None, positive: bool = False, allow_none=False
):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return float(value)


def check_choice(name: str, value, choices) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def check_bounds(name: str, value) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) with xmin < xmax and ymin < ymax."""
    try:
        xmin, xmax, ymin, ymax = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be (xmin, xmax, ymin, ymax), got {value!r}") from None
    if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)) or xmin >= xmax or ymin >= ymax:
        raise ValueError(f"{name} must be finite with xmin < xmax and ymin < ymax, got {value!r}")
    return xmin, xmax, ymin, ymax


def check_size(name: str, value) -> tuple[float, float]:
    """A positive side length, or a (width, height) pair of them."""
    pair = (value, value) if isinstance(value, numbers.Real) else value
    try:
        w, h = (float(v) for v in pair)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a side length or (width, height), got {value!r}"
        ) from None
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return w, h


def check_episode_length(episode_seconds, control_dt, max_cycles) -> tuple[float, int]:
    """(control_dt, control steps per episode): ``max_cycles`` when given, else the steps that
    fill ``episode_seconds`` (at least one)."""
    control_dt = check_float("control_dt", control_dt, positive=True)
    episode_seconds = check_float("episode_seconds", episode_seconds, positive=True)
    if max_cycles is None:
        return control_dt, max(1, round(episode_seconds / control_dt))
    return control_dt, check_int("max_cycles", max_cycles)
