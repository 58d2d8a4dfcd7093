"""Stable-Baselines3 adapter: :class:`BallBeamVectorEnv` as an SB3 ``VecEnv``.

Stable-Baselines3 (extra ``rl``) drives its own ``VecEnv`` interface: ``reset()`` returns only the
observations, ``step`` returns ``(obs, rewards, dones, infos)`` with a list of one dict per env,
and a finished env is reset within the same step, its last observation in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` telling a time limit
from a termination. :class:`SB3VecEnv` runs a :class:`BallBeamVectorEnv` in Gymnasium's
``SAME_STEP`` autoreset mode and translates, so SB3 trains on the batched env at its full speed.

Example:
    >>> from stable_baselines3 import PPO
    >>> from ballbeam_gym.sb3 import SB3VecEnv
    >>> venv = SB3VecEnv.make(8, frame_skip=20, randomize_ball=True)
    >>> model = PPO("MlpPolicy", venv, n_steps=64, seed=0)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from .vector_env import BallBeamVectorEnv

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """A :class:`BallBeamVectorEnv` seen through Stable-Baselines3's ``VecEnv`` API.

    Args:
        venv: the vector env, in ``autoreset_mode=SAME_STEP`` (as :meth:`make` builds it).

    Raises:
        ValueError: for a vector env in another autoreset mode.
    """

    def __init__(self, venv: BallBeamVectorEnv) -> None:
        if not isinstance(venv, BallBeamVectorEnv):
            raise ValueError(f"venv must be a BallBeamVectorEnv, got {type(venv).__name__}")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3VecEnv needs a BallBeamVectorEnv with autoreset_mode=AutoresetMode.SAME_STEP "
                f"(SB3 resets finished envs within the step), got {venv.autoreset_mode}; "
                "build it with SB3VecEnv.make(num_envs, **kwargs)"
            )
        self.venv = venv
        self.render_mode = venv.render_mode
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    @classmethod
    def make(cls, num_envs: int, **kwargs: Any) -> SB3VecEnv:
        """Build the vector env in ``SAME_STEP`` mode and wrap it.

        Args:
            num_envs: number of envs.
            **kwargs: arguments of :class:`BallBeamVectorEnv`.

        Returns:
            The adapter.
        """
        return cls(BallBeamVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))

    # --- VecEnv API -------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Reset every env with the seeds and options set by ``seed()`` / ``set_options()``."""
        options = self._merged_options()
        obs, infos = self.venv.reset(seed=list(self._seeds), options=options)
        self.reset_infos = self._split_infos(infos, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; finished envs are reset, their last observation in the infos."""
        assert self._actions is not None, "step_async() must come first"
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = infos["final_obs"]
            for i in np.flatnonzero(dones):
                out[i]["terminal_observation"] = final[i]
                out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            reset = self._split_infos(infos, dones)
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = reset[i]
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per env (the vector env needs ``render_mode="rgb_array"``)."""
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the vector env, once per selected env (they share it)."""
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env; it applies to every env, so only all envs may be selected."""
        if len(self._get_indices(indices)) != self.num_envs:
            raise ValueError(
                "the envs share one BallBeamVectorEnv: set_attr applies to all of them"
            )
        setattr(self.venv, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the vector env once, reporting its result for each selected env."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """The rows are not Gymnasium envs, so they are never wrapped."""
        return [False] * len(self._get_indices(indices))

    # --- helpers ----------------------------------------------------------------------------------
    def _merged_options(self) -> dict[str, Any] | None:
        """SB3's per-env option dicts as one dict of per-env values for the vector env."""
        options = list(self._options)
        if not any(options):
            return None
        keys = set(options[0])
        if any(set(o) != keys for o in options):
            raise ValueError(
                f"every env needs the same option keys for a batched reset, got {[sorted(o) for o in options]}"
            )
        return {
            key: (
                [o[key] for o in options]
                if key != "x0"
                else np.array([o[key] for o in options], dtype=np.float64)
            )
            for key in keys
        }

    def _split_infos(self, infos: dict[str, Any], rows: np.ndarray) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key, value in infos.items():
            mask = infos.get(f"_{key}")
            if key.startswith("_") or mask is None or key == "final_obs":
                continue
            for i in np.flatnonzero(mask & rows):
                out[i][key] = value[i]
        return out
