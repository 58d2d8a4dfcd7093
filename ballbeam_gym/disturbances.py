"""External force on the ball, tau_B of eq. (3), as profile objects.

A profile is a force along the beam (N, positive toward the far end ``x1 = l``) that enters the ball
row as ``tau_B / (m_B + J_B / R^2)``. Every built-in profile is, on the 1 ms integration grid, a
force held over a range of ticks, ``(start_tick, end_tick, force_n)``: that triple is what the
integrator samples at the start of each internal step (:func:`ballbeam_gym.integrator.integrate`),
so the single env and the vector env apply exactly the same force.

| Profile                         | Force                                                   |
|---------------------------------|---------------------------------------------------------|
| :class:`NoDisturbance`          | 0                                                       |
| :class:`Pulse` (start, duration, magnitude) | ``magnitude`` for ``start <= t < start + duration`` |
| :class:`Step` (start, magnitude) | ``magnitude`` for ``t >= start``                       |
| :class:`Impulse` (time, impulse) | ``impulse / 1 ms`` during the 1 ms step at ``time``: a momentum kick |

:class:`RandomPulse` draws a :class:`Pulse` per reset from ranges (for training and sweeps).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from .integrator import DT_INTERNAL

__all__ = [
    "CASE4_DISTURBANCE",
    "Disturbance",
    "Impulse",
    "NoDisturbance",
    "Pulse",
    "RandomPulse",
    "Step",
    "resolve_disturbance",
]

_NEVER = 2**62  # an end tick no episode reaches


def _check_finite(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")


def _check_time(owner: str, name: str, value: float) -> None:
    _check_finite(owner, **{name: value})
    if value < 0.0:
        raise ValueError(f"{owner}.{name} must be >= 0 s, got {value!r}")


def _tick(t: float) -> int:
    return round(t / DT_INTERNAL)


class Disturbance(ABC):
    """A force profile tau_B(t) on the ball (N)."""

    @abstractmethod
    def ticks(self) -> tuple[int, int, float]:
        """The profile on the 1 ms grid: ``(start_tick, end_tick, force_n)``."""

    def force(self, t: Any) -> Any:
        """The force (N) that the integrator applies during the 1 ms step starting at t (s).

        Args:
            t: time since reset (s), float or array.

        Returns:
            Force (N), shaped like t.
        """
        start, end, force = self.ticks()
        k = np.rint(np.asarray(t, dtype=np.float64) / DT_INTERNAL)
        return np.where((k >= start) & (k < end), force, 0.0)


@dataclass(frozen=True)
class NoDisturbance(Disturbance):
    """No external force."""

    def ticks(self) -> tuple[int, int, float]:
        """See :meth:`Disturbance.ticks`."""
        return 0, 0, 0.0


@dataclass(frozen=True)
class Pulse(Disturbance):
    """A rectangular force pulse.

    Attributes:
        start: start time (s) since reset, >= 0.
        duration: length of the pulse (s), >= 1 ms.
        magnitude: force (N), positive toward the beam's far end.
    """

    start: float
    duration: float
    magnitude: float

    def __post_init__(self) -> None:
        _check_time("Pulse", "start", self.start)
        _check_finite("Pulse", duration=self.duration, magnitude=self.magnitude)
        if self.duration < DT_INTERNAL:
            raise ValueError(f"Pulse.duration must be >= 0.001 s, got {self.duration!r}")

    def ticks(self) -> tuple[int, int, float]:
        """See :meth:`Disturbance.ticks`."""
        start = _tick(self.start)
        return start, start + max(_tick(self.duration), 1), float(self.magnitude)


@dataclass(frozen=True)
class Step(Disturbance):
    """A constant force from ``start`` on.

    Attributes:
        start: start time (s) since reset, >= 0.
        magnitude: force (N), positive toward the beam's far end.
    """

    start: float
    magnitude: float

    def __post_init__(self) -> None:
        _check_time("Step", "start", self.start)
        _check_finite("Step", magnitude=self.magnitude)

    def ticks(self) -> tuple[int, int, float]:
        """See :meth:`Disturbance.ticks`."""
        return _tick(self.start), _NEVER, float(self.magnitude)


@dataclass(frozen=True)
class Impulse(Disturbance):
    """A momentum kick: ``impulse / 1 ms`` of force during the 1 ms step at ``time``.

    The ball's velocity jumps by about ``impulse / (m_B + J_B / R^2)``.

    Attributes:
        time: time of the kick (s) since reset, >= 0.
        impulse: impulse (N s), positive toward the beam's far end.
    """

    time: float
    impulse: float

    def __post_init__(self) -> None:
        _check_time("Impulse", "time", self.time)
        _check_finite("Impulse", impulse=self.impulse)

    def ticks(self) -> tuple[int, int, float]:
        """See :meth:`Disturbance.ticks`."""
        start = _tick(self.time)
        return start, start + 1, float(self.impulse) / DT_INTERNAL


@dataclass(frozen=True)
class RandomPulse:
    """Draws a :class:`Pulse` per reset: uniform start, duration and |magnitude|, random sign.

    Attributes:
        start_range: range of the start time (s).
        duration_range: range of the duration (s).
        magnitude_range: range of the force's magnitude (N); the sign is drawn with equal odds.
        probability: chance that an episode has a pulse at all.
    """

    start_range: tuple[float, float] = (2.0, 16.0)
    duration_range: tuple[float, float] = (0.05, 0.2)
    magnitude_range: tuple[float, float] = (0.0, 0.04)
    probability: float = 0.5

    def __post_init__(self) -> None:
        for name in ("start_range", "duration_range", "magnitude_range"):
            lo, hi = getattr(self, name)
            _check_finite("RandomPulse", **{f"{name}[0]": lo, f"{name}[1]": hi})
            if not 0.0 <= lo <= hi:
                raise ValueError(
                    f"RandomPulse.{name} must satisfy 0 <= low <= high, got {(lo, hi)}"
                )
        if self.duration_range[0] < DT_INTERNAL:
            raise ValueError(
                f"RandomPulse.duration_range must start at >= 0.001 s, got {self.duration_range}"
            )
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(
                f"RandomPulse.probability must lie in [0, 1], got {self.probability!r}"
            )

    def sample(self, rng: np.random.Generator) -> Disturbance:
        """Draw one profile.

        Args:
            rng: the env's seeded generator.

        Returns:
            A :class:`Pulse`, or :class:`NoDisturbance` with probability ``1 - probability``.
        """
        active, start, duration, magnitude, sign = rng.random(5)
        if active >= self.probability:
            return NoDisturbance()
        lo, hi = self.start_range
        start_s = lo + (hi - lo) * start
        lo, hi = self.duration_range
        duration_s = lo + (hi - lo) * duration
        lo, hi = self.magnitude_range
        force = (lo + (hi - lo) * magnitude) * (1.0 if sign < 0.5 else -1.0)
        return Pulse(start=float(start_s), duration=float(duration_s), magnitude=float(force))


#: Case 4's disturbance: a pulse at t = 10 s (see the README for how it was sized).
CASE4_DISTURBANCE = Pulse(start=10.0, duration=0.1, magnitude=0.03)


def resolve_disturbance(spec: Any) -> Disturbance | RandomPulse:
    """Turn a disturbance specification into a profile or a sampler.

    Args:
        spec: ``None`` or ``"none"`` (no force), a :class:`Disturbance`, a :class:`RandomPulse`,
            or ``"random"`` (a :class:`RandomPulse` with its default ranges).

    Returns:
        The profile or sampler.

    Raises:
        ValueError: for anything else.
    """
    if spec is None or (isinstance(spec, str) and spec == "none"):
        return NoDisturbance()
    if isinstance(spec, (Disturbance, RandomPulse)):
        return spec
    if isinstance(spec, str) and spec == "random":
        return RandomPulse()
    raise ValueError(
        "a disturbance is None, 'none', 'random', or a Pulse, Step, Impulse, NoDisturbance or "
        f"RandomPulse object, got {spec!r}"
    )
