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

Every field is a real number (:mod:`ballbeam_gym.validation`), checked at construction: times in
``[0, MAX_EPISODE_SECONDS]`` (a force later than the longest episode never acts, and its tick
must fit the envs' 64-bit tick counters), forces within ``+-MAX_FORCE_N`` (an impulse within
``+-MAX_FORCE_N * 1 ms``, the force it is applied as). A profile of another class is checked
through its :meth:`Disturbance.ticks` when an env receives it (:func:`resolve_disturbance`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from .integrator import DT_INTERNAL, MAX_EPISODE_SECONDS
from .validation import describe, integer, real, reals

__all__ = [
    "CASE4_DISTURBANCE",
    "MAX_FORCE_N",
    "Disturbance",
    "Impulse",
    "NoDisturbance",
    "Pulse",
    "RandomPulse",
    "Step",
    "check_ticks",
    "resolve_disturbance",
]

_NEVER = 2**62  # an end tick no episode reaches
#: The largest force a profile may apply (N): 360 times the nominal ball's weight (0.28 N), 3300
#: times case 4's pulse. 100 N for 1 ms already moves a nominal ball 2.5 m/s; beyond, the only
#: news a force can bring is an overflow.
MAX_FORCE_N = 100.0
_LATE = (
    "a force later than MAX_EPISODE_SECONDS, the longest episode, never acts; see docs/limits.md"
)
_STRONG = "MAX_FORCE_N; see docs/limits.md"


def _time(profile: Any, name: str, low: float = 0.0) -> float:
    """Read and store a time field (s) of a frozen profile."""
    value = real(
        getattr(profile, name), f"{type(profile).__name__}.{name}", low=low,
        high=MAX_EPISODE_SECONDS, unit="s", why=_LATE,
    )  # fmt: skip
    object.__setattr__(profile, name, value)
    return value


def _force(profile: Any, name: str, limit: float = MAX_FORCE_N, unit: str = "N") -> float:
    """Read and store a force (or impulse) field of a frozen profile."""
    value = real(
        getattr(profile, name), f"{type(profile).__name__}.{name}", low=-limit, high=limit,
        unit=unit, why=_STRONG,
    )  # fmt: skip
    object.__setattr__(profile, name, value)
    return value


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
        _time(self, "start")
        _time(self, "duration", low=DT_INTERNAL)
        _force(self, "magnitude")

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
        _time(self, "start")
        _force(self, "magnitude")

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
        _time(self, "time")
        _force(self, "impulse", MAX_FORCE_N * DT_INTERNAL, "N s")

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
        for name, low, high, unit, why in (
            ("start_range", 0.0, MAX_EPISODE_SECONDS, "s", _LATE),
            ("duration_range", DT_INTERNAL, MAX_EPISODE_SECONDS, "s", _LATE),
            ("magnitude_range", 0.0, MAX_FORCE_N, "N", _STRONG),
        ):
            value = getattr(self, name)
            lo, hi = reals(
                value, f"RandomPulse.{name}", size=2, low=low, high=high, unit=unit, why=why
            )
            if lo > hi:
                raise ValueError(
                    f"RandomPulse.{name} must satisfy low <= high, got {describe(value)}"
                )
            object.__setattr__(self, name, (lo, hi))
        p = real(self.probability, "RandomPulse.probability", low=0.0, high=1.0)
        object.__setattr__(self, "probability", p)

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


def check_ticks(profile: Disturbance) -> tuple[int, int, float]:
    """The ticks of a profile, checked: what the envs write into their 64-bit tick columns.

    The built-in profiles satisfy this by construction; a profile of another class (a subclass
    of :class:`Disturbance` with its own :meth:`~Disturbance.ticks`) is checked here.

    Args:
        profile: the profile.

    Returns:
        ``(start_tick, end_tick, force_n)`` with ``0 <= start_tick <= end_tick <= 2**62``
        (integers) and ``|force_n| <= MAX_FORCE_N / 1 ms`` (an impulse's force).

    Raises:
        ValueError: naming the profile and the bad entry.
    """
    owner = f"{type(profile).__name__}.ticks()"
    ticks = profile.ticks()
    if not isinstance(ticks, tuple) or len(ticks) != 3:
        raise ValueError(
            f"{owner} must return (start_tick, end_tick, force_n), got {describe(ticks)}"
        )
    start = integer(ticks[0], f"{owner} start_tick", low=0, high=_NEVER)
    end = integer(ticks[1], f"{owner} end_tick", low=start, high=_NEVER)
    force = real(
        ticks[2],
        f"{owner} force_n",
        low=-MAX_FORCE_N / DT_INTERNAL,
        high=MAX_FORCE_N / DT_INTERNAL,
        unit="N",
        why=_STRONG,
    )
    return start, end, force


def resolve_disturbance(spec: Any) -> Disturbance | RandomPulse:
    """Turn a disturbance specification into a profile or a sampler.

    Args:
        spec: ``None`` or ``"none"`` (no force), a :class:`Disturbance`, a :class:`RandomPulse`,
            or ``"random"`` (a :class:`RandomPulse` with its default ranges).

    Returns:
        The profile or sampler.

    Raises:
        ValueError: for anything else, or a profile whose ticks are out of range
            (:func:`check_ticks`).
    """
    if spec is None or (isinstance(spec, str) and spec == "none"):
        return NoDisturbance()
    if isinstance(spec, Disturbance):
        check_ticks(spec)
        return spec
    if isinstance(spec, RandomPulse):
        return spec
    if isinstance(spec, str) and spec == "random":
        return RandomPulse()
    raise ValueError(
        "a disturbance is None, 'none', 'random', or a Pulse, Step, Impulse, NoDisturbance or "
        f"RandomPulse object, got {describe(spec)}"
    )
