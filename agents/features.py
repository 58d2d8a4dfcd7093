"""What a learned agent sees and does: the fixed observation features and the action scale.

Training (:mod:`agents.train`) and inference (:class:`agents.policy.LearnedPolicy`) both go through
these two functions, so whatever normalisation an agent learned with travels with it.

Features of a ``BallBeam-v0`` observation ``[x1, x2, x3, x4, y_d]`` (all O(1) on the beam):

| Feature | Value                 | Why                                                    |
|---------|-----------------------|--------------------------------------------------------|
| 0       | (x1 - y_d) / 0.2 m    | the tracking error, so one policy serves any setpoint  |
| 1       | x2 / 0.5 m/s          | ball velocity                                          |
| 2       | x3 / 0.095 rad        | beam angle, +-1 at the stops                           |
| 3       | x4 / 2 rad/s          | beam angular velocity                                  |
| 4       | (y_d - 0.2 m) / 0.1 m | the setpoint itself (the motor's load depends on it)   |

The policy's action a in [-1, 1] is the voltage ``u = a * u_max``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FEATURE_SCALE", "FEATURE_SHIFT", "features", "volts"]

FEATURE_SHIFT = np.array([0.0, 0.0, 0.0, 0.0, 0.2], dtype=np.float64)
FEATURE_SCALE = np.array([0.2, 0.5, 0.095, 2.0, 0.1], dtype=np.float64)


def features(obs: np.ndarray) -> np.ndarray:
    """The features of one observation ``(5,)`` or a batch ``(n, 5)`` (float32).

    Args:
        obs: ``BallBeam-v0`` observations.

    Returns:
        The features, same shape.
    """
    obs = np.asarray(obs, dtype=np.float64)
    out = (obs - FEATURE_SHIFT) / FEATURE_SCALE
    out[..., 0] = (obs[..., 0] - obs[..., 4]) / FEATURE_SCALE[0]
    return out.astype(np.float32)


def volts(action: np.ndarray, u_max: float) -> np.ndarray:
    """The voltage of a normalised action in [-1, 1] (clipped there first).

    Args:
        action: the policy's output.
        u_max: the supply limit (V).

    Returns:
        Volts, same shape.
    """
    return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * u_max
