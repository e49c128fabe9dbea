"""Argument checks that raise ValueError naming the argument and what is allowed.

The rule every face follows: a wrong type or a wrong value raises ``ValueError`` whose message names
the argument and what is allowed, before anything is built. Numbers must be real numbers (``bool``
is not one), flags must be real booleans (``bool`` or ``numpy.bool_``), sizes and regions are numbers
or tuples of them (never strings), and what cannot be simulated is refused up front: see the limits
below, which the faces' docstrings state.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

# Limits on what one world may need. A safe rule: nothing that makes one world need more than about
# 1 GiB, nor an episode of more than 10**7 control steps.
MAX_WORLD_BYTES = 1 << 30
MAX_EPISODE_STEPS = 10**7
# Agents per world. Area Coverage senses large swarms on a cell grid (memory linear in N) and goes
# to MAX_AGENTS. Surround Target (placement quadratic in N) and Wall Climb (a MuJoCo body per
# agent, untested beyond) stop at MAX_AGENTS_SMALL; Maze has its own, lower limit.
MAX_AGENTS = 16_384
MAX_AGENTS_SMALL = 4096
MAX_K = 1024  # k-tant sectors
MAX_LENGTH = 1e4  # metres: arena sides, region coordinates, ranges, cell sizes (10 km)
MAX_NOISE = 1e4  # sensor noise std, beyond every observation bound
MIN_CONTROL_DT, MAX_CONTROL_DT = 1e-4, 10.0  # seconds per control step
MAX_THREADS = 1024

_REAL_KINDS = frozenset("fiu")  # numpy dtype kinds of real numbers (bool is "b")


def _show(value) -> str:
    """repr of a value, shortened (a huge int or array must not flood the message)."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond Python's str() digit limit
        return f"<{type(value).__name__} too large to print>"
    return text if len(text) <= 80 else text[:60] + f"... ({type(value).__name__})"


def is_real(value) -> bool:
    """A real number: int, float or a numpy number; ``bool`` and ``numpy.bool_`` excluded."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_int(value) -> bool:
    """An integer (Python or numpy); ``bool`` and ``numpy.bool_`` excluded."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def check_int(name: str, value, minimum: int = 1, maximum: int | None = None) -> int:
    if not is_int(value) or value < minimum or (maximum is not None and value > maximum):
        allowed = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ValueError(f"{name} must be an integer {allowed}, got {_show(value)}")
    return int(value)


def check_float(
    name: str,
    value,
    minimum: float | None = None,
    positive: bool = False,
    allow_none=False,
    maximum: float | None = None,
):
    if value is None and allow_none:
        return None
    number = None
    if is_real(value):
        try:
            number = float(value)
        except (OverflowError, TypeError, ValueError):  # an int beyond float64, an odd Real
            number = None
    if number is None or not math.isfinite(number):
        what = "None or a finite number" if allow_none else "a finite number"
        raise ValueError(f"{name} must be {what}, got {_show(value)}")
    if positive and number <= 0:
        raise ValueError(f"{name} must be > 0, got {_show(value)}")
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be >= {minimum:g}, got {_show(value)}")
    if maximum is not None and number > maximum:
        raise ValueError(f"{name} must be <= {maximum:g}, got {_show(value)}")
    return number


def check_length(name: str, value, allow_none=False):
    """A length in metres in (0, MAX_LENGTH]."""
    return check_float(name, value, positive=True, allow_none=allow_none, maximum=MAX_LENGTH)


def check_noise(name: str, value) -> float:
    """A noise standard deviation in [0, MAX_NOISE]."""
    return check_float(name, value, minimum=0.0, maximum=MAX_NOISE)


def check_bool(name: str, value, allow_none=False):
    """A real boolean (``bool`` or ``numpy.bool_``): not 0/1, not a string, not a list."""
    if value is None and allow_none:
        return None
    if not isinstance(value, (bool, np.bool_)):
        what = "True, False or None" if allow_none else "True or False"
        raise ValueError(f"{name} must be {what} (a bool), got {_show(value)}")
    return bool(value)


