"""Policy specs: one resolver that turns a string into a policy with Stable-Baselines3's ``predict``.

Every front end (``ballbeam-compare``, ``ballbeam-sweep``, ``ballbeam-tune``, ...) and the
Python API name policies the same way. A spec is ``[LABEL=]TARGET[:key=value]...``:

* a **registered name** (:mod:`ballbeam_gym.lab.registry`): a classical controller (``dsc``,
  ``tsfadsc``, ``smc``, ``lqr``, ``nmpc``) with its default design, a tuned configuration
  (``smc-tuned``, ...), any third-party package's policy; options are constructor arguments:
  ``smc:pole=4``. A family of trained seeds is named one seed at a time, ``sac-rig@3``; the
  scripts expand a bare family name (``sac-rig``) into all its seeds (:func:`expand_families`);
* ``module:attr``: an object with ``predict`` (used as it is), or a class or factory called
  with ``dt=`` and the options;
* ``path/model.zip``: a Stable-Baselines3 model of any algorithm, fed what it was trained on
  (:func:`_sb3_zip`): options ``frame_skip`` (its control period in ms: required unless this
  project's trainer or an RL Zoo folder around the zip records it), ``obs`` (``raw`` or
  ``features``, when its observation space does not tell), ``algo`` (for loading; read from the
  zip by default), ``vecnormalize`` (the path of a ``vecnormalize.pkl``);
* an RL Zoo run folder, ``logs/<algo>/<env>_<n>``: its model, the env kwargs (``frame_skip``) of
  its ``args.yml`` and ``config.yml``, its ``env_wrapper``, its ``vecnormalize.pkl`` when
  present; option ``model=last`` (default, as RL Zoo's ``enjoy``) or ``best``;
* a **policy file** that a registered loader reads (:data:`~ballbeam_gym.lab.registry.FILE_GROUP`):
  a training run's export (``runs/x/0``, ``runs/x/0/policy``), a tuned configuration
  (``path/tuned.json``).

``LABEL`` names the row in tables (default: the target's name). Values are Python literals
(``pole=4``, ``k=(0.5,1,30,30)``) or plain strings. Every spec is checked before any episode runs:
the policy is built and given one observation and a batch of two; anything that does not return
one finite voltage per observation is a :class:`PolicySpecError` naming the spec and what was
expected. A policy that cannot take a batch is run one observation at a time
(``ResolvedPolicy.batched`` is False); nothing about it changes.

**Pickles run code.** A Stable-Baselines3 ``.zip`` and a ``vecnormalize.pkl`` hold pickled Python
objects, so loading one runs code from it. The resolver loads only the files a spec names (an RL
Zoo folder names its own ``vecnormalize.pkl``); it reads a zip's plain JSON part first and checks
its spaces before it unpickles anything. The project's own shipped files are pickle-free.
"""

from __future__ import annotations

import ast
import importlib
import json
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ballbeam_gym.policy import HoldPolicy, check_dt

__all__ = [
    "ParsedSpec",
    "PolicySpecError",
    "ResolvedPolicy",
    "builtin_names",
    "expand_families",
    "parse_spec",
    "resolve_policy",
]

_LABEL = re.compile(r"^([A-Za-z0-9_][A-Za-z0-9_.+@-]*)=(.+)$")
_OPTION = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)=(.*)$")
_MODULE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
#: The probe's observation: ``BallBeam-v1``'s on the causal track (y_d and its derivatives).
_PROBE_OBS = np.array([0.3, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0], dtype=np.float32)
#: Observation layouts of a model: ``RAW``, the env's own observations with volts as actions (a
#: model trained on ``BallBeam-v0`` itself); ``FEATURES``, the features of :mod:`ballbeam_gym.features`
#: with actions in [-1, 1] (a model trained through ``FeatureVecEnv`` or ``FeatureWrapper``). A
#: zip's action space tells them apart: [-1, 1] means ``FEATURES``.
#: ``FEATURES_V1``: :func:`ballbeam_gym.features.features_v1` of ``BallBeam-v1``'s observation
#: (the features, then the reference's scaled rates: what ``ballbeam-train``'s plain designs see).
RAW = "raw"
FEATURES = "features"
FEATURES_V1 = "features-v1"
LAYOUTS = (RAW, FEATURES, FEATURES_V1)
_ENV_ID = "BallBeam-v0"


class PolicySpecError(ValueError):
    """A policy spec names nothing usable; the message names the spec and what was expected."""


