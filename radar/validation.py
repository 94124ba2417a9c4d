"""Validation helpers shared by every config and scene type.

Each helper raises a ValueError that names the owner, the field, the value and
the allowed range, so a bad setting is reported at the edge instead of as a
crash deep in numpy or a silent NaN.

Two ways to use them. A ``__post_init__`` can call ``require_*`` directly (for
checks that relate several fields). Or a dataclass field declares its own bound
where it is defined, ``dataclasses.field`` metadata made by ``bounded``,
``optional_bounded``, ``integer``, ``positive``, ``one_of``, ``flag`` or
``nested``, and ``__post_init__`` calls ``validate_fields(self)`` once: the
bound then sits beside the default and the field's name is not written twice.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterable
from numbers import Integral, Real
from typing import Any

import numpy as np


def _fmt(owner: str, field: str) -> str:
    return f"{owner}.{field}" if owner else field


def require_real(owner: str, field: str, value: object) -> float:
    """Return ``value`` as a finite float, or raise naming the field."""
    if type(value) is float and math.isfinite(value):  # the common case, fast
        return value
    if isinstance(value, bool) or not isinstance(value, Real | np.floating | np.integer):
        raise ValueError(f"{_fmt(owner, field)} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{_fmt(owner, field)} must be finite, got {value!r}")
    return out


def require_range(
    owner: str,
    field: str,
    value: object,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Return ``value`` as a float inside [lo, hi] (or open ends), else raise."""
    out = require_real(owner, field, value)
    below = out <= lo if lo_open else out < lo
    above = out >= hi if hi_open else out > hi
    if below or above:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise ValueError(
            f"{_fmt(owner, field)} must be in {left}{lo:g}, {hi:g}{right}, got {value!r}"
        )
    return out


def require_positive(owner: str, field: str, value: object) -> float:
    """A finite float strictly above zero."""
    return require_range(owner, field, value, 0.0, math.inf, lo_open=True)


def require_int(
    owner: str, field: str, value: object, lo: int | None = None, hi: int | None = None
) -> int:
    """An integer (not a bool) inside [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, Integral | np.integer):
        raise ValueError(f"{_fmt(owner, field)} must be an integer, got {value!r}")
    out = int(value)
    if (lo is not None and out < lo) or (hi is not None and out > hi):
        lo_s = "-inf" if lo is None else str(lo)
        hi_s = "inf" if hi is None else str(hi)
        raise ValueError(f"{_fmt(owner, field)} must be in [{lo_s}, {hi_s}], got {value!r}")
    return out


def require_choice(owner: str, field: str, value: object, choices: Iterable[object]) -> object:
    """One of ``choices``."""
    options = tuple(choices)
    if value not in options:
        listed = ", ".join(repr(c) for c in options)
        raise ValueError(f"{_fmt(owner, field)} must be one of {listed}, got {value!r}")
    return value


def require_generator(rng: object, field: str = "rng") -> np.random.Generator:
    """Randomness only through a passed numpy Generator (same seed, same result)."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(
            f"{field} must be a numpy.random.Generator (numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


#: The ``dataclasses.field`` metadata key that holds a field's check.
CHECK = "check"


def _field(default: Any, check: Callable[[str, str, Any], Any]) -> Any:
    return dataclasses.field(default=default, metadata={CHECK: check})


def bounded(default: float, lo: float = -math.inf, hi: float = math.inf, *,
            lo_open: bool = False, hi_open: bool = False) -> Any:
    """A real field in [lo, hi] (open ends on request), checked by ``validate_fields``."""
    return _field(default, functools.partial(require_range, lo=lo, hi=hi, lo_open=lo_open,
                                             hi_open=hi_open))


def positive(default: float) -> Any:
    """A finite real field strictly above zero."""
    return _field(default, require_positive)


def integer(default: int, lo: int | None = None, hi: int | None = None) -> Any:
    """An integer field (not a bool) in [lo, hi]."""
    return _field(default, functools.partial(require_int, lo=lo, hi=hi))


def one_of(default: object, choices: Iterable[object]) -> Any:
    """A field that takes one of ``choices``."""
    return _field(default, functools.partial(require_choice, choices=tuple(choices)))


def optional_bounded(lo: float = -math.inf, hi: float = math.inf, *, default: float | None = None,
                     lo_open: bool = False, hi_open: bool = False) -> Any:
    """A real field that may be None ("not set", the default unless ``default`` is given);
    when set, in [lo, hi]."""
    check = functools.partial(require_range, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open)
    return _field(default, functools.partial(_unless_none, check=check))


def _unless_none(owner: str, field: str, value: object, *, check: Callable) -> Any:
    return None if value is None else check(owner, field, value)


def require_bool(owner: str, field: str, value: object) -> bool:
    """A bool (not 0/1 or a string: a YAML "false" would read as true)."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{_fmt(owner, field)} must be a bool, got {value!r}")
    return bool(value)


def flag(default: bool) -> Any:
    """A bool field."""
    return _field(default, require_bool)


def require_instance(owner: str, field: str, value: object, *, cls: type) -> Any:
    """An instance of ``cls``."""
    if not isinstance(value, cls):
        raise ValueError(f"{_fmt(owner, field)} must be a {cls.__name__}, got {value!r}")
    return value


def nested(cls: type) -> Any:
    """A field holding a settings object of type ``cls``, by default ``cls()``."""
    return dataclasses.field(default_factory=cls,
                             metadata={CHECK: functools.partial(require_instance, cls=cls)})


def validate_fields(obj: Any) -> None:
    """Check every field of the dataclass instance ``obj`` that declares a bound, in
    declaration order, and store the checked value (a float for a real, an int for an
    integer), so a numpy scalar or an int given for a real is normalised once.

    Raises the ``require_*`` helpers' ValueError, owned by the class's name.
    """
    owner = type(obj).__name__
    for f in dataclasses.fields(obj):
        check = f.metadata.get(CHECK)
        if check is not None:
            object.__setattr__(obj, f.name, check(owner, f.name, getattr(obj, f.name)))
