"""What a control period ends with: the observation, the reward and the episode flags.

Shared by the env (floats), the vector env (arrays) and its Numba kernel (compiled per row), so the
three agree exactly.

Reward, per step, with e = x1 - y_d at the end of the step and u the applied voltage:

``r = (1 - w_p) exp(-|e| / position_scale) + w_p exp(-|e| / precision_scale)
- voltage_weight (u / u_max)^2 - stop_penalty * (fraction of the step on a stop)``

and ``r = -termination_penalty`` on the step where the ball leaves the beam. Two scales: the wide
term (5 cm) has a slope everywhere on the beam, so a far ball still feels the way home; the narrow
one (5 mm, weight ``w_p = precision_weight = 0.5``) pays for the last millimetres, where this
project's settling band lies (3.6 mm, 2 % of the paper's cases' initial error; the paper defines no
band). The tracking part is 1 on the setpoint, 0.90 at 1 mm, 0.71 at 3.6 mm, 0.34 at 2 cm and 0.07
at 0.1 m. A step spent entirely on a stop costs 2, more than the best tracking earns, so a policy
gains nothing by slamming the beam onto its stops (the fraction counts the 1 ms internal steps, so a
touch within a coarse control period is charged too). With the defaults every step's reward lies in
``[-2.01, 1]`` and the terminal one is -100.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from . import _xp as xp
from .validation import describe, real

__all__ = ["MAX_REWARD_WEIGHT", "RewardWeights", "observation", "reward", "step_outcome"]

#: The largest voltage weight, stop penalty and termination penalty: every reward then lies
#: within about [-2e6, 1], finite in float32 (Stable-Baselines3's reward dtype) with room to spare.
MAX_REWARD_WEIGHT = 1e6


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward; see the module docstring.

    Attributes:
        position_scale: length scale of the wide tracking term (m), > 0.
        precision_scale: length scale of the narrow tracking term (m), > 0.
        precision_weight: weight of the narrow term, in [0, 1].
        voltage_weight: weight of the normalised voltage effort, in [0, MAX_REWARD_WEIGHT].
        stop_penalty: penalty per step with the beam on a stop, in [0, MAX_REWARD_WEIGHT].
        termination_penalty: penalty when the ball leaves the beam, in [0, MAX_REWARD_WEIGHT].

    Each is a real number (:mod:`ballbeam_gym.validation`), stored as a float.
    """

    position_scale: float = 0.05
    precision_scale: float = 0.005
    precision_weight: float = 0.5
    voltage_weight: float = 0.01
    stop_penalty: float = 2.0
    termination_penalty: float = 100.0

    def __post_init__(self) -> None:
        scale = {"low": 0.0, "low_open": True, "unit": "m"}
        weight = {"low": 0.0, "high": MAX_REWARD_WEIGHT, "why": "MAX_REWARD_WEIGHT"}
        bounds: dict[str, dict[str, Any]] = {
            "position_scale": scale, "precision_scale": scale,
            "precision_weight": {"low": 0.0, "high": 1.0},
            "voltage_weight": weight, "stop_penalty": weight, "termination_penalty": weight,
        }  # fmt: skip
        for name, limits in bounds.items():
            value = real(getattr(self, name), f"RewardWeights.{name}", **limits)
            object.__setattr__(self, name, value)

    @classmethod
    def resolve(cls, weights: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        """Weights from ``None`` (the defaults), a :class:`RewardWeights`, or a mapping of some fields.

        Raises:
            ValueError: for a mapping with other keys, or invalid values.
        """
        if weights is None:
            return cls()
        if isinstance(weights, cls):
            return weights
        if isinstance(weights, Mapping):
            names = [f.name for f in fields(cls)]
            unknown = set(weights) - set(names)
            if unknown:
                raise ValueError(
                    f"unknown reward weight(s) {describe(sorted(map(str, unknown)))}; valid are "
                    f"{names}"
                )
            return cls(**weights)
        raise ValueError(
            f"reward_weights must be None, a RewardWeights or a mapping, got {describe(weights)}"
        )

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """The weights in field order, the form :func:`reward` takes."""
        return (
            self.position_scale,
            self.precision_scale,
            self.precision_weight,
            self.voltage_weight,
            self.stop_penalty,
            self.termination_penalty,
        )


def reward(
    x1: Any,
    target: Any,
    u: Any,
    stop_fraction: Any,
    off_beam: Any,
    u_max: float,
    w: tuple[float, float, float, float, float, float],
) -> Any:
    """The per-step reward; floats or arrays.

    Args:
        x1: ball position at the end of the step (m).
        target: setpoint y_d (m).
        u: applied voltage (V).
        stop_fraction: the fraction of the step's 1 ms internal steps that ended on a stop.
        off_beam: whether the ball has left the beam (the episode terminates).
        u_max: supply limit (V).
        w: :meth:`RewardWeights.as_tuple`.

    Returns:
        The reward.
    """
    (
        position_scale,
        precision_scale,
        precision_weight,
        voltage_weight,
        stop_penalty,
        termination_penalty,
    ) = w
    un = u / u_max
    e = abs(x1 - target)
    r = (1.0 - precision_weight) * xp.exp(-e / position_scale) + precision_weight * xp.exp(
        -e / precision_scale
    )
    r = r - voltage_weight * un * un
    r = r - stop_penalty * stop_fraction
    return xp.where(off_beam, -termination_penalty, r)


def step_outcome(
    x1: Any,
    stop_fraction: Any,
    target: Any,
    u: Any,
    tick: Any,
    horizon_ticks: int,
    l: float,  # noqa: E741
    u_max: float,
    w: tuple[float, float, float, float, float, float],
) -> tuple[Any, Any, Any, Any]:
    """Reward and flags at the end of a control period.

    Args:
        x1: ball position (m).
        stop_fraction: fraction of the period's internal steps that ended on a stop.
        target: setpoint y_d (m).
        u: applied voltage (V).
        tick: internal steps since reset.
        horizon_ticks: the episode's length in internal steps.
        l: beam length (m).
        u_max: supply limit (V).
        w: :meth:`RewardWeights.as_tuple`.

    Returns:
        ``(reward, terminated, truncated, on_stop)``: terminated when the ball is off the beam,
        truncated when the time is up and the ball still on the beam, on_stop when the beam touched
        or rested on a stop during the period.
    """
    terminated = (x1 < 0.0) | (x1 > l)
    truncated = (terminated ^ True) & (tick >= horizon_ticks)
    r = reward(x1, target, u, stop_fraction, terminated, u_max, w)
    return r, terminated, truncated, stop_fraction > 0.0


def observation(
    x1: Any, x2: Any, x3: Any, x4: Any, target: Any, low: Any, high: Any
) -> tuple[Any, Any, Any, Any, Any]:
    """The observation ``[x1, x2, x3, x4, y_d]``, each component clipped to the space's bounds.

    Args:
        x1: ball position (m).
        x2: ball velocity (m/s).
        x3: beam angle (rad).
        x4: beam angular velocity (rad/s).
        target: setpoint y_d (m).
        low: the five lower bounds.
        high: the five upper bounds.

    Returns:
        The five components (float64; the env stores them as float32).
    """
    return (
        xp.clip(x1, low[0], high[0]),
        xp.clip(x2, low[1], high[1]),
        xp.clip(x3, low[2], high[2]),
        xp.clip(x4, low[3], high[3]),
        target,
    )
