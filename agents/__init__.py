"""Stable-Baselines3 agents trained on ``BallBeam-v0``, shipped as small NumPy policies.

>>> import agents
>>> agents.available()                      # doctest: +SKIP
['ppo', 'sac', 'td3']
>>> policy = agents.load("sac")             # doctest: +SKIP
>>> u, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)  # doctest: +SKIP

Loading reads only the package's own ``agents/shipped/<name>.npz|.json`` or, with ``path=``, the
export of a run the user trained (``runs/<algo>/policy``); the weights are plain arrays read with
``allow_pickle=False``, so loading never runs code. Training needs the ``rl`` extra; using a
shipped agent needs only NumPy.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .policy import LearnedPolicy, PolicyFileError

__all__ = [
    "SHIPPED_DIR",
    "LearnedPolicy",
    "PolicyFileError",
    "available",
    "info",
    "load",
    "make_policy",
    "policy_names",
]

SHIPPED_DIR = Path(__file__).parent / "shipped"


def available() -> list[str]:
    """Names of the shipped agents."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.json") if p.with_suffix(".npz").is_file())


def _retrain_hint(name: str) -> str:
    return (
        f"Retrain it with `python -m agents.train --algo {name} --seed 0 --out runs/{name} "
        f"--ship {name}` (see the README, 'Learned agents')."
    )


def load(
    name: str | None = None, *, path: str | Path | None = None, dt: float = 0.001
) -> LearnedPolicy:
    """A shipped agent by name, or a policy the user exported by training.

    Args:
        name: one of :func:`available`.
        path: instead of a name, the stem of a trained run's export (e.g. ``runs/sac/policy``).
        dt: the control period of the env it will run on (s), 1 ms by default; the agent holds its
            action over its own, coarser period.

    Returns:
        The policy, with ``predict`` like the controllers'.

    Raises:
        ValueError: for an unknown name, or neither or both of ``name`` and ``path``.
        PolicyFileError: for a missing or corrupt file, naming it and how to retrain it.
    """
    if (name is None) == (path is None):
        raise ValueError("give either the name of a shipped agent or the path of a trained policy")
    if path is not None:
        return LearnedPolicy.from_files(
            path, dt=dt, hint="Re-run its `python -m agents.train` command."
        )
    names = available()
    known = {p.stem for p in SHIPPED_DIR.glob("*.json")} | {
        p.stem for p in SHIPPED_DIR.glob("*.npz")
    }
    if name not in known | set(names):
        raise ValueError(f"unknown agent {name!r}; shipped agents are {names}")
    return LearnedPolicy.from_files(SHIPPED_DIR / name, dt=dt, hint=_retrain_hint(str(name)))


def policy_names() -> list[str]:
    """Every name :func:`make_policy` knows: the classical controllers, then the shipped agents."""
    from controllers import CONTROLLERS

    return [*CONTROLLERS, *available()]


def make_policy(name: str, dt: float = 0.001) -> Any:
    """A classical controller (default gains) or a shipped agent, by name, for an env of period dt.

    Args:
        name: ``"dsc"``, ``"tsfadsc"``, ``"smc"``, ``"lqr"`` or a shipped agent's name.
        dt: the env's control period (s).

    Returns:
        The policy, with ``predict``.

    Raises:
        ValueError: for an unknown name, listing the known ones.
    """
    from controllers import CONTROLLERS

    if name in CONTROLLERS:
        return CONTROLLERS[name](dt=dt)
    if name in available():
        return load(name, dt=dt)
    raise ValueError(f"unknown policy {name!r}; valid names are {policy_names()}")


def info(name: str) -> dict:
    """What a shipped agent's JSON file says (training command, time, evaluation)."""
    if name not in available():
        raise ValueError(f"unknown agent {name!r}; shipped agents are {available()}")
    return json.loads((SHIPPED_DIR / name).with_suffix(".json").read_text())
