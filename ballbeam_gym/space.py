"""Search spaces: the free design parameters of a controller and their ranges, for tuning.

Each classical controller declares its own as ``search_space`` beside its defaults (see each
class's docstring). A :class:`Dimension` is one scalar, mapped onto a constructor argument or onto
one element of a tuple argument (``k[0]`` for DSC's k1); :func:`build_kwargs` turns the values a
tuner proposes into the constructor's keyword arguments, the rest staying at their defaults.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ballbeam_gym.validation import flag, integer, real

__all__ = ["Dimension", "build_kwargs", "space_bounds"]


@dataclass(frozen=True)
class Dimension:
    """One tunable scalar.

    Attributes:
        name: its name in a study (``"k1"``).
        low: the lower bound (in the argument's unit), a real number (an integer for an integer
            dimension).
        high: the upper bound, > low.
        log: sample on a log scale (a gain spanning decades).
        argument: the constructor argument it sets (``"k"``).
        index: the element of a tuple argument it sets, or None for a scalar argument.
        integer: an integer parameter (a horizon).
    """

    name: str
    low: float
    high: float
    log: bool = False
    argument: str = ""
    index: int | None = None
    integer: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a dimension's name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "log", flag(self.log, f"dimension {self.name!r} log"))
        object.__setattr__(self, "integer", flag(self.integer, f"dimension {self.name!r} integer"))
        read = integer if self.integer else real
        low = read(self.low, f"dimension {self.name!r} low")
        high = read(self.high, f"dimension {self.name!r} high")
        if not low < high:
            raise ValueError(f"dimension {self.name!r} needs low < high, got {low}, {high}")
        if self.log and low <= 0.0:
            raise ValueError(f"log dimension {self.name!r} needs low > 0, got {low}")
        if self.index is not None:
            object.__setattr__(
                self, "index", integer(self.index, f"dimension {self.name!r} index", low=0)
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        if not self.argument:
            object.__setattr__(self, "argument", self.name)


def build_kwargs(
    cls: type, space: Sequence[Dimension], values: Mapping[str, Any]
) -> dict[str, Any]:
    """Constructor keyword arguments of ``cls`` from a point of its search space.

    Tuple arguments start from the constructor's default and get the proposed elements.

    Args:
        cls: the controller class.
        space: its dimensions.
        values: ``{dimension name: value}``; missing dimensions keep their defaults.

    Returns:
        The keyword arguments (tuples as tuples).

    Raises:
        ValueError: for a value that is not a real number (an integer for an integer dimension),
            one outside its dimension's range, or an unknown dimension.
    """
    dims = {d.name: d for d in space}
    unknown = set(values) - set(dims)
    if unknown:
        raise ValueError(
            f"unknown dimension(s) {sorted(unknown)} of {cls.__name__}; valid are {sorted(dims)}"
        )
    defaults = {
        p.name: p.default
        for p in inspect.signature(cls.__init__).parameters.values()
        if p.default is not inspect.Parameter.empty
    }
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        d = dims[name]
        label, why = f"{cls.__name__} dimension {name}", "outside the search space"
        if d.integer:
            v: float = integer(value, label, low=int(d.low), high=int(d.high), why=why)
        else:
            v = real(value, label, low=d.low, high=d.high, why=why)
        if d.index is None:
            kwargs[d.argument] = v
        else:
            current = list(kwargs.get(d.argument, defaults[d.argument]))
            current[d.index] = v
            kwargs[d.argument] = tuple(current)
    return kwargs


def space_bounds(space: Sequence[Dimension]) -> list[dict[str, Any]]:
    """Points at the edges of a space: each dimension at its low and its high bound in turn.

    The other dimensions sit at their mid-points (geometric for log dimensions); a test builds a
    controller at each point.
    """
    mid = {d.name: (math.sqrt(d.low * d.high) if d.log else 0.5 * (d.low + d.high)) for d in space}
    mid = {d.name: round(mid[d.name]) if d.integer else mid[d.name] for d in space}
    points = []
    for d in space:
        for bound in (d.low, d.high):
            points.append({**mid, d.name: bound})
    return points
