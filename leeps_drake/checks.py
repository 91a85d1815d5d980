"""Config validation helpers: one ValueError line naming the field and what it must be. Free of
pydrake and torch, so that every config dataclass can use them."""
from __future__ import annotations

import numbers


def check(ok: bool, message: str) -> None:
    """Raises ValueError(message) unless ok (config validation: one line naming the field)."""
    if not ok:
        raise ValueError(message)


def check_number(name: str, value, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False, integer: bool = False) -> None:
    """`value` is a finite number (an integer if `integer`) in [low, high] ((low, high] if
    low_open); otherwise ValueError naming `name` and the bound."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    ok = v == v and abs(v) != float("inf") and (not integer or v == int(v))
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v <= high
    if not ok:
        kind = "an integer" if integer else "finite"
        lo = "" if low is None else f" {'>' if low_open else '>='} {low}"
        hi = "" if high is None else f"{' and' if lo else ''} <= {high}"
        raise ValueError(f"{name} must be {kind}{lo}{hi}, got {value!r}")


def check_interval(name: str, values, *, low: float | None = None, low_open: bool = False,
                   integer: bool = False) -> None:
    """`values` is [lo, hi] with lo <= hi, both as check_number asks."""
    if not isinstance(values, (list, tuple)) or len(values) != 2:
        raise ValueError(f"{name} must be a [low, high] pair, got {values!r}")
    for v in values:
        check_number(name, v, low=low, low_open=low_open, integer=integer)
    check(values[0] <= values[1], f"{name} must have low <= high, got {list(values)}")