@dataclass(frozen=True)
class ParsedSpec:
    """A spec split into its parts.

    Attributes:
        text: the spec as given.
        label: the row's name.
        target: what to load (a name, ``module:attr`` or a path).
        options: the ``key=value`` options, values parsed as Python literals where they are ones.
    """

    text: str
    label: str
    target: str
    options: dict[str, Any] = field(default_factory=dict)


def _value(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def parse_spec(text: str) -> ParsedSpec:
    """Split ``[LABEL=]TARGET[:key=value]...`` (see the module docstring).

    Args:
        text: the spec.

    Returns:
        Its parts.

    Raises:
        PolicySpecError: for an empty spec or label.
    """
    if not isinstance(text, str) or not text.strip():
        raise PolicySpecError(f"a policy spec must be a non-empty string, got {text!r}")
    rest, label = text.strip(), None
    match = _LABEL.match(rest)
    if match and not any(ch in match.group(1) for ch in ":/\\"):
        label, rest = match.group(1), match.group(2)
    parts = rest.split(":")
    options: dict[str, Any] = {}
    while len(parts) > 1 and _OPTION.match(parts[-1]):
        key, value = _OPTION.match(parts[-1]).groups()  # type: ignore[union-attr]
        options[key] = _value(value)
        parts.pop()
    target = ":".join(parts)
    if not target:
        raise PolicySpecError(f"policy spec {text!r} names no policy")
    if label is None:
        path = Path(target)
        label = path.stem if path.suffix in (".zip", ".json") else path.name or target
        if ":" in target and not path.exists():
            label = target.rsplit(":", 1)[-1].rsplit(".", 1)[-1]
    return ParsedSpec(
        text=text, label=label, target=target, options=dict(reversed(options.items()))
    )


# --- the policies the resolver builds --------------------------------------------------------------
class SB3Policy:
    """A Stable-Baselines3 model (or policy) fed ``BallBeam-v0`` observations, returning volts.

    Args:
        model: anything with SB3's ``predict``.
        layout: ``"raw"`` (the model saw the env's observations, the first ``width`` values),
            ``"features"`` (it saw :func:`ballbeam_gym.features.features`) or ``"features-v1"``
            (:func:`ballbeam_gym.features.features_v1`).
        u_max: the supply (V).
        normalize: an SB3 ``VecNormalize`` whose observation statistics the model was trained
            with, or None.
        action_box: the model's action space ``(low, high)``, mapped linearly onto
            ``[-u_max, u_max]`` (default: [-1, 1] for the features, the supply for ``"raw"``).
        width: how many of the observation's values the model reads: 5 (``BallBeam-v0``'s) or 7
            (``BallBeam-v1``'s, with ẏ_d and ÿ_d); ``"features-v1"`` needs 7.
    """

    def __init__(
        self,
        model: Any,
        layout: str = RAW,
        u_max: float = 12.0,
        normalize: Any = None,
        action_box: tuple[float, float] | None = None,
        width: int | None = None,
    ) -> None:
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {list(LAYOUTS)}, got {layout!r}")
        if width is None:
            width = 7 if layout == FEATURES_V1 else 5
        if width not in (5, 7) or ((layout == FEATURES_V1) != (width == 7) and layout != RAW):
            raise ValueError(
                f"layout {layout!r} reads {7 if layout == FEATURES_V1 else 5} values, got width "
                f"{width!r}"
            )
        self.width = width
        self.model = model
        self.layout = layout
        self.u_max = float(u_max)
        self.normalize = normalize
        if action_box is None:
            action_box = (-1.0, 1.0) if layout != RAW else (-self.u_max, self.u_max)
        self.action_box = (float(action_box[0]), float(action_box[1]))

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Volts for raw observations, deterministic."""
        from ballbeam_gym.features import features, features_v1, volts

        # The benchmark's v1 observation begins with BallBeam-v0's five values, then ẏ_d, ÿ_d.
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape[-1] < self.width:
            raise ValueError(
                f"this model reads {self.width} values of the observation (layout "
                f"{self.layout!r}: BallBeam-v1's [x1, x2, x3, x4, y_d, ẏ_d, ÿ_d]), got "
                f"{obs.shape[-1]}"
            )
        obs = obs[..., : self.width]
        if self.layout == FEATURES:
            obs = features(obs)
        elif self.layout == FEATURES_V1:
            obs = features_v1(obs)
        if self.normalize is not None:
            obs = np.asarray(self.normalize.normalize_obs(obs), dtype=np.float32)
        action, state = self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=True
        )
        low, high = self.action_box
        action = np.clip(np.asarray(action, dtype=np.float64), low, high)
        # The model's action box onto the supply: identity for a model that acts in volts.
        action = volts((2.0 * action - (low + high)) / (high - low), self.u_max)
        return action.astype(np.float32), state


@dataclass
class ResolvedPolicy:
    """A policy built from a spec, checked, ready for the evaluation layer.

    Attributes:
        label: the row's name.
        spec: the spec it was built from.
        kind: ``"builtin"`` (a registered policy), ``"tuned"`` (a registered tuned
            configuration), ``"agent"`` (a family's seed), ``"object"``, ``"sb3"``, ``"zoo"``, or
            the name of the registered file loader (``"agent-export"``, ``"tuned-configuration"``).
        policy: the object with ``predict``.
        batched: whether ``predict`` takes a batch ``(n, 5)``; if not, the evaluation layer runs
            it one observation at a time.
        provenance: what was loaded (files, algorithm, control period, layout).
    """

    label: str
    spec: str
    kind: str
    policy: Any
    batched: bool
    provenance: dict[str, Any] = field(default_factory=dict)

    @property
    def family(self) -> str | None:
        """The family of trained seeds it belongs to (``sac-rig`` for ``sac-rig@3``), or None."""
        return self.provenance.get("family")

    @property
    def name(self) -> str:
        """The label (the evaluation layer names trajectories by it)."""
        return self.label

    @property
    def state_fields(self) -> tuple[str, ...] | None:
        """The inner policy's named state columns, when it has them (controllers, agents)."""
        return getattr(self.policy, "state_fields", None)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The policy's ``predict``."""
        return self.policy.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )


# --- the kinds of target ---------------------------------------------------------------------------
def builtin_names() -> list[str]:
    """Every registered name (:mod:`ballbeam_gym.lab.registry`): controllers, tuned, agent families."""
    from . import registry

    return registry.names()


def _fail(spec: ParsedSpec, message: str) -> PolicySpecError:
    return PolicySpecError(f"policy spec {spec.text!r}: {message}")


_MEMBER = re.compile(r"^(.+)@(\d+)$")


def _builtin(spec: ParsedSpec, dt: float) -> tuple[Any, str, dict[str, Any]] | None:
    """A registered name (``tsfadsc``, ``smc-tuned``), or a family's member (``sac-rig@3``)."""
    from . import registry

    match = _MEMBER.match(spec.target)
    name, seed = (match.group(1), int(match.group(2))) if match else (spec.target, None)
    registered = registry.policies()
    if name not in registered:
        return None
    entry = registered[name]
    try:
        obj = registry.load(name)
    except ImportError as err:
        raise _fail(
            spec, f"{name} ({entry.value}, from {entry.distribution}) cannot be imported: {err}"
        ) from None
    seeds = getattr(obj, "seeds", None)
    if seeds is not None and seed is None:
        raise _fail(
            spec,
            f"{name} is a family of {len(tuple(seeds))} training seeds {tuple(seeds)}; name one "
            f"as {name}@SEED (the scripts expand a family into its seeds themselves)",
        )
    try:
        policy = registry.make(name, dt=dt, seed=seed, **spec.options)
    except TypeError as err:
        raise _fail(spec, f"bad option for {name}: {err}") from None
    except (ValueError, ImportError) as err:
        raise _fail(spec, str(err)) from None
    info: dict[str, Any] = {
        "name": name,
        "entry_point": entry.value,
        "distribution": entry.distribution,
    }
    if seed is not None:
        info.update(family=name, seed=seed)
    provenance = getattr(obj, "provenance", None)
    if callable(provenance) and seed is not None:
        info["provenance"] = provenance(seed)
    elif isinstance(provenance, dict):
        info["provenance"] = provenance
    kind = "agent" if seed is not None else ("tuned" if isinstance(provenance, dict) else "builtin")
    return policy, kind, info


def _import(spec: ParsedSpec, dt: float) -> tuple[Any, str, dict[str, Any]]:
    module_name, attr = spec.target.split(":", 1)
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise _fail(spec, f"cannot import module {module_name!r} ({err})") from None
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise _fail(spec, f"module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if hasattr(obj, "predict") and not isinstance(obj, type):
        if spec.options:
            raise _fail(spec, "options apply to a class or factory, not to an object")
        return obj, "object", {"object": spec.target}
    if callable(obj):
        try:
            made = obj(dt=dt, **spec.options)
        except TypeError as err:
            raise _fail(
                spec,
                f"{spec.target} must accept dt= (the control period in s) and the options: {err}",
            ) from None
        if not hasattr(made, "predict"):
            raise _fail(
                spec,
                f"{spec.target}(dt=...) returned {type(made).__name__}, which has no predict(); "
                "expected an object with Stable-Baselines3's predict(observation, state, "
                "episode_start, deterministic)",
            )
        return made, "object", {"object": spec.target}
    raise _fail(
        spec,
        f"{spec.target} is a {type(obj).__name__}; expected an object with predict(), or a class "
        "or factory called with dt=",
    )


def _space(data: Mapping[str, Any], key: str) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
    """Shape and bounds of a Box space from a zip's JSON data, without unpickling it."""
    space = data.get(key) or {}
    if "Box" not in str(space.get(":type:", "")):
        raise ValueError(f"its {key} is {space.get(':type:', 'missing')}, not a Box")
    shape = tuple(space.get("_shape") or ())

    def bounds(text: Any) -> np.ndarray:
        return np.array(str(text).strip("[]").split(), dtype=np.float64)

    return shape, bounds(space.get("low")), bounds(space.get("high"))


#: Algorithm classes by the module of the policy class a zip records (checked in order).
_ALGOS = (
    ("sb3_contrib.common.recurrent", "sb3_contrib", "RecurrentPPO"),
    ("sb3_contrib.tqc", "sb3_contrib", "TQC"),
    ("sb3_contrib.ars", "sb3_contrib", "ARS"),
    ("sb3_contrib.crossq", "sb3_contrib", "CrossQ"),
    ("stable_baselines3.sac", "stable_baselines3", "SAC"),
    ("stable_baselines3.td3", "stable_baselines3", "TD3"),
    ("stable_baselines3.dqn", "stable_baselines3", "DQN"),
)


def _algorithm(data: Mapping[str, Any], override: Any) -> Any:
    names = {
        "ppo": ("stable_baselines3", "PPO"), "a2c": ("stable_baselines3", "A2C"),
        "sac": ("stable_baselines3", "SAC"), "td3": ("stable_baselines3", "TD3"),
        "ddpg": ("stable_baselines3", "DDPG"), "dqn": ("stable_baselines3", "DQN"),
        "tqc": ("sb3_contrib", "TQC"), "trpo": ("sb3_contrib", "TRPO"),
        "ars": ("sb3_contrib", "ARS"), "crossq": ("sb3_contrib", "CrossQ"),
        "recurrentppo": ("sb3_contrib", "RecurrentPPO"), "ppo_lstm": ("sb3_contrib", "RecurrentPPO"),
    }  # fmt: skip
    if override is not None:
        key = str(override).lower()
        if key not in names:
            raise ValueError(f"unknown algo {override!r}; valid are {sorted(names)}")
        package, cls = names[key]
    else:
        module = str((data.get("policy_class") or {}).get("__module__", ""))
        package, cls = "stable_baselines3", ("PPO" if "n_epochs" in data else "A2C")
        for prefix, pkg, name in _ALGOS:
            if module.startswith(prefix):
                package, cls = pkg, name
                break
    try:
        return getattr(importlib.import_module(package), cls)
    except ImportError:
        raise ValueError(f"{cls} needs the package {package}: pip install {package}") from None


#: The attribute this project's trainer sets on a model before saving it, recorded in the zip's
#: JSON data: ``{"obs": layout, "frame_skip": ms per decision}``.
TRAINING_ATTRIBUTE = "ballbeam_training"


def _known_layouts() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The observation spaces a model may have been trained on: ``(layout, low, high)``."""
    from ballbeam_gym.env import observation_bounds
    from ballbeam_gym.features import (
        ACCEL_SCALE_M_S2,
        RATE_SCALE_M_S,
        feature_bounds,
    )
    from ballbeam_gym.params import BallBeamParams

    low, high = observation_bounds(BallBeamParams())
    low1, high1 = observation_bounds(BallBeamParams(), observation="v1")
    f_low, f_high = feature_bounds(low, high)
    scale = np.array([RATE_SCALE_M_S, ACCEL_SCALE_M_S2])
    rates = ((low1[5:7] / scale).astype(np.float32), (high1[5:7] / scale).astype(np.float32))
    return [
        (RAW, low, high),
        (FEATURES, f_low, f_high),
        (RAW, low1, high1),
        (FEATURES_V1, np.concatenate([f_low, rates[0]]), np.concatenate([f_high, rates[1]])),
    ]


def _layout_of(obs_low: np.ndarray, obs_high: np.ndarray) -> str | None:
    """The layout whose observation space the model's is (to float32 precision), if any."""
    for name, low, high in _known_layouts():
        if (
            obs_low.shape == low.shape
            and np.allclose(obs_low, low, rtol=1e-6, atol=1e-7)
            and np.allclose(obs_high, high, rtol=1e-6, atol=1e-7)
        ):
            return name
    return None


def _sb3_zip(
    spec: ParsedSpec, path: Path, dt: float, defaults: Mapping[str, Any] | None = None
) -> tuple[Any, dict[str, Any]]:
    """Load a zip (checked first from its JSON), wrapped to take raw observations and hold.

    What the model was trained on decides how it is fed, never a guess: the layout is the one
    whose observation space the zip records (``raw``: BallBeam-v0's own; ``features``: the
    :class:`~ballbeam_gym.features.FeatureWrapper`'s), or what this project's trainer
    recorded, or what an RL Zoo run folder around the zip records, or the ``obs`` option; its
    action box is mapped linearly onto the supply (a model trained through Gymnasium's
    ``RescaleAction(-1, 1)`` acts in [-1, 1]). The control period comes from the trainer's record,
    the run folder or the ``frame_skip`` option; a bare zip must name it.
    """
    from ballbeam_gym.params import BallBeamParams

    folder_defaults, zoo_info = ({}, {}) if defaults is not None else _zoo_settings(spec, path)
    options = {**folder_defaults, **(defaults or {}), **spec.options}
    known = {"frame_skip", "obs", "algo", "vecnormalize", "model"}
    unknown = set(options) - known
    if unknown:
        raise _fail(
            spec, f"unknown option(s) {sorted(unknown)} for a model; valid are {sorted(known)}"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError, OSError) as err:
        raise _fail(
            spec,
            f"{path} is not a Stable-Baselines3 model zip (expected a zip with a JSON 'data' entry: {err})",
        ) from None
    if not isinstance(data, dict):
        raise _fail(spec, f"{path}: the zip's 'data' entry is not a JSON object")
    try:
        obs_shape, obs_low, obs_high = _space(data, "observation_space")
        act_shape, act_low, act_high = _space(data, "action_space")
    except (ValueError, TypeError) as err:
        raise _fail(spec, f"{path}: the model's action is not one voltage: {err}") from None
    if act_shape != (1,) or act_low.shape != (1,) or not float(act_low[0]) < float(act_high[0]):
        raise _fail(
            spec, f"the model's action has shape {act_shape}; expected one voltage, shape (1,)"
        )
    if obs_shape not in ((5,), (7,)):
        raise _fail(
            spec,
            f"the model observes shape {obs_shape}; expected BallBeam-v0's (5,) [x1, x2, x3, x4, "
            "y_d] or BallBeam-v1's (7,) [..., ẏ_d, ÿ_d] (frame stacks, previews and time "
            "features are not supported)",
        )
    recorded = (
        data.get(TRAINING_ATTRIBUTE) if isinstance(data.get(TRAINING_ATTRIBUTE), dict) else {}
    )
    layout = options.get("obs", recorded.get("obs"))
    trained_on = _layout_of(obs_low, obs_high)
    if layout is None:
        layout = trained_on
    if layout is None:
        raise _fail(
            spec,
            f"{path}'s observation space ({obs_low.tolist()} to {obs_high.tolist()}) is neither "
            "BallBeam-v0's nor the FeatureWrapper's, and nothing records what it saw; name it: "
            f":obs={RAW} (the env's observations) or :obs={FEATURES}",
        )
    if layout not in LAYOUTS:
        raise _fail(spec, f"obs must be one of {list(LAYOUTS)}, got {layout!r}")
    if (layout == FEATURES_V1) != (obs_shape == (7,)) and layout != RAW:
        raise _fail(
            spec,
            f"obs={layout} reads {7 if layout == FEATURES_V1 else 5} values; the model observes "
            f"shape {obs_shape}",
        )
    frame_skip = options.get("frame_skip", recorded.get("frame_skip"))
    if frame_skip is None:
        raise _fail(
            spec,
            f"{path} does not record its control period; name it in ms per decision, e.g. "
            f"{spec.label}={spec.target}:frame_skip=20 for an agent trained with "
            "gym.make('BallBeam-v0', frame_skip=20) (frame_skip=1: every 1 ms step)",
        )
    if (
        isinstance(frame_skip, bool)
        or not isinstance(frame_skip, int)
        or not 1 <= frame_skip <= 100_000
    ):
        raise _fail(
            spec,
            f"frame_skip must be an integer in [1, 100000] (ms per decision), got {frame_skip!r}",
        )
    hold = frame_skip * 0.001 / dt
    if abs(hold - round(hold)) > 1e-9 or round(hold) < 1:
        raise _fail(spec, f"the model's period {frame_skip} ms must be a multiple of dt = {dt} s")
    try:
        algo = _algorithm(data, options.get("algo"))
    except ValueError as err:
        raise _fail(spec, str(err)) from None
    try:
        model = algo.load(str(path), device="cpu")
    except Exception as err:  # a zip's pickles can fail in any way
        raise _fail(
            spec,
            f"{path} could not be loaded as a {algo.__name__} model ({type(err).__name__}: {err})",
        ) from None
    normalize = None
    if options.get("vecnormalize") is not None:
        normalize = _vecnormalize(spec, Path(str(options["vecnormalize"])))
    u_max = BallBeamParams().u_max
    policy: Any = SB3Policy(
        model, layout, u_max=u_max, normalize=normalize,
        action_box=(float(act_low[0]), float(act_high[0])), width=obs_shape[0],
    )  # fmt: skip
    if round(hold) > 1:
        policy = HoldPolicy(policy, round(hold))
    info = {
        "file": str(path), "algo": algo.__name__, "frame_skip": frame_skip, "obs": layout,
        "action_box": [float(act_low[0]), float(act_high[0])],
        "vecnormalize": None if normalize is None else str(options["vecnormalize"]),
        **zoo_info,
    }  # fmt: skip
    return policy, info


def _zoo_settings(spec: ParsedSpec, path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The settings an RL Zoo run folder records for a zip inside it (none for a bare zip)."""
    folder = path.parent
    if not any((d / "config.yml").is_file() for d in folder.iterdir() if d.is_dir()):
        return {}, {}
    defaults, info = _zoo_defaults(spec, folder)
    return defaults, {"zoo_folder": str(folder), **info}


def _vecnormalize(spec: ParsedSpec, path: Path) -> Any:
    import pickle

    if not path.is_file():
        raise _fail(spec, f"vecnormalize file {path} is missing")
    try:
        with path.open("rb") as f:
            normalize = pickle.load(f)  # the user named it; see the module docstring
    except Exception as err:  # a pickle can fail in any way
        raise _fail(
            spec, f"{path} is not a pickled SB3 VecNormalize ({type(err).__name__}: {err})"
        ) from None
    if not hasattr(normalize, "normalize_obs"):
        raise _fail(spec, f"{path} holds a {type(normalize).__name__}, not an SB3 VecNormalize")
    normalize.training = False
    return normalize


class _ZooLoader:
    """YAML loading of RL Zoo's ``config.yml`` / ``args.yml`` (ordered dicts), without code."""

    @staticmethod
    def load(path: Path) -> dict[str, Any]:
        import yaml

        class Loader(yaml.SafeLoader):
            pass

        def ordered(loader: Any, node: Any) -> dict[str, Any]:
            pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
            return {k: v for k, v in pairs}

        Loader.add_constructor(
            "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered
        )
        return Loader(path.read_text()).get_single_data() or {}


def _zoo_defaults(spec: ParsedSpec, folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """What an RL Zoo run folder records: the zip's options, and the run's provenance."""
    params_dirs = [d for d in folder.iterdir() if d.is_dir() and (d / "config.yml").is_file()]
    if len(params_dirs) != 1:
        raise _fail(spec, f"{folder} is not an RL Zoo run folder (expected one <env>/config.yml)")
    params_dir = params_dirs[0]
    files = [params_dir / "config.yml", params_dir / "args.yml"]
    loaded: list[dict[str, Any]] = []
    for f in files:
        if not f.is_file():
            loaded.append({})
            continue
        try:
            data = _ZooLoader.load(f)
        except Exception as err:  # yaml.YAMLError, a bad OrderedDict node, unreadable bytes
            raise _fail(spec, f"{f} is not RL Zoo's YAML ({type(err).__name__}: {err})") from None
        if not isinstance(data, dict):
            raise _fail(spec, f"{f} holds a {type(data).__name__}; expected RL Zoo's mapping")
        loaded.append(data)
    config, args = loaded
    env_kwargs: dict[str, Any] = {}
    for source, f in ((config, files[0]), (args, files[1])):
        kwargs = source.get("env_kwargs") or {}
        if not isinstance(kwargs, dict):
            raise _fail(spec, f"{f}: env_kwargs is a {type(kwargs).__name__}, expected a mapping")
        env_kwargs.update(kwargs)
    for key in ("frame_stack", "vec_env_wrapper"):
        if config.get(key):
            raise _fail(
                spec, f"the run uses {key}={config[key]!r}, which the resolver does not support"
            )
    frame_skip = env_kwargs.get("frame_skip", 1)  # the env's default when the run sets none
    if isinstance(frame_skip, bool) or not isinstance(frame_skip, int):
        raise _fail(spec, f"{folder}: env_kwargs frame_skip is {frame_skip!r}, not an integer")
    defaults: dict[str, Any] = {"frame_skip": frame_skip}
    wrapper = config.get("env_wrapper")
    if wrapper:
        if str(wrapper) != "ballbeam_gym.features.FeatureWrapper":
            raise _fail(
                spec,
                f"the run wraps its env in {wrapper!r}; only "
                "ballbeam_gym.features.FeatureWrapper is supported",
            )
        defaults["obs"] = FEATURES
    else:
        defaults["obs"] = RAW
    if args.get("algo"):
        defaults["algo"] = args["algo"]
    vecnorm = params_dir / "vecnormalize.pkl"
    if vecnorm.is_file():
        defaults["vecnormalize"] = str(vecnorm)
    return defaults, {"env_id": params_dir.name, "env_kwargs": env_kwargs}


def _zoo(spec: ParsedSpec, folder: Path, dt: float) -> tuple[Any, dict[str, Any]]:
    defaults, info = _zoo_defaults(spec, folder)
    which = spec.options.get("model", "last")
    candidates = {"last": folder / f"{info['env_id']}.zip", "best": folder / "best_model.zip"}
    if which not in candidates:
        raise _fail(spec, f"model must be 'last' or 'best', got {which!r}")
    path = candidates[which]
    if not path.is_file():
        raise _fail(spec, f"the run folder has no {path.name}")
    inner = ParsedSpec(
        spec.text, spec.label, str(path), {k: v for k, v in spec.options.items() if k != "model"}
    )
    policy, zip_info = _sb3_zip(inner, path, dt, defaults)
    return policy, {**zip_info, "zoo_folder": str(folder), **info}


def _registered_file(
    spec: ParsedSpec, path: Path, dt: float
) -> tuple[Any, str, dict[str, Any]] | None:
    """A policy file one of the registered loaders accepts (a tuned JSON, an agent's export)."""
    from . import registry

    for name, loader in registry.file_loaders().items():
        if not loader.accepts(path):
            continue
        try:
            policy, info = loader.load(path, dt=dt, **spec.options)
        except TypeError as err:
            raise _fail(spec, f"bad option for {path}: {err}") from None
        except ValueError as err:  # PolicyFileError included
            raise _fail(spec, str(err)) from None
        return policy, name, {"loader": name, **info}
    return None


def _path(spec: ParsedSpec, dt: float) -> tuple[Any, str, dict[str, Any]] | None:
    path = Path(spec.target)
    found = (
        _registered_file(spec, path, dt)
        if path.exists() or path.with_suffix(".npz").exists()
        else None
    )
    if found is not None:
        return found
    if path.is_dir():
        if any((d / "config.yml").is_file() for d in path.iterdir() if d.is_dir()):
            policy, info = _zoo(spec, path, dt)
            return policy, "zoo", info
        raise _fail(
            spec,
            f"{path} is a folder but neither an RL Zoo run (<env>/config.yml) nor a training run's "
            "export (policy.npz and policy.json)",
        )
    if path.suffix == ".zip":
        if not path.is_file():
            raise _fail(spec, f"model file {path} does not exist")
        policy, info = _sb3_zip(spec, path, dt)
        return policy, "sb3", info
    if path.is_file():
        raise _fail(
            spec,
            f"{path} is neither an SB3 .zip nor a file a registered loader reads "
            "(a tuned configuration .json, an agent's .npz/.json)",
        )
    if path.suffix in (".zip", ".json", ".npz", ".pkl") or "/" in spec.target:
        raise _fail(spec, f"file or folder {path} does not exist")
    return None


def _check_action(spec: ParsedSpec, action: Any, n: int | None) -> None:
    try:
        arr = np.asarray(action)
    except Exception as err:
        raise _fail(spec, f"predict() returned {action!r}, not an array of volts ({err})") from None
    if arr.dtype.kind not in "fiu":
        raise _fail(spec, f"predict() returned {arr.dtype} actions; expected real volts")
    valid = {(), (1,), (1, 1)} if n is None else {(n, 1), (n,)}
    if arr.shape not in valid:
        expected = "(1,)" if n is None else f"({n}, 1)"
        raise _fail(
            spec,
            f"the policy's action has shape {arr.shape}; expected one voltage per observation, "
            f"shape {expected}",
        )
    if not np.isfinite(arr.astype(np.float64)).all():
        raise _fail(spec, f"predict() returned a non-finite voltage {arr!r}")


def _probe(spec: ParsedSpec, policy: Any) -> bool:
    """Check one observation; return whether a batch works too."""
    try:
        out = policy.predict(
            _PROBE_OBS.copy(), state=None, episode_start=np.array([True]), deterministic=True
        )
    except Exception as err:
        raise _fail(
            spec,
            f"predict() failed on the observation {_PROBE_OBS.tolist()}: {type(err).__name__}: {err}",
        ) from None
    if not (isinstance(out, tuple) and len(out) == 2):
        raise _fail(spec, "predict() must return (actions, state) as Stable-Baselines3's does")
    _check_action(spec, out[0], None)
    batch = np.stack([_PROBE_OBS, _PROBE_OBS + np.float32([0.05, 0, 0, 0, 0, 0, 0])])
    try:
        out = policy.predict(
            batch, state=None, episode_start=np.array([True, True]), deterministic=True
        )
        _check_action(spec, out[0], 2)
    except Exception:
        return False
    return True


def resolve_policy(spec: str | ParsedSpec, dt: float = 0.001) -> ResolvedPolicy:
    """Build and check the policy a spec names.

    Args:
        spec: ``[LABEL=]TARGET[:key=value]...`` (see the module docstring).
        dt: the control period of the env it will run on (s), 1 ms by default; policies with a
            coarser period hold their action.

    Returns:
        The policy with its label, kind, batch capability and provenance.

    Raises:
        PolicySpecError: when the spec names nothing usable, before any episode runs.
    """
    parsed = spec if isinstance(spec, ParsedSpec) else parse_spec(spec)
    dt = check_dt(dt)
    found = _builtin(parsed, dt)
    if found is None:
        found = _path(parsed, dt)
    if found is None and _MODULE.match(parsed.target):
        found = _import(parsed, dt)
    if found is None:
        raise PolicySpecError(
            f"policy spec {parsed.text!r}: {parsed.target!r} is not a built-in name (valid: "
            f"{builtin_names()}), an existing file or folder (.zip, RL Zoo run, ballbeam_gym.agents.train run, "
            "tuned .json), or module:attr"
        )
    policy, kind, info = found
    batched = _probe(parsed, policy)
    return ResolvedPolicy(parsed.label, parsed.text, kind, policy, batched, info)


def expand_families(specs: list[str]) -> list[str]:
    """Every spec that names a registered family whole (``sac-rig``, ``x=sac-rig``) as its seeds.

    ``sac-rig`` becomes ``sac-rig@0=sac-rig@0``, ... (label and member alike); other specs are
    kept as they are.
    """
    from . import registry

    out: list[str] = []
    for text in specs:
        try:
            parsed = parse_spec(text)
        except PolicySpecError:
            out.append(text)
            continue
        seeds = None
        if parsed.target in registry.policies():
            try:
                seeds = registry.family_seeds(parsed.target)
            except ImportError:
                seeds = None
        if not seeds:
            out.append(text)
            continue
        options = "".join(f":{k}={v!r}" for k, v in parsed.options.items())
        out += [f"{parsed.label}@{s}={parsed.target}@{s}{options}" for s in seeds]
    return out
