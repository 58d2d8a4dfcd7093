"""The reward of ``BallBeam-v0``, shared by the env and the vector env.

Per step, with e = x1 - y_d at the end of the step and u the applied voltage:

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

__all__ = ["RewardWeights", "reward"]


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


def reward(
    x1: Any, target: Any, u: Any, on_stop: Any, off_beam: Any, u_max: float, w: RewardWeights
) -> Any:
    """The per-step reward; floats or arrays.

    Args:
        x1: ball position at the end of the step (m).
        target: setpoint y_d (m).
        u: applied voltage (V).
        on_stop: whether the beam rests on a stop at the end of the step.
        off_beam: whether the ball has left the beam (the episode terminates).
        u_max: supply limit (V).
        w: weights.

    Returns:
        The reward.
    """
    un = u / u_max
    r = xp.exp(-abs(x1 - target) / w.position_scale) - w.voltage_weight * un * un
    r = r - xp.where(on_stop, w.stop_penalty, 0.0)
    return xp.where(off_beam, -w.termination_penalty, r)
