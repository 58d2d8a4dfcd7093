"""The one training and tuning distribution: where the agents learn and the controllers are tuned.

Protocol v2 trains every agent (``ballbeam-train``) and tunes every classical controller
(``ballbeam-tune``) on the same episodes' distribution, documented here once. It is a set of the
1 ms env's arguments (:data:`ENV_KWARGS`) and of the rig model's (:data:`RIG`): the trainer passes
them to its vector env, whose rows draw a fresh episode at every reset; the tuner's episodes are
draws of that very env (:func:`draw_episodes`), so both see one distribution, by construction.

| Feature | Distribution |
|---------|--------------|
| start x(0) | uniform in [0.05, -0.1, -0.08, -0.3] - [0.35, 0.1, 0.08, 0.3] (m, m/s, rad, rad/s) |
| ball | m_B uniform in [18, 32] g, R in [8, 10] mm (both of the paper's balls inside) |
| setpoint | constant, uniform in [0.1, 0.3] m (60 %); a sine, square wave, ramp in that range (15, 10, 15 %) |
| force pulse | half the episodes: 0.05-0.2 s long, up to 0.04 N of either sign, from 2 to 16 s |
| motor | one factor for the motor constant K_t = K_b, one for R_a, each uniform within +-10 % of Table I |
| plant | the paper's model (7) in 80 % of the episodes, this project's power-consistent model in 20 % |
| rig | the rig model (ADC, encoder, filters, PWM) always; 0.5 mm noise in half; 0-3 samples of delay |

The evaluation suites (:mod:`ballbeam_gym.lab.suites`, ``validation``/``test``/``stress``) are
built from the same draws and move one or more features outside these ranges by a documented
margin; :data:`BOX` holds the ranges they are measured against. The profiles are
:func:`~ballbeam_gym.scenarios.random_reference`'s, the pulses
:class:`~ballbeam_gym.disturbances.RandomPulse`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..disturbances import NoDisturbance
from ..params import BallBeamParams
from .suites import Episode, disturbance_as_dict

__all__ = [
    "BOX",
    "DISTRIBUTION_SEED",
    "ENV_KWARGS",
    "MOTOR_RANGE",
    "RIG",
    "draw_episodes",
    "episode_of",
]

#: The motor's half-width of randomisation (relative), for K_t = K_b and R_a alike.
MOTOR_RANGE = 0.10
#: The 1 ms env's arguments that draw an episode of the distribution at every reset.
ENV_KWARGS: dict[str, Any] = {
    "x0_low": (0.05, -0.1, -0.08, -0.3),
    "x0_high": (0.35, 0.1, 0.08, 0.3),
    "randomize_ball": True,
    "ball_mass_range": (0.018, 0.032),
    "ball_radius_range": (0.008, 0.010),
    "target": "random",
    "target_range": (0.1, 0.3),
    "reference_mix": {"constant": 0.6, "sine": 0.15, "square": 0.10, "ramp": 0.15},
    "disturbance": "random",
    "randomize_motor": MOTOR_RANGE,
    "model_mix": {"nominal": 0.8, "consistent": 0.2},
}
#: The rig model's arguments (:class:`~ballbeam_gym.wrappers.RigVectorWrapper`).
RIG: dict[str, Any] = {"noise": True, "noise_probability": 0.5, "delay_steps": (0, 3)}
#: The ranges of the distribution, ``(low, high)`` per feature: what the suites' margins are
#: measured from (pulse magnitude in N, motor factors relative, delay in samples).
BOX: dict[str, tuple[float, float]] = {
    "x1": (0.05, 0.35),
    "x2": (-0.1, 0.1),
    "x3": (-0.08, 0.08),
    "x4": (-0.3, 0.3),
    "ball_mass": (0.018, 0.032),
    "ball_radius": (0.008, 0.010),
    "target": (0.1, 0.3),
    "pulse_magnitude": (0.0, 0.04),
    "motor_constant": (1.0 - MOTOR_RANGE, 1.0 + MOTOR_RANGE),
    "armature_resistance": (1.0 - MOTOR_RANGE, 1.0 + MOTOR_RANGE),
    "delay_steps": (0.0, 3.0),
}
#: The generator seed of the tuner's draws (the suites use their own, :mod:`.suites`).
DISTRIBUTION_SEED = 20261217


def _round(value: float, digits: int = 6) -> float:
    return float(round(float(value), digits))


def episode_of(
    scenario: Any, index: int, seed: int, rig: Mapping[str, Any] | None, tags: tuple[str, ...]
) -> Episode:
    """An :class:`~ballbeam_gym.lab.suites.Episode` that replays a drawn scenario.

    Args:
        scenario: the env's :class:`~ballbeam_gym.scenarios.Scenario` of the draw.
        index: the episode's index.
        seed: its reset seed (the rig's noise follows from it).
        rig: the row's rig settings (``{"noise": bool, "delay_steps": int}``), or None.
        tags: labels.
    """
    table = BallBeamParams()
    params = {
        f: _round(getattr(scenario.params, f))
        for f in ("K_t", "K_b", "R_a")
        if getattr(scenario.params, f) != getattr(table, f)
    }
    reference = scenario.reference
    target = _round(reference.value(0.0)) if reference.is_constant else reference.as_dict()
    disturbance = None
    if not isinstance(scenario.disturbance, NoDisturbance):
        disturbance = disturbance_as_dict(scenario.disturbance)
    return Episode(
        index=index,
        x0=tuple(_round(v) for v in scenario.x0),  # type: ignore[arg-type]
        ball={"mass": _round(scenario.ball.mass), "radius": _round(scenario.ball.radius, 7)},
        target=target,
        disturbance=disturbance,
        params=params or None,
        model=None if scenario.model == "nominal" else scenario.model,
        rig=None if rig is None else dict(rig),
        seed=seed,
        tags=tags,
    )


def draw_episodes(
    n: int,
    seed: int = DISTRIBUTION_SEED,
    seconds: float = 20.0,
    env_kwargs: Mapping[str, Any] | None = None,
    rig: Mapping[str, Any] | None = None,
    tags: tuple[str, ...] = ("training",),
) -> list[Episode]:
    """``n`` episodes of the distribution: the draws of the env the trainer runs, row i seeded ``seed + i``.

    Args:
        n: episodes.
        seed: the draws' seed.
        seconds: each episode's length (s).
        env_kwargs: the env's arguments (default :data:`ENV_KWARGS`).
        rig: the rig's (default :data:`RIG`; ``{}`` for no rig model).
        tags: labels of the episodes.

    Returns:
        The episodes, each with explicit reset options and its rig settings, seeded ``seed + i``.
    """
    from ..vector_env import BallBeamVectorEnv
    from ..wrappers import RigVectorWrapper

    kwargs = dict(ENV_KWARGS if env_kwargs is None else env_kwargs)
    rig = dict(RIG if rig is None else rig)
    base = BallBeamVectorEnv(n, episode_seconds=seconds, backend="python", **kwargs)
    venv: Any = RigVectorWrapper(base, **rig) if rig else base
    venv.reset(seed=seed)
    episodes = []
    for i, scenario in enumerate(base.scenarios):
        row_rig = None
        if rig:
            delay = venv.delay if isinstance(venv.delay, int) else int(venv.delay[i])
            row_rig = {"noise": bool(venv._row_noisy[i]), "delay_steps": delay}
        episodes.append(episode_of(scenario, i, seed + i, row_rig, tags))
    return [e if e.seconds == seconds else _with_seconds(e, seconds) for e in episodes]


def _with_seconds(e: Episode, seconds: float) -> Episode:
    import dataclasses

    return dataclasses.replace(e, seconds=seconds)
