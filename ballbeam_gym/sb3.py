"""Stable-Baselines3 adapter: :class:`BallBeamVectorEnv` as an SB3 ``VecEnv``.

Stable-Baselines3 (extra ``rl``) drives its own ``VecEnv`` interface: ``reset()`` returns only the
observations, ``step`` returns ``(obs, rewards, dones, infos)`` with a list of one dict per env,
and a finished env is reset within the same step, its last observation in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` telling a time limit
from a termination. :class:`SB3VecEnv` runs a :class:`BallBeamVectorEnv` in Gymnasium's
``SAME_STEP`` autoreset mode and translates, so SB3 trains on the batched env at its full speed.
With ``rig=`` the rows are measured and driven through the rig model
(:class:`~ballbeam_gym.wrappers.RigVectorWrapper`), and ``terminal_observation`` is the measured
final observation.

At each episode's end the adapter reports the episode as Stable-Baselines3's ``Monitor`` and
``VecMonitor`` do, ``infos[i]["episode"] = {"r": return, "l": length, "t": seconds}``, so that
an algorithm logs ``rollout/ep_rew_mean`` and ``rollout/ep_len_mean`` without a wrapper. Wrapped
in ``VecMonitor`` (as SB3's examples do) nothing is counted twice: ``VecMonitor`` replaces the
entry with its own, of the same episode.

The vector env's compiled kernel picks its threads as it runs (``threads=`` fixes them; see
:mod:`ballbeam_gym.threads`). Inside Stable-Baselines3's ``SubprocVecEnv`` workers, or any worker
process started by :mod:`multiprocessing`, it runs on one thread by default: the workers already
share the cores.

Example:
    >>> from stable_baselines3 import PPO
    >>> from ballbeam_gym.sb3 import SB3VecEnv
    >>> venv = SB3VecEnv.make(8, frame_skip=20, randomize_ball=True)
    >>> model = PPO("MlpPolicy", venv, n_steps=64, seed=0)
    >>> rig = SB3VecEnv.make(8, rig={"noise": True, "delay_steps": (0, 3)}, randomize_ball=True)
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from .vector_env import BallBeamVectorEnv
from .wrappers import RigVectorWrapper

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """A :class:`BallBeamVectorEnv` seen through Stable-Baselines3's ``VecEnv`` API.

    Args:
        venv: the vector env, in ``autoreset_mode=SAME_STEP`` (as :meth:`make` builds it), or a
            :class:`~ballbeam_gym.wrappers.RigVectorWrapper` around one.

    Raises:
        ValueError: for another kind of env, or a vector env in another autoreset mode.
    """

    def __init__(self, venv: BallBeamVectorEnv | RigVectorWrapper) -> None:
        if not isinstance(venv, (BallBeamVectorEnv, RigVectorWrapper)) or not isinstance(
            venv.unwrapped, BallBeamVectorEnv
        ):
            raise ValueError(
                "venv must be a BallBeamVectorEnv or a RigVectorWrapper around one, got "
                f"{type(venv).__name__}"
            )
        mode = venv.unwrapped.autoreset_mode
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3VecEnv needs a BallBeamVectorEnv with autoreset_mode=AutoresetMode.SAME_STEP "
                f"(SB3 resets finished envs within the step), got {mode}; "
                "build it with SB3VecEnv.make(num_envs, **kwargs)"
            )
        self.venv = venv
        self.render_mode = venv.render_mode
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        # The running episodes, as SB3's Monitor keeps them: return, length, and the clock.
        self._returns = np.zeros(self.num_envs)
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        self._t_start = time.time()

    @classmethod
    def make(cls, num_envs: int, rig: Mapping[str, Any] | None = None, **kwargs: Any) -> SB3VecEnv:
        """Build the vector env in ``SAME_STEP`` mode (under the rig model with ``rig``) and wrap it.

        Args:
            num_envs: number of envs.
            rig: ``None`` (the plant as it is) or the arguments of
                :class:`~ballbeam_gym.wrappers.RigWrapper`, e.g. ``{}`` for the default rig.
            **kwargs: arguments of :class:`BallBeamVectorEnv`.

        Returns:
            The adapter.

        Raises:
            ValueError: for a ``rig`` that is neither None nor a dict, or bad arguments.
        """
        if rig is not None and not isinstance(rig, Mapping):
            raise ValueError(f"rig must be None or a dict of RigWrapper arguments, got {rig!r}")
        venv = BallBeamVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        return cls(venv if rig is None else RigVectorWrapper(venv, **rig))

    # --- VecEnv API -------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Reset every env with the seeds and options set by ``seed()`` / ``set_options()``."""
        options = self._merged_options()
        obs, infos = self.venv.reset(seed=list(self._seeds), options=options)
        self.reset_infos = self._split_infos(infos, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return obs

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Set the reset options of the next :meth:`reset` (one dict for all envs, or one per env).

        Raises:
            ValueError: for options the vector env would refuse (unknown keys, bad values, envs
                with different keys); nothing is stored then.
        """
        n = self.num_envs
        per_env: list[Any] | None = None
        if options is None or isinstance(options, Mapping):
            per_env = [options or {}] * n
        elif isinstance(options, (list, tuple)):
            per_env = list(options)
        if per_env is None or len(per_env) != n or not all(isinstance(o, Mapping) for o in per_env):
            raise ValueError(
                f"options must be None, a dict or a list of {n} dicts, got {options!r}"
            )
        for config, o in zip(self.venv.unwrapped._configs, per_env, strict=True):
            config.resolve(o)
        keys = set(per_env[0])
        if any(set(o) != keys for o in per_env):
            raise ValueError(
                "every env needs the same option keys for a batched reset, got "
                f"{[sorted(o) for o in per_env]}"
            )
        super().set_options([dict(o) for o in per_env])

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; finished envs are reset, their last observation and episode in the infos.

        Returns:
            ``(obs, rewards, dones, infos)``; a finished env's info has ``terminal_observation``,
            ``TimeLimit.truncated`` and ``episode`` (``r`` the return of the float32 rewards
            returned, ``l`` the steps, ``t`` the seconds since this adapter was built, as SB3's
            ``Monitor``).
        """
        assert self._actions is not None, "step_async() must come first"
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        rewards = rewards.astype(np.float32)
        dones = terminated | truncated
        self._returns += rewards
        self._lengths += 1
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = infos["final_obs"]
            elapsed = round(time.time() - self._t_start, 6)
            for i in np.flatnonzero(dones):
                out[i]["terminal_observation"] = final[i]
                out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                out[i]["episode"] = {
                    "r": round(float(self._returns[i]), 6), "l": int(self._lengths[i]),
                    "t": elapsed,
                }  # fmt: skip
            self._returns[dones] = 0.0
            self._lengths[dones] = 0
            reset = self._split_infos(infos, dones)
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = reset[i]
        return obs, rewards, dones, out

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per env (the vector env needs ``render_mode="rgb_array"``)."""
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the vector env, once per selected env (they share it)."""
        return [getattr(self._owner(attr_name), attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env; it applies to every env, so only all envs may be selected."""
        if len(self._get_indices(indices)) != self.num_envs:
            raise ValueError(
                "the envs share one BallBeamVectorEnv: set_attr applies to all of them"
            )
        setattr(self._owner(attr_name), attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the vector env once, reporting its result for each selected env."""
        result = getattr(self._owner(method_name), method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """The rows are not Gymnasium envs, so they are never wrapped."""
        return [False] * len(self._get_indices(indices))

    # --- helpers ----------------------------------------------------------------------------------
    def _owner(self, attr_name: str) -> VectorEnv:
        """The outermost env of the wrapper chain that has the attribute (else the vector env)."""
        env: VectorEnv = self.venv
        while not hasattr(env, attr_name) and isinstance(env, VectorWrapper):
            env = env.env
        return env

    def _merged_options(self) -> dict[str, Any] | None:
        """SB3's per-env option dicts (same keys, see :meth:`set_options`) as one dict of per-env values."""
        options = list(self._options)
        if not any(options):
            return None
        return {
            key: (
                [o[key] for o in options]
                if key != "x0"
                else np.array([o[key] for o in options], dtype=np.float64)
            )
            for key in options[0]
        }

    def _split_infos(self, infos: dict[str, Any], rows: np.ndarray) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key, value in infos.items():
            mask = infos.get(f"_{key}")
            if key.startswith("_") or mask is None or key in ("final_obs", "final_info"):
                continue
            for i in np.flatnonzero(mask & rows):
                out[i][key] = value[i]
        return out
