"""What a learned agent sees and does: the fixed observation features and the action scale.

Training (:mod:`ballbeam_gym.agents.train`, and RL Zoo through :class:`FeatureWrapper`) and inference
(:class:`ballbeam_gym.agents.policy.LearnedPolicy`) all go through these two functions, so whatever
normalisation an agent learned with travels with it.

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

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = [
    "FEATURE_SCALE",
    "FEATURE_SHIFT",
    "FeatureWrapper",
    "feature_bounds",
    "features",
    "volts",
]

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


#: The scales of the reference's rates in a ``BallBeam-v1`` observation's features: ẏ_d / 0.1 m/s,
#: ÿ_d / 0.1 m/s² (the agents' inputs, ``ballbeam_gym.agents.policy``, use the same).
RATE_SCALE_M_S = 0.1
ACCEL_SCALE_M_S2 = 0.1


def features_v1(obs: np.ndarray) -> np.ndarray:
    """The features of ``BallBeam-v1`` observations (float32, ``(..., 7)``).

    :func:`features` of the first five values, then ẏ_d / :data:`RATE_SCALE_M_S` and
    ÿ_d / :data:`ACCEL_SCALE_M_S2`.

    Args:
        obs: ``BallBeam-v1`` observations ``(7,)`` or ``(n, 7)`` (or wider: the preview is
            left out).

    Returns:
        The features.
    """
    obs = np.asarray(obs, dtype=np.float64)
    rates = obs[..., 5:7] / np.array([RATE_SCALE_M_S, ACCEL_SCALE_M_S2])
    return np.concatenate([features(obs[..., :5]), rates.astype(np.float32)], axis=-1)


def feature_bounds(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest box holding the features of every observation between ``low`` and ``high``.

    Args:
        low: lower bounds of the observation ``(5,)``.
        high: upper bounds of the observation ``(5,)``.

    Returns:
        ``(low, high)`` of the features, float32.
    """
    lo, hi = features(low), features(high)
    # The tracking error is smallest with the ball low and the setpoint high, and the reverse.
    lo[0] = np.float32((float(low[0]) - float(high[4])) / FEATURE_SCALE[0])
    hi[0] = np.float32((float(high[0]) - float(low[4])) / FEATURE_SCALE[0])
    return lo, hi


def volts(action: np.ndarray, u_max: float) -> np.ndarray:
    """The voltage of a normalised action in [-1, 1] (clipped there first).

    Args:
        action: the policy's output.
        u_max: the supply limit (V).

    Returns:
        Volts, same shape.
    """
    return np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * u_max


class FeatureWrapper(
    gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], gym.utils.RecordConstructorArgs
):
    """``BallBeam-v0`` as the learned agents see it: :func:`features` out, [-1, 1] in.

    Observations become their features (a ``Box`` of :func:`feature_bounds`), and an action a in
    ``Box(-1, 1, (1,))`` drives the motor with ``volts(a, u_max)``. This is the ``env_wrapper`` of
    RL Zoo files ``examples/rl_zoo/*.yml``, so that an RL Zoo run trains on what the plain agents
    see (``agents/configs/{ppo,sac,td3}.yml``); :mod:`ballbeam_gym.lab.resolve` recognises it in a run's
    ``config.yml`` and feeds such a model features.

    Args:
        env: a ``BallBeam-v0`` env (or one with its spaces: observations ``(5,)``, one voltage).

    Raises:
        ValueError: for an env with other spaces.

    Example:
        >>> import gymnasium as gym, ballbeam_gym
        >>> env = FeatureWrapper(gym.make("BallBeam-v0", frame_skip=20))
        >>> obs, info = env.reset(seed=0)
        >>> obs, reward, terminated, truncated, info = env.step(np.array([0.2], dtype=np.float32))
        >>> round(info["voltage"], 6)  # 0.2 of the 12 V supply
        2.4
    """

    def __init__(self, env: gym.Env) -> None:
        obs_space, act_space = env.observation_space, env.action_space
        if not (isinstance(obs_space, spaces.Box) and obs_space.shape == (5,)):
            raise ValueError(
                "FeatureWrapper needs BallBeam-v0's observation space, Box of shape (5,) "
                f"[x1, x2, x3, x4, y_d]; got {obs_space}"
            )
        if not (
            isinstance(act_space, spaces.Box)
            and act_space.shape == (1,)
            and float(act_space.high[0]) == -float(act_space.low[0]) > 0.0
        ):
            raise ValueError(
                "FeatureWrapper needs BallBeam-v0's action space, one voltage in a symmetric Box "
                f"(-u_max, u_max, (1,)); got {act_space}"
            )
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        #: The supply (V) that an action of 1 applies.
        self.u_max = float(act_space.high[0])
        low, high = feature_bounds(obs_space.low, obs_space.high)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The features of an observation."""
        return features(observation)

    def action(self, action: Any) -> np.ndarray:
        """The voltage of a normalised action (V), shape ``(1,)``.

        Raises:
            ValueError: for an action that is not real numbers (the env rejects the rest).
        """
        arr = np.asarray(action)
        if arr.dtype.kind not in "fiu":
            raise ValueError(
                f"action must be a real number in [-1, 1] (a fraction of the {self.u_max} V "
                f"supply), got {action!r} of dtype {arr.dtype}"
            )
        return volts(arr, self.u_max)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env with the action's voltage; return the observation's features."""
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        return self.observation(obs), reward, terminated, truncated, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env; return the observation's features."""
        obs, info = self.env.reset(seed=seed, options=options)
        return self.observation(obs), info
