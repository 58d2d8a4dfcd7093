"""What the process pool's forkserver imports before it forks any worker (:mod:`.executors`).

The core, the evaluation layer and NumPy are imported, and the env's single-threaded compiled
kernels are compiled by a short run, so that every worker forked from the server starts with them
ready instead of compiling them itself. Nothing here starts a thread: the forkserver must stay
single-threaded to fork safely.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import runner  # noqa: F401  (the tasks' module)
from .rollout import rollout_batch


class _Hold:
    """A constant voltage: the cheapest batched policy."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """2.1 V for every row."""
        return np.full((len(observation), 1), 2.1, dtype=np.float32), None


def _warm_up() -> None:
    import gymnasium as gym

    env = gym.make("BallBeam-v1", disable_env_checker=True, episode_seconds=0.002)
    env.reset(seed=0)
    env.step(np.array([2.1], dtype=np.float32))
    for rig in (None, {"noise": True}):
        rollout_batch(_Hold(), 2, seed=0, rig=rig, episode_seconds=0.003)


_warm_up()
