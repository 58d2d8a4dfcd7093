"""Learned policies in NumPy: what an agent sees, how its action becomes volts, and its files.

Every shipped or exported agent is one :class:`AgentPolicy`: a multilayer perceptron inside an
:class:`AgentInterface`, run in NumPy (no torch or Stable-Baselines3 at inference). All it carries
between calls is in the ``predict`` state rows (:attr:`AgentInterface.state_fields`), so one
policy object serves any number of envs and a batch equals its rows one by one. The interface is
what the :class:`AgentSpec` says:

* **what the network sees** (:attr:`AgentSpec.observation`): the features
  (:func:`ballbeam_gym.features.features`) of the last measurement (``"last"``), or of the mean of
  the measurements since the previous decision (``"mean"``: the samples of a hold averaged, a
  decimation filter against the rig's position noise), or both; then the features of the
  ``history`` previous decisions' windows; then, optionally, the integral of the tracking error,
  the output it holds now (``previous_output``) and, for a residual, the base policy's voltage
  now;
* **what its action does** (:attr:`AgentSpec.action`): with a in [-1, 1] and Y the output's scale
  (``u_max``, or the residual's bound), ``"direct"`` y = a Y; ``"lowpass"`` y = y_prev +
  alpha (a Y - y_prev), a first-order filter at the decision rate; ``"incremental"`` y =
  clip(y_prev + a max_step, +-Y);
* **residual** (:attr:`AgentSpec.residual_base`): y is a correction added to a registered policy's
  voltage (a classical controller, :mod:`ballbeam_gym.lab.registry`), which runs at the env's
  period on every measurement: u = clip(u_base + y, +-u_max) with ``|y| <= bound_v``. With y = 0
  it is the base policy, exactly.

The decision is taken every ``agent_dt`` (20 ms) and held (zero-order hold) over the env's ``dt``.
:class:`AgentInterface` is this bookkeeping without a network, which the training env of
:mod:`ballbeam_gym.agents.envs` runs too, so training and inference compute the network's input
and the volts with the same code. The simplest spec (``observation="last"``, no history, integral
or previous output, ``"direct"``) is a plain SB3 agent that acts on one observation every 20 ms.

**Files** (format :data:`FORMAT_VERSION`). ``<stem>.npz``: the actor's layers ``W0, b0, W1, b1,
...`` (float32, read with ``allow_pickle=False``: loading runs no code). ``<stem>.json``:
``format``, ``layers``, ``activation`` (``"relu"``, ``"tanh"``, ``"identity"``), ``squash``
(``"tanh"``: SAC and TD3's squashing; ``"clip"``: PPO's Gaussian mean clipped to [-1, 1]),
``pre_squash_clip`` (SAC with gSDE clips its mean to +-2 before the tanh; null for none),
``agent_dt`` (s), ``u_max`` (V), ``spec`` (:meth:`AgentSpec.as_dict`), ``inputs`` (the network's
input names, in order) and the provenance (``algo``, ``command``, ``timesteps``, ``seed``,
``train_seconds``, ``config``, ...). Files of the earlier formats 1 and 2 are converted by
:func:`ballbeam_gym.agents.convert.convert`.

Example:
    >>> from ballbeam_gym import agents
    >>> policy = agents.load("sac-rig@0")                   # doctest: +SKIP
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

from ballbeam_gym.features import (
    ACCEL_SCALE_M_S2,
    FEATURE_SCALE,
    FEATURE_SHIFT,
    RATE_SCALE_M_S,
    features,
)
from ballbeam_gym.policy import Policy, check_dt
from ballbeam_gym.validation import flag, integer, real

__all__ = [
    "ACTIONS",
    "ACTIVATIONS",
    "FORMAT_VERSION",
    "INTEGRAL_LIMIT_M_S",
    "INTEGRAL_SCALE_M_S",
    "MAX_HISTORY",
    "OBSERVATIONS",
    "SQUASHES",
    "AgentInterface",
    "AgentPolicy",
    "AgentSpec",
    "PolicyFileError",
    "load_weights",
    "policy_files",
    "save_weights",
]

#: The agents' file format (1: the plain agents, 2: the rig agents, before they were one design).
FORMAT_VERSION = 3
OBSERVATIONS = ("last", "mean", "both")
ACTIONS = ("direct", "lowpass", "incremental")
#: How the network's last output becomes an action in [-1, 1].
SQUASHES = ("tanh", "clip")
_OBS_NAMES = ("e", "x2", "x3", "x4", "yd")
#: The longest history (decisions) a spec may declare: it sizes the state rows and the network's
#: input, so a file cannot ask for gigabytes. (The decision period is bounded by ``check_dt``.)
MAX_HISTORY = 100
#: The scale of a preview value's lead over y_d in the inputs (m); the reference's rates are
#: scaled by :data:`ballbeam_gym.features.RATE_SCALE_M_S` and ``ACCEL_SCALE_M_S2``.
PREVIEW_SCALE_M = 0.1
#: The most preview values a spec may read.
MAX_PREVIEW = 500
#: The error integral's scale in the input and its clip (m s): 1 cm held for 1 s is 1.
INTEGRAL_SCALE_M_S = 0.01
INTEGRAL_LIMIT_M_S = 0.05
#: The hidden activations a NumPy policy can run, by name.
ACTIVATIONS = {
    "relu": lambda x: np.maximum(x, 0.0),
    "tanh": np.tanh,
    "identity": lambda x: x,
}


class PolicyFileError(ValueError):
    """A policy file is missing, unreadable or inconsistent; the message names the file."""


def save_weights(
    path: str | Path, weights: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[Path, Path]:
    """Write the layers as ``<path>.npz`` (``W0, b0, W1, b1, ...``, float32).

    Returns:
        The ``.npz`` path and the ``.json`` path beside it (for the caller to write).
    """
    stem = Path(path)
    stem.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for i, (w, b) in enumerate(weights):
        arrays[f"W{i}"] = np.asarray(w).astype(np.float32)
        arrays[f"b{i}"] = np.asarray(b).astype(np.float32)
    npz, meta = stem.with_suffix(".npz"), stem.with_suffix(".json")
    np.savez_compressed(npz, **arrays)
    return npz, meta


def policy_files(path: str | Path, hint: str = "") -> tuple[Path, Path]:
    """The ``.npz`` and ``.json`` of a policy's file stem, both present.

    Raises:
        PolicyFileError: naming the missing file and the hint (how to recreate it).
    """
    stem = Path(path)
    npz, meta = stem.with_suffix(".npz"), stem.with_suffix(".json")
    for f in (npz, meta):
        if not f.is_file():
            raise PolicyFileError(f"policy file {f} is missing. {hint}".strip())
    return npz, meta


#: The most layers a policy file may declare (the shipped ones have 3).
MAX_LAYERS = 64


def load_weights(npz: Path, layers: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The ``layers`` layers of a ``.npz`` written by :func:`save_weights`; runs no code.

    Raises:
        KeyError, OSError, ValueError: for a missing layer or a corrupt file.
    """
    if isinstance(layers, bool) or not isinstance(layers, int) or not 1 <= layers <= MAX_LAYERS:
        raise ValueError(f"layers must be an integer in [1, {MAX_LAYERS}], got {layers!r}")
    with np.load(npz, allow_pickle=False) as data:
        return [(np.array(data[f"W{i}"]), np.array(data[f"b{i}"])) for i in range(layers)]


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """What an agent sees and how its action becomes volts; stored as the JSON's ``spec`` field.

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
        residual_base: ``None``, or the registered policy the output corrects (a name of
            :mod:`ballbeam_gym.lab.registry` whose policy keeps its state in rows, e.g. ``"tsfadsc"``).
        residual_base_kwargs: its constructor arguments (its design; default its own).
        residual_bound_v: the correction's bound (V), > 0 for a residual.
        reference_rates: whether the input holds the setpoint's exact ẏ_d and ÿ_d (over
            :data:`RATE_SCALE_M_S`, :data:`ACCEL_SCALE_M_S2`) from a ``BallBeam-v1`` observation.
        preview: how many of the observation's preview values of y_d the input holds, each as its
            lead over y_d now (over :data:`PREVIEW_SCALE_M`): values ``preview_stride``,
            ``2 preview_stride``, ... of the preview (the ``preview`` track).
        preview_stride: every how many preview values one is read.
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
    reference_rates: bool = False
    preview: int = 0
    preview_stride: int = 1

    def __post_init__(self) -> None:
        # A frozen dataclass: the parsed numbers replace what was given (np.float32 -> float).
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put("agent_dt", check_dt(self.agent_dt, "agent_dt"))
        put("u_max", real(self.u_max, "u_max", low=0.0, low_open=True, unit="V"))
        if self.observation not in OBSERVATIONS:
            raise ValueError(
                f"unknown observation {self.observation!r}; valid are {list(OBSERVATIONS)}"
            )
        put("history", integer(self.history, "history", low=0, high=MAX_HISTORY, unit="decisions"))
        put("error_integral", flag(self.error_integral, "error_integral"))
        put("previous_output", flag(self.previous_output, "previous_output"))
        if self.action not in ACTIONS:
            raise ValueError(f"unknown action {self.action!r}; valid are {list(ACTIONS)}")
        put(
            "lowpass_alpha",
            real(self.lowpass_alpha, "lowpass_alpha", low=0.0, low_open=True, high=1.0),
        )
        put("max_step_v", real(self.max_step_v, "max_step_v", low=0.0, low_open=True, unit="V"))
        put("residual_bound_v", real(self.residual_bound_v, "residual_bound_v", low=0.0, unit="V"))
        put("reference_rates", flag(self.reference_rates, "reference_rates"))
        put("preview", integer(self.preview, "preview", low=0, high=MAX_PREVIEW, unit="values"))
        put(
            "preview_stride",
            integer(self.preview_stride, "preview_stride", low=1, high=MAX_PREVIEW, unit="values"),
        )
        if self.preview and not self.reference_rates:
            raise ValueError("preview needs reference_rates=True (both come from BallBeam-v1)")
        if self.residual_base is None:
            if self.residual_bound_v != 0.0 or self.residual_base_kwargs:
                raise ValueError("residual_bound_v and residual_base_kwargs need a residual_base")
        else:
            if not isinstance(self.residual_base, str) or not self.residual_base:
                raise ValueError(
                    f"residual_base must be the name of a registered policy, got {self.residual_base!r}"
                )
            if not 0.0 < self.residual_bound_v <= self.u_max:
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
        if self.reference_rates:
            names += [f"yd_dot/{RATE_SCALE_M_S:g}", f"yd_ddot/{ACCEL_SCALE_M_S2:g}"]
        names += [
            f"(preview[{j * self.preview_stride - 1}]-yd)/{PREVIEW_SCALE_M:g}"
            for j in range(1, self.preview + 1)
        ]
        if self.error_integral:
            names.append("int_e/0.01")
        if self.previous_output:
            names.append("y_prev/Y")
        if self.residual_base is not None:
            names.append("u_base/u_max")
        return names

    @property
    def observation_width(self) -> int:
        """The smallest observation it reads: 5 (``BallBeam-v0``), or v1's 7 plus the preview."""
        if not self.reference_rates:
            return 5
        return 7 + self.preview * self.preview_stride

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the JSON file (the fixed feature scaling included, for the reader)."""
        data = dataclasses.asdict(self)
        data["residual_base_kwargs"] = dict(self.residual_base_kwargs)
        data["feature_shift"] = FEATURE_SHIFT.tolist()
        data["feature_scale"] = FEATURE_SCALE.tolist()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AgentSpec:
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
            raise ValueError(f"unknown spec field(s) {sorted(unknown)}; valid are {sorted(names)}")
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


class AgentInterface:
    """The bookkeeping of an agent around its network, on state rows (see the module docstring).

    Per measurement, in this order: :meth:`observe` (add it to the window; a residual's base
    controller takes its step); at a decision, :meth:`decision_input` (the network's input) and
    :meth:`commit` (the network's action becomes the held output; the history moves on; the
    window empties); then :meth:`voltage`. :class:`AgentPolicy` runs this every ``dt``;
    :class:`ballbeam_gym.agents.envs.DecisionVecEnv` runs it over the 1 ms env during training.

    Args:
        spec: the agent's spec.
        dt: the env's period (s); must divide ``spec.agent_dt``.

    Raises:
        ValueError: for a ``dt`` that does not divide the decision period, or a residual base
            whose arguments its constructor refuses.
    """

    def __init__(self, spec: AgentSpec, dt: float = 0.001) -> None:
        self.spec = spec
        self.dt = check_dt(dt)
        ratio = spec.agent_dt / self.dt
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            ms = round(spec.agent_dt * 1e3)  # at most MAX_AGENT_DT_S: a short list
            periods = [m / 1e3 for m in range(1, ms + 1) if ms % m == 0]
            raise ValueError(
                f"dt = {self.dt!r} s (the control period of the env the agent runs on) must divide "
                f"the agent's control period {spec.agent_dt} s, so that it holds its action for a "
                f"whole number of steps: dt = {', '.join(f'{d:g}' for d in periods)}"
            )
        self.hold = round(ratio)
        self.u_max = spec.u_max
        self.base: Any = None
        if spec.residual_base is not None:
            from ballbeam_gym.lab import registry

            self.base = registry.make(spec.residual_base, dt=self.dt, **spec.residual_base_kwargs)
            if not getattr(self.base, "state_fields", None):
                raise ValueError(
                    f"residual_base {spec.residual_base!r} keeps no state in rows (state_fields); "
                    "a residual needs a base policy that does, such as a classical controller"
                )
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
            obs: ``(n, w)`` observations: ``BallBeam-v0``'s (w = 5) or v1's.
            rows: ``(n, k)`` state.

        Returns:
            The new rows (a copy).
        """
        rows = np.array(rows, dtype=np.float64)
        obs = np.asarray(obs, dtype=np.float64)
        rows[:, 3] += 1.0
        rows[:, self._window] += obs[:, :5]
        if self.base is not None:
            u, base_rows = self.base.predict(obs, state=rows[:, self._base], deterministic=True)
            rows[:, self._u_base] = u[:, 0]
            rows[:, self._base] = base_rows
        return rows

    def decision_input(self, obs: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The network's input at a decision, after :meth:`observe` of ``obs``.

        Args:
            obs: ``(n, w)`` the measurement just observed, at least
                :attr:`AgentSpec.observation_width` wide.
            rows: ``(n, k)`` state.

        Returns:
            ``(n, input_size)`` float32, :attr:`AgentSpec.input_names`.

        Raises:
            ValueError: for an observation narrower than the spec reads.
        """
        spec = self.spec
        n = len(rows)
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape[1] < spec.observation_width:
            raise ValueError(
                f"this agent reads {spec.observation_width} observation values (BallBeam-v1's "
                f"with {spec.preview * spec.preview_stride} preview values); got {obs.shape[1]}"
            )
        last = features(obs[:, :5])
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
        if spec.reference_rates:
            rates = obs[:, 5:7] / np.array([RATE_SCALE_M_S, ACCEL_SCALE_M_S2])
            parts.append(rates.astype(np.float32))
        if spec.preview:
            stride = spec.preview_stride
            lead = obs[:, 7 + stride - 1 : 7 + stride * spec.preview : stride] - obs[:, 4:5]
            parts.append((lead / PREVIEW_SCALE_M).astype(np.float32))
        if self._int_e is not None:
            parts.append((self._integral(rows) / INTEGRAL_SCALE_M_S)[:, None].astype(np.float32))
        if spec.previous_output:
            parts.append((rows[:, 2:3] / spec.scale).astype(np.float32))
        if self._u_base is not None:
            parts.append((rows[:, self._u_base, None] / self.u_max).astype(np.float32))
        return np.concatenate(parts, axis=1).reshape(n, self.input_size).astype(np.float32)

    def _integral(self, rows: np.ndarray) -> np.ndarray:
        """The error integral with this window's samples (m s), clipped (see :class:`AgentSpec`)."""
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


class AgentPolicy(Policy):
    """An agent: a multilayer perceptron inside a :class:`AgentInterface`, NumPy only.

    Args:
        weights: ``[(W, b), ...]`` per layer, ``W`` of shape ``(out, in)``.
        activation: hidden activation, ``"relu"`` or ``"tanh"``.
        spec: what it sees and how its action becomes volts.
        dt: the env's period (s); must divide ``spec.agent_dt``.
        pre_squash_clip: clip the last layer's output to +-this before the tanh (SAC with gSDE);
            ``None`` for no clip.
        squash: ``"tanh"`` (SAC, TD3) or ``"clip"`` (PPO: the Gaussian mean clipped to [-1, 1]).
        metadata: what its JSON says (training command, evaluation, ...).

    Raises:
        ValueError: for weights that do not chain from the spec's input width to one output.

    Example:
        >>> policy = AgentPolicy.from_files("agents/shipped/sac-rig/0")   # doctest: +SKIP
    """

    state_fields: ClassVar[tuple[str, ...]] = ("initialised",)

    def __init__(
        self,
        weights: list[tuple[np.ndarray, np.ndarray]],
        activation: str,
        spec: AgentSpec,
        dt: float = 0.001,
        pre_squash_clip: float | None = None,
        metadata: Mapping[str, Any] | None = None,
        squash: str = "tanh",
    ) -> None:
        if squash not in SQUASHES:
            raise ValueError(f"unknown squash {squash!r}; valid are {list(SQUASHES)}")
        if activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r}; valid are {sorted(ACTIVATIONS)}")
        self.interface = AgentInterface(spec, dt)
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
        if squash == "clip" and pre_squash_clip is not None:
            raise ValueError("pre_squash_clip applies to the tanh squash only")
        self.activation = activation
        self.squash = squash
        self.pre_squash_clip = pre_squash_clip
        self.metadata = dict(metadata or {})

    @property
    def hold(self) -> int:
        """Env steps per decision."""
        return self.interface.hold

    def network(self, x: np.ndarray) -> np.ndarray:
        """The normalised action in [-1, 1] for inputs ``(n, input_size)``.

        One matrix-vector product per row and layer (a stacked ``matmul`` of each layer's matrix
        with every row as a column), so that a row's action does not depend on the batch it came
        in: BLAS sums a matrix-matrix product's terms in an order that does.
        """
        act = ACTIVATIONS[self.activation]
        last = len(self.weights) - 1
        h = np.asarray(x, dtype=np.float64)
        for i, (w, b) in enumerate(self.weights):
            h = np.matmul(w, h[:, :, None])[:, :, 0] + b
            if i < last:
                h = act(h)
        out = h[:, 0]
        if self.squash == "clip":
            return np.clip(out, -1.0, 1.0)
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
        """Write ``<path>.npz`` (weights) and ``<path>.json`` (see the module docstring).

        Returns:
            The two paths.
        """
        npz, meta = save_weights(path, self.weights)
        reserved = (
            "format", "layers", "activation", "squash", "pre_squash_clip", "agent_dt", "u_max",
            "spec", "inputs",
        )  # fmt: skip
        info = {
            "format": FORMAT_VERSION,
            "layers": len(self.weights),
            "activation": self.activation,
            "squash": self.squash,
            "pre_squash_clip": self.pre_squash_clip,
            "agent_dt": self.spec.agent_dt,
            "u_max": self.spec.u_max,
            "spec": self.spec.as_dict(),
            "inputs": self.spec.input_names,
            **{k: v for k, v in self.metadata.items() if k not in reserved},
        }
        meta.write_text(json.dumps(info, indent=2) + "\n")
        return npz, meta

    @classmethod
    def from_files(cls, path: str | Path, dt: float = 0.001, hint: str = "") -> AgentPolicy:
        """Load ``<path>.npz`` and ``<path>.json``.

        Raises:
            ValueError: for a ``dt`` that does not divide the agent's period (the caller's fault).
            PolicyFileError: naming the file and the hint when a file is missing, corrupt or of
                an earlier format (with the command that converts it).
        """
        check_dt(dt)
        npz, meta = policy_files(path, hint)
        try:
            info = json.loads(meta.read_text())
            if not isinstance(info, dict):
                raise ValueError(f"it holds a {type(info).__name__}, not a JSON object")
            fmt = info.get("format")
            if fmt in (1, 2) and not isinstance(fmt, bool):
                raise PolicyFileError(
                    f"policy files {npz} / {meta} are of the earlier format {fmt}; convert them "
                    f"with `python -m ballbeam_gym.agents.convert {Path(path)}`"
                )
            if fmt != FORMAT_VERSION or isinstance(fmt, bool):
                raise ValueError(f"format {fmt!r}, expected {FORMAT_VERSION}")
            spec = AgentSpec.from_dict(info["spec"])
            if info.get("inputs") != spec.input_names:
                raise ValueError(f"inputs {info.get('inputs')} differ from {spec.input_names}")
            for key in ("agent_dt", "u_max"):
                if info.get(key) != getattr(spec, key):
                    raise ValueError(f"{key} {info.get(key)!r} differs from the spec's")
            weights = load_weights(npz, info["layers"])
            arguments = dict(
                activation=info["activation"],
                spec=spec,
                pre_squash_clip=info.get("pre_squash_clip"),
                squash=info.get("squash"),
                metadata=info,
            )
            cls(weights, dt=spec.agent_dt, **arguments)  # the files' own faults
        except PolicyFileError:
            raise
        except Exception as err:
            raise PolicyFileError(
                f"policy files {npz} / {meta} are corrupt ({type(err).__name__}: {err}). {hint}".strip()
            ) from err
        return cls(weights, dt=dt, **arguments)  # a dt that does not divide agent_dt: the caller's

    def __repr__(self) -> str:
        s = self.spec
        kind = f"residual on {s.residual_base}, +-{s.residual_bound_v} V" if s.residual_base else ""
        return (
            f"AgentPolicy({self.metadata.get('algo', '?')}, {s.observation}, history={s.history}, "
            f"{s.action}{', ' + kind if kind else ''}, agent_dt={s.agent_dt}, dt={self.dt})"
        )
