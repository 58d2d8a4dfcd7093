"""The agents' training env: decisions held over the 1 ms env (rig or not), smoothness in the reward.

:class:`DecisionVecEnv` turns a 1 ms :class:`~ballbeam_gym.sb3.SB3VecEnv` (the plant as it is, or
under the rig model: ``SB3VecEnv.make(n, rig={"noise": True, "delay_steps": (0, 3)}, frame_skip=1,
...)``) into the env an agent deciding every 20 ms sees. It runs the agent's :class:`~ballbeam_gym.agents.policy.AgentInterface`
(the code :class:`~ballbeam_gym.agents.policy.AgentPolicy` runs at inference): per 1 ms measurement
``observe``; at a decision ``decision_input`` (the observation SB3 gets) and ``commit`` (SB3's
action becomes the held output: direct, low-pass or incremental, or a residual's correction);
the ``voltage`` goes to the env. So the policy trains on the 1 ms plant (and the rig's sensor filters and delay
line) running between its decisions, and what it learned is what it runs.

**Reward per decision** (in the units of the 20 ms env's reward, so the env's weights mean what
they mean there): the mean of the 1 ms rewards over the hold (the termination penalty counted in
full), minus the smoothness terms of the held output y with scale Y (u_max, or a residual's
bound) and Δy its change at this decision:

``r = mean(r_1ms) - rate_l1 |Δy| / Y - rate_l2 (Δy / Y)^2 - output_l2 (y / Y)^2``

``rate_l1`` prices the voltage's total variation directly (the held voltage changes only at the
decisions, so ``sum |Δy|`` is its total variation); ``output_l2`` keeps a residual's correction
small where it gains nothing.

**Episodes that end inside a hold.** The 1 ms env resets a row the moment its episode ends
(``SAME_STEP``): at a truncation that is always a hold's last step (the episode's length must be
a whole number of holds, checked), so the new episode starts at a decision. A termination (the
ball off the beam) can fall inside a hold; that row's last measurement is its
``terminal_observation`` (the decision input it would have seen), its reward counts the steps up
to the end, and the steps of the hold after it are discarded: the row is reset again at the
hold's end (``reset_mask``, fresh episode, fresh rig), so every episode an agent sees starts
with its own first decision at t = 0.

Example:
    >>> from ballbeam_gym.sb3 import SB3VecEnv
    >>> from ballbeam_gym.agents.policy import AgentInterface, AgentSpec
    >>> venv = SB3VecEnv.make(4, rig={"noise": True, "delay_steps": (0, 3)}, frame_skip=1)
    >>> env = DecisionVecEnv(venv, AgentInterface(AgentSpec(action="lowpass", lowpass_alpha=0.3)))
    >>> obs = env.reset()
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from ballbeam_gym.integrator import DT_INTERNAL
from ballbeam_gym.sb3 import SB3VecEnv

from .policy import AgentInterface

__all__ = ["DecisionVecEnv"]

#: Bound of the observation box SB3 sees (informational: features are O(1)).
_OBS_BOUND = 10.0


class DecisionVecEnv(VecEnv):
    """A 1 ms :class:`SB3VecEnv` seen by an agent that decides every ``interface.hold`` steps.

    Args:
        venv: the 1 ms env (``frame_skip=1``), usually under the rig model.
        interface: the agent's bookkeeping (its spec: observation, history, action, residual).
        rate_l1: weight of ``|Δy| / Y`` (see the module docstring), >= 0.
        rate_l2: weight of ``(Δy / Y)^2``, >= 0.
        output_l2: weight of ``(y / Y)^2``, >= 0.
        episodes: ``None`` (the env's own draws), or one dict of reset options per env that every
            :meth:`reset` starts, env i seeded with ``episode_seed + i`` (a fixed evaluation set:
            the seeds fix the rig's noise and delays).
        episode_seed: see ``episodes``.

    Raises:
        ValueError: for an env that is not at 1 ms per step of the interface, an episode length
            that is not a whole number of holds, negative weights, or ``episodes`` of another
            length than the env's.
    """

    def __init__(
        self,
        venv: SB3VecEnv,
        interface: AgentInterface,
        rate_l1: float = 0.0,
        rate_l2: float = 0.0,
        output_l2: float = 0.0,
        episodes: Sequence[dict[str, Any]] | None = None,
        episode_seed: int = 0,
    ) -> None:
        if not isinstance(venv, SB3VecEnv):
            raise ValueError(f"venv must be an SB3VecEnv, got {type(venv).__name__}")
        base = venv.venv.unwrapped
        if abs(base.dt - interface.dt) > 1e-12:
            raise ValueError(
                f"the env's period {base.dt} s differs from the interface's dt = {interface.dt} s"
            )
        ticks = round(base.episode_seconds / DT_INTERNAL)
        if ticks % (interface.hold * base.frame_skip) != 0:
            raise ValueError(
                f"episode_seconds = {base.episode_seconds} s must be a whole number of the agent's "
                f"{interface.spec.agent_dt} s decisions"
            )
        for name, w in (("rate_l1", rate_l1), ("rate_l2", rate_l2), ("output_l2", output_l2)):
            if not (np.isfinite(w) and w >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {w!r}")
        if episodes is not None and len(episodes) != venv.num_envs:
            raise ValueError(
                f"episodes needs one dict of options per env ({venv.num_envs}), got {len(episodes)}"
            )
        self.venv = venv
        self.interface = interface
        self.weights = (float(rate_l1), float(rate_l2), float(output_l2))
        self.episodes = None if episodes is None else [dict(o) for o in episodes]
        self.episode_seed = int(episode_seed)
        self._termination_penalty = float(base.reward_weights.termination_penalty)
        observation_space = spaces.Box(
            -_OBS_BOUND, _OBS_BOUND, shape=(interface.input_size,), dtype=np.float32
        )
        action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        super().__init__(venv.num_envs, observation_space, action_space)
        n = venv.num_envs
        self._rows = interface.initial_state(n)
        self._obs = np.zeros((n, venv.observation_space.shape[0]), dtype=np.float32)
        self._x = np.zeros((n, interface.input_size), dtype=np.float32)
        self._actions: np.ndarray | None = None

    # --- VecEnv API -------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Reset every env (to the fixed ``episodes``, if given); return the first decision inputs."""
        if self.episodes is not None:
            self.venv.seed(self.episode_seed)
            self.venv.set_options(self.episodes)
        obs = self.venv.reset()
        self.reset_infos = list(self.venv.reset_infos)
        self._obs = obs
        self._rows = self.interface.observe(obs, self.interface.initial_state(self.num_envs))
        self._x = self.interface.decision_input(obs, self._rows)
        return self._x.copy()

    def step_async(self, actions: np.ndarray) -> None:
        """Store the normalised actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        """One decision: the held output over ``hold`` 1 ms steps; see the module docstring."""
        assert self._actions is not None, "step_async() must come first"
        face, n, hold = self.interface, self.num_envs, self.interface.hold
        scale = face.spec.scale
        y_prev = self._rows[:, 2].copy()
        rows = face.commit(self._actions, self._x, self._rows)
        dy = (rows[:, 2] - y_prev) / scale
        rate_l1, rate_l2, output_l2 = self.weights
        penalty = rate_l1 * np.abs(dy) + rate_l2 * dy * dy + output_l2 * (rows[:, 2] / scale) ** 2
        total = np.zeros(n)
        live = np.ones(n, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        obs = self._obs
        for k in range(hold):
            u = face.voltage(rows).astype(np.float32).reshape(n, 1)
            self.venv.step_async(u)
            obs, rewards, dones, step_infos = self.venv.step_wait()
            ending = dones & live
            running = live & ~dones
            total[running] += rewards[running] / hold
            if running.any():
                rows[running] = face.observe(obs[running], rows[running])
            for i in np.flatnonzero(ending):
                info = step_infos[i]
                truncated = bool(info.get("TimeLimit.truncated", False))
                # the termination penalty in full, as on the 20 ms env; a time limit's step as any
                total[i] += rewards[i] / hold if truncated else rewards[i]
                final = np.asarray(info["terminal_observation"], dtype=np.float32).reshape(1, -1)
                last_row = face.observe(final, rows[i : i + 1])
                infos[i] = {
                    "terminal_observation": face.decision_input(final, last_row)[0],
                    "TimeLimit.truncated": truncated,
                    "end_step_ms": k + 1,
                }
            live &= ~dones
        ended = ~live
        if ended.any():
            early = np.array([ended[i] and infos[i]["end_step_ms"] < hold for i in range(n)])
            if (
                early.any()
            ):  # steps after the end ran on a new episode: start it again, at a decision
                obs, _ = self.venv.venv.reset(options={"reset_mask": early})
                obs = np.asarray(obs, dtype=np.float32).copy()
            rows[ended] = face.observe(obs[ended], face.initial_state(int(ended.sum())))
        self._rows = rows
        self._obs = np.asarray(obs, dtype=np.float32)
        self._x = face.decision_input(self._obs, rows)
        reward = (total - penalty).astype(np.float32)
        return self._x.copy(), reward, ended, infos

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the 1 ms env's next reset (env i with ``seed + i``)."""
        return self.venv.seed(seed)

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options of the 1 ms env's next reset."""
        self.venv.set_options(options)

    def close(self) -> None:
        """Close the 1 ms env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of this env, else of the 1 ms env."""
        if hasattr(self, attr_name):
            return [getattr(self, attr_name)] * len(self._get_indices(indices))
        return self.venv.get_attr(attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the 1 ms env."""
        self.venv.set_attr(attr_name, value, indices)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the 1 ms env."""
        return self.venv.env_method(method_name, *method_args, indices=indices, **method_kwargs)

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """The rows are not Gymnasium envs, so they are never wrapped."""
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The 1 ms env's frames."""
        return self.venv.get_images()
