"""Reference profiles y_d(t): the setpoint of an episode as a function of time.

The paper balances the ball at a constant y_d = 0.2 m, and its designs carry the reference's
derivative: x̄2 = -k1 S1 + ẏ_d in (14) and (34). A profile gives both, on floats (one env) and on
arrays (a batch of rows or a whole time axis):

| Profile | y_d(t) (m) | ẏ_d(t) (m/s) | ÿ_d(t) (m/s²) |
|---------|------------|--------------|---------------|
| :class:`Constant` (target) | target | 0 | 0 |
| :class:`Sine` (center, amplitude, period, phase) | center + amplitude sin(2 pi t / period + phase) | its derivative | its 2nd |
| :class:`Square` (low, high, period, start_high) | low and high in turn, each a half period | 0 (see below) | 0 |
| :class:`Ramp` (start, end, t_start, t_end) | start, linear to end on [t_start, t_end] | the slope on it, else 0 | 0 |

``BallBeam-v1``'s observation carries ẏ_d and ÿ_d exactly (:meth:`Reference.rate`,
:meth:`Reference.accel`), and optionally a preview of y_d's next values
(:mod:`ballbeam_gym.env`); :meth:`Reference.rate_bound` and :meth:`Reference.accel_bound` are
their largest magnitudes, which the env checks against its observation bounds.

``BallBeam-v0`` and the vector env accept a profile as ``target`` (constructor argument or reset
option, one per row in the vector env); the observation's last component is y_d at the sample's
time, and the reward tracks it. A square wave's jumps are steps of the setpoint: ``rate`` is 0
almost everywhere and undefined at the jump, which is how the classical controllers treat it.

Every profile validates its fields at construction (real numbers, never bools or strings; see
:mod:`ballbeam_gym.validation`) and refuses any whose value or rate would overflow or underflow
at any time of any episode (``0 <= t <= MAX_EPISODE_SECONDS``, an hour): a period so short that
``2 pi t / period`` or the rate overflows, a half period that underflows to 0, a ramp so steep
that its slope overflows. It reports the range it sweeps over an episode
(:meth:`Reference.bounds`, computed from the formula rather than sampled), which the envs check
against the beam (0 < y_d < l) up to the time of the episode's last step.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from . import _xp as xp
from .integrator import MAX_EPISODE_SECONDS
from .validation import describe, flag, real

__all__ = [
    "REFERENCES",
    "Constant",
    "Ramp",
    "Reference",
    "Sine",
    "Square",
    "reference_from_dict",
]


_TWO_PI = 2.0 * math.pi
#: Angles (rad) beyond which :meth:`Sine.bounds` takes the full range rather than the arc's.
_ARC_PRECISE = 2.0**30


def _set(profile: Any, name: str, unit: str, **bounds: Any) -> float:
    """Read a field of a frozen profile with :func:`~ballbeam_gym.validation.real`, store the float."""
    value = real(getattr(profile, name), f"{type(profile).__name__}.{name}", unit=unit, **bounds)
    object.__setattr__(profile, name, value)
    return value


def _overflow(profile: Any, what: str) -> ValueError:
    return ValueError(
        f"{profile!r}: {what} overflows or underflows; a profile's value and rate must be finite "
        f"at every time 0 <= t <= {MAX_EPISODE_SECONDS:g} s (MAX_EPISODE_SECONDS, the longest "
        "episode; see docs/limits.md)"
    )


class Reference(ABC):
    """A setpoint profile y_d(t) (m); see the module docstring."""

    #: Short name used in tables and in :func:`reference_from_dict`.
    kind: ClassVar[str]

    @abstractmethod
    def value(self, t: Any) -> Any:
        """y_d at time t (s since reset): a float for a float, an array for an array (m)."""

    @abstractmethod
    def rate(self, t: Any) -> Any:
        """ẏ_d at time t (m/s), shaped like t."""

    def accel(self, t: Any) -> Any:
        """ÿ_d at time t (m/s²), shaped like t: 0 for a piecewise-linear profile."""
        return 0.0 if isinstance(t, float) else np.zeros(np.shape(t))

    def rate_bound(self) -> float:
        """The largest |ẏ_d| at any time (m/s): 0 unless a profile says otherwise."""
        return 0.0

    def accel_bound(self) -> float:
        """The largest |ÿ_d| at any time (m/s²): 0 unless a profile says otherwise."""
        return 0.0

    @abstractmethod
    def bounds(self, t_end: float | None = None) -> tuple[float, float]:
        """The smallest and the largest value y_d takes over ``0 <= t <= t_end`` (m).

        Args:
            t_end: the end of the time range (s), >= 0; None for every ``t >= 0``.
        """

    @property
    def is_constant(self) -> bool:
        """Whether y_d never changes (the envs then skip evaluating it)."""
        return False

    def as_dict(self) -> dict[str, Any]:
        """The profile as plain data, ``{"kind": ..., **fields}`` (see :func:`reference_from_dict`)."""
        return {"kind": self.kind, **asdict(self)}  # type: ignore[call-overload]


@dataclass(frozen=True)
class Constant(Reference):
    """A constant setpoint.

    Attributes:
        target: y_d (m).
    """

    kind: ClassVar[str] = "constant"
    target: float

    def __post_init__(self) -> None:
        _set(self, "target", "m")

    def value(self, t: Any) -> Any:
        """See :meth:`Reference.value`."""
        return self.target if isinstance(t, float) else np.full(np.shape(t), self.target)

    def rate(self, t: Any) -> Any:
        """See :meth:`Reference.rate`."""
        return 0.0 if isinstance(t, float) else np.zeros(np.shape(t))

    def bounds(self, t_end: float | None = None) -> tuple[float, float]:
        """See :meth:`Reference.bounds`."""
        return self.target, self.target

    @property
    def is_constant(self) -> bool:
        """Always True."""
        return True


@dataclass(frozen=True)
class Sine(Reference):
    """``y_d = center + amplitude sin(2 pi t / period + phase)``.

    Attributes:
        center: mean value (m).
        amplitude: amplitude (m), >= 0.
        period: period (s), > 0.
        phase: phase at t = 0 (rad).
    """

    kind: ClassVar[str] = "sine"
    center: float
    amplitude: float
    period: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        center = _set(self, "center", "m")
        amplitude = _set(self, "amplitude", "m", low=0.0)
        period = _set(self, "period", "s", low=0.0, low_open=True)
        _set(self, "phase", "rad")
        w = _TWO_PI / period
        if not math.isfinite(w):
            raise _overflow(self, "the angular frequency 2 pi / period")
        if not (math.isfinite(center - amplitude) and math.isfinite(center + amplitude)):
            raise _overflow(self, "center +- amplitude")
        # w * w finite (checked here whatever the amplitude) bounds w by 1.3e154 rad/s, so the
        # angle w t + phase stays finite over any episode (MAX_EPISODE_SECONDS) as well.
        if not (math.isfinite(w * w) and math.isfinite(amplitude * w * w)):
            raise _overflow(self, "the rate and acceleration amplitudes amplitude w, amplitude w^2")

    def value(self, t: Any) -> Any:
        """See :meth:`Reference.value`."""
        w = 2.0 * math.pi / self.period
        return self.center + self.amplitude * xp.sin(w * t + self.phase)

    def rate(self, t: Any) -> Any:
        """See :meth:`Reference.rate`."""
        w = 2.0 * math.pi / self.period
        return self.amplitude * w * xp.cos(w * t + self.phase)

    def accel(self, t: Any) -> Any:
        """See :meth:`Reference.accel`: ``-amplitude w² sin(w t + phase)``."""
        w = 2.0 * math.pi / self.period
        return -self.amplitude * w * w * xp.sin(w * t + self.phase)

    def rate_bound(self) -> float:
        """``amplitude w`` (m/s)."""
        return self.amplitude * _TWO_PI / self.period

    def accel_bound(self) -> float:
        """``amplitude w²`` (m/s²)."""
        w = _TWO_PI / self.period
        return self.amplitude * w * w

    def bounds(self, t_end: float | None = None) -> tuple[float, float]:
        """See :meth:`Reference.bounds`: the extremes of the sine on its arc of angles."""
        full = self.center - self.amplitude, self.center + self.amplitude
        if t_end is None or self.amplitude == 0.0:
            return full
        w = _TWO_PI / self.period
        start, end = self.phase, w * float(t_end) + self.phase
        # A whole period, or angles so large that their rounding blurs the arc: the full range.
        if end - start >= _TWO_PI or max(abs(start), abs(end)) > _ARC_PRECISE:
            return full
        values = [self.value(0.0), self.value(float(t_end))]
        # The extremes sin = +-1 inside the arc, at pi/2 + k pi (at most two in less than 2 pi).
        first = math.ceil((start - 0.5 * math.pi) / math.pi)
        for k in range(first, first + 3):
            if 0.5 * math.pi + k * math.pi <= end:
                values.append(full[1] if k % 2 == 0 else full[0])
        return min(values), max(values)


@dataclass(frozen=True)
class Square(Reference):
    """Steps between two setpoints every half period.

    ``y_d = high`` for ``t`` in ``[0, period/2)`` when ``start_high``, else ``low``; then the two
    alternate every ``period / 2``.

    Attributes:
        low: the lower setpoint (m).
        high: the upper setpoint (m), >= low.
        period: period (s), > 0.
        start_high: start on ``high`` rather than ``low``.
    """

    kind: ClassVar[str] = "square"
    low: float
    high: float
    period: float
    start_high: bool = False

    def __post_init__(self) -> None:
        _set(self, "low", "m")
        _set(self, "high", "m")
        period = _set(self, "period", "s", low=0.0, low_open=True)
        object.__setattr__(self, "start_high", flag(self.start_high, "Square.start_high"))
        if self.high < self.low:
            raise ValueError(f"Square needs low <= high, got low={self.low!r}, high={self.high!r}")
        half = 0.5 * period
        if not (half > 0.0 and math.isfinite(MAX_EPISODE_SECONDS / half)):
            raise _overflow(self, "the half period, or t / (period / 2)")

    def value(self, t: Any) -> Any:
        """See :meth:`Reference.value`."""
        half = 0.5 * self.period
        if isinstance(t, float):
            upper = (math.floor(t / half) % 2 == 0) == self.start_high
            return self.high if upper else self.low
        upper = (np.floor(np.asarray(t, dtype=np.float64) / half) % 2 == 0) == self.start_high
        return np.where(upper, self.high, self.low)

    def rate(self, t: Any) -> Any:
        """See :meth:`Reference.rate`: 0 (a step has no derivative)."""
        return 0.0 if isinstance(t, float) else np.zeros(np.shape(t))

    def bounds(self, t_end: float | None = None) -> tuple[float, float]:
        """See :meth:`Reference.bounds`: the first level alone while t_end is in the first half period."""
        if t_end is not None and float(t_end) / (0.5 * self.period) < 1.0:
            first = self.high if self.start_high else self.low
            return first, first
        return self.low, self.high


@dataclass(frozen=True)
class Ramp(Reference):
    """``start`` until ``t_start``, then linear to ``end`` at ``t_end``, then ``end``.

    Attributes:
        start: the setpoint before the ramp (m).
        end: the setpoint after it (m).
        t_start: start of the ramp (s), >= 0.
        t_end: end of the ramp (s), > t_start.
    """

    kind: ClassVar[str] = "ramp"
    start: float
    end: float
    t_start: float
    t_end: float

    def __post_init__(self) -> None:
        for name, unit in (("start", "m"), ("end", "m"), ("t_start", "s"), ("t_end", "s")):
            _set(self, name, unit)
        if self.t_start < 0.0 or self.t_end <= self.t_start:
            raise ValueError(
                f"Ramp needs 0 <= t_start < t_end (s), got t_start={self.t_start!r}, "
                f"t_end={self.t_end!r}"
            )
        if not math.isfinite(self.slope):
            raise _overflow(self, "the slope (end - start) / (t_end - t_start)")

    @property
    def slope(self) -> float:
        """ẏ_d on the ramp (m/s)."""
        return (self.end - self.start) / (self.t_end - self.t_start)

    def value(self, t: Any) -> Any:
        """See :meth:`Reference.value`."""
        return self.start + self.slope * (xp.clip(t, self.t_start, self.t_end) - self.t_start)

    def rate_bound(self) -> float:
        """``|slope|`` (m/s)."""
        return abs(self.slope)

    def rate(self, t: Any) -> Any:
        """See :meth:`Reference.rate` (the one-sided value at the kinks: the ramp's own slope)."""
        on = (t >= self.t_start) & (t < self.t_end)
        return xp.where(on, self.slope, 0.0)

    def bounds(self, t_end: float | None = None) -> tuple[float, float]:
        """See :meth:`Reference.bounds`: the ramp is monotone, so its ends are its extremes."""
        a = self.start
        b = self.value(self.t_end if t_end is None else float(t_end))
        return min(a, b), max(a, b)


#: The profiles by their ``kind``.
REFERENCES: dict[str, type[Reference]] = {cls.kind: cls for cls in (Constant, Sine, Square, Ramp)}


def reference_from_dict(data: dict[str, Any]) -> Reference:
    """Rebuild a profile from :meth:`Reference.as_dict`.

    Args:
        data: ``{"kind": "sine", "center": 0.2, ...}``.

    Returns:
        The profile.

    Raises:
        ValueError: for an unknown kind or fields that do not fit it.
    """
    if not isinstance(data, dict) or "kind" not in data:
        raise ValueError(f"a reference dict needs a 'kind' key, got {describe(data)}")
    fields = dict(data)
    kind = fields.pop("kind")
    if not isinstance(kind, str) or kind not in REFERENCES:
        raise ValueError(
            f"unknown reference kind {describe(kind)}; valid kinds are {sorted(REFERENCES)}"
        )
    try:
        return REFERENCES[kind](**fields)
    except TypeError as err:
        raise ValueError(f"bad fields for a {kind!r} reference: {err}") from None
