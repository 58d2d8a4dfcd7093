"""What a control period ends with: the observation, the reward and the episode flags.

Shared by the env (floats), the vector env (arrays) and its Numba kernel (compiled per row), so the
three agree exactly.

Reward, per step, with e = x1 - y_d at the end of the step and u the applied voltage:

``r = exp(-|e| / position_scale) - voltage_weight (u / u_max)^2 - stop_penalty [beam on a stop]``

and ``r = -termination_penalty`` on the step where the ball leaves the beam. The tracking term is 1
on the setpoint, 0.93 at 3.6 mm (the paper's 2 % band), 0.14 at 0.1 m; its slope never vanishes, so
a far ball still feels the way home, and it is sharpest at the setpoint, which pays for precision.
With the defaults every step's reward lies in ``[-0.51, 1]`` and the terminal one is -100.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from . import _xp as xp

__all__ = ["RewardWeights", "observation", "reward", "step_outcome"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward; see the module docstring.

    Attributes:
        position_scale: length scale of the tracking term (m), > 0.
        voltage_weight: weight of the normalised voltage effort, >= 0.
        stop_penalty: penalty per step with the beam on a stop, >= 0.
        termination_penalty: penalty when the ball leaves the beam, >= 0.
    """

    position_scale: float = 0.05
    voltage_weight: float = 0.01
    stop_penalty: float = 0.5
    termination_penalty: float = 100.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.position_scale) and self.position_scale > 0.0):
            raise ValueError(
                f"RewardWeights.position_scale must be > 0 m, got {self.position_scale!r}"
            )
        for name in ("voltage_weight", "stop_penalty", "termination_penalty"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(
                    f"RewardWeights.{name} must be a finite number >= 0, got {value!r}"
                )

    def as_tuple(self) -> tuple[float, float, float, float]:
        """The weights in field order, the form :func:`reward` takes."""
        return (
            self.position_scale,
            self.voltage_weight,
            self.stop_penalty,
            self.termination_penalty,
        )


def reward(
    x1: Any,
    target: Any,
    u: Any,
    on_stop: Any,
    off_beam: Any,
    u_max: float,
    w: tuple[float, float, float, float],
) -> Any:
    """The per-step reward; floats or arrays.

    Args:
        x1: ball position at the end of the step (m).
        target: setpoint y_d (m).
        u: applied voltage (V).
        on_stop: whether the beam rests on a stop at the end of the step.
        off_beam: whether the ball has left the beam (the episode terminates).
        u_max: supply limit (V).
        w: :meth:`RewardWeights.as_tuple`.

    Returns:
        The reward.
    """
    position_scale, voltage_weight, stop_penalty, termination_penalty = w
    un = u / u_max
    r = xp.exp(-abs(x1 - target) / position_scale) - voltage_weight * un * un
    r = r - xp.where(on_stop, stop_penalty, 0.0)
    return xp.where(off_beam, -termination_penalty, r)


def step_outcome(
    x1: Any,
    x3: Any,
    target: Any,
    u: Any,
    tick: Any,
    horizon_ticks: int,
    l: float,  # noqa: E741
    x3_stop: float,
    u_max: float,
    w: tuple[float, float, float, float],
) -> tuple[Any, Any, Any, Any]:
    """Reward and flags at the end of a control period.

    Args:
        x1: ball position (m).
        x3: beam angle (rad).
        target: setpoint y_d (m).
        u: applied voltage (V).
        tick: internal steps since reset.
        horizon_ticks: the episode's length in internal steps.
        l: beam length (m).
        x3_stop: stop angle (rad).
        u_max: supply limit (V).
        w: :meth:`RewardWeights.as_tuple`.

    Returns:
        ``(reward, terminated, truncated, on_stop)``: terminated when the ball is off the beam,
        truncated when the time is up and the ball still on the beam.
    """
    terminated = (x1 < 0.0) | (x1 > l)
    on_stop = abs(x3) >= x3_stop
    truncated = (terminated ^ True) & (tick >= horizon_ticks)
    return reward(x1, target, u, on_stop, terminated, u_max, w), terminated, truncated, on_stop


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