def check_choice(name: str, value, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {_show(value)}")
    return value


def check_seed(name: str, value):
    """None or a non-negative integer (Python or numpy; not bool), as Gymnasium's reset takes."""
    if value is None:
        return None
    if not is_int(value) or value < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {_show(value)}")
    return int(value)


def _numbers(name: str, value, count: int, form: str) -> tuple[float, ...]:
    """``count`` finite real numbers from a tuple, list or 1-D array (never a string)."""
    if isinstance(value, np.ndarray):
        items = list(value) if value.ndim == 1 else None
    elif isinstance(value, (tuple, list)):
        items = list(value)
    else:
        items = None
    if items is None or len(items) != count or not all(is_real(v) for v in items):
        raise ValueError(f"{name} must be {form} (real numbers), got {_show(value)}")
    try:
        numbers_ = tuple(float(v) for v in items)
    except (OverflowError, TypeError, ValueError):
        numbers_ = (math.inf,)
    if not all(math.isfinite(v) for v in numbers_):
        raise ValueError(f"{name} must be {form} of finite numbers, got {_show(value)}")
    return numbers_


def check_bounds(name: str, value) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) with xmin < xmax and ymin < ymax, coordinates within MAX_LENGTH."""
    xmin, xmax, ymin, ymax = _numbers(name, value, 4, "(xmin, xmax, ymin, ymax)")
    if xmin >= xmax or ymin >= ymax:
        raise ValueError(f"{name} must have xmin < xmax and ymin < ymax, got {_show(value)}")
    if max(abs(xmin), abs(xmax), abs(ymin), abs(ymax)) > MAX_LENGTH:
        raise ValueError(
            f"{name} coordinates must be within +-{MAX_LENGTH:g} m, got {_show(value)}"
        )
    return xmin, xmax, ymin, ymax


def check_size(name: str, value) -> tuple[float, float]:
    """A side length in (0, MAX_LENGTH] m, or a (width, height) pair of them."""
    if is_real(value):
        pair = (check_length(name, value),) * 2
    else:
        pair = _numbers(name, value, 2, "a side length or (width, height)")
    w, h = pair
    if not (0 < w <= MAX_LENGTH and 0 < h <= MAX_LENGTH):
        raise ValueError(f"{name} must be in (0, {MAX_LENGTH:g}] m, got {_show(value)}")
    return w, h


def check_episode_length(episode_seconds, control_dt, max_cycles) -> tuple[float, int]:
    """(control_dt, control steps per episode): ``max_cycles`` when given, else the steps that
    fill ``episode_seconds`` (at least one). At most MAX_EPISODE_STEPS steps."""
    control_dt = check_float(
        "control_dt", control_dt, minimum=MIN_CONTROL_DT, maximum=MAX_CONTROL_DT
    )
    episode_seconds = check_float("episode_seconds", episode_seconds, positive=True)
    if max_cycles is None:
        ratio = episode_seconds / control_dt  # finite: control_dt >= MIN_CONTROL_DT
        if not ratio <= MAX_EPISODE_STEPS + 0.5:
            raise ValueError(
                f"episode_seconds / control_dt must be at most {MAX_EPISODE_STEPS} steps, got "
                f"episode_seconds={_show(episode_seconds)}, control_dt={_show(control_dt)}"
            )
        return control_dt, max(1, round(ratio))
    return control_dt, check_int("max_cycles", max_cycles, maximum=MAX_EPISODE_STEPS)


def as_real_array(name: str, value) -> np.ndarray:
    """``value`` as a float64 array when it holds real numbers only; else ValueError naming ``name``.

    Strings, bools, complex numbers, None and other objects are refused (never read as numbers);
    so is a Python int too large for float64. Finiteness and shape are the caller's to check.
    """
    if isinstance(value, np.ndarray):
        array = value
    elif isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be real numbers (int or float), got {_show(value)}")
    else:
        try:
            array = np.asarray(value)
        except (ValueError, TypeError, OverflowError):
            raise ValueError(
                f"{name} must be an array of real numbers, got {_show(value)}"
            ) from None
        if array.dtype.kind in _REAL_KINDS and array.size:
            # a list may mix bools into numbers ([True, 0.5] becomes float64): look at the items
            array = np.asarray(value, dtype=object)
    kind = array.dtype.kind
    if kind == "O":
        flat = array.reshape(-1)
        for item in flat:
            if not is_real(item):
                raise ValueError(
                    f"{name} must be real numbers (int or float), got an item {_show(item)}"
                )
        try:
            values = [float(item) for item in flat]
        except OverflowError:
            raise ValueError(f"{name} holds an integer too large for float64") from None
        return np.array(values, dtype=np.float64).reshape(array.shape)
    if kind not in _REAL_KINDS:
        raise ValueError(
            f"{name} must be real numbers (int or float), got an array of dtype {array.dtype}"
        )
    return array.astype(np.float64, copy=False)
