"""One strict parser for the numbers the project reads: arguments, reset options and file fields.

Each numeric argument of the env, the vector env, the wrappers, the profiles, the parameters and the
controllers, and each numeric field of a tuned or shipped JSON file, is read by one of these functions:

| Function | Accepts | Returns |
|----------|---------|---------|
| :func:`real` | a real number: Python ``int`` or ``float``, NumPy integer or floating scalar, or a 0-d array of one | ``float`` |
| :func:`integer` | an integer: Python ``int``, NumPy integer scalar, or a 0-d array of one | ``int`` |
| :func:`reals` | a list, tuple or 1-d array of real numbers (optionally of a given length) | ``tuple`` of ``float`` |
| :func:`flag` | ``True`` or ``False`` (Python or NumPy) | ``bool`` |
| :func:`mapping` | a mapping with string keys (a JSON object, keyword arguments) | the mapping |

Refused everywhere a number is required: ``bool`` and ``numpy.bool_`` (``True`` is not 1 kg),
``str`` and ``bytes`` (``'1234'`` is not four gains), ``complex``, ``None`` and every other type;
a float where an integer is required (``2.0`` frames); NaN and infinities, unless the caller passes
``finite=False`` (and checks them itself). Bounds are checked as documented by the caller (``low``/``high``, each open or
closed), so that one call states the whole contract of a field. The error is a ``ValueError`` that
names the field, says what it must be and shows the value it got, e.g.::

    DSC k[2] must be a finite real number > 0, got '3'
    num_envs must be an integer in [1, 262144], got 10000000 (MAX_NUM_ENVS: about 3 kB and
    0.27 ms per row; see docs/limits.md)

Messages are cheap to build whatever the value: an integer of thousands of digits is described by
its size, a long string or sequence is shortened, so a refusal never costs more than the value.

:func:`check_memory` refuses an allocation a size argument would make beyond
:data:`MEMORY_LIMIT_BYTES` before anything is allocated. The documented limits of every size are
listed in ``docs/limits.md``.

Example:
    >>> from ballbeam_gym.validation import integer, real, reals
    >>> real(np.float32(18.91), "BallBeamParams.R_a", low=0.0, low_open=True, unit="ohm")
    18.90999984741211
    >>> reals([0.5, 1, 30, 30], "DSC k", size=4, low=0.0, low_open=True)
    (0.5, 1.0, 30.0, 30.0)
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "MEMORY_LIMIT_BYTES",
    "check_memory",
    "describe",
    "flag",
    "integer",
    "mapping",
    "real",
    "reals",
]

#: The largest single allocation (bytes) a size argument may ask for (1 GiB); see
#: :func:`check_memory` and ``docs/limits.md``.
MEMORY_LIMIT_BYTES = 2**30

_REAL_SCALARS = (int, float, np.integer, np.floating)
_INTEGER_SCALARS = (int, np.integer)
_BOOLS = (bool, np.bool_)
_repr = reprlib.Repr()
_repr.maxstring = 40
_repr.maxother = 40
_repr.maxlist = _repr.maxtuple = 6


def describe(value: Any) -> str:
    """A short ``repr`` of a value for an error message, cheap whatever its size.

    Args:
        value: anything.

    Returns:
        ``repr(value)`` for small values; an integer of more than 30 digits is described by its
        size, strings and containers are shortened with ``...``.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 100:
        digits = int(value.bit_length() * math.log10(2)) + 1
        return f"{'-' if value < 0 else ''}an integer of about {digits} digits"
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    try:
        return _repr.repr(value)
    except Exception:  # a value whose repr fails is still described
        return f"a {type(value).__name__}"


def _as_scalar(value: Any) -> Any:
    """A 0-d NumPy array as its scalar; anything else unchanged."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value[()]
    return value


def _number(x: float) -> str:
    """A bound for a message: an integer exactly, a float in ``%g``."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def _interval(
    low: float | None, high: float | None, low_open: bool, high_open: bool, unit: str
) -> str:
    """`` in [low, high] unit``, `` > low unit``, ... for a message (`` (unit)`` without bounds)."""
    suffix = f" {unit}" if unit else ""
    lo, hi = ("" if b is None else _number(b) for b in (low, high))
    if low is not None and high is not None:
        return f" in {'(' if low_open else '['}{lo}, {hi}{')' if high_open else ']'}{suffix}"
    if low is not None:
        return f" {'>' if low_open else '>='} {lo}{suffix}"
    if high is not None:
        return f" {'<' if high_open else '<='} {hi}{suffix}"
    return f" ({unit})" if unit else ""


def _fail(name: str, kind: str, bounds: str, value: Any, why: str) -> ValueError:
    because = f" ({why})" if why else ""
    return ValueError(f"{name} must be {kind}{bounds}, got {describe(value)}{because}")


def _inside(
    v: float, low: float | None, high: float | None, low_open: bool, high_open: bool
) -> bool:
    if low is not None and not (v > low if low_open else v >= low):
        return False
    return high is None or (v < high if high_open else v <= high)


