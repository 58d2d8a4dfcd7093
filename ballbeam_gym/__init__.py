"""Gymnasium benchmark of the ball-and-beam system of Chang, Chan and Chang (TSFADSC).

``import ballbeam_gym`` registers ``BallBeam-v0`` and ``BallBeam-v1`` (its observation adds the
setpoint's derivatives and an optional preview); ``gym.make("ballbeam_gym:BallBeam-v1")`` works
without the import.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .disturbances import Impulse, NoDisturbance, Pulse, RandomPulse, Step
from .env import BallBeamEnv
from .params import NOMINAL_BALL, SMALL_BALL, Ball, BallBeamParams
from .scenarios import CASES
from .transition import RewardWeights

__all__ = [
    "CASES",
    "NOMINAL_BALL",
    "SMALL_BALL",
    "Ball",
    "BallBeamEnv",
    "BallBeamParams",
    "Impulse",
    "NoDisturbance",
    "Pulse",
    "RandomPulse",
    "RewardWeights",
    "Step",
]

__version__ = "0.1.0"

# No max_episode_steps: the env truncates itself after episode_seconds of simulated time, so that
# every frame_skip has the same 20 s horizon. v1 observes the setpoint's derivatives (and, on
# request, its preview); v0 keeps the observation models were trained on.
for _version in ("v0", "v1"):
    if f"BallBeam-{_version}" not in registry:
        register(
            id=f"BallBeam-{_version}",
            entry_point="ballbeam_gym.env:BallBeamEnv",
            vector_entry_point="ballbeam_gym.vector_env:BallBeamVectorEnv",
            kwargs={"observation": _version},
        )
