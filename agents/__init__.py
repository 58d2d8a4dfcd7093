"""Stable-Baselines3 agents trained on ``BallBeam-v0``, shipped as small NumPy policies.

>>> import agents
>>> ballbeam_gym.agents.available()                      # doctest: +SKIP
['ppo', 'sac', 'td3']
>>> policy = ballbeam_gym.agents.load("sac")             # doctest: +SKIP
>>> u, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)  # doctest: +SKIP

Loading reads only the package's own ``agents/shipped/<name>.npz|.json`` or, with ``path=``, the
export of a run the user trained (``runs/<algo>/policy``); the weights are plain arrays read with
``allow_pickle=False``, so loading never runs code. Training needs the ``rl`` extra; using a
shipped agent needs only NumPy.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ballbeam_gym.policy import check_dt

from .policy import LearnedPolicy, PolicyFileError

if TYPE_CHECKING:
    from .rig_policy import RigPolicy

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
    """Names of the shipped agents: format 1 (``agents/shipped``), then the rig agents (``shipped/rig``)."""
    from .rig_policy import rig_available

    plain = sorted(p.stem for p in SHIPPED_DIR.glob("*.json") if p.with_suffix(".npz").is_file())
    return plain + rig_available()


def _retrain_hint(name: str) -> str:
    return (
        f"Retrain it with `python -m ballbeam_gym.agents.train --algo {name} --seed 0 --out runs/{name} "
        f"--ship {name}` (see the README, 'Learned agents')."
    )


def load(
    name: str | None = None, *, path: str | Path | None = None, dt: float = 0.001
) -> LearnedPolicy | RigPolicy:
    """A shipped agent by name, or a policy the user exported by training.

    Args:
        name: one of :func:`available`.
        path: instead of a name, the stem of a trained run's export (e.g. ``runs/sac/policy``).
        dt: the control period of the env it will run on (s), 1 ms by default; the agent holds its
            action over its own, coarser period.

    Returns:
        The policy, with ``predict`` like the controllers': a :class:`LearnedPolicy` for a
        format-1 file, a :class:`~ballbeam_gym.agents.rig_policy.RigPolicy` for a format-2 (rig) one.

    Raises:
        ValueError: for an unknown name, neither or both of ``name`` and ``path``, or a ``dt``
            that is not a positive number dividing the agent's period (naming ``dt``).
        PolicyFileError: for a missing or corrupt file, naming it and how to retrain it; only
            for the files' own faults.
    """
    dt = check_dt(dt)
    if (name is None) == (path is None):
        raise ValueError("give either the name of a shipped agent or the path of a trained policy")
    from .rig_policy import load_policy_files, load_rig, rig_available

    if path is not None:
        return load_policy_files(
            path,
            dt=dt,
            hint="Re-run its `python -m ballbeam_gym.agents.train` (or `ballbeam_gym.agents.rig_train`) command.",
        )
    if name in rig_available():
        return load_rig(name, dt=dt)
    names = available()
    known = {p.stem for p in SHIPPED_DIR.glob("*.json")} | {
        p.stem for p in SHIPPED_DIR.glob("*.npz")
    }
    if name not in known | set(names):
        raise ValueError(f"unknown agent {name!r}; shipped agents are {names}")
    return LearnedPolicy.from_files(SHIPPED_DIR / name, dt=dt, hint=_retrain_hint(str(name)))


def policy_names() -> list[str]:
    """Every built-in policy name: the classical controllers, the shipped agents, the tuned configurations."""
    from .resolve import builtin_names

    return builtin_names()


def make_policy(spec: str, dt: float = 0.001) -> Any:
    """The policy a spec names, built and checked (see :mod:`ballbeam_gym.agents.resolve`).

    Args:
        spec: a built-in name (``"tsfadsc"``, ``"sac"``, ...) or any policy spec.
        dt: the env's control period (s).

    Returns:
        A :class:`~ballbeam_gym.agents.resolve.ResolvedPolicy`, with ``predict``.

    Raises:
        ballbeam_gym.agents.resolve.PolicySpecError: (a ``ValueError``) for a spec that names nothing usable.
    """
    from .resolve import resolve_policy

    return resolve_policy(spec, dt=dt)


def info(name: str) -> dict:
    """What a shipped agent's JSON file says (training command, time, evaluation)."""
    from .rig_policy import RIG_SHIPPED_DIR, rig_available

    if name not in available():
        raise ValueError(f"unknown agent {name!r}; shipped agents are {available()}")
    folder = RIG_SHIPPED_DIR if name in rig_available() else SHIPPED_DIR
    return json.loads((folder / name).with_suffix(".json").read_text())
