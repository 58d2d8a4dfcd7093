"""Learned agents: Stable-Baselines3 policies trained on the env, shipped as small NumPy files.

>>> from ballbeam_gym import agents
>>> agents.available()                      # doctest: +SKIP
['ppo', 'residual-tsfadsc', 'sac', 'sac-rig', 'td3']
>>> policy = agents.load("sac-rig@0")       # doctest: +SKIP
>>> u, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)  # doctest: +SKIP

Each shipped family is a design trained with one or more seeds (:mod:`.families`), one policy
format (:mod:`.policy`), one trainer (``python -m ballbeam_gym.agents.train --config NAME``),
one quality check (:mod:`.quality`) and one report (:mod:`ballbeam_gym.lab.rig_study`). Training
needs the ``rl`` extra; using a shipped agent needs only NumPy.
"""

from __future__ import annotations

from .families import SHIPPED_DIR, AgentFamily, available, info, load, seeds
from .policy import AgentPolicy, AgentSpec, PolicyFileError

__all__ = [
    "SHIPPED_DIR",
    "AgentFamily",
    "AgentPolicy",
    "AgentSpec",
    "PolicyFileError",
    "available",
    "info",
    "load",
    "seeds",
]
