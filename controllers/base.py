"""The policy contract shared by every controller: Stable-Baselines3's ``predict``.

``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, state)``
takes one ``BallBeam-v0`` observation ``[x1, x2, x3, x4, y_d]`` of shape ``(5,)`` or a batch
``(n_envs, 5)`` and returns volts shaped ``(1,)`` or ``(n_envs, 1)``, clipped to the supply.
Everything that lives for one episode is in the returned ``state``, a float64 array of one row per
env whose columns are the controller's :attr:`Controller.state_fields`; a row whose
``episode_start`` is True, and every row when ``state`` is None, starts afresh. The controller
object itself holds only its design (gains and the parameters it designs with), so one object
serves any number of envs, and Stable-Baselines3's ``evaluate_policy`` drives it like a model.

A control law is written once as :meth:`Controller._law` on the elementwise helpers of
:mod:`ballbeam_gym._xp`: one observation runs it on Python floats (a few microseconds), a batch on
NumPy arrays.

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

from ballbeam_gym import _xp as xp
from ballbeam_gym.integrator import MAX_CONTROL_PERIOD_S
from ballbeam_gym.params import BallBeamParams, Coefficients
from ballbeam_gym.scenarios import X2_OBSERVATION_MAX, X4_OBSERVATION_MAX
from ballbeam_gym.validation import check_memory, describe, integer, real

__all__ = [
    "OBSERVATION_LIMIT_FACTOR",
    "REFERENCE_ACCEL_MAX",
    "REFERENCE_RATE_MAX",
    "Controller",
    "Policy",
    "check_dt",
    "episode_starts",
    "next_initialised",
    "observation_limits",
    "reference_derivatives",
]

_OBS_SIZE = 5
_OBS_NAMES = ("x1", "x2", "x3", "x4", "y_d")
_OBS_UNITS = ("m", "m/s", "rad", "rad/s", "m")
#: An observation component beyond this many times the largest magnitude of the env's observation
#: space (:func:`observation_limits`) is refused: no ball-and-beam produces it, so it is a unit
#: error, a typo or corrupted data, and a control law fed it would only return garbage.
OBSERVATION_LIMIT_FACTOR = 10.0
#: A setpoint that moves faster than this between two samples (m/s) has jumped (a step of a square
#: wave): its derivative is taken as 0 there. The tracking suite's fastest sine moves at 0.13 m/s.
REFERENCE_RATE_MAX = 1.0
#: Likewise for the reference's second derivative (m/s^2): a ramp's kinks are not accelerations.
#: The tracking suite's sines reach 0.16 m/s^2.
REFERENCE_ACCEL_MAX = 5.0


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


def observation_limits(params: BallBeamParams) -> tuple[float, ...]:
    """The largest magnitude a policy accepts in each observation component.

    :data:`OBSERVATION_LIMIT_FACTOR` times the largest magnitude of the env's observation space
    (``ballbeam_gym.env.observation_bounds``): ``|x1| <= 12.5 l``, ``|x2| <= 50`` m/s,
    ``|x3| <= 10 x3_stop``, ``|x4| <= 150`` rad/s, ``|y_d| <= 10 l``; 5 m, 50 m/s, 0.95 rad,
    150 rad/s and 4 m for Table I.

    Args:
        params: the plant the policy is designed for.

    Returns:
        ``(x1, x2, x3, x4, y_d)`` limits, each > 0.
    """
    k = OBSERVATION_LIMIT_FACTOR
    return (
        k * 1.25 * params.l, k * X2_OBSERVATION_MAX, k * params.x3_stop, k * X4_OBSERVATION_MAX,
        k * params.l,
    )  # fmt: skip


@functools.lru_cache(maxsize=16)
def _limit_array(limits: tuple[float, ...]) -> np.ndarray:
    """:func:`observation_limits` as an array, built once per set of limits."""
    return np.array(limits, dtype=np.float64)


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


def reference_derivatives(
    y_d: Any, yd_prev: Any, yd_rate_prev: Any, initialised: Any, dt: float
) -> tuple[Any, Any]:
    """The setpoint's derivatives ẏ_d and ÿ_d, estimated from the observed y_d.

    The observation carries y_d at each sample but not its derivatives, which the paper's designs
    use (x̄2 = -k1 S1 + ẏ_d, (14) and (34)). They are backward differences of the samples, kept
    in the controller's state: ``ẏ_d = (y_d[k] - y_d[k-1]) / dt`` and ``ÿ_d`` the difference of
    those. A difference above :data:`REFERENCE_RATE_MAX` (:data:`REFERENCE_ACCEL_MAX`) is a jump
    of the setpoint, whose derivative is 0 almost everywhere, and counts as 0. ẏ_d is 0 on an
    episode's first sample, ÿ_d on its first two. For a constant setpoint both are exactly 0, so
    the paper's cases are unchanged.

    Args:
        y_d: the setpoint now (m).
        yd_prev: the setpoint at the previous sample (m), from the state.
        yd_rate_prev: the previous sample's ẏ_d estimate (m/s), from the state.
        initialised: the samples seen this episode, capped at 2 (:func:`next_initialised`).
        dt: the control period (s).

    Returns:
        ``(ẏ_d, ÿ_d)``.
    """
    rate = xp.where(initialised > 0.5, (y_d - yd_prev) / dt, 0.0)
    rate = xp.where(abs(rate) > REFERENCE_RATE_MAX, 0.0, rate)
    accel = xp.where(initialised > 1.5, (rate - yd_rate_prev) / dt, 0.0)
    accel = xp.where(abs(accel) > REFERENCE_ACCEL_MAX, 0.0, accel)
    return rate, accel


def next_initialised(initialised: Any) -> Any:
    """The ``initialised`` column after a sample: the samples seen, capped at 2 (0 means fresh)."""
    return xp.minimum(initialised + 1.0, 2.0)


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
        if obs.ndim != 2 or obs.shape[-1] != _OBS_SIZE:
            raise ValueError(
                f"observation must have shape ({_OBS_SIZE},) or (n_envs, {_OBS_SIZE}) "
                f"[x1, x2, x3, x4, y_d], got shape {obs.shape}"
            )
        obs = obs.astype(np.float64, copy=False)
        inside = np.abs(obs) <= _limit_array(self.obs_limits)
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
        x1, x2, x3, x4, y_d = values
        a, b, c, d, e = self.obs_limits
        # Chained comparisons are False for NaN, so this also refuses non-finite values.
        if not (
            -a <= x1 <= a and -b <= x2 <= b and -c <= x3 <= c and -d <= x4 <= d and -e <= y_d <= e
        ):
            limits = self.obs_limits
            column = next(i for i, v in enumerate(values) if not -limits[i] <= v <= limits[i])
            raise self._observation_error(column, values[column], "")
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
        limit, unit = self.obs_limits[column], _OBS_UNITS[column]
        what = "is not finite" if not math.isfinite(value) else "is out of range"
        return ValueError(
            f"observation{where} {_OBS_NAMES[column]} = {value!r} {unit} {what}; it must be finite "
            f"and within [{-limit:g}, {limit:g}] {unit}, {OBSERVATION_LIMIT_FACTOR:g}x the env's "
            "observation bounds (nothing a ball-and-beam produces comes near them). Observations "
            "are [x1 m, x2 m/s, x3 rad, x4 rad/s, y_d m]."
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


class Controller(Policy):
    """Base class of the classical controllers: a control law on floats or arrays.

    Args:
        params: the plant parameters the controller designs with (default: Table I's nominal
            values). The plant's own parameters live in the env; passing different ones here is
            how model mismatch is studied.
        dt: control period (s), the env's ``dt``.
    """

    def __init__(self, params: BallBeamParams | None = None, dt: float = 0.001) -> None:
        self.params = BallBeamParams() if params is None else params
        if not isinstance(self.params, BallBeamParams):
            raise ValueError(f"params must be a BallBeamParams, got {type(self.params).__name__}")
        self.dt = check_dt(dt)
        self.u_max = self.params.u_max
        self.obs_limits = observation_limits(self.params)
        self.c: Coefficients = self.params.coefficients()

    def _act_one(self, obs: list[float], row: list[float]) -> tuple[float, list[float]]:
        """One observation runs :meth:`_law` on Python floats."""
        out = self._law(*obs, *row)
        return float(out[0]), [float(v) for v in out[1:]]

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch runs :meth:`_law` on arrays."""
        n = obs.shape[0]
        out = self._law(*obs.T, *rows.T)
        columns = [np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)) for v in out[1:]]
        return np.broadcast_to(np.asarray(out[0], dtype=np.float64), (n,)), np.stack(
            columns, axis=1
        )

    @abstractmethod
    def _law(self, x1: Any, x2: Any, x3: Any, x4: Any, y_d: Any, *state: Any) -> tuple[Any, ...]:
        """One control step on floats or arrays.

        Args:
            x1: ball position (m).
            x2: ball velocity (m/s).
            x3: beam angle (rad).
            x4: beam angular velocity (rad/s).
            y_d: setpoint (m).
            *state: the columns of :attr:`state_fields`, ``initialised`` first (0 or 1).

        Returns:
            ``(u, *new_state)``: the voltage before clipping and the new columns.
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dt={self.dt})"
