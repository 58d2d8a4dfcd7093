"""The real rig's sensors and actuator as Gymnasium wrappers: ADC, encoder, velocity estimates, PWM.

The paper's controllers ran on a DSP/FPGA rig sampled at 1 ms (Section V-B, Figs. 16-17): the FPGA
reads the ball-position sensor through an A/D converter and the motor through an encoder, and drives
the motor by PWM. The paper gives none of their resolutions; the defaults below are those of such
a rig, each configurable.

| Element | Default | Resolution | Why |
|---------|---------|------------|-----|
| Ball-position ADC | 12 bits over [0, l] | 0.098 mm | a DSP/FPGA board's ADC; the sensor spans the beam |
| Position noise | off; 0.5 mm rms with ``noise=True`` | - | a resistive or optical ball track |
| Encoder | 2000 counts/rev, motor shaft | 7.5e-5 rad of x3 | 500-line quadrature: the "motor speed encoder" of V-B |
| Velocities | difference + 1st-order low-pass | 25 Hz ball, 50 Hz beam | raw differences of a 0.1 mm grid jump by 0.1 m/s |
| PWM | 10 bits, sign and magnitude, +-u_max | 11.7 mV at 12 V | a 1024-count FPGA PWM (20 kHz from 20 MHz) |
| Dead zone | 0 V (off) | - | optional: smaller voltages do not move the motor |
| Delay | 0 samples (off); or drawn per episode | 1 ms each | optional: the DSP's computation time |

The encoder counts the motor angle ``theta_m = n theta`` (gear ratio n); the large gear's angle
theta and the beam angle follow from ``d sin(theta) = l sin(alpha)``:
``x3 = asin((d / l) sin(counts * 2 pi / (cpr * n)))``. It is zeroed with the beam level.

Each element is one function of this module, written once on the elementwise helpers of
:mod:`ballbeam_gym._xp`: :func:`adc_reading`, :func:`encoder_angle`, :func:`velocity_estimate`,
:func:`pwm_voltage` and :func:`delay_line`. The single-env wrappers :class:`RigSensors`,
:class:`RigActuator` and :class:`RigWrapper` call them on floats; :class:`RigVectorWrapper` calls
them on arrays, one entry per row of a :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`, and
row i equals ``RigWrapper(BallBeamEnv(...))`` reset with ``seed + i``, observation for observation,
across autoresets (tested).

The wrappers keep the env's observation layout: x1..x4 are measured, ``y_d`` (and, in
``BallBeam-v1``'s observation, its derivatives and preview) is known exactly, so every controller and
agent runs on them unchanged; ``info["true_observation"]`` has what the env
itself observed, and ``info["voltage"]`` the voltage the motor actually got. Every argument is
checked: numbers must be real numbers, flags real bools.

**Randomness.** Everything random comes from the env's generator (``env.np_random``; row i of the
vector env: ``venv.unwrapped._rngs[i]``, the generator its episodes are drawn from), so a seed fixes
the noisy trajectory. At each reset, in this order: the env draws its episode (the scenario), the
actuator draws the episode's delay (only if ``delay_steps`` is a pair ``(low, high)``, one
``integers(low, high, endpoint=True)``), the sensors draw whether the episode is noisy (only with
``noise_probability`` set, one ``random()``) and the noise of the first measurement; then one
``standard_normal()`` per measurement (only in a noisy episode, with ``position_noise_std > 0``;
otherwise nothing is drawn).

Example:
    >>> import gymnasium as gym, ballbeam_gym
    >>> from ballbeam_gym.wrappers import RigWrapper
    >>> env = RigWrapper(gym.make("BallBeam-v0", case=1))
    >>> env = RigWrapper(gym.make("BallBeam-v0"), adc_bits=10, pwm_bits=8, noise=True, delay_steps=1)
    >>> env = RigWrapper(gym.make("BallBeam-v0"), delay_steps=(0, 3))   # 0-3 samples per episode
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorWrapper

from ._xp import asin, clip, sign, sin, where
from .env import observation_bounds, resolve_backend
from .params import BallBeamParams
from .validation import describe, flag, integer, real, reals
from .vector_env import BallBeamVectorEnv

__all__ = [
    "MAX_DELAY_STEPS",
    "MAX_ENCODER_CPR",
    "RigActuator",
    "RigSensors",
    "RigVectorWrapper",
    "RigWrapper",
    "adc_reading",
    "delay_line",
    "encoder_angle",
    "pwm_voltage",
    "velocity_estimate",
]

_SENSOR_KEYS = (
    "position_range",
    "position_noise_std",
    "noise_probability",
    "encoder_cpr",
    "velocity_cutoff_hz",
    "velocity_estimation",
)
_ACTUATOR_KEYS = ("dead_zone",)
_RIG_ARGUMENTS = ("adc_bits", "pwm_bits", "noise", "delay_steps", *_SENSOR_KEYS, *_ACTUATOR_KEYS)
#: The longest computation delay (control periods): the rig's is 0-3. 100 periods are 0.1 s at
#: 1 ms and 2 s at 20 ms, longer than the ball takes to roll off a tilted beam; the delay line
#: holds that many commands per row and is walked once per step (docs/limits.md).
MAX_DELAY_STEPS = 100
#: The most encoder counts per motor revolution: 2^32, a 32-bit counter (catalogue encoders have
#: up to 2^24); beyond, the count's angle underflows toward 0 (docs/limits.md).
MAX_ENCODER_CPR = 2**32


# --- the rig's elements, one function each, on floats (one env) or arrays (rows) ------------------
def _rint(x: Any) -> Any:
    """The nearest integer, ties to even, elementwise: :func:`round` on floats, ``numpy.rint`` else."""
    return round(x) if isinstance(x, float) else np.rint(x)


def adc_reading(x1_m: Any, low_m: float, high_m: float, lsb_m: float, noise_m: Any = 0.0) -> Any:
    """The ADC's reading of the ball position (m): the position plus noise, saturated, quantised.

    Args:
        x1_m: ball position (m).
        low_m: the sensor's lower end (m), code 0.
        high_m: its upper end (m); readings saturate at both ends.
        lsb_m: one code (m), ``(high - low) / (2^bits - 1)``.
        noise_m: the noise sample added before quantisation (m), 0 without noise.

    Returns:
        ``low + code * lsb`` with the nearest code (ties to even).
    """
    code = _rint((clip(x1_m + noise_m, low_m, high_m) - low_m) / lsb_m)
    return low_m + code * lsb_m


def encoder_angle(x3_rad: Any, l_over_d: float, d_over_l: float, count_rad: float) -> Any:
    """The beam angle from the motor encoder's counts (rad).

    The gear's angle ``theta = asin((l/d) sin(x3))`` (from ``d sin(theta) = l sin(x3)``) is counted
    in steps of ``count_rad = 2 pi / (cpr n)``; the reading is the beam angle of the nearest count,
    ``asin((d/l) sin(counts * count_rad))``.

    Args:
        x3_rad: beam angle (rad).
        l_over_d: l / d.
        d_over_l: d / l.
        count_rad: the gear's angle per encoder count (rad).

    Returns:
        The measured beam angle (rad).
    """
    theta = asin(clip(l_over_d * sin(x3_rad), -1.0, 1.0))
    counts = _rint(theta / count_rad)
    return asin(d_over_l * sin(counts * count_rad))


def velocity_estimate(estimate: Any, now: Any, before: Any, gain: float, dt_s: float) -> Any:
    """One sample of the velocity estimator: the backward difference through a first-order low-pass.

    Args:
        estimate: the previous estimate.
        now: this sample's measurement.
        before: the previous sample's measurement.
        gain: the low-pass's gain per sample, ``1 - exp(-2 pi f_c dt)``.
        dt_s: the sampling period (s).

    Returns:
        The new estimate, ``estimate + gain ((now - before) / dt - estimate)``.
    """
    return estimate + gain * ((now - before) / dt_s - estimate)


def pwm_voltage(u_v: Any, u_max_v: float, dead_zone_v: float, lsb_v: float) -> Any:
    """The voltage the PWM stage produces for a command: saturation, dead zone, duty grid (V).

    Args:
        u_v: the commanded voltage (V).
        u_max_v: the supply (V); the command saturates at ``+-u_max``.
        dead_zone_v: commands with ``|u| < dead_zone`` give 0 V.
        lsb_v: one duty step (V), ``u_max / (2^bits - 1)``; sign and magnitude.

    Returns:
        ``sign(u) * k * lsb`` with the nearest duty count k (ties to even), or 0 in the dead zone.
    """
    u = clip(u_v, -u_max_v, u_max_v)
    magnitude = abs(u)
    return where(magnitude < dead_zone_v, 0.0, sign(u) * (_rint(magnitude / lsb_v) * lsb_v))


def delay_line(command: Any, line: tuple[Any, ...], delay: Any) -> tuple[Any, tuple[Any, ...]]:
    """The command the motor gets ``delay`` samples after it was issued.

    Args:
        command: this sample's command (V).
        line: the last ``len(line)`` commands, newest first (0 V before the episode's first).
        delay: samples of delay, ``0 <= delay <= len(line)``.

    Returns:
        ``(applied, line)``: the command of ``delay`` samples ago (this one for 0) and the line
        one sample on.
    """
    applied = command
    for samples, past in enumerate(line, start=1):
        applied = where(delay == samples, past, applied)
    return applied, (command, *line[:-1]) if line else ()


def _draw_delay(rng: np.random.Generator, low: int, high: int) -> int:
    """An episode's delay (samples), uniform in ``[low, high]``."""
    return int(rng.integers(low, high, endpoint=True))


#: The keys of the reset option ``"rig"``: an episode's rig fixed instead of drawn.
RIG_OPTION_KEYS = ("noise", "delay_steps")


def _rig_option(options: Mapping[str, Any] | None, key: str) -> tuple[Any, dict[str, Any] | None]:
    """Take ``options["rig"][key]`` out of the reset options.

    Returns:
        ``(value or None, options without it)``: the options to pass on (``"rig"`` dropped once
        empty), never the caller's dict.
    """
    if options is None or "rig" not in options:
        return None, None if options is None else dict(options)
    rig = options["rig"]
    if not isinstance(rig, Mapping) or not set(rig) <= set(RIG_OPTION_KEYS):
        extra = sorted(set(rig) - set(RIG_OPTION_KEYS)) if isinstance(rig, Mapping) else None
        raise ValueError(
            f"options['rig'] must be a mapping with keys among {list(RIG_OPTION_KEYS)}, got "
            f"{describe(rig) if extra is None else f'the unknown key(s) {extra}'}"
        )
    rest = {k: v for k, v in rig.items() if k != key}
    out = {k: v for k, v in options.items() if k != "rig"}
    if rest:
        out["rig"] = rest
    return rig.get(key), out


def _episode_delay(value: Any, line_length: int) -> int:
    """An episode's fixed delay (samples) from the reset option, within the delay line."""
    return integer(
        value, "options['rig']['delay_steps']", low=0, high=line_length,
        why="the wrapper's delay line: delay_steps (or the top of its range)",
    )  # fmt: skip


def _episode_noise(value: Any, noisy: bool) -> bool:
    """Whether an episode's readings are noisy, from the reset option; needs a noisy wrapper."""
    on = flag(value, "options['rig']['noise']")
    if on and not noisy:
        raise ValueError(
            "options['rig']['noise'] = True needs a wrapper built with noise=True (and a "
            "position_noise_std > 0)"
        )
    return on


@functools.cache
def _encoder_rows() -> Any:
    """:func:`encoder_angle` compiled over rows by Numba, or None without Numba.

    NumPy's array arcsine may differ from :func:`math.asin` (libm) in the last bit (it does on
    AVX-512 machines, in about 8 % of arguments); compiled, the rows run libm's, as the single
    wrapper does, so that they equal it bit for bit.
    """
    if resolve_backend("auto") != "numba":
        return None
    import numba
    from numba.extending import overload, register_jitable

    from . import _numba  # noqa: F401  (registers the scalar implementations of _xp)

    overload(_rint)(lambda x: lambda x: round(x))
    register_jitable(encoder_angle)

    @numba.njit
    def rows(
        x3: np.ndarray, l_over_d: float, d_over_l: float, count: float, out: np.ndarray
    ) -> None:  # pragma: no cover - compiled
        for i in range(x3.shape[0]):
            out[i] = encoder_angle(x3[i], l_over_d, d_over_l, count)

    return rows


# --- argument checks ------------------------------------------------------------------------------
def _is_pair(value: Any) -> bool:
    return isinstance(value, (tuple, list, np.ndarray)) and np.shape(value) == (2,)


def _delay_steps(value: Any) -> int | tuple[int, int]:
    """``delay_steps``: an integer or a pair, within ``[0, MAX_DELAY_STEPS]``."""
    try:
        if not _is_pair(value):
            return integer(value, "delay_steps", low=0, high=MAX_DELAY_STEPS)
        low, high = (integer(v, "delay_steps", low=0, high=MAX_DELAY_STEPS) for v in value)
        if low > high:
            raise ValueError("low > high")
        return low, high
    except ValueError:
        raise ValueError(
            f"delay_steps must be an integer in [0, {MAX_DELAY_STEPS}] or a pair (low, high) of "
            f"integers with 0 <= low <= high <= {MAX_DELAY_STEPS} (drawn per episode), got "
            f"{describe(value)} (MAX_DELAY_STEPS; see docs/limits.md)"
        ) from None


def _split_rig_kwargs(
    owner: str, kwargs: Mapping[str, Any]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The sensor and the actuator arguments among ``kwargs``."""
    unknown = set(kwargs) - set(_SENSOR_KEYS) - set(_ACTUATOR_KEYS)
    if unknown:
        raise ValueError(
            f"unknown {owner} argument(s) {sorted(unknown)}; valid are {list(_RIG_ARGUMENTS)}"
        )
    sensors = {k: v for k, v in kwargs.items() if k in _SENSOR_KEYS}
    actuator = {k: v for k, v in kwargs.items() if k in _ACTUATOR_KEYS}
    return sensors, actuator


class _SensorSettings:
    """The sensor arguments, validated the same way by :class:`RigSensors` and the vector wrapper."""

    def _configure_sensors(
        self,
        params: BallBeamParams,
        dt: float,
        *,
        adc_bits: int = 12,
        position_range: tuple[float, float] | None = None,
        noise: bool = False,
        position_noise_std: float = 5e-4,
        encoder_cpr: int = 2000,
        velocity_cutoff_hz: tuple[float, float] = (25.0, 50.0),
        velocity_estimation: bool = True,
        noise_probability: float | None = None,
    ) -> None:
        self.adc_bits = integer(adc_bits, "adc_bits", low=1, high=24)
        if position_range is None:
            lo, hi = 0.0, float(params.l)
        else:
            bad = (
                "position_range must be None or (low, high), real numbers with low < high in m, "
                f"got {describe(position_range)}"
            )
            if not _is_pair(position_range):
                raise ValueError(bad)
            low, high = observation_bounds(params, np.float64)
            lo, hi = reals(
                position_range, "position_range", size=2, low=float(low[0]), high=float(high[0]),
                unit="m", why="inside the observation's x1 bounds, beyond which x1 is clipped",
            )  # fmt: skip
            if not lo < hi:
                raise ValueError(bad)
        self.position_range = (lo, hi)
        self.noise = flag(noise, "noise")
        self.position_noise_std = real(
            position_noise_std, "position_noise_std", low=0.0, high=float(params.l), unit="m",
            why="at most the beam's length",
        )  # fmt: skip
        self.encoder_cpr = integer(
            encoder_cpr, "encoder_cpr", low=1, high=MAX_ENCODER_CPR, why="MAX_ENCODER_CPR"
        )
        self.velocity_estimation = flag(velocity_estimation, "velocity_estimation")
        if not _is_pair(velocity_cutoff_hz):
            raise ValueError(
                f"velocity_cutoff_hz must be (ball Hz, beam Hz), got {describe(velocity_cutoff_hz)}"
            )
        self.velocity_cutoff_hz = reals(
            velocity_cutoff_hz, "velocity_cutoff_hz", size=2, low=0.0, low_open=True, unit="Hz"
        )
        self.position_lsb = (hi - lo) / (2**self.adc_bits - 1)
        self._d_over_l = params.d / params.l
        self._l_over_d = params.l / params.d
        self._count = 2.0 * math.pi / (self.encoder_cpr * params.n)  # large-gear angle per count
        self._gains = tuple(
            1.0 - math.exp(-2.0 * math.pi * fc * dt) for fc in self.velocity_cutoff_hz
        )
        self._dt = dt
        self._noisy = self.noise and self.position_noise_std > 0.0
        if noise_probability is not None:
            if not self.noise:
                raise ValueError(
                    "noise_probability is the share of episodes with the position noise on: it "
                    "needs noise=True"
                )
            noise_probability = real(noise_probability, "noise_probability", low=0.0, high=1.0)
        self.noise_probability = noise_probability

    def _draw_noisy(self, rng: np.random.Generator) -> bool:
        """Whether this episode's readings are noisy: a draw when ``noise_probability`` is set."""
        if self.noise_probability is None:
            return self._noisy
        return self._noisy and bool(rng.random() < self.noise_probability)


class _ActuatorSettings:
    """The actuator arguments, validated the same way by :class:`RigActuator` and the vector wrapper."""

    def _configure_actuator(
        self,
        params: BallBeamParams,
        *,
        pwm_bits: int = 10,
        dead_zone: float = 0.0,
        delay_steps: int | tuple[int, int] = 0,
    ) -> None:
        self.u_max = float(params.u_max)
        self.pwm_bits = integer(pwm_bits, "pwm_bits", low=1, high=24)
        self.dead_zone = real(
            dead_zone, "dead_zone", low=0.0, high=self.u_max, high_open=True, unit="V",
            why="below the supply u_max",
        )  # fmt: skip
        self.delay_steps: int | tuple[int, int] = _delay_steps(delay_steps)
        if isinstance(self.delay_steps, tuple):
            self._delay_range: tuple[int, int] | None = self.delay_steps
            self._line_length = self.delay_steps[1]
        else:
            self._delay_range = None
            self._line_length = self.delay_steps
        self.voltage_lsb = self.u_max / (2**self.pwm_bits - 1)


# --- the single-env wrappers ----------------------------------------------------------------------
class RigSensors(_SensorSettings, gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """The rig's measurements: ADC ball position, encoder beam angle, filtered velocity estimates.

    Velocities are backward differences of the quantised signals at the control period, smoothed by
    a first-order low-pass (a DSP's usual estimator); they start at 0 at each reset.

    Args:
        env: a ``BallBeam-v0`` env (possibly wrapped).
        adc_bits: resolution of the ball-position ADC, 1-24 bits.
        position_range: the sensor's range ``(low, high)`` in m, default ``(0, l)``, within the
            observation's x1 bounds ``[-l/4, 5l/4]``; readings saturate at its ends.
        noise: add Gaussian noise to the position reading before quantisation (a bool).
        position_noise_std: its standard deviation (m), in ``[0, l]``.
        encoder_cpr: encoder counts per motor revolution, in ``[1, MAX_ENCODER_CPR]``.
        velocity_cutoff_hz: cut-off frequencies (Hz) of the low-pass filters of the ball and the beam
            velocity estimates.
        velocity_estimation: estimate x2 and x4 from the measurements (the rig); ``False`` passes the
            env's true velocities through (to study the other elements alone).
        noise_probability: with ``noise=True``, the share of episodes whose readings are noisy
            (drawn at each reset, after the delay); None: every episode.

    Example:
        >>> env = RigSensors(gym.make("BallBeam-v0", case=1), adc_bits=10)
    """

    def __init__(
        self,
        env: gym.Env,
        adc_bits: int = 12,
        position_range: tuple[float, float] | None = None,
        noise: bool = False,
        position_noise_std: float = 5e-4,
        encoder_cpr: int = 2000,
        velocity_cutoff_hz: tuple[float, float] = (25.0, 50.0),
        velocity_estimation: bool = True,
        noise_probability: float | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, adc_bits=adc_bits, position_range=position_range, noise=noise,
            position_noise_std=position_noise_std, encoder_cpr=encoder_cpr,
            velocity_cutoff_hz=velocity_cutoff_hz, velocity_estimation=velocity_estimation,
            noise_probability=noise_probability,
        )  # fmt: skip
        gym.ObservationWrapper.__init__(self, env)
        self._configure_sensors(
            env.unwrapped.params, env.unwrapped.dt, adc_bits=adc_bits,
            position_range=position_range, noise=noise, position_noise_std=position_noise_std,
            encoder_cpr=encoder_cpr, velocity_cutoff_hz=velocity_cutoff_hz,
            velocity_estimation=velocity_estimation, noise_probability=noise_probability,
        )  # fmt: skip
        self._previous: tuple[float, float] | None = None
        self._velocity = (0.0, 0.0)
        self._episode_noisy = self._noisy

    # --- the measurements ------------------------------------------------------------------------
    def measure_position(self, x1: float) -> float:
        """The ADC reading of the ball position (m): (noise,) saturation, quantisation."""
        noise = 0.0
        if self._episode_noisy:
            noise = self.position_noise_std * float(self.np_random.standard_normal())
        lo, hi = self.position_range
        return adc_reading(float(x1), lo, hi, self.position_lsb, noise)

    def measure_angle(self, x3: float) -> float:
        """The beam angle from the motor encoder's counts (rad)."""
        return encoder_angle(float(x3), self._l_over_d, self._d_over_l, self._count)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env and the velocity estimators (they start at 0).

        ``options["rig"]["noise"]`` (a bool) fixes whether this episode's readings are noisy
        instead of drawing it (``noise_probability``); True needs ``noise=True``. The other
        options go to the env.
        """
        fixed, options = _rig_option(options, "noise")
        episode_noisy = None if fixed is None else _episode_noise(fixed, self._noisy)
        obs, info = self.env.reset(seed=seed, options=options)
        self._previous = None
        self._velocity = (0.0, 0.0)
        self._episode_noisy = (
            self._draw_noisy(self.np_random) if episode_noisy is None else episode_noisy
        )
        info["true_observation"] = obs
        return self.observation(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        """Step the env; the measured observation, the true one in ``info["true_observation"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["true_observation"] = obs
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The measured observation: x1..x4 measured; y_d (and v1's derivatives, preview) exact."""
        x1, x2, x3, x4, *reference = observation.tolist()
        p, a = self.measure_position(x1), self.measure_angle(x3)
        if not self.velocity_estimation:
            return np.array((p, x2, a, x4, *reference), dtype=np.float32)
        if self._previous is not None:
            (p0, a0), (v_ball, v_beam) = self._previous, self._velocity
            self._velocity = (
                velocity_estimate(v_ball, p, p0, self._gains[0], self._dt),
                velocity_estimate(v_beam, a, a0, self._gains[1], self._dt),
            )
        self._previous = (p, a)
        return np.array((p, self._velocity[0], a, self._velocity[1], *reference), dtype=np.float32)


class RigActuator(_ActuatorSettings, gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """The rig's motor drive: saturation at the supply, dead zone, PWM duty grid, computation delay.

    The command is saturated at ``+-u_max``, zeroed inside the dead zone, and quantised to the
    sign-and-magnitude duty grid ``u_max * k / (2^pwm_bits - 1)``; the motor gets it
    ``delay`` samples later (0 V before the first command arrives). ``delay_steps`` fixes the
    delay, or draws it per episode from the env's ``np_random`` right after the env's reset.

    Args:
        env: a ``BallBeam-v0`` env (possibly wrapped).
        pwm_bits: duty resolution, 1-24 bits.
        dead_zone: voltages with ``|u| < dead_zone`` give 0 V (V), in ``[0, u_max)``.
        delay_steps: computation delay in whole control periods, an integer in
            ``[0, MAX_DELAY_STEPS]`` (100), or a pair ``(low, high)`` of such integers: the delay
            is drawn uniformly in ``[low, high]`` per episode (``self.delay`` holds the episode's).

    Example:
        >>> env = RigActuator(gym.make("BallBeam-v0", case=1), pwm_bits=8, delay_steps=1)
    """

    def __init__(
        self,
        env: gym.Env,
        pwm_bits: int = 10,
        dead_zone: float = 0.0,
        delay_steps: int | tuple[int, int] = 0,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, pwm_bits=pwm_bits, dead_zone=dead_zone, delay_steps=delay_steps
        )
        gym.ActionWrapper.__init__(self, env)
        self._configure_actuator(
            env.unwrapped.params, pwm_bits=pwm_bits, dead_zone=dead_zone, delay_steps=delay_steps
        )
        self.delay = self._line_length if self._delay_range is None else self._delay_range[0]
        self._line: tuple[float, ...] = (0.0,) * self._line_length

    def quantise(self, u: float) -> float:
        """Saturation, dead zone and the duty grid (V)."""
        return pwm_voltage(float(u), self.u_max, self.dead_zone, self.voltage_lsb)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env, draw the episode's delay (for a range) and empty the delay line.

        ``options["rig"]["delay_steps"]`` (an integer in ``[0, len(line)]``) fixes the episode's
        delay instead of drawing it. The other options go to the env.
        """
        fixed, options = _rig_option(options, "delay_steps")
        delay = None if fixed is None else _episode_delay(fixed, self._line_length)
        obs, info = self.env.reset(seed=seed, options=options)
        if delay is not None:
            self.delay = delay
        elif self._delay_range is not None:
            self.delay = _draw_delay(self.np_random, *self._delay_range)
        self._line = (0.0,) * self._line_length
        return obs, info

    def action(self, action: Any) -> np.ndarray:
        """The voltage the motor gets this sample."""
        raw = np.asarray(action)
        u = raw.astype(np.float64).reshape(-1) if raw.dtype.kind in "fiu" else None
        if u is None or u.shape != (1,) or not math.isfinite(u[0]):
            raise ValueError(
                f"action must be one finite real voltage (V), shape (1,), got {action!r}"
            )
        applied, self._line = delay_line(self.quantise(u[0]), self._line, self.delay)
        return np.array([applied], dtype=np.float64)


class RigWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The whole rig: :class:`RigSensors` around :class:`RigActuator` around the env.

    Args:
        env: a ``BallBeam-v0`` env (possibly wrapped).
        adc_bits: see :class:`RigSensors`.
        pwm_bits: see :class:`RigActuator`.
        noise: see :class:`RigSensors`.
        delay_steps: see :class:`RigActuator` (an integer, or a range drawn per episode).
        **kwargs: the other arguments of :class:`RigSensors` and :class:`RigActuator`.

    Example:
        >>> env = RigWrapper(gym.make("BallBeam-v0", case=1))
    """

    def __init__(
        self,
        env: gym.Env,
        adc_bits: int = 12,
        pwm_bits: int = 10,
        noise: bool = False,
        delay_steps: int | tuple[int, int] = 0,
        **kwargs: Any,
    ) -> None:
        sensor_kwargs, actuator_kwargs = _split_rig_kwargs("RigWrapper", kwargs)
        actuator = RigActuator(env, pwm_bits=pwm_bits, delay_steps=delay_steps, **actuator_kwargs)
        sensors = RigSensors(actuator, adc_bits=adc_bits, noise=noise, **sensor_kwargs)
        gym.utils.RecordConstructorArgs.__init__(
            self,
            adc_bits=adc_bits,
            pwm_bits=pwm_bits,
            noise=noise,
            delay_steps=delay_steps,
            **kwargs,
        )
        gym.Wrapper.__init__(self, sensors)
        self.sensors = sensors
        self.actuator = actuator


# --- the vector wrapper ---------------------------------------------------------------------------
class RigVectorWrapper(_SensorSettings, _ActuatorSettings, VectorWrapper):
    """The whole rig on every row of a :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`.

    Row i equals ``RigWrapper(BallBeamEnv(**kwargs), **rig)`` reset with ``seed + i``, observation
    for observation, across terminations and autoresets in every autoreset mode: the same element
    functions on arrays, each row's noise and delay drawn from that row's generator
    (``venv.unwrapped._rngs[i]``) in the single wrapper's order. In ``NEXT_STEP`` mode a row the
    env resets on a step ignores the step's command and restarts its filters and delay line; in
    ``SAME_STEP`` mode a finished row's last observation is measured with its filters as they were,
    into ``infos["final_obs"]``, before they restart for the new episode.

    The encoder's arcsine runs compiled by Numba when it is installed (libm's, as the single
    wrapper's :func:`math.asin`); without Numba NumPy's, which may differ in the last bit.

    Infos: the env's, ``voltage`` the voltage the motor got, plus ``true_observation``, the env's
    own observations ``(num_envs, 5)`` (with its ``_true_observation`` mask); ``final_obs`` holds
    the measured final observations.

    Args:
        env: a :class:`~ballbeam_gym.vector_env.BallBeamVectorEnv`, possibly wrapped.
        adc_bits: see :class:`RigSensors`.
        pwm_bits: see :class:`RigActuator`.
        noise: see :class:`RigSensors`.
        delay_steps: see :class:`RigActuator`; a range draws one delay per row and episode.
        **kwargs: the other arguments of :class:`RigSensors` and :class:`RigActuator`.

    Raises:
        ValueError: for bad arguments (as :class:`RigWrapper`) or an env that is not a
            ``BallBeamVectorEnv``.

    Example:
        >>> from ballbeam_gym.vector_env import BallBeamVectorEnv
        >>> envs = RigVectorWrapper(BallBeamVectorEnv(256), noise=True, delay_steps=(0, 3))
        >>> obs, infos = envs.reset(seed=0)
    """

    def __init__(
        self,
        env: gym.vector.VectorEnv,
        adc_bits: int = 12,
        pwm_bits: int = 10,
        noise: bool = False,
        delay_steps: int | tuple[int, int] = 0,
        **kwargs: Any,
    ) -> None:
        sensor_kwargs, actuator_kwargs = _split_rig_kwargs("RigVectorWrapper", kwargs)
        base = getattr(env, "unwrapped", None)
        if not isinstance(base, BallBeamVectorEnv):
            raise ValueError(
                f"RigVectorWrapper needs a BallBeamVectorEnv (possibly wrapped), got {env!r}"
            )
        VectorWrapper.__init__(self, env)
        self._configure_actuator(
            base.params, pwm_bits=pwm_bits, delay_steps=delay_steps, **actuator_kwargs
        )
        self._configure_sensors(
            base.params, base.dt, adc_bits=adc_bits, noise=noise, **sensor_kwargs
        )
        self._base = base
        self._encoder = _encoder_rows()
        n = self.num_envs
        self.delay: int | np.ndarray = (
            self._line_length
            if self._delay_range is None
            else np.full(n, self._delay_range[0], dtype=np.int64)
        )
        self._line: tuple[np.ndarray, ...] = tuple(np.zeros(n) for _ in range(self._line_length))
        self._p = np.zeros(n)  # last measured position and angle
        self._a = np.zeros(n)
        self._v_ball = np.zeros(n)  # velocity estimates
        self._v_beam = np.zeros(n)
        width = base.single_observation_space.shape[0]
        self._obs = np.zeros((n, width), dtype=np.float32)  # last measured observations
        self._row_noisy = np.full(n, self._noisy)  # whether each row's episode is noisy
        self._ended = np.zeros(n, dtype=bool)  # rows the env resets on the next step (NEXT_STEP)
        self._started = False

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env's rows (all, or ``options["reset_mask"]``) and their rig.

        Args:
            seed: as :meth:`BallBeamVectorEnv.reset`.
            options: as :meth:`BallBeamVectorEnv.reset`.

        Returns:
            ``(observations, infos)``: measured observations (rows not reset keep their last
            ones) and the env's infos with ``true_observation``.
        """
        fixed_noise, options = _rig_option(options, "noise")
        fixed_delay, options = _rig_option(options, "delay_steps")
        noise = self._per_row(fixed_noise, "noise", lambda v: _episode_noise(v, self._noisy))
        delay = self._per_row(
            fixed_delay, "delay_steps", lambda v: _episode_delay(v, self._line_length)
        )
        obs, infos = self.env.reset(seed=seed, options=options)
        mask = None if options is None else options.get("reset_mask")
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        self._obs = self._obs.copy()
        self._obs[rows] = self._begin(rows, obs, noise, delay)
        self._ended[rows] = False
        self._started = True
        return self._obs, self._with_truth(infos, obs)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Drive every row's motor with its command and measure the rows.

        Args:
            actions: commanded volts, shape ``(num_envs, 1)`` (or ``(num_envs,)``), real numbers.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``, the observations
            measured.

        Raises:
            ValueError: for actions of another shape, dtype, or with non-finite entries; nothing
                changes then.
            RuntimeError: before the first reset.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        raw = np.asarray(actions)
        if raw.dtype.kind not in "fiu" or raw.shape not in ((n, 1), (n,)):
            raise ValueError(
                f"actions must be real voltages (V) of shape ({n}, 1), got an array of dtype "
                f"{raw.dtype} and shape {raw.shape}"
            )
        u = raw.astype(np.float64).reshape(n)
        if not np.isfinite(u).all():
            raise ValueError(
                f"actions must be finite voltages (V); rows {np.flatnonzero(~np.isfinite(u)).tolist()} "
                "are not"
            )
        command = pwm_voltage(u, self.u_max, self.dead_zone, self.voltage_lsb)
        applied, line = delay_line(command, self._line, self.delay)
        mode = self._base.autoreset_mode
        # The single wrapper measures a finished row before its reset draws the next episode; in
        # SAME_STEP mode that reset happens inside the env's step, so the noise is drawn first.
        noise_first = self._noise() if mode == AutoresetMode.SAME_STEP else None
        obs, rewards, terminated, truncated, infos = self.env.step(applied.reshape(n, 1))
        self._line = line
        done = terminated | truncated
        if mode == AutoresetMode.SAME_STEP:
            if done.any():
                rows = np.flatnonzero(done)
                final = self._measure(infos["final_obs"], noise_first)
                measured = final.copy()
                measured[rows] = self._begin(rows, obs)
                infos = {**infos, "final_obs": final}
            else:
                measured = self._measure(obs, noise_first)
        else:
            restart = self._ended if mode == AutoresetMode.NEXT_STEP else None
            if restart is not None and restart.any():
                rows = np.flatnonzero(restart)
                noise = None
                if self._noisy:  # the restarting rows draw theirs after their delay, in _begin
                    noise = np.zeros(n)
                    steady = np.flatnonzero(~restart)
                    noise[steady] = self._noise(steady)
                measured = self._measure(obs, noise)
                measured[rows] = self._begin(rows, obs)
            else:
                measured = self._measure(obs, self._noise())
            self._ended = done
        self._obs = measured
        return measured, rewards, terminated, truncated, self._with_truth(infos, obs)

    # --- helpers ----------------------------------------------------------------------------------
    def _per_row(self, value: Any, key: str, check: Any) -> list[Any] | None:
        """A ``options["rig"]`` entry as one checked value per row (a scalar serves every row)."""
        if value is None:
            return None
        n = self.num_envs
        if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, str):
            values = list(value)
            if len(values) != n:
                raise ValueError(
                    f"options['rig']['{key}'] must hold one value per row ({n}), got {len(values)}"
                )
        else:
            values = [value] * n
        return [check(v.item() if isinstance(v, np.generic) else v) for v in values]

    def _noise(self, rows: np.ndarray | None = None) -> np.ndarray | None:
        """One noise sample (m) per row (all rows, or ``rows``), from the row's generator.

        Only the rows whose episode is noisy draw (their sample; the others 0), as the single
        wrapper draws only in a noisy episode.
        """
        if not self._noisy:
            return None
        rngs = self._base._rngs
        index = np.arange(self.num_envs) if rows is None else np.asarray(rows, dtype=np.int64)
        noisy = self._row_noisy[index]
        samples = np.zeros(len(index))
        # one Python call per noisy row is the price of a generator per row (the single env's)
        samples[noisy] = [rngs[i].standard_normal() for i in index[noisy].tolist()]
        return self.position_noise_std * samples

    def _angles(self, x3: np.ndarray) -> np.ndarray:
        if self._encoder is None:
            return encoder_angle(x3, self._l_over_d, self._d_over_l, self._count)
        out = np.empty_like(x3)
        self._encoder(x3, self._l_over_d, self._d_over_l, self._count, out)
        return out

    def _measure(self, true_obs: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """Every row's measured observation; the velocity estimators advance one sample."""
        x = true_obs.astype(np.float64)
        lo, hi = self.position_range
        p = adc_reading(x[:, 0], lo, hi, self.position_lsb, 0.0 if noise is None else noise)
        a = self._angles(np.ascontiguousarray(x[:, 2]))
        if self.velocity_estimation:
            self._v_ball = velocity_estimate(self._v_ball, p, self._p, self._gains[0], self._dt)
            self._v_beam = velocity_estimate(self._v_beam, a, self._a, self._gains[1], self._dt)
            x[:, 1], x[:, 3] = self._v_ball, self._v_beam
        self._p, self._a = p, a
        x[:, 0], x[:, 2] = p, a
        return x.astype(np.float32)

    def _begin(
        self,
        rows: np.ndarray,
        true_obs: np.ndarray,
        noise: list[bool] | None = None,
        delay: list[int] | None = None,
    ) -> np.ndarray:
        """Start the rig of the rows the env has just reset: their delay, delay line, filters.

        Args:
            rows: the rows.
            true_obs: the env's observations, all rows.
            noise: each row's noise on/off for the episode (the reset option), else drawn.
            delay: each row's delay for the episode (the reset option), else drawn.

        Returns:
            The rows' first measured observations.
        """
        rngs = self._base._rngs
        if delay is not None or self._delay_range is not None:
            line_delay = np.broadcast_to(np.asarray(self.delay, dtype=np.int64), self.num_envs)
            line_delay = line_delay.copy()
            for i in rows:
                line_delay[i] = (
                    delay[i] if delay is not None else _draw_delay(rngs[i], *self._delay_range)
                )
            self.delay = line_delay
        if noise is not None:
            for i in rows:
                self._row_noisy[i] = noise[i]
        elif self.noise_probability is not None:
            for i in rows:
                self._row_noisy[i] = self._draw_noisy(rngs[i])
        if self._line:
            fresh = np.zeros(self.num_envs, dtype=bool)
            fresh[rows] = True
            self._line = tuple(where(fresh, 0.0, past) for past in self._line)
        noise = self._noise(rows)
        x = true_obs[rows].astype(np.float64)
        lo, hi = self.position_range
        p = adc_reading(x[:, 0], lo, hi, self.position_lsb, 0.0 if noise is None else noise)
        a = self._angles(np.ascontiguousarray(x[:, 2]))
        self._p[rows], self._a[rows] = p, a
        if self.velocity_estimation:
            self._v_ball[rows] = self._v_beam[rows] = 0.0
            x[:, 1] = x[:, 3] = 0.0
        x[:, 0], x[:, 2] = p, a
        return x.astype(np.float32)

    def _with_truth(self, infos: dict[str, Any], true_obs: np.ndarray) -> dict[str, Any]:
        return {
            **infos,
            "true_observation": true_obs,
            "_true_observation": np.ones(self.num_envs, dtype=bool),
        }
