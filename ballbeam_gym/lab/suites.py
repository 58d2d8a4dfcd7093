"""Benchmark suites: fixed, seeded, versioned lists of episodes that every policy runs alike.

| Suite | Version | Episodes | What |
|-------|---------|----------|------|
| ``paper`` | 1 | 8 | the paper's cases 1-4, in simulation and under the default rig model |
| ``validation`` | 1 | 120 | protocol v2's validation split: where every design choice is made |
| ``test`` | 2 | 240 | protocol v2's test split, new seeds: never used for any choice |
| ``stress`` | 1 | 120 | two or three categories outside the distribution at once, further out |
| ``tracking`` | 2 | 30 | time-varying references on the ``preview`` track (1 s of y_d ahead) |
| ``tracking-causal`` | 1 | 30 | the same episodes on the ``causal`` track |
| ``holdout`` | 1 | 240 | protocol v1's test split, kept for history: design choices were made on it |

The v2 suites (``validation``, ``test``, ``stress``) are draws of the one training and tuning
distribution (:mod:`ballbeam_gym.lab.distribution`) with one feature (``stress``: two or three)
moved outside it by a documented margin (:data:`CATEGORIES`, :data:`STRESS_RANGES`,
:func:`margins`; the table is in ``docs/benchmark.md``). The rest of this docstring describes
protocol v1's holdout suite.

An :class:`Episode` is plain data (JSON-able: the suite's fingerprint is the SHA-256 of its
canonical JSON); :meth:`Episode.reset_options` turns it into the env's reset options. Results
carry the suite's name and version. The version changes whenever the episodes change: each
version's fingerprint is recorded in :data:`FINGERPRINTS`, :func:`get_suite` refuses a suite that
builds to another fingerprint (a NumPy whose generator streams differ, say) and a test fails when
the episodes change without a new version.

**The holdout distribution** (240 episodes, generator seed 20261013). The shipped agents trained
on x(0) in [0.02, -0.1, -0.09, -0.3]-[0.38, 0.1, 0.09, 0.3], balls of 0.018-0.032 kg and 8-10 mm,
y_d in [0.1, 0.3] m, a force pulse of up to 0.04 N in half the episodes, Table I's motor, no rig
(:data:`TRAINING_BOX`); the tuner draws from the same box (:mod:`ballbeam_gym.lab.tuning`). Every
holdout episode lies outside that box in at least one of its own features, by its category
(episode i has category i mod 6, 40 episodes each):

| Category | Outside the box by |
|----------|--------------------|
| ``end`` | x1(0) in [0.005, 0.02) or (0.38, 0.395] m: starts near either end |
| ``rolling`` | x2(0) in +-[0.12, 0.25] m/s: a rolling ball |
| ``light`` | m_B in [0.012, 0.016] kg |
| ``heavy`` | m_B in [0.034, 0.040] kg |
| ``radius`` | R in [7.0, 7.7] mm or [10.3, 11.0] mm |
| ``setpoint`` | y_d in [0.08, 0.095) or (0.305, 0.32] m |

The other features are drawn inside the box (x1(0) in [0.05, 0.35], x3(0) in +-0.08 rad, y_d in
[0.1, 0.3] m, m_B and R in the training ranges). Half the episodes (a seeded draw) have a
rectangular force pulse of either sign, starting uniformly in [3, 15] s, 0.05-0.2 s long, of
0.005-0.04 N. Episodes with (i div 6) mod 4 = 1 run a mismatched plant: K_t, K_b and R_a each
scaled by a factor uniform in [0.85, 1.15] while every controller designs with Table I; episodes
with (i div 6) mod 4 = 3 run under the rig model with its position noise on
(``RigWrapper(noise=True)``): 60 of each, 10 in every category. Every episode lasts 20 s; episode i is reset with
seed 1000 + i (which seeds the rig's noise).

**Success.** ``paper`` and ``holdout``: the ball stays on the beam for the whole episode and within
+-3.6 mm of y_d over its last second (this project's band, 2 % of the cases' initial error; the
paper defines none). ``tracking``: the ball stays on the beam and the beam never rests on a stop;
how closely the ball follows is the RMS tracking error from 5 s on, which ranks the policies. (A
square wave's steps of up to 16 cm keep every policy's RMS error near 3 cm, so no tolerance on it
would tell policies apart there.)
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..disturbances import Disturbance, Impulse, NoDisturbance, Pulse, Step
from ..params import BallBeamParams
from ..references import Reference, reference_from_dict
from ..scenarios import CASES

__all__ = [
    "FINGERPRINTS",
    "SUITES",
    "TRAINING_BOX",
    "Episode",
    "Suite",
    "disturbance_as_dict",
    "disturbance_from_dict",
    "get_suite",
    "suite_names",
]

#: Protocol v1's training box: the distribution the v1 agents and the RL Zoo examples
#: (``examples/rl_zoo/*.yml``) trained on and the tuner drew from, ``(low, high)`` per feature;
#: the holdout v1 categories are measured against it. Protocol v2 trains and tunes on
#: :mod:`ballbeam_gym.lab.distribution` (its ``BOX``), which the v2 suites are measured against.
TRAINING_BOX: dict[str, tuple[float, float]] = {
    "x1": (0.02, 0.38),
    "x2": (-0.1, 0.1),
    "x3": (-0.09, 0.09),
    "x4": (-0.3, 0.3),
    "ball_mass": (0.018, 0.032),
    "ball_radius": (0.008, 0.010),
    "target": (0.1, 0.3),
    "pulse_magnitude": (0.0, 0.04),
}
HOLDOUT_CATEGORIES = ("end", "rolling", "light", "heavy", "radius", "setpoint")


def disturbance_as_dict(d: Disturbance) -> dict[str, Any] | None:
    """A disturbance profile as plain data (``None`` for none)."""
    if isinstance(d, NoDisturbance):
        return None
    kind = {Pulse: "pulse", Step: "step", Impulse: "impulse"}.get(type(d))
    if kind is None:
        raise ValueError(f"cannot store the disturbance {d!r} in a suite")
    return {"kind": kind, **asdict(d)}  # type: ignore[call-overload]


def disturbance_from_dict(data: Mapping[str, Any] | None) -> Disturbance:
    """The inverse of :func:`disturbance_as_dict`."""
    if data is None:
        return NoDisturbance()
    fields = dict(data)
    kind = fields.pop("kind", None)
    classes = {"pulse": Pulse, "step": Step, "impulse": Impulse}
    if kind not in classes:
        raise ValueError(f"unknown disturbance kind {kind!r}; valid are {sorted(classes)}")
    return classes[kind](**fields)


@dataclass(frozen=True)
class Episode:
    """One episode of a suite, as plain data.

    Attributes:
        index: its position in the suite.
        case: the paper's case (its start, ball and disturbance), or None.
        x0: initial state ``[x1, x2, x3, x4]`` (overrides the case's).
        ball: ``{"mass": kg, "radius": m}`` or a name, or None (the case's or the nominal ball).
        target: y_d (m) or a reference profile's ``as_dict()``.
        disturbance: :func:`disturbance_as_dict` form, or None (the case's, else none).
        params: plant parameters that differ from Table I (``{"K_t": ...}``), or None.
        model: the plant's model (``"consistent"``, ...), or None for the env's (7).
        rig: ``RigWrapper`` arguments when the episode runs under the rig model, else None.
        seed: the reset seed (it seeds the rig's noise).
        seconds: the episode's length (s).
        tags: labels for tables (the holdout category, ``"mismatch"``, ``"rig"``, ...).
    """

    index: int
    case: int | None = None
    x0: tuple[float, float, float, float] | None = None
    ball: Any = None
    target: Any = 0.2
    disturbance: dict[str, Any] | None = None
    params: dict[str, float] | None = None
    model: str | None = None
    rig: dict[str, Any] | None = None
    seed: int = 0
    seconds: float = 20.0
    tags: tuple[str, ...] = ()

    @property
    def mode(self) -> str:
        """``"rig"`` under the rig model, else ``"sim"``."""
        return "sim" if self.rig is None else "rig"

    def reference(self) -> Reference | float:
        """The setpoint: a number or a profile."""
        return reference_from_dict(self.target) if isinstance(self.target, dict) else self.target

    def reset_options(self) -> dict[str, Any]:
        """The env's reset options for this episode."""
        options: dict[str, Any] = {"target": self.reference()}
        if self.case is not None:
            options["case"] = self.case
        if self.x0 is not None:
            options["x0"] = list(self.x0)
        if self.ball is not None:
            options["ball"] = self.ball
        if self.disturbance is not None:
            options["disturbance"] = disturbance_from_dict(self.disturbance)
        if self.params is not None:
            options["params"] = dict(self.params)
        if self.model is not None:
            options["model"] = self.model
        return options

    def as_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        data = asdict(self)
        data["tags"] = list(self.tags)
        data["x0"] = None if self.x0 is None else list(self.x0)
        return data


@dataclass(frozen=True)
class Suite:
    """A named, versioned list of episodes.

    Attributes:
        name: ``"paper"``, ``"validation"``, ``"test"``, ...
        version: changes whenever the episodes or the track change.
        description: one line.
        success: ``"band"`` (within 3.6 mm over the last second) or ``"tracking"`` (never on a
            stop); always with the ball on the beam throughout.
        episodes: the episodes.
        track: the information track, ``"causal"`` (the v1 observation: y_d and its exact
            derivatives) or ``"preview"`` (and the next ``preview_steps`` values of y_d); the
            scorecard ranks within a track.
        preview_steps: the preview's length on the ``preview`` track.
        preview_dt: its spacing (s).
        split: ``"validation"`` (where designs are chosen), ``"test"`` (never used for a
            choice), ``"stress"``, or ``""`` (a study's suite: the paper's cases, tracking, the
            holdout v1 that design choices were made on).
    """

    name: str
    version: str
    description: str
    success: str
    episodes: tuple[Episode, ...] = field(default_factory=tuple)
    track: str = "causal"
    preview_steps: int = 0
    preview_dt: float = 0.02
    split: str = ""

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The env arguments of its episodes' observation: ``BallBeam-v1``'s, with the track's preview.

        On the ``preview`` track: ``preview_steps`` values of y_d, ``preview_dt`` apart.
        """
        kwargs: dict[str, Any] = {"observation": "v1"}
        if self.track == "preview":
            kwargs.update(preview_steps=self.preview_steps, preview_dt=self.preview_dt)
        return kwargs

    def fingerprint(self) -> str:
        """SHA-256 of the episodes' canonical JSON."""
        text = json.dumps(
            [e.as_dict() for e in self.episodes], sort_keys=True, separators=(",", ":")
        )
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def modes(self) -> list[str]:
        """The modes its episodes run in, in the order ``sim``, ``rig``."""
        present = {e.mode for e in self.episodes}
        return [m for m in ("sim", "rig") if m in present]


def _paper() -> Suite:
    episodes = [
        Episode(index=k, case=case, rig=rig, seed=0, tags=(f"case {case}",))
        for k, (rig, case) in enumerate((rig, case) for rig in (None, {}) for case in sorted(CASES))
    ]
    return Suite(
        "paper", "1", "the paper's cases 1-4, simulation and the default rig model", "band",
        tuple(episodes),
    )  # fmt: skip


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(lo + (hi - lo) * rng.random())


def _r(value: float, digits: int = 6) -> float:
    """Rounded, so that the suite's JSON (and its fingerprint) does not hang on the last bits."""
    return float(round(value, digits))


def _holdout() -> Suite:
    rng = np.random.default_rng(20261013)
    table = BallBeamParams()
    episodes = []
    for i in range(240):
        category = HOLDOUT_CATEGORIES[i % 6]
        x1 = _uniform(rng, 0.05, 0.35)
        x2 = 0.0
        x3 = _uniform(rng, -0.08, 0.08)
        mass = _uniform(rng, 0.018, 0.032)
        radius = _uniform(rng, 0.008, 0.010)
        target = _uniform(rng, 0.1, 0.3)
        special = rng.random()
        side = rng.random() < 0.5
        if category == "end":
            x1 = 0.005 + 0.015 * special if side else 0.395 - 0.015 * special
        elif category == "rolling":
            x2 = (0.12 + 0.13 * special) * (1.0 if side else -1.0)
        elif category == "light":
            mass = 0.012 + 0.004 * special
        elif category == "heavy":
            mass = 0.034 + 0.006 * special
        elif category == "radius":
            radius = 0.0070 + 0.0007 * special if side else 0.0110 - 0.0007 * special
        else:
            target = 0.08 + 0.015 * special if side else 0.32 - 0.015 * special
        pulse, start, duration, magnitude, sign = rng.random(5)
        disturbance = None
        if pulse < 0.5:
            disturbance = {
                "kind": "pulse",
                "start": _r(3.0 + 12.0 * start, 3),
                "duration": _r(0.05 + 0.15 * duration, 3),
                "magnitude": _r((0.005 + 0.035 * magnitude) * (1.0 if sign < 0.5 else -1.0)),
            }
        scale = 0.85 + 0.3 * rng.random(3)
        params = None
        tags = [category]
        variant = (i // 6) % 4  # 10 of each category's 40 mismatched, 10 on the rig
        if variant == 1:
            params = {
                f: _r(getattr(table, f) * float(k))
                for f, k in zip(("K_t", "K_b", "R_a"), scale, strict=True)
            }
            tags.append("mismatch")
        rig = {"noise": True} if variant == 3 else None
        if rig is not None:
            tags.append("rig")
        if disturbance is not None:
            tags.append("pulse")
        episodes.append(
            Episode(
                index=i,
                x0=(_r(x1), _r(x2), _r(x3), 0.0),
                ball={"mass": _r(mass), "radius": _r(radius, 7)},
                target=_r(target),
                disturbance=disturbance,
                params=params,
                rig=rig,
                seed=1000 + i,
                tags=tuple(tags),
            )
        )
    return Suite(
        "holdout", "1", "240 episodes outside the training distribution: ends, rolling balls, "
        "light, heavy and odd-sized balls, extreme setpoints; pulses, mismatch, rig with noise; "
        "protocol v1's test split, kept for history: design choices were made on it",
        "band", tuple(episodes),
    )  # fmt: skip


def _tracking() -> Suite:
    rng = np.random.default_rng(20261014)
    episodes = []
    for i in range(30):
        if i < 12:
            reference: dict[str, Any] = {
                "kind": "sine", "center": 0.2, "amplitude": _r(_uniform(rng, 0.03, 0.1)),
                "period": _r(_uniform(rng, 5.0, 20.0), 3), "phase": _r(_uniform(rng, 0.0, 2 * math.pi)),
            }  # fmt: skip
            tag = "sine"
        elif i < 21:
            reference = {
                "kind": "square", "low": _r(_uniform(rng, 0.12, 0.18)),
                "high": _r(_uniform(rng, 0.22, 0.28)), "period": _r(_uniform(rng, 8.0, 16.0), 3),
                "start_high": bool(rng.random() < 0.5),
            }  # fmt: skip
            tag = "square"
        else:
            start, end = _uniform(rng, 0.1, 0.3), _uniform(rng, 0.1, 0.3)
            while abs(end - start) < 0.08:  # at least 8 cm of travel
                end = _uniform(rng, 0.1, 0.3)
            t0 = _uniform(rng, 2.0, 4.0)
            reference = {
                "kind": "ramp", "start": _r(start), "end": _r(end), "t_start": _r(t0, 3),
                "t_end": _r(t0 + _uniform(rng, 8.0, 14.0), 3),
            }  # fmt: skip
            tag = "ramp"
        profile = reference_from_dict(reference)
        x0 = (_r(float(profile.value(0.0))), _r(float(profile.rate(0.0))), 0.0, 0.0)
        episodes.append(Episode(index=i, x0=x0, target=reference, seed=2000 + i, tags=(tag,)))
    return Suite(
        "tracking", "1", "time-varying references: 12 sines, 9 square waves, 9 slow ramps",
        "tracking", tuple(episodes),
    )  # fmt: skip


#: The categories of the v2 suites and how each moves its episodes outside the training and
#: tuning distribution (:data:`~ballbeam_gym.lab.distribution.BOX`): ``(feature, ranges)``, the
#: ranges drawn from (either, with equal probability). :data:`MARGINS` says by how much.
CATEGORIES: dict[str, tuple[str, tuple[tuple[float, float], ...]]] = {
    "in-distribution": ("", ()),
    "end": ("x1", ((0.005, 0.025), (0.375, 0.395))),
    "rolling": ("x2", ((-0.3, -0.2), (0.2, 0.3))),
    "light": ("ball_mass", ((0.010, 0.014),)),
    "heavy": ("ball_mass", ((0.036, 0.045),)),
    "radius": ("ball_radius", ((0.0060, 0.0075), (0.0105, 0.0120))),
    "setpoint": ("target", ((0.05, 0.08), (0.32, 0.35))),
    "motor": ("motor", ((0.75, 0.85), (1.15, 1.25))),
    "delay": ("delay_steps", ((5.0, 8.0),)),
    "pulse": ("pulse_magnitude", ((0.06, 0.10),)),
}
#: The stress suite's harder ranges (three categories per episode, see :func:`_stress`).
STRESS_RANGES: dict[str, tuple[tuple[float, float], ...]] = {
    "end": ((0.003, 0.015), (0.385, 0.397)),
    "rolling": ((-0.4, -0.3), (0.3, 0.4)),
    "light": ((0.008, 0.011),),
    "heavy": ((0.045, 0.055),),
    "radius": ((0.0055, 0.0065), (0.0115, 0.0125)),
    "setpoint": ((0.04, 0.06), (0.34, 0.36)),
    "motor": ((0.65, 0.75), (1.25, 1.35)),
    "delay": ((8.0, 12.0),),
    "pulse": ((0.10, 0.16),),
}


def _margin(feature: str, ranges: tuple[tuple[float, float], ...]) -> tuple[float, float]:
    """A category's least distance to the distribution's range, absolute and relative to its width."""
    from .distribution import BOX

    if not feature:
        return 0.0, 0.0
    if feature == "motor":  # both factors, K_t = K_b and R_a, drawn in these ranges
        feature = "motor_constant"
    lo, hi = BOX[feature]
    distance = min((a - hi) if a >= hi else (lo - b) if b <= lo else 0.0 for a, b in ranges)
    return float(distance), float(distance / (hi - lo))


def margins() -> dict[str, tuple[float, float]]:
    """Every v2 category's margin outside the distribution: ``(absolute, relative to the box)``."""
    return {name: _margin(*CATEGORIES[name]) for name in CATEGORIES}


def _pick(rng: np.random.Generator, ranges: tuple[tuple[float, float], ...]) -> float:
    lo, hi = ranges[int(rng.integers(len(ranges)))] if len(ranges) > 1 else ranges[0]
    return float(lo + (hi - lo) * rng.random())


def _outside(
    e: Episode, feature: str, ranges: tuple[tuple[float, float], ...], rng: np.random.Generator
) -> Episode:
    """``e`` with one feature drawn in ``ranges``, outside the distribution."""
    import dataclasses

    from ..params import BallBeamParams

    if feature == "x1" or feature == "x2":
        x0 = list(e.x0 or (0.2, 0.0, 0.0, 0.0))
        x0[0 if feature == "x1" else 1] = _r(_pick(rng, ranges))
        return dataclasses.replace(e, x0=tuple(x0))
    if feature == "ball_mass":
        return dataclasses.replace(e, ball={**e.ball, "mass": _r(_pick(rng, ranges))})
    if feature == "ball_radius":
        return dataclasses.replace(e, ball={**e.ball, "radius": _r(_pick(rng, ranges), 7)})
    if feature == "target":
        return dataclasses.replace(e, target=_r(_pick(rng, ranges)))
    if feature == "motor":
        table = BallBeamParams()
        k, r = _pick(rng, ranges), _pick(rng, ranges)
        params = {"K_t": _r(table.K_t * k), "K_b": _r(table.K_b * k), "R_a": _r(table.R_a * r)}
        return dataclasses.replace(e, params=params)
    if feature == "delay_steps":
        return dataclasses.replace(e, rig={"noise": True, "delay_steps": round(_pick(rng, ranges))})
    if feature == "pulse_magnitude":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        disturbance = {
            "kind": "pulse", "start": _r(3.0 + 12.0 * float(rng.random()), 3),
            "duration": _r(0.05 + 0.1 * float(rng.random()), 3),
            "magnitude": _r(sign * _pick(rng, ranges)),
        }  # fmt: skip
        return dataclasses.replace(e, disturbance=disturbance)
    raise AssertionError(feature)


def _base_draws(n: int, seed: int) -> list[Episode]:
    """``n`` draws of the training and tuning distribution, with a constant setpoint each."""
    from .distribution import ENV_KWARGS, draw_episodes

    constant = {**ENV_KWARGS, "reference_mix": None}
    return draw_episodes(n, seed=seed, env_kwargs=constant, tags=())


def _v2(
    name: str, version: str, seed: int, per_category: int, split: str, description: str
) -> Suite:
    """``validation`` or ``test``: per category, draws of the distribution with one feature outside."""
    import dataclasses

    names = list(CATEGORIES)
    base = _base_draws(per_category * len(names), seed)
    rng = np.random.default_rng(seed)
    episodes = []
    for i, e in enumerate(base):
        category = names[i % len(names)]
        feature, ranges = CATEGORIES[category]
        if feature:
            e = _outside(e, feature, ranges, rng)
        tags = [category] + [t for t in _features(e) if t != category]
        episodes.append(dataclasses.replace(e, index=i, tags=tuple(tags)))
    return Suite(name, version, description, "band", tuple(episodes), split=split)


def _features(e: Episode) -> list[str]:
    """Labels of what an episode has besides its category: the consistent plant, noise, a pulse."""
    out = []
    if e.model == "consistent":
        out.append("consistent")
    if e.rig and e.rig.get("noise"):
        out.append("noise")
    if e.disturbance is not None:
        out.append("pulse")
    return out


def _validation() -> Suite:
    return _v2(
        "validation", "1", 40000, 12, "validation",
        "120 episodes, 12 per category: where every design choice, tuning and model selection "
        "is made",
    )  # fmt: skip


def _test() -> Suite:
    return _v2(
        "test", "2", 50000, 24, "test",
        "240 episodes, 24 per category, new seeds: never used for any choice",
    )  # fmt: skip


def _stress() -> Suite:
    """120 episodes, each outside the distribution in three categories at once, further out."""
    import dataclasses

    names = [c for c in CATEGORIES if c != "in-distribution"]
    base = _base_draws(120, 60000)
    rng = np.random.default_rng(60000)
    episodes = []
    for i, e in enumerate(base):
        chosen = sorted(rng.choice(len(names), size=3, replace=False).tolist())
        picked = [names[j] for j in chosen]
        if "light" in picked and "heavy" in picked:
            picked.remove("heavy")
        for category in picked:
            e = _outside(e, CATEGORIES[category][0], STRESS_RANGES[category], rng)
        tags = ["+".join(picked), *picked, *_features(e)]
        episodes.append(dataclasses.replace(e, index=i, tags=tuple(dict.fromkeys(tags))))
    return Suite(
        "stress", "1", "120 episodes, each outside the distribution in three categories at once, "
        "further than the test suite's", "band", tuple(episodes), split="stress",
    )  # fmt: skip


#: The preview track of the tracking suite: 50 future values of y_d, 20 ms apart (1 s).
TRACKING_PREVIEW = (50, 0.02)


def _tracking_preview() -> Suite:
    import dataclasses

    suite = _tracking()
    return dataclasses.replace(
        suite, version="2", track="preview", preview_steps=TRACKING_PREVIEW[0],
        preview_dt=TRACKING_PREVIEW[1],
        description=f"{suite.description}; the preview track: the next 1 s of y_d observed",
    )  # fmt: skip


def _tracking_causal() -> Suite:
    import dataclasses

    suite = _tracking()
    return dataclasses.replace(
        suite, name="tracking-causal",
        description=f"{suite.description}; the causal track: y_d and its exact derivatives",
    )  # fmt: skip


SUITES = {
    "paper": _paper, "validation": _validation, "test": _test, "stress": _stress,
    "tracking": _tracking_preview, "tracking-causal": _tracking_causal, "holdout": _holdout,
}  # fmt: skip

#: ``{name: (version, fingerprint)}`` of the published version of each suite.
FINGERPRINTS: dict[str, tuple[str, str]] = {
    "paper": ("1", "a8169daf6ae96a748362cf9f34e7e5a9dbb26802fb167d50062039b74e11f84a"),
    "holdout": ("1", "7c3b6322849c912f00b9f0e8d8ccf1ca9d59ee711e88688326f3b7d1efeedc49"),
    "tracking": ("2", "7606ed6c243c8f421e1cecb446f46390428019190b906910d11c7d625217a5a7"),
    "tracking-causal": ("1", "7606ed6c243c8f421e1cecb446f46390428019190b906910d11c7d625217a5a7"),
    "validation": ("1", "7dca23a2a05405c8d5d45784f2e219a2e9b41571c29a3be40ad17fd1ae0239b8"),
    "test": ("2", "bcd0315f0a074bc3d239a8041975e7cbb0045d29d18696ff042b65d49f3af802"),
    "stress": ("1", "4e12c1c889dc468b668454ef17e4016a27be63586ae74cac126d0b0e966cce3f"),
}


def suite_names() -> list[str]:
    """The suites' names."""
    return list(SUITES)


def get_suite(name: str, check: bool = True) -> Suite:
    """A suite by name.

    Args:
        name: one of :func:`suite_names`.
        check: refuse a suite whose episodes do not match its version's recorded fingerprint.

    Raises:
        ValueError: for an unknown name or a fingerprint that does not match.
    """
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; valid suites are {suite_names()}")
    suite = SUITES[name]()
    if check and name in FINGERPRINTS:
        version, expected = FINGERPRINTS[name]
        if (suite.version, suite.fingerprint()) != (version, expected):
            raise ValueError(
                f"suite {name!r} version {suite.version} builds to fingerprint "
                f"{suite.fingerprint()[:12]}..., but version {version} is {expected[:12]}...: its "
                "episodes differ from the published ones (a NumPy with other generator streams?)"
            )
    return suite
