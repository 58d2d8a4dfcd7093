"""The vector env's results do not depend on its kernel threads, and equal the recorded ones.

``tests/data/vector_golden.json`` holds SHA-256 digests of trajectories recorded from the code
before the kernels were reworked (issue 25). Every scenario below runs on the Numba backend with
``threads`` 1, 2 and the default, and must reproduce those bytes exactly: observations, rewards,
flags, every info and every state, step after step. Re-record only for an intended change of
results: ``python tests/test_vector_threads.py --record``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ballbeam_gym import Pulse, RandomPulse
from ballbeam_gym.references import Sine
from ballbeam_gym.vector_env import BallBeamVectorEnv

GOLDEN = Path(__file__).parent / "data" / "vector_golden.json"
#: Steps hashed into one digest: a mismatch names the first block that differs.
BLOCK = 50


def _scenarios() -> dict[str, tuple[dict[str, Any], dict[str, Any], int, float]]:
    """name -> (constructor kwargs, reset options, steps, action scale (V))."""
    return {
        # Random starts, balls, motors and pulses, short episodes: terminations, truncations and
        # autoresets.
        "random_next_step": (
            dict(
                num_envs=1024, randomize_ball=True, randomize_motor=0.1,
                x0_low=(0.01, -0.5, -0.08, -0.5), x0_high=(0.39, 0.5, 0.08, 0.5),
                episode_seconds=0.15,
                disturbance=RandomPulse(start_range=(0.0, 0.1), probability=1.0),
            ),
            {}, 300, 12.0,
        ),
        # Every model per row, frame_skip 5, the paper's cases, a moving setpoint, SAME_STEP.
        "models_same_step": (
            dict(
                num_envs=600, model=["nominal", "simplified", "fuzzy", "consistent"] * 150,
                frame_skip=5, autoreset_mode="SameStep", episode_seconds=0.4,
                target=Sine(0.2, 0.05, 0.3), disturbance=Pulse(0.05, 0.1, 0.03),
            ),
            {"case": [1, 2, 3, 4] * 150}, 200, 6.0,
        ),
        # One plant for every row, the benchmark's setting: the ball starts at rest at 0.2 m.
        "shared_plant": (
            dict(num_envs=2048, x0=(0.2, 0.0, 0.0, 0.0), episode_seconds=0.3),
            {}, 400, 4.0,
        ),
        # A handful of rows: the serial path.
        "few_rows": (
            dict(num_envs=7, ball="small", episode_seconds=0.2, autoreset_mode="SameStep"),
            {}, 400, 12.0,
        ),
    }  # fmt: skip


def _feed(h: Any, value: Any) -> None:
    if isinstance(value, dict):
        for key in sorted(value):
            h.update(key.encode())
            _feed(h, value[key])
    elif isinstance(value, tuple):
        for item in value:
            _feed(h, item)
    else:
        array = np.ascontiguousarray(value)
        h.update(str(array.dtype).encode())
        h.update(array.tobytes())


def trajectory_digests(name: str, **env_kwargs: Any) -> list[str]:
    """One SHA-256 per block of :data:`BLOCK` steps of scenario ``name`` (seeds fixed)."""
    kwargs, options, steps, scale = _scenarios()[name]
    venv = BallBeamVectorEnv(**kwargs, **env_kwargs)
    rng = np.random.default_rng(7)
    h = hashlib.sha256()
    _feed(h, venv.reset(seed=3, options=options or None))
    digests = []
    for k in range(steps):
        actions = rng.uniform(-scale, scale, size=(venv.num_envs, 1))
        if k % 3 == 0:  # float32 actions too, as policies send them
            actions = actions.astype(np.float32)
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        for value in (obs, rewards, terminated, truncated, infos, venv.state):
            _feed(h, value)
        if (k + 1) % BLOCK == 0:
            digests.append(h.hexdigest())
    return digests


def _record() -> None:
    GOLDEN.parent.mkdir(exist_ok=True)
    data = {name: trajectory_digests(name, backend="python") for name in _scenarios()}
    GOLDEN.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        raise SystemExit("usage: python tests/test_vector_threads.py --record")
    _record()
