"""Agents for the rig: smoothed, history-aware and residual policies in NumPy (format 2).

The shipped agents of :mod:`ballbeam_gym.agents.policy` (format 1) map one observation to a voltage and hold it
for 20 ms. The agents of this module were trained on the 1 ms env under the rig model
(:mod:`ballbeam_gym.agents.smooth`, :mod:`ballbeam_gym.agents.rig_train`) and carry more at inference, all of it in the
``predict`` state rows (:attr:`RigInterface.state_fields`), so one policy object serves any number
of envs and a batch equals its rows one by one:

* **what the network sees** (:attr:`RigSpec.observation`): the features (:func:`ballbeam_gym.features.features`)
  of the last measurement, as the format-1 agents, or of the mean of the measurements since the
  previous decision (``"mean"``: the 20 samples of a hold averaged, a decimation filter against the
  rig's position noise), or both; then the features of the ``history`` previous decisions' windows;
  then the output it holds now (``previous_output``) and, for a residual, the base controller's
  voltage now;
* **what its action does** (:attr:`RigSpec.action`): with a in [-1, 1] and Y the output's scale
  (``u_max``, or the residual's bound), ``"direct"`` y = a Y; ``"lowpass"`` y = y_prev +
  alpha (a Y - y_prev), a first-order filter at the decision rate; ``"incremental"`` y =
  clip(y_prev + a max_step, +-Y);
* **residual** (:attr:`RigSpec.residual_base`): y is a correction added to a classical
  controller's voltage, which runs at the env's period on every measurement: u = clip(u_base + y,
  +-u_max) with ``|y| <= bound_v``. With y = 0 it is the base controller, exactly.

The decision is taken every ``agent_dt`` (20 ms) and held (zero-order hold) over the env's
``dt``; the window, the history, the held output and the base controller's state are columns of
the state. :class:`RigInterface` is this bookkeeping without a network, which the training envs of
:mod:`ballbeam_gym.agents.smooth` run too, so training and inference compute the network's input and the volts
with the same code.

**Files.** ``<name>.npz``: the actor's layers ``W0, b0, W1, b1, ...`` (``allow_pickle=False``).
``<name>.json``: ``format`` 2, ``kind`` ``"rig"``, ``layers``, ``activation`` (``"relu"``,
``"tanh"``), ``squash`` (``"tanh"``: SAC and TD3's squashing), ``pre_squash_clip`` (SAC with gSDE
clips the mean to +-2 before the tanh; null for none), ``agent_dt`` (s), ``u_max`` (V), ``rig``
(:meth:`RigSpec.as_dict`: every field below), ``inputs`` (the network's input names, in order)
and the provenance (``algo``, ``command``, ``timesteps``, ``train_seconds``, ``config``, ...).

Example:
    >>> from ballbeam_gym.agents.rig_policy import load_rig
    >>> policy = load_rig("sac-rig")                        # doctest: +SKIP
    >>> u, state = policy.predict([0.38, 0, 0, 0, 0.2])     # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from ballbeam_gym.controllers import CONTROLLERS
from ballbeam_gym.controllers.base import Controller

from ballbeam_gym.features import FEATURE_SCALE, FEATURE_SHIFT, features
from ballbeam_gym.policy import Policy, check_dt

from .policy import (
    ACTIVATIONS,
    LearnedPolicy,
    PolicyFileError,
    load_weights,
    policy_files,
    save_weights,
)

__all__ = [
    "ACTIONS",
    "INTEGRAL_LIMIT_M_S",
    "INTEGRAL_SCALE_M_S",
    "OBSERVATIONS",
    "RESIDUAL_BASES",
    "RIG_FORMAT_VERSION",
    "RIG_SHIPPED_DIR",
    "RigInterface",
    "RigPolicy",
    "RigSpec",
    "load_policy_files",
    "load_rig",
    "rig_available",
]

RIG_FORMAT_VERSION = 2
#: Where the shipped rig agents live (format 2; ``agents/shipped`` holds the format-1 agents).
RIG_SHIPPED_DIR = Path(__file__).parent / "shipped" / "rig"
OBSERVATIONS = ("last", "mean", "both")
ACTIONS = ("direct", "lowpass", "incremental")
#: Classical controllers a residual may correct (see the README, "Rig agents", for the choice).
RESIDUAL_BASES = ("tsfadsc", "lqr")
_OBS_NAMES = ("e", "x2", "x3", "x4", "yd")
#: The error integral's scale in the input and its clip (m s): 1 cm held for 1 s is 1.
INTEGRAL_SCALE_M_S = 0.01
INTEGRAL_LIMIT_M_S = 0.05


@dataclasses.dataclass(frozen=True)
class RigSpec:
    """What a rig agent sees and how its action becomes volts; stored as the JSON's ``rig`` field.

    Attributes:
        agent_dt: the decision period (s); the output is held in between.
        u_max: the supply (V).
        observation: ``"last"``, ``"mean"`` or ``"both"`` (see the module docstring).
        history: number of previous decisions' observation features in the input.
        error_integral: whether the input holds the integral of the tracking error since the
            episode began (the windows' mean error times ``agent_dt``, clipped to
            ±:data:`INTEGRAL_LIMIT_M_S`, over :data:`INTEGRAL_SCALE_M_S`): integral action for a
            policy that would otherwise settle off the setpoint.
        previous_output: whether the input holds the output held now, over its scale.
        action: ``"direct"``, ``"lowpass"`` or ``"incremental"``.
        lowpass_alpha: the low-pass's gain per decision, in (0, 1] (``"lowpass"``).
        max_step_v: the largest change of the output per decision (V) (``"incremental"``).
        residual_base: ``None``, or the controller the output corrects (:data:`RESIDUAL_BASES`).
        residual_base_kwargs: its constructor arguments (its design; default Table I's).
        residual_bound_v: the correction's bound (V), > 0 for a residual.
    """

    agent_dt: float = 0.02
    u_max: float = 12.0
    observation: str = "mean"
    history: int = 0
    error_integral: bool = False
    previous_output: bool = True
    action: str = "direct"
    lowpass_alpha: float = 1.0
    max_step_v: float = 12.0
    residual_base: str | None = None
    residual_base_kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    residual_bound_v: float = 0.0

    def __post_init__(self) -> None:
        check_dt(self.agent_dt)
        if not (_finite(self.u_max) and self.u_max > 0.0):
            raise ValueError(f"u_max must be > 0 V, got {self.u_max!r}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(
                f"unknown observation {self.observation!r}; valid are {list(OBSERVATIONS)}"
            )
        if isinstance(self.history, bool) or not isinstance(self.history, int) or self.history < 0:
            raise ValueError(f"history must be an integer >= 0, got {self.history!r}")
        if not isinstance(self.error_integral, bool):
            raise ValueError(f"error_integral must be True or False, got {self.error_integral!r}")
        if not isinstance(self.previous_output, bool):
            raise ValueError(f"previous_output must be True or False, got {self.previous_output!r}")
        if self.action not in ACTIONS:
            raise ValueError(f"unknown action {self.action!r}; valid are {list(ACTIONS)}")
        if not (_finite(self.lowpass_alpha) and 0.0 < self.lowpass_alpha <= 1.0):
            raise ValueError(f"lowpass_alpha must lie in (0, 1], got {self.lowpass_alpha!r}")
        if not (_finite(self.max_step_v) and self.max_step_v > 0.0):
            raise ValueError(f"max_step_v must be > 0 V, got {self.max_step_v!r}")
        if self.residual_base is None:
            if self.residual_bound_v != 0.0 or self.residual_base_kwargs:
                raise ValueError("residual_bound_v and residual_base_kwargs need a residual_base")
        else:
            if self.residual_base not in RESIDUAL_BASES:
                raise ValueError(
                    f"unknown residual_base {self.residual_base!r}; valid are {list(RESIDUAL_BASES)}"
                )
            if not (_finite(self.residual_bound_v) and 0.0 < self.residual_bound_v <= self.u_max):
                raise ValueError(
                    f"residual_bound_v must lie in (0, u_max = {self.u_max}] V, got "
                    f"{self.residual_bound_v!r}"
                )
            if not isinstance(self.residual_base_kwargs, Mapping):
                raise ValueError(
                    f"residual_base_kwargs must be a dict, got {self.residual_base_kwargs!r}"
                )

    @property
    def scale(self) -> float:
        """Y, the output's scale (V): ``u_max``, or the residual's bound."""
        return self.residual_bound_v if self.residual_base is not None else self.u_max

    @property
    def input_names(self) -> list[str]:
        """The network's inputs, in order."""
        names = []
        if self.observation in ("mean", "both"):
            names += [f"mean_{k}" for k in _OBS_NAMES]
        if self.observation in ("last", "both"):
            names += [f"last_{k}" for k in _OBS_NAMES]
        window = "last" if self.observation == "last" else "mean"
        names += [f"{window}_{k}[-{j}]" for j in range(1, self.history + 1) for k in _OBS_NAMES]
        if self.error_integral:
            names.append("int_e/0.01")
        if self.previous_output:
            names.append("y_prev/Y")
        if self.residual_base is not None:
            names.append("u_base/u_max")
        return names

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the JSON file (the fixed feature scaling included, for the reader)."""
        data = dataclasses.asdict(self)
        data["residual_base_kwargs"] = dict(self.residual_base_kwargs)
        data["feature_shift"] = FEATURE_SHIFT.tolist()
        data["feature_scale"] = FEATURE_SCALE.tolist()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RigSpec:
        """The inverse of :meth:`as_dict`.

        Raises:
            ValueError: for unknown keys, bad values, or a feature scaling other than this
                version's :mod:`ballbeam_gym.features`.
        """
        data = dict(data)
        for key, fixed in (("feature_shift", FEATURE_SHIFT), ("feature_scale", FEATURE_SCALE)):
            if key in data and not np.allclose(data.pop(key), fixed, rtol=0.0, atol=0.0):
                raise ValueError(f"{key} differs from ballbeam_gym.features' {fixed.tolist()}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown rig field(s) {sorted(unknown)}; valid are {sorted(names)}")
        if "residual_base_kwargs" in data:
            data["residual_base_kwargs"] = _tuples(data["residual_base_kwargs"])
        return cls(**data)


def _finite(value: Any) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _tuples(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """JSON lists back to the tuples the controllers' arguments are."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}


class RigInterface:
    """The bookkeeping of a rig agent around its network, on state rows (see the module docstring).

    Per measurement, in this order: :meth:`observe` (add it to the window; a residual's base
    controller takes its step); at a decision, :meth:`decision_input` (the network's input) and
    :meth:`commit` (the network's action becomes the held output; the history moves on; the
    window empties); then :meth:`voltage`. :class:`RigPolicy` runs this every ``dt``;
    :class:`ballbeam_gym.agents.smooth.RigHoldVecEnv` runs it over the 1 ms env during training.

    Args:
        spec: the agent's spec.
        dt: the env's period (s); must divide ``spec.agent_dt``.

    Raises:
        ValueError: for a ``dt`` that does not divide the decision period, or a residual base
            whose arguments its constructor refuses.
    """

    def __init__(self, spec: RigSpec, dt: float = 0.001) -> None:
        self.spec = spec
        self.dt = check_dt(dt)
        ratio = spec.agent_dt / self.dt
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"the env's dt = {self.dt} s must divide the agent's control period "
                f"{spec.agent_dt} s"
            )
        self.hold = round(ratio)
        self.u_max = spec.u_max
        self.base: Controller | None = None
        if spec.residual_base is not None:
            self.base = CONTROLLERS[spec.residual_base](dt=self.dt, **spec.residual_base_kwargs)
            if abs(self.base.u_max - spec.u_max) > 1e-12:
                raise ValueError(
                    f"the base controller's supply {self.base.u_max} V differs from u_max = "
                    f"{spec.u_max} V"
                )
        history = [f"h{j}_{k}" for j in range(1, spec.history + 1) for k in _OBS_NAMES]
        base_fields = [] if self.base is None else ["u_base"] + [
            f"base_{f}" for f in self.base.state_fields
        ]  # fmt: skip
        #: The state's columns: the decision clock, the held output y (V), the window's count and
        #: sums (raw observations), the error integral (m s), the history (features), and a
        #: residual's base controller's voltage and state.
        self.state_fields: tuple[str, ...] = (
            "initialised", "hold_count", "y", "window_n",
            *(f"window_{k}" for k in ("x1", "x2", "x3", "x4", "yd")),
            *(["int_e"] if spec.error_integral else []), *history, *base_fields,
        )  # fmt: skip
        column = {name: i for i, name in enumerate(self.state_fields)}
        self._window = slice(4, 9)
        self._int_e = column.get("int_e")
        start = 9 + spec.error_integral
        self._history = slice(start, start + len(history))
        self._u_base = column.get("u_base")
        self._base = slice(len(self.state_fields) - len(base_fields) + 1, len(self.state_fields))
        #: The width of the network's input.
        self.input_size = len(spec.input_names)

    def initial_state(self, n: int) -> np.ndarray:
        """Fresh rows: zeros (the base controller's fresh state too)."""
        return np.zeros((n, len(self.state_fields)), dtype=np.float64)

    def observe(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Take one measurement into the rows: the window and, for a residual, the base's step.

        Args:
            obs: ``(n, 5)`` observations.
            rows: ``(n, k)`` state.

        Returns:
            The new rows (a copy).
        """
        rows = np.array(rows, dtype=np.float64)
        obs = np.asarray(obs, dtype=np.float64)
        rows[:, 3] += 1.0
        rows[:, self._window] += obs
        if self.base is not None:
            u, base_rows = self.base.predict(obs, state=rows[:, self._base], deterministic=True)
            rows[:, self._u_base] = u[:, 0]
            rows[:, self._base] = base_rows
        return rows

    def decision_input(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The network's input at a decision, after :meth:`observe` of ``obs``.

        Args:
            obs: ``(n, 5)`` the measurement just observed.
            rows: ``(n, k)`` state.

        Returns:
            ``(n, input_size)`` float32, :attr:`RigSpec.input_names`.
        """
        spec = self.spec
        n = len(rows)
        last = features(np.asarray(obs, dtype=np.float64))
        mean = features(rows[:, self._window] / np.maximum(rows[:, 3:4], 1.0))
        parts = []
        if spec.observation in ("mean", "both"):
            parts.append(mean)
        if spec.observation in ("last", "both"):
            parts.append(last)
        if spec.history:
            now = last if spec.observation == "last" else mean
            hist = rows[:, self._history].astype(np.float32)
            fresh = rows[:, 0] < 0.5  # an episode's first decision: the past is the present
            if fresh.any():
                hist[fresh] = np.tile(now[fresh], (1, spec.history))
            parts.append(hist)
        if self._int_e is not None:
            parts.append((self._integral(rows) / INTEGRAL_SCALE_M_S)[:, None].astype(np.float32))
        if spec.previous_output:
            parts.append((rows[:, 2:3] / spec.scale).astype(np.float32))
        if self._u_base is not None:
            parts.append((rows[:, self._u_base, None] / self.u_max).astype(np.float32))
        return np.concatenate(parts, axis=1).reshape(n, self.input_size).astype(np.float32)

    def _integral(self, rows: np.ndarray) -> np.ndarray:
        """The error integral with this window's samples (m s), clipped (see :class:`RigSpec`)."""
        assert self._int_e is not None
        n = np.maximum(rows[:, 3], 1.0)
        e = (rows[:, 4] - rows[:, 8]) / n  # the window's mean x1 - y_d
        now = rows[:, self._int_e] + e * self.spec.agent_dt
        return np.clip(now, -INTEGRAL_LIMIT_M_S, INTEGRAL_LIMIT_M_S)

    def output(self, action: np.ndarray, y_prev: np.ndarray) -> np.ndarray:
        """The new held output (V) for normalised actions in [-1, 1] (clipped there first)."""
        spec = self.spec
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        y_max = spec.scale
        if spec.action == "direct":
            return a * y_max
        if spec.action == "lowpass":
            return y_prev + spec.lowpass_alpha * (a * y_max - y_prev)
        return np.clip(y_prev + a * spec.max_step_v, -y_max, y_max)

    def commit(self, action: np.ndarray, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """A decision: the action becomes the held output, the history moves on, the window empties.

        Args:
            action: ``(n,)`` or ``(n, 1)`` the network's normalised actions.
            x: ``(n, input_size)`` the input it acted on (:meth:`decision_input`).
            rows: ``(n, k)`` state.

        Returns:
            The new rows (a copy).
        """
        spec = self.spec
        rows = np.array(rows, dtype=np.float64)
        rows[:, 2] = self.output(action, rows[:, 2])
        if spec.history:
            # The input starts with the window's features (the mean's for "both"), then the history.
            now = x[:, 0:5]
            offset = 10 if spec.observation == "both" else 5
            past = x[:, offset : offset + 5 * spec.history]
            rows[:, self._history] = np.concatenate([now, past[:, : 5 * (spec.history - 1)]], 1)
        if self._int_e is not None:
            rows[:, self._int_e] = self._integral(rows)
        rows[:, 0] = 1.0
        rows[:, 1] = self.hold
        rows[:, 3] = 0.0
        rows[:, self._window] = 0.0
        return rows

    def voltage(self, rows: np.ndarray) -> np.ndarray:
        """The voltage now (V, before the supply's clip for a direct output): y, or clip(u_base + y)."""
        if self._u_base is None:
            return rows[:, 2].copy()
        return np.clip(rows[:, self._u_base] + rows[:, 2], -self.u_max, self.u_max)


class RigPolicy(Policy):
    """A rig agent: a multilayer perceptron inside a :class:`RigInterface`, NumPy only.

    Args:
        weights: ``[(W, b), ...]`` per layer, ``W`` of shape ``(out, in)``.
        activation: hidden activation, ``"relu"`` or ``"tanh"``.
        spec: what it sees and how its action becomes volts.
        dt: the env's period (s); must divide ``spec.agent_dt``.
        pre_squash_clip: clip the last layer's output to +-this before the tanh (SAC with gSDE);
            ``None`` for no clip.
        metadata: what its JSON says (training command, evaluation, ...).

    Raises:
        ValueError: for weights that do not chain from the spec's input width to one output.

    Example:
        >>> policy = RigPolicy.from_files("agents/shipped/rig/sac-rig")   # doctest: +SKIP
    """

    state_fields: ClassVar[tuple[str, ...]] = ("initialised",)

    def __init__(
        self,
        weights: list[tuple[np.ndarray, np.ndarray]],
        activation: str,
        spec: RigSpec,
        dt: float = 0.001,
        pre_squash_clip: float | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r}; valid are {sorted(ACTIVATIONS)}")
        self.interface = RigInterface(spec, dt)
        self.spec = spec
        self.dt = self.interface.dt
        self.u_max = spec.u_max
        self.state_fields = self.interface.state_fields  # type: ignore[misc]
        self.weights = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in weights]
        width = self.interface.input_size
        for i, (w, b) in enumerate(self.weights):
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(
                    f"layer {i}: weights {w.shape} and bias {b.shape} do not chain from "
                    f"{width} inputs"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {i} has non-finite weights")
            width = w.shape[0]
        if width != 1:
            raise ValueError(f"the last layer must have 1 output, got {width}")
        if pre_squash_clip is not None and not (_finite(pre_squash_clip) and pre_squash_clip > 0):
            raise ValueError(f"pre_squash_clip must be None or > 0, got {pre_squash_clip!r}")
        self.activation = activation
        self.pre_squash_clip = pre_squash_clip
        self.metadata = dict(metadata or {})

    @property
    def hold(self) -> int:
        """Env steps per decision."""
        return self.interface.hold

    def network(self, x: np.ndarray) -> np.ndarray:
        """The normalised action in [-1, 1] for inputs ``(n, input_size)``.

        Row by row (matrix-vector products), so that a row's action does not depend on the
        batch it came in: BLAS sums a matrix product's terms in an order that does.
        """
        act = ACTIVATIONS[self.activation]
        last = len(self.weights) - 1
        out = np.empty(len(x))
        for r, row in enumerate(np.asarray(x, dtype=np.float64)):
            h = row
            for i, (w, b) in enumerate(self.weights):
                h = w @ h + b
                if i < last:
                    h = act(h)
            out[r] = h[0]
        if self.pre_squash_clip is not None:
            out = np.clip(out, -self.pre_squash_clip, self.pre_squash_clip)
        return np.tanh(out)

    def _act(self, obs: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        face = self.interface
        rows = face.observe(obs, rows)
        due = (rows[:, 0] < 0.5) | (rows[:, 1] <= 0.0)
        if due.any():
            x = face.decision_input(obs[due], rows[due])
            rows[due] = face.commit(self.network(x), x, rows[due])
        rows[:, 1] -= 1.0
        return face.voltage(rows), rows

    # --- files ------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``<path>.npz`` (weights) and ``<path>.json`` (format 2; see the module docstring).

        Returns:
            The two paths.
        """
        npz, meta = save_weights(path, self.weights)
        reserved = ("format", "kind", "layers", "activation", "squash", "pre_squash_clip", "rig")
        info = {
            "format": RIG_FORMAT_VERSION,
            "kind": "rig",
            "layers": len(self.weights),
            "activation": self.activation,
            "squash": "tanh",
            "pre_squash_clip": self.pre_squash_clip,
            "agent_dt": self.spec.agent_dt,
            "u_max": self.spec.u_max,
            "rig": self.spec.as_dict(),
            "inputs": self.spec.input_names,
            **{k: v for k, v in self.metadata.items() if k not in (*reserved, "inputs")},
        }
        meta.write_text(json.dumps(info, indent=2) + "\n")
        return npz, meta

    @classmethod
    def from_files(cls, path: str | Path, dt: float = 0.001, hint: str = "") -> RigPolicy:
        """Load ``<path>.npz`` and ``<path>.json`` (format 2).

        Raises:
            ValueError: for a ``dt`` that does not divide the agent's period (the caller's fault).
            PolicyFileError: naming the file and the hint when a file is missing or corrupt.
        """
        check_dt(dt)
        npz, meta = policy_files(path, hint)
        try:
            info = json.loads(meta.read_text())
            if info.get("format") != RIG_FORMAT_VERSION or info.get("kind") != "rig":
                raise ValueError(
                    f"format {info.get('format')!r} kind {info.get('kind')!r}, expected "
                    f"{RIG_FORMAT_VERSION} 'rig'"
                )
            if info.get("squash") != "tanh":
                raise ValueError(f"squash {info.get('squash')!r}, expected 'tanh'")
            spec = RigSpec.from_dict(info["rig"])
            if info.get("inputs") != spec.input_names:
                raise ValueError(f"inputs {info.get('inputs')} differ from {spec.input_names}")
            weights = load_weights(npz, int(info["layers"]))
            arguments = dict(
                activation=info["activation"],
                spec=spec,
                pre_squash_clip=info.get("pre_squash_clip"),
                metadata=info,
            )
            cls(weights, dt=spec.agent_dt, **arguments)  # the files' own faults
        except PolicyFileError:
            raise
        except Exception as err:
            raise PolicyFileError(
                f"policy files {npz} / {meta} are corrupt ({err}). {hint}".strip()
            ) from err
        return cls(weights, dt=dt, **arguments)  # a dt that does not divide agent_dt: the caller's

    def __repr__(self) -> str:
        s = self.spec
        kind = f"residual on {s.residual_base}, +-{s.residual_bound_v} V" if s.residual_base else ""
        return (
            f"RigPolicy({self.metadata.get('algo', '?')}, {s.observation}, history={s.history}, "
            f"{s.action}{', ' + kind if kind else ''}, agent_dt={s.agent_dt}, dt={self.dt})"
        )


def load_policy_files(
    path: str | Path, dt: float = 0.001, hint: str = ""
) -> LearnedPolicy | RigPolicy:
    """Either format's files: format 1 a :class:`~ballbeam_gym.agents.policy.LearnedPolicy`, 2 a :class:`RigPolicy`.

    Args:
        path: file stem.
        dt: the env's period (s).
        hint: how to recreate the files, for the error message.

    Raises:
        PolicyFileError: for missing or corrupt files.
    """
    meta = Path(path).with_suffix(".json")
    try:
        fmt = json.loads(meta.read_text()).get("format") if meta.is_file() else None
    except (OSError, ValueError, AttributeError):
        fmt = None
    if fmt == RIG_FORMAT_VERSION:
        return RigPolicy.from_files(path, dt=dt, hint=hint)
    return LearnedPolicy.from_files(path, dt=dt, hint=hint)


def rig_available() -> list[str]:
    """Names of the shipped rig agents."""
    if not RIG_SHIPPED_DIR.is_dir():
        return []
    return sorted(p.stem for p in RIG_SHIPPED_DIR.glob("*.json") if p.with_suffix(".npz").is_file())


def load_rig(name: str, dt: float = 0.001) -> RigPolicy:
    """A shipped rig agent by name (``sac-rig``, ``residual-tsfadsc``).

    Raises:
        ValueError: for an unknown name.
        PolicyFileError: for a missing or corrupt file.
    """
    names = rig_available()
    if name not in names:
        raise ValueError(f"unknown rig agent {name!r}; shipped rig agents are {names}")
    hint = (
        f"Retrain it with `python -m ballbeam_gym.agents.rig_train --config {name} --out runs/{name} "
        f"--ship {name}` (see the README, 'Rig agents')."
    )
    return RigPolicy.from_files(RIG_SHIPPED_DIR / name, dt=dt, hint=hint)
