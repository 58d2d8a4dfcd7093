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
| Delay | 0 samples (off) | 1 ms each | optional: the DSP's computation time |

The encoder counts the motor angle ``theta_m = n theta`` (gear ratio n); the large gear's angle
theta and the beam angle follow from ``d sin(theta) = l sin(alpha)``:
``x3 = asin((d / l) sin(counts * 2 pi / (cpr * n)))``. It is zeroed with the beam level.

The wrappers keep the env's observation layout ``[x1, x2, x3, x4, y_d]`` (y_d is known exactly),
so every controller and agent runs on them unchanged; ``info["true_observation"]`` has what the env
itself observed, and ``info["voltage"]`` the voltage the motor actually got. Noise is drawn from
the env's ``np_random``, so a seed fixes the noisy trajectory. Every numeric argument is checked.

Example:
    >>> import gymnasium as gym, ballbeam_gym
    >>> from ballbeam_gym.wrappers import RigWrapper
    >>> env = RigWrapper(gym.make("BallBeam-v0", case=1))
    >>> env = RigWrapper(gym.make("BallBeam-v0"), adc_bits=10, pwm_bits=8, noise=True, delay_steps=1)
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["RigActuator", "RigSensors", "RigWrapper"]


def _check_int(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        valid = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
        raise ValueError(f"{name} must be {valid}, got {value!r}")
    return int(value)


def _check_float(name: str, value: Any, lo: float, *, strict: bool = True) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and (v > lo if strict else v >= lo)):
        raise ValueError(
            f"{name} must be a finite number {'>' if strict else '>='} {lo}, got {value!r}"
        )
    return v


