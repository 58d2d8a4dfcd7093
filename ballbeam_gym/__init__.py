"""Gymnasium benchmark of the ball-and-beam system of Chang, Chan and Chang (TSFADSC).

``import ballbeam_gym`` registers ``BallBeam-v0``; ``gym.make("ballbeam_gym:BallBeam-v0")`` works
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

if "BallBeam-v0" not in registry:
    # No max_episode_steps: the env truncates itself after episode_seconds of simulated time, so
    # that every frame_skip has the same 20 s horizon.
    register(
        id="BallBeam-v0",
        entry_point="ballbeam_gym.env:BallBeamEnv",
        vector_entry_point="ballbeam_gym.vector_env:BallBeamVectorEnv",
    )