def real(
    value: Any,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    finite: bool = True,
    unit: str = "",
    why: str = "",
) -> float:
    """A real number, checked against its bounds.

    Args:
        value: the value to read.
        name: the field's name for the message (``"DSC k[2]"``, ``"Ball.mass"``).
        low: the lower bound, or None.
        high: the upper bound, or None.
        low_open: exclude ``low`` itself (``> low`` rather than ``>= low``).
        high_open: exclude ``high`` itself.
        finite: refuse NaN and infinities (the default); False passes them on to the caller
            (a bound refuses NaN all the same).
        unit: the unit, for the message.
        why: the reason for a limit, appended to the message.

    Returns:
        The value as a float.

    Raises:
        ValueError: naming the field, its valid values and the value given.
    """
    v = _as_scalar(value)
    kind = "a finite real number" if finite else "a real number"
    if isinstance(v, _BOOLS) or not isinstance(v, _REAL_SCALARS):
        raise _fail(name, kind, _interval(low, high, low_open, high_open, unit), value, why)
    try:
        x = float(v)
    except OverflowError:  # a Python int beyond float's range
        x = math.inf if v > 0 else -math.inf
    if (finite and not math.isfinite(x)) or not _inside(x, low, high, low_open, high_open):
        raise _fail(name, kind, _interval(low, high, low_open, high_open, unit), value, why)
    return x


def integer(
    value: Any,
    name: str,
    *,
    low: int | None = None,
    high: int | None = None,
    unit: str = "",
    why: str = "",
) -> int:
    """An integer (never a float, even an integral one, nor a bool), checked against its bounds.

    Args:
        value: the value to read.
        name: the field's name for the message.
        low: the smallest value allowed, or None.
        high: the largest value allowed, or None.
        unit: the unit, for the message.
        why: the reason for a limit, appended to the message.

    Returns:
        The value as a Python int.

    Raises:
        ValueError: naming the field, its valid values and the value given.
    """
    v = _as_scalar(value)
    if (
        isinstance(v, _BOOLS)
        or not isinstance(v, _INTEGER_SCALARS)
        or not _inside(int(v), low, high, False, False)
    ):
        raise _fail(name, "an integer", _interval(low, high, False, False, unit), value, why)
    return int(v)


def reals(
    value: Any,
    name: str,
    *,
    size: int | None = None,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    finite: bool = True,
    unit: str = "",
    why: str = "",
) -> tuple[float, ...]:
    """A sequence of real numbers, each read by :func:`real` with the same bounds.

    Args:
        value: a list, a tuple or a 1-d NumPy array (a string, a mapping or a set is not).
        name: the field's name; element i is named ``name[i]`` in messages.
        size: the number of elements required, or None for any.
        low: as :func:`real`, for every element.
        high: as :func:`real`.
        low_open: as :func:`real`.
        high_open: as :func:`real`.
        finite: as :func:`real`.
        unit: as :func:`real`.
        why: as :func:`real`.

    Returns:
        The elements as a tuple of floats.

    Raises:
        ValueError: for another kind of container or another length (naming the field), or for
            the first bad element (naming it, ``name[i]``).
    """
    many = f"{size} real numbers" if size is not None else "real numbers"
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or (size is not None and value.shape != (size,)):
            raise ValueError(
                f"{name} must be a sequence of {many}, got an array of shape {value.shape}"
            )
        if value.dtype.kind in "fiu":  # the common case, checked in one pass
            x = value.astype(np.float64)
            ok = np.isfinite(x) if finite else np.ones(x.shape, dtype=bool)
            if low is not None:
                ok &= (x > low) if low_open else (x >= low)
            if high is not None:
                ok &= (x < high) if high_open else (x <= high)
            if ok.all():
                return tuple(x.tolist())
        items: Sequence[Any] = list(value)
    elif isinstance(value, (list, tuple)):
        items = value
    else:
        raise ValueError(f"{name} must be a sequence of {many}, got {describe(value)}")
    if size is not None and len(items) != size:
        raise ValueError(
            f"{name} must be a sequence of {many}, got {len(items)}: {describe(value)}"
        )
    bounds = dict(
        low=low,
        high=high,
        low_open=low_open,
        high_open=high_open,
        finite=finite,
        unit=unit,
        why=why,
    )
    return tuple(real(v, f"{name}[{i}]", **bounds) for i, v in enumerate(items))  # type: ignore[arg-type]


def flag(value: Any, name: str) -> bool:
    """A boolean: ``True`` or ``False`` (Python or NumPy), never a number or a string.

    Args:
        value: the value to read.
        name: the field's name for the message.

    Returns:
        The value as a Python bool.

    Raises:
        ValueError: naming the field, for anything else.
    """
    v = _as_scalar(value)
    if not isinstance(v, _BOOLS):
        raise ValueError(f"{name} must be True or False, got {describe(value)}")
    return bool(v)


def check_memory(nbytes: int, what: str, limit: int = MEMORY_LIMIT_BYTES) -> None:
    """Refuse an allocation beyond ``limit`` bytes, before it is made.

    Args:
        nbytes: the bytes the allocation would take (an estimate from the sizes asked for).
        what: what would be allocated and from which arguments, for the message.
        limit: the cap (bytes); default :data:`MEMORY_LIMIT_BYTES`.

    Raises:
        ValueError: naming ``what``, the memory it would take and the limit.
    """
    if nbytes > limit:
        raise ValueError(
            f"{what} would take {nbytes / 2**30:.3g} GiB, beyond the limit of {limit / 2**30:g} GiB "
            "for one array (ballbeam_gym.validation.MEMORY_LIMIT_BYTES; see docs/limits.md)"
        )


def mapping(value: Any, name: str) -> Mapping[str, Any]:
    """A mapping with string keys (a JSON object, keyword arguments).

    Args:
        value: the value to read.
        name: the field's name for the message.

    Returns:
        The value.

    Raises:
        ValueError: naming the field, for anything else or a key that is not a string.
    """
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a mapping (a dict), got {describe(value)}")
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        raise ValueError(f"{name} must have string keys, got the key {describe(bad[0])}")
    return value
