"""One cost J per episode, in metres, and the score that places it between a floor and an oracle.

**The cost** (:func:`episode_cost`): a mean tracking error with the effort, the stops and a lost
ball charged in the same unit (m), from what :func:`~ballbeam_gym.lab.metrics.metrics` returns, the
episode's length T (s) and the beam's length l (m):

``J = IAE_on_beam / T + W_TV TV + W_STOP t_stop / T + FAIL (T - t_end) / T l``

| Term | Weight | What it charges |
|------|--------|-----------------|
| ``IAE_on_beam / T`` | 1 | the mean ``abs(x1 - y_d)`` while the ball is on the beam (``iae``, m s) |
| ``W_TV TV`` | :data:`W_TV` = 1e-5 m per V/s | the voltage's total variation per second (``voltage_tv_per_s``): 100 V/s = 1 mm |
| ``W_STOP t_stop / T`` | :data:`W_STOP` = 0.05 m | the beam on a stop (``time_on_stop_s``): all of T = 5 cm |
| ``FAIL (T - t_end) / T l`` | :data:`FAIL` = 1 | a ball lost at ``t_end`` (``duration_s``): l for the rest |

A ball that leaves the beam at ``t_end`` is charged an error of the beam's length from then until
T, more than any ball on the beam can have (``abs(x1 - y_d) < l``): the worst case, not a dropped
sample, so losing the ball early costs more than any tracking error and losing it late a little
more than tracking it badly until then. ``t_end = T`` when the episode was
not terminated. A terminated episode's voltage TV counts over its own duration (it is a rate).
Success in the suites' sense (the ball within 3.6 mm at the end) is not a term: a ball that stays
on the beam but settles slowly is charged by its mean error.

**The normalised score** (:func:`normalised_scores`), per episode, between a floor (a simple
reference controller, the default LQR) and an oracle (the best that can be done on that episode):

``score = (J_floor - J) / max(J_floor - J_oracle, EPS)``

1 is as good as the oracle, 0 as good as the floor, negative worse than the floor; nothing is
clipped. :data:`EPS` (1e-4 m, 0.1 mm of mean error) keeps an episode where the floor is about as
good as the oracle from blowing up: there, differences of J count in units of 0.1 mm. The oracle
itself scores exactly 1 wherever it beats the floor by at least EPS, and
``(J_floor - J_oracle) / EPS`` below 1 where it does not. When the floor loses the ball its J is
large (up to about l = 0.4 m), so every competent policy scores near 1 on that episode: that
episode separates the policies from the floor, not from each other, which is what it shows.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..params import BallBeamParams
from ..validation import flag, real

__all__ = [
    "COST_KEYS",
    "DURATION_TOLERANCE",
    "EPS",
    "FAIL",
    "W_STOP",
    "W_TV",
    "episode_cost",
    "normalised_scores",
]

#: Weight of the voltage's total variation per second (m per V/s): 100 V/s cost like 1 mm.
W_TV = 1e-5
#: Weight of the fraction of the episode with the beam on a stop (m): all of it costs 5 cm.
W_STOP = 0.05
#: Multiplier of the lost ball's charge, the beam's length for the rest of the episode (1).
FAIL = 1.0
#: The smallest floor-to-oracle gap the score divides by (m): 0.1 mm of mean error.
EPS = 1e-4
#: How much longer than T an episode may have run (fraction of T): an env whose control period
#: does not divide T ends on the first step at or after T.
DURATION_TOLERANCE = 0.01
#: The metrics :func:`episode_cost` reads.
COST_KEYS = ("iae", "voltage_tv_per_s", "time_on_stop_s", "terminated", "duration_s")
_BEAM_LENGTH_M = BallBeamParams().l


def episode_cost(
    metrics: Mapping[str, Any], episode_seconds: float, beam_length: float = _BEAM_LENGTH_M
) -> float:
    """The cost J of one episode (m; see the module docstring).

    Args:
        metrics: :func:`~ballbeam_gym.lab.metrics.metrics` of the episode (at least
            :data:`COST_KEYS`, from a trajectory recorded at every step: a subsampled one has no
            voltage TV).
        episode_seconds: the episode's length T (s), > 0.
        beam_length: the beam's length l (m), > 0 (Table I's 0.4 m).

    Returns:
        J >= 0 (m).

    Raises:
        ValueError: for a missing or invalid metric (naming it), a voltage TV of ``None``, or a
            ``duration_s`` that does not fit T (shorter than T without a termination, or longer
            than T by more than :data:`DURATION_TOLERANCE`).
    """
    T = real(episode_seconds, "episode_seconds", low=0.0, low_open=True, unit="s")
    l = real(beam_length, "beam_length", low=0.0, low_open=True, unit="m")  # noqa: E741
    missing = [k for k in COST_KEYS if k not in metrics]
    if missing:
        raise ValueError(
            f"the metrics lack {missing}, which J needs (all of {list(COST_KEYS)}); "
            "ballbeam_gym.lab.metrics.metrics() returns them"
        )
    if metrics["voltage_tv_per_s"] is None:
        raise ValueError(
            "the metrics have no voltage TV (voltage_tv_per_s is None: a subsampled trajectory); "
            "J needs a trajectory recorded at every step (record_every=1)"
        )
    iae = real(metrics["iae"], "metrics['iae']", low=0.0, unit="m s")
    tv = real(metrics["voltage_tv_per_s"], "metrics['voltage_tv_per_s']", low=0.0, unit="V/s")
    stop = real(metrics["time_on_stop_s"], "metrics['time_on_stop_s']", low=0.0, unit="s")
    terminated = flag(metrics["terminated"], "metrics['terminated']")
    high = T * (1.0 + DURATION_TOLERANCE)
    duration = real(metrics["duration_s"], "metrics['duration_s']", low=0.0, high=high, unit="s")
    if not terminated and duration < T * (1.0 - 1e-9):
        raise ValueError(
            f"metrics['duration_s'] = {duration:g} s is shorter than episode_seconds = {T:g} s, "
            "but the episode was not terminated: these are the metrics of another episode length"
        )
    t_end = min(duration, T) if terminated else T
    return float(iae / T + W_TV * tv + W_STOP * stop / T + FAIL * (T - t_end) / T * l)


def _costs(values: ArrayLike, name: str) -> np.ndarray:
    """An array of costs: real, finite, >= 0, at least one-dimensional."""
    try:
        x = np.asarray(values)
    except Exception as err:
        raise ValueError(f"{name} must be an array of costs J >= 0 (m), got {values!r}") from err
    if x.dtype.kind not in "fiu" or x.ndim == 0 or x.size == 0:
        raise ValueError(
            f"{name} must be a non-empty array of costs J >= 0 (m), got {x.dtype} of shape {x.shape}"
        )
    x = x.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(x) | (x < 0.0))
    if bad.size:
        raise ValueError(
            f"{name} must be finite costs J >= 0 (m), got {float(x.flat[bad[0]])!r} at flat index "
            f"{int(bad[0])}"
        )
    return x


def normalised_scores(J: ArrayLike, J_floor: ArrayLike, J_oracle: ArrayLike) -> np.ndarray:
    """Normalised scores ``(J_floor - J) / max(J_floor - J_oracle, EPS)`` (module docstring).

    Args:
        J: costs (m), shape ``(..., episodes)``: one run, or one row per run (seed).
        J_floor: the floor's cost per episode (m), shape ``(episodes,)``.
        J_oracle: the oracle's cost per episode (m), shape ``(episodes,)``.

    Returns:
        The scores, shaped like ``J`` (1: the oracle, 0: the floor).

    Raises:
        ValueError: for costs that are not finite and >= 0, or shapes that do not match.
    """
    j = _costs(J, "J")
    floor = _costs(J_floor, "J_floor")
    oracle = _costs(J_oracle, "J_oracle")
    if floor.ndim != 1 or oracle.shape != floor.shape or j.shape[-1] != floor.shape[0]:
        raise ValueError(
            "J_floor and J_oracle must be one cost per episode and J (..., episodes) on the same "
            f"episodes; got J {j.shape}, J_floor {floor.shape}, J_oracle {oracle.shape}"
        )
    return (floor - j) / np.maximum(floor - oracle, EPS)
