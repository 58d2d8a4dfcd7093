"""The policy contract every policy of the project shares: Stable-Baselines3's ``predict``.

``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, state)``
takes one observation or a batch, ``BallBeam-v0``'s ``[x1, x2, x3, x4, y_d]`` (shape ``(5,)`` or
``(n_envs, 5)``) or ``BallBeam-v1``'s, which goes on with ẏ_d, ÿ_d and an optional preview of
y_d (width ``7 + K``), and returns volts shaped ``(1,)`` or ``(n_envs, 1)``, clipped to the
supply. A policy reads what it needs of it (:func:`observation_layout`); the benchmark gives
every policy the v1 observation.
Everything that lives for one episode is in the returned ``state``, a float64 array of one row per
env whose columns are the policy's :attr:`Policy.state_fields`; a row whose ``episode_start`` is
True, and every row when ``state`` is None, starts afresh. The policy object itself holds only its
design, so one object serves any number of envs, and Stable-Baselines3's ``evaluate_policy``
drives it like a model.

This module is the core's part of that contract, shared by the controllers
(:mod:`ballbeam_gym.controllers`), the agents (:mod:`ballbeam_gym.agents`) and the evaluation
layer (:mod:`ballbeam_gym.lab`), none of which needs another's code for it: :class:`Policy` (the
checked ``predict`` around a subclass's ``_act``), :func:`check_dt` (a control period),
:func:`episode_starts` (SB3's ``episode_start``), :class:`HoldPolicy` (any policy deciding every
k-th call and holding its action, zero-order hold).

``predict`` is the boundary where input is checked, so that a control law only ever sees
plausible numbers: observations must be real numbers within :data:`OBSERVATION_LIMIT_FACTOR`
times the env's observation bounds, states finite, ``episode_start`` booleans (or 0/1). Each
refusal is a ``ValueError`` naming the component, column or argument. A non-finite output of
inputs that passed is a ``FloatingPointError``: a bug of the policy.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from .integrator import MAX_CONTROL_PERIOD_S
from .params import BallBeamParams
from .scenarios import X2_OBSERVATION_MAX, X4_OBSERVATION_MAX
from .validation import check_memory, describe, integer, real

__all__ = [
    "OBSERVATION_LIMIT_FACTOR",
    "HoldPolicy",
    "Policy",
    "check_dt",
    "episode_starts",
    "observation_layout",
    "observation_limits",
]

_OBS_SIZE = 5
_OBS_NAMES = ("x1", "x2", "x3", "x4", "y_d", "yd_dot", "yd_ddot")
_OBS_UNITS = ("m", "m/s", "rad", "rad/s", "m", "m/s", "m/s^2")
#: The largest |ẏ_d| (m/s) and |ÿ_d| (m/s²) the v1 observation holds (``ballbeam_gym.env``'s).
_RATE_BOUND, _ACCEL_BOUND = 1.0, 10.0
#: An observation component beyond this many times the largest magnitude of the env's observation
#: space (:func:`observation_limits`) is refused: no ball-and-beam produces it, so it is a unit
#: error, a typo or corrupted data, and a control law fed it would only return garbage.
OBSERVATION_LIMIT_FACTOR = 10.0


def _all_finite(a: np.ndarray) -> bool:
    """Whether every entry is finite (a finite sum settles it in one pass for small arrays)."""
    return math.isfinite(float(a.sum())) or bool(np.isfinite(a).all())


def check_dt(dt: float, name: str = "dt") -> float:
    """Validate a control period.

    Args:
        dt: the period (s), a real number (:func:`ballbeam_gym.validation.real`).
        name: the argument's name, for the message.

    Returns:
        It as a float.

    Raises:
        ValueError: unless it is a real number in ``(0, MAX_CONTROL_PERIOD_S]`` = (0, 1] s
            (booleans and strings are not), naming the argument.
    """
    try:
        return real(dt, name, low=0.0, low_open=True, high=MAX_CONTROL_PERIOD_S)
    except ValueError:
        raise ValueError(
            f"{name} must be a finite control period in (0, {MAX_CONTROL_PERIOD_S:g}] s, got "
            f"{describe(dt)} (MAX_CONTROL_PERIOD_S; see docs/limits.md)"
        ) from None


def observation_layout(width: int) -> tuple[bool, int]:
    """``(has the setpoint's derivatives, preview length)`` of an observation of ``width`` values.

    5: ``BallBeam-v0``'s; 7 + K: ``BallBeam-v1``'s with a preview of K values of y_d.

    Raises:
        ValueError: for another width (6, or fewer than 5).
    """
    if width == _OBS_SIZE:
        return False, 0
    if width >= 7:
        return True, width - 7
    raise ValueError(
        f"observation must have 5 values [x1, x2, x3, x4, y_d] (BallBeam-v0) or 7 + K "
        f"[..., yd_dot, yd_ddot, K preview values] (BallBeam-v1), got {width}"
    )


def observation_limits(params: BallBeamParams) -> tuple[float, ...]:
    """The largest magnitude a policy accepts in each observation component.

    :data:`OBSERVATION_LIMIT_FACTOR` times the largest magnitude of the env's observation space
    (``ballbeam_gym.env.observation_bounds``): ``|x1| <= 12.5 l``, ``|x2| <= 50`` m/s,
    ``|x3| <= 10 x3_stop``, ``|x4| <= 150`` rad/s, ``|y_d| <= 10 l``; 5 m, 50 m/s, 0.95 rad,
    150 rad/s and 4 m for Table I.

    Args:
        params: the plant the policy is designed for.

    Returns:
        ``(x1, x2, x3, x4, y_d, yd_dot, yd_ddot)`` limits, each > 0 (a preview value's is y_d's).
    """
    k = OBSERVATION_LIMIT_FACTOR
    return (
        k * 1.25 * params.l, k * X2_OBSERVATION_MAX, k * params.x3_stop, k * X4_OBSERVATION_MAX,
        k * params.l, k * _RATE_BOUND, k * _ACCEL_BOUND,
    )  # fmt: skip


@functools.lru_cache(maxsize=64)
def _limit_array(limits: tuple[float, ...], width: int = _OBS_SIZE) -> np.ndarray:
    """:func:`observation_limits` for an observation of ``width`` values, built once per width."""
    base = list(limits[:_OBS_SIZE]) if width == _OBS_SIZE else list(limits[:7])
    return np.array(base + [limits[4]] * (width - len(base)), dtype=np.float64)


def _observation_array(observation: Any) -> np.ndarray:
    """The observation as a float array, or a ValueError unless it holds real numbers."""
    if isinstance(observation, np.ndarray) and observation.dtype.kind == "f":
        return observation
    arr = np.asarray(observation)
    if arr.dtype.kind not in "fiu":
        raise ValueError(
            f"observation must hold real numbers, got {observation!r} (dtype {arr.dtype}); "
            "booleans, strings and complex numbers are not observations"
        )
    return arr.astype(np.float64)


def episode_starts(episode_start: Any, n: int) -> np.ndarray:
    """Validate Stable-Baselines3's ``episode_start`` for ``n`` observations.

    Args:
        episode_start: booleans, or the numbers 0 and 1, one per observation (any shape of ``n``
            entries); a string, another number or a complex one is refused, not read as truthy.
        n: the number of observations.

    Returns:
        ``(n,)`` booleans.

    Raises:
        ValueError: naming ``episode_start``, for other values or another number of entries.
    """
    arr = np.asarray(episode_start)
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "fiu" or not ((arr == 0) | (arr == 1)).all():
            raise ValueError(
                "episode_start must be booleans (or the numbers 0 and 1), one per observation, "
                f"got {episode_start!r}"
            )
        arr = arr != 0
    arr = arr.reshape(-1)
    if arr.shape != (n,):
        raise ValueError(
            f"episode_start must have {n} entries, one per observation, got shape "
            f"{np.shape(episode_start)}"
        )
    return arr


class Policy(ABC):
    """The contract: ``predict`` with per-episode state in rows; see the module docstring.

    Subclasses set :attr:`state_fields` and :attr:`u_max` and implement :meth:`_act`.
    """

    #: Names of the columns of the per-episode state; the first is always ``"initialised"``.
    state_fields: ClassVar[tuple[str, ...]] = ("initialised",)
    #: Supply limit (V): actions are clipped to ``[-u_max, u_max]``.
    u_max: float
    #: The largest magnitude accepted per observation component (:func:`observation_limits`);
    #: Table I's unless the subclass designs for another plant.
    obs_limits: tuple[float, ...] = observation_limits(BallBeamParams())

    def initial_state(self, n_envs: int = 1) -> np.ndarray:
        """A fresh state for ``n_envs`` envs: every row uninitialised.

        Args:
            n_envs: number of rows, an integer >= 0.

        Returns:
            ``(n_envs, len(state_fields))`` zeros.

        Raises:
            ValueError: for another ``n_envs``, or one whose state would take more than
                :data:`~ballbeam_gym.validation.MEMORY_LIMIT_BYTES`.
        """
        width = len(self.state_fields)
        if type(n_envs) is not int or n_envs < 0:  # the hot path passes a small int
            n_envs = integer(n_envs, "n_envs", low=0)
        check_memory(8 * n_envs * width, f"a state of {n_envs} rows of {width} columns")
        return np.zeros((n_envs, width), dtype=np.float64)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Volts for one observation or a batch.

        Args:
            observation: ``[x1, x2, x3, x4, y_d]``, shape ``(5,)`` or ``(n_envs, 5)``.
            state: the state returned by the previous call, or ``None`` to start every row afresh.
            episode_start: booleans, one per row; True re-initialises that row.
            deterministic: accepted for Stable-Baselines3 compatibility; the controllers are
                deterministic.

        Returns:
            ``(actions, state)``: volts of shape ``(1,)`` or ``(n_envs, 1)`` (float32, within
            ``+-u_max``), and the new state ``(n_envs, len(state_fields))``.

        Raises:
            ValueError: for an observation that is not real numbers, of the wrong shape, or with
                a component that is not finite or beyond :attr:`obs_limits` (naming it, its value
                and the accepted range); for a state that does not match the observations or is
                not finite (naming the column); for an ``episode_start`` that is not booleans or
                0/1, one per observation.
            FloatingPointError: when valid inputs give a non-finite action or state: a bug.
        """
        obs = _observation_array(observation)
        if obs.shape == (_OBS_SIZE,):
            return self._predict_one(obs, state, episode_start)
        if obs.ndim not in (1, 2) or obs.shape[-1] < _OBS_SIZE:
            raise ValueError(
                f"observation must have shape (5,) or (n_envs, 5) [x1, x2, x3, x4, y_d] "
                f"(BallBeam-v0), or 7 + K values (BallBeam-v1), got shape {obs.shape}"
            )
        observation_layout(obs.shape[-1])
        if obs.ndim == 1:
            return self._predict_one(obs, state, episode_start)
        obs = obs.astype(np.float64, copy=False)
        inside = np.abs(obs) <= _limit_array(self.obs_limits, obs.shape[1])
        if not inside.all():
            row, column = np.argwhere(~inside)[0]
            raise self._observation_error(int(column), float(obs[row, column]), f" (row {row})")
        n = obs.shape[0]
        width = len(self.state_fields)
        if state is None:
            rows = self.initial_state(n)
        else:
            rows = np.array(state, dtype=np.float64)
            if rows.shape != (n, width):
                raise ValueError(
                    f"state must have shape ({n}, {width}) for {n} observation(s) "
                    f"(columns {self.state_fields}), got shape {rows.shape}"
                )
            if not _all_finite(rows):
                row, column = np.argwhere(~np.isfinite(rows))[0]
                raise self._state_error(int(column), float(rows[row, column]), f" (row {row})")
        if episode_start is not None:
            starts = episode_starts(episode_start, n)
            if starts.any():
                rows[starts] = self.initial_state(1)[0]
        u, new_state = self._act(obs, rows)
        if not (_all_finite(u) and _all_finite(new_state)):
            raise FloatingPointError(
                f"{type(self).__name__} produced a non-finite output for observation {obs!r}; "
                "this is a bug, please report it"
            )
        actions = np.minimum(np.maximum(u, -self.u_max), self.u_max).astype(np.float32)
        return actions.reshape(n, 1), new_state

    def _predict_one(
        self, obs: np.ndarray, state: Any, episode_start: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` for one observation, on Python floats (the same checks, less overhead)."""
        values = obs.tolist()
        x1, x2, x3, x4, y_d = values[:5]
        a, b, c, d, e = self.obs_limits[:5]
        # Chained comparisons are False for NaN, so this also refuses non-finite values.
        if not (
            -a <= x1 <= a and -b <= x2 <= b and -c <= x3 <= c and -d <= x4 <= d and -e <= y_d <= e
        ):
            limits = self.obs_limits
            column = next(i for i, v in enumerate(values) if not -limits[i] <= v <= limits[i])
            raise self._observation_error(column, values[column], "")
        if len(values) > _OBS_SIZE:
            limits = _limit_array(self.obs_limits, len(values))
            for i in range(_OBS_SIZE, len(values)):
                if not -limits[i] <= values[i] <= limits[i]:
                    raise self._observation_error(i, values[i], "")
        width = len(self.state_fields)
        if state is None:
            row = self.initial_state(1)[0].tolist()
        else:
            rows = np.asarray(state, dtype=np.float64)
            if rows.shape != (1, width):
                raise ValueError(
                    f"state must have shape (1, {width}) for 1 observation(s) "
                    f"(columns {self.state_fields}), got shape {rows.shape}"
                )
            row = rows[0].tolist()
            if not (math.isfinite(sum(row)) or all(map(math.isfinite, row))):
                column = next(i for i, v in enumerate(row) if not math.isfinite(v))
                raise self._state_error(column, row[column], "")
        if episode_start is not None and episode_start is not False:
            if (
                type(episode_start) is np.ndarray
                and episode_start.dtype == np.bool_
                and episode_start.size == 1
            ):  # what Stable-Baselines3 passes
                start = episode_start.item()
            else:
                start = episode_starts(episode_start, 1)[0]
            if start:
                row = self.initial_state(1)[0].tolist()
        u, new_row = self._act_one(values, row)
        if not (math.isfinite(u) and all(map(math.isfinite, new_row))):
            raise FloatingPointError(
                f"{type(self).__name__} produced a non-finite output for observation {obs!r}; "
                "this is a bug, please report it"
            )
        u_max = self.u_max
        u = -u_max if u < -u_max else (u_max if u > u_max else u)
        return np.array([u], dtype=np.float32), np.array([new_row], dtype=np.float64)

    def _observation_error(self, column: int, value: float, where: str) -> ValueError:
        limit = float(_limit_array(self.obs_limits, max(7, column + 1))[column])
        name, unit = (
            (_OBS_NAMES[column], _OBS_UNITS[column])
            if column < 7
            else (f"preview[{column - 7}]", "m")
        )
        what = "is not finite" if not math.isfinite(value) else "is out of range"
        return ValueError(
            f"observation{where} {name} = {value!r} {unit} {what}; it must be finite "
            f"and within [{-limit:g}, {limit:g}] {unit}, {OBSERVATION_LIMIT_FACTOR:g}x the env's "
            "observation bounds (nothing a ball-and-beam produces comes near them). Observations "
            "are [x1 m, x2 m/s, x3 rad, x4 rad/s, y_d m] (BallBeam-v0), then yd_dot m/s, "
            "yd_ddot m/s^2 and the preview's y_d values (BallBeam-v1)."
        )

    def _state_error(self, column: int, value: float, where: str) -> ValueError:
        return ValueError(
            f"state{where} column {self.state_fields[column]!r} is {value!r}; a state must be "
            "finite: pass the state the previous predict() returned, or None to start afresh"
        )

    def _act_one(self, obs: list[float], row: list[float]) -> tuple[float, list[float]]:
        """:meth:`_act` for one observation; override where floats are faster than arrays."""
        u, new_rows = self._act(np.array([obs]), np.array([row]))
        return float(u[0]), new_rows[0].tolist()

    def state_dict(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """The columns of a state by name.

        Args:
            state: a state returned by :meth:`predict`.

        Returns:
            ``{field: column}``.
        """
        rows = np.atleast_2d(state)
        return {name: rows[:, i] for i, name in enumerate(self.state_fields)}

    @abstractmethod
    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Volts and new state for validated observations.

        Args:
            obs: ``(n, 5)`` float64 observations.
            rows: ``(n, len(state_fields))`` state, fresh rows zeroed.

        Returns:
            ``(u, new_rows)``: ``(n,)`` volts before clipping and the new ``(n, k)`` state.
        """


class HoldPolicy:
    """Zero-order hold: the inner policy decides every ``hold`` calls, its action held in between.

    Per row, the position in the hold and the held action travel in the state, beside the inner
    policy's own state: ``state = (hold_rows, inner_state)`` with ``hold_rows`` of shape ``(n, 2)``
    (calls left, held volts). Rows whose ``episode_start`` is True start a new hold. When several
    rows are due at once the inner policy is called on the whole batch (its state advances for
    every row), which is exact for stateless policies and for rows that start together.

    Args:
        inner: anything with ``predict``.
        hold: calls per decision, >= 1.
    """

    def __init__(self, inner: Any, hold: int) -> None:
        if isinstance(hold, bool) or not isinstance(hold, (int, np.integer)) or hold < 1:
            raise ValueError(f"hold must be an integer >= 1, got {hold!r}")
        self.inner = inner
        self.hold = int(hold)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """See Stable-Baselines3's ``predict``; the action has the inner policy's shape."""
        obs = np.asarray(observation)
        single = obs.ndim == 1
        n = 1 if single else obs.shape[0]
        rows, inner_state = (None, None) if state is None else state
        if rows is None:
            rows = np.zeros((n, 2))
        rows = np.array(rows, dtype=np.float64)
        starts = np.zeros(n, dtype=bool)
        if episode_start is not None:
            starts = episode_starts(episode_start, n)
        due = starts | (rows[:, 0] <= 0.0)
        if due.any():
            action, inner_state = self.inner.predict(
                observation, state=inner_state, episode_start=episode_start, deterministic=True
            )
            u = np.asarray(action, dtype=np.float64).reshape(n)
            rows[due, 1] = u[due]
            rows[due, 0] = self.hold
        rows[:, 0] -= 1.0
        out = rows[:, 1].astype(np.float32)
        return (out.reshape(1) if single else out.reshape(n, 1)), (rows, inner_state)