class RigSensors(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """The rig's measurements: ADC ball position, encoder beam angle, filtered velocity estimates.

    Velocities are backward differences of the quantised signals at the control period, smoothed by
    a first-order low-pass (a DSP's usual estimator).

    Args:
        env: a ``BallBeam-v0`` env (possibly wrapped).
        adc_bits: resolution of the ball-position ADC, 1-24 bits.
        position_range: the sensor's range ``(low, high)`` in m, default ``(0, l)``; readings
            saturate at its ends.
        noise: add Gaussian noise to the position reading before quantisation.
        position_noise_std: its standard deviation (m).
        encoder_cpr: encoder counts per motor revolution, >= 1.
        velocity_cutoff_hz: cut-off frequencies (Hz) of the low-pass filters of the ball and the beam
            velocity estimates.
        velocity_estimation: estimate x2 and x4 from the measurements (the rig); ``False`` passes the
            env's true velocities through (to study the other elements alone).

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
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, adc_bits=adc_bits, position_range=position_range, noise=noise,
            position_noise_std=position_noise_std, encoder_cpr=encoder_cpr,
            velocity_cutoff_hz=velocity_cutoff_hz, velocity_estimation=velocity_estimation,
        )  # fmt: skip
        gym.ObservationWrapper.__init__(self, env)
        params = env.unwrapped.params
        self.adc_bits = _check_int("adc_bits", adc_bits, 1, 24)
        lo, hi = (0.0, params.l) if position_range is None else position_range
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"position_range must be (low, high) with low < high in m, got {position_range!r}"
            )
        self.position_range = (lo, hi)
        self.noise = bool(noise)
        self.position_noise_std = _check_float(
            "position_noise_std", position_noise_std, 0.0, strict=False
        )
        self.encoder_cpr = _check_int("encoder_cpr", encoder_cpr, 1)
        self.velocity_estimation = bool(velocity_estimation)
        cutoffs = tuple(velocity_cutoff_hz)
        if len(cutoffs) != 2:
            raise ValueError(
                f"velocity_cutoff_hz must be (ball Hz, beam Hz), got {velocity_cutoff_hz!r}"
            )
        self.velocity_cutoff_hz = (
            _check_float("velocity_cutoff_hz[0]", cutoffs[0], 0.0),
            _check_float("velocity_cutoff_hz[1]", cutoffs[1], 0.0),
        )
        self.position_lsb = (hi - lo) / (2**self.adc_bits - 1)
        self._gear = params.n
        self._d_over_l = params.d / params.l
        self._l_over_d = params.l / params.d
        self._count = 2.0 * math.pi / (self.encoder_cpr * params.n)  # large-gear angle per count
        dt = env.unwrapped.dt
        self._gains = tuple(
            1.0 - math.exp(-2.0 * math.pi * fc * dt) for fc in self.velocity_cutoff_hz
        )
        self._dt = dt
        self._previous: tuple[float, float] | None = None
        self._velocity = [0.0, 0.0]

    # --- the measurements ------------------------------------------------------------------------
    def measure_position(self, x1: float) -> float:
        """The ADC reading of the ball position (m): (noise,) saturation, quantisation."""
        if self.noise and self.position_noise_std > 0.0:
            x1 = x1 + self.position_noise_std * float(self.np_random.standard_normal())
        lo, hi = self.position_range
        code = round((min(max(x1, lo), hi) - lo) / self.position_lsb)
        return lo + code * self.position_lsb

    def measure_angle(self, x3: float) -> float:
        """The beam angle from the motor encoder's counts (rad)."""
        theta = math.asin(max(-1.0, min(1.0, self._l_over_d * math.sin(x3))))
        counts = round(theta / self._count)
        return math.asin(self._d_over_l * math.sin(counts * self._count))

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env and the velocity estimators (they start at 0)."""
        obs, info = self.env.reset(**kwargs)
        self._previous = None
        self._velocity = [0.0, 0.0]
        info["true_observation"] = obs
        return self.observation(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        """Step the env; the measured observation, the true one in ``info["true_observation"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["true_observation"] = obs
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """Measured ``[x1, x2, x3, x4, y_d]`` from the true observation."""
        x1, x2, x3, x4, y_d = observation.tolist()
        p, a = self.measure_position(x1), self.measure_angle(x3)
        if not self.velocity_estimation:
            return np.array((p, x2, a, x4, y_d), dtype=np.float32)
        if self._previous is not None:
            for i, (now, before) in enumerate(((p, self._previous[0]), (a, self._previous[1]))):
                raw = (now - before) / self._dt
                self._velocity[i] += self._gains[i] * (raw - self._velocity[i])
        self._previous = (p, a)
        return np.array((p, self._velocity[0], a, self._velocity[1], y_d), dtype=np.float32)


class RigActuator(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """The rig's motor drive: saturation at the supply, dead zone, PWM duty grid, computation delay.

    The command is saturated at ``+-u_max``, zeroed inside the dead zone, and quantised to the
    sign-and-magnitude duty grid ``u_max * k / (2^pwm_bits - 1)``; the motor gets it
    ``delay_steps`` samples later (0 V before the first command arrives).

    Args:
        env: a ``BallBeam-v0`` env (possibly wrapped).
        pwm_bits: duty resolution, 1-24 bits.
        dead_zone: voltages with ``|u| < dead_zone`` give 0 V (V), in ``[0, u_max)``.
        delay_steps: computation delay in whole control periods, >= 0.

    Example:
        >>> env = RigActuator(gym.make("BallBeam-v0", case=1), pwm_bits=8, delay_steps=1)
    """

    def __init__(
        self, env: gym.Env, pwm_bits: int = 10, dead_zone: float = 0.0, delay_steps: int = 0
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, pwm_bits=pwm_bits, dead_zone=dead_zone, delay_steps=delay_steps
        )
        gym.ActionWrapper.__init__(self, env)
        self.u_max = float(env.unwrapped.params.u_max)
        self.pwm_bits = _check_int("pwm_bits", pwm_bits, 1, 24)
        self.dead_zone = _check_float("dead_zone", dead_zone, 0.0, strict=False)
        if self.dead_zone >= self.u_max:
            raise ValueError(
                f"dead_zone must lie in [0, u_max = {self.u_max}) V, got {dead_zone!r}"
            )
        self.delay_steps = _check_int("delay_steps", delay_steps, 0)
        self.voltage_lsb = self.u_max / (2**self.pwm_bits - 1)
        self._queue: deque[float] = deque()

    def quantise(self, u: float) -> float:
        """Saturation, dead zone and the duty grid (V)."""
        u = min(max(u, -self.u_max), self.u_max)
        if abs(u) < self.dead_zone:
            return 0.0
        return math.copysign(round(abs(u) / self.voltage_lsb) * self.voltage_lsb, u)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the env and empty the delay line."""
        self._queue = deque([0.0] * self.delay_steps)
        return self.env.reset(**kwargs)

    def action(self, action: Any) -> np.ndarray:
        """The voltage the motor gets this sample."""
        u = np.asarray(action, dtype=np.float64).reshape(-1)
        if u.shape != (1,) or not math.isfinite(float(u[0])):
            raise ValueError(f"action must be one finite voltage, shape (1,), got {action!r}")
        self._queue.append(self.quantise(float(u[0])))
        return np.array([self._queue.popleft()], dtype=np.float64)


class RigWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The whole rig: :class:`RigSensors` around :class:`RigActuator` around the env.

    Args:
        env: a ``BallBeam-v0`` env (possibly wrapped).
        adc_bits: see :class:`RigSensors`.
        pwm_bits: see :class:`RigActuator`.
        noise: see :class:`RigSensors`.
        delay_steps: see :class:`RigActuator`.
        **kwargs: the other arguments of :class:`RigSensors` and :class:`RigActuator`.

    Example:
        >>> env = RigWrapper(gym.make("BallBeam-v0", case=1))
    """

    _SENSOR_KEYS = (
        "position_range",
        "position_noise_std",
        "encoder_cpr",
        "velocity_cutoff_hz",
        "velocity_estimation",
    )
    _ACTUATOR_KEYS = ("dead_zone",)

    def __init__(
        self,
        env: gym.Env,
        adc_bits: int = 12,
        pwm_bits: int = 10,
        noise: bool = False,
        delay_steps: int = 0,
        **kwargs: Any,
    ) -> None:
        unknown = set(kwargs) - set(self._SENSOR_KEYS) - set(self._ACTUATOR_KEYS)
        if unknown:
            raise ValueError(
                f"unknown RigWrapper argument(s) {sorted(unknown)}; valid are "
                f"{['adc_bits', 'pwm_bits', 'noise', 'delay_steps', *self._SENSOR_KEYS, *self._ACTUATOR_KEYS]}"
            )
        actuator = RigActuator(
            env, pwm_bits=pwm_bits, delay_steps=delay_steps,
            **{k: v for k, v in kwargs.items() if k in self._ACTUATOR_KEYS},
        )  # fmt: skip
        sensors = RigSensors(
            actuator, adc_bits=adc_bits, noise=noise,
            **{k: v for k, v in kwargs.items() if k in self._SENSOR_KEYS},
        )  # fmt: skip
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
