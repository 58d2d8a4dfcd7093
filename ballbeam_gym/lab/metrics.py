"""What a trajectory says: settling time, overshoot, errors, effort, time on the stops, recovery.

:func:`metrics` turns a :class:`~ballbeam_gym.lab.rollout.Trajectory` into the numbers of the
scorecard and the reproduction report. Every metric is checked on closed-form signals in the tests.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .rollout import Trajectory

__all__ = [
    "BAND_M",
    "HF_CUTOFF_HZ",
    "METRIC_COLUMNS",
    "SUCCESS_RULES",
    "TRACKING_FROM_S",
    "high_frequency_fraction",
    "metrics",
    "settling_time",
    "total_variation_rate",
]

#: The settling band of this project (the paper defines none): 2 % of the 0.18 m initial error of
#: the paper's cases, 3.6 mm.
BAND_M = 0.02 * 0.18
#: Voltage power above this frequency counts as chatter (Hz).
HF_CUTOFF_HZ = 10.0
#: The RMS tracking error is taken from this time on (s), after the initial transient.
TRACKING_FROM_S = 5.0
#: ``"band"``: the ball within the band over the episode's last second; ``"tracking"``: the beam
#: never on a stop (a reference can be followed closely or loosely, but not by slamming the beam;
#: how closely is the RMS error, which ranks). Both need the ball on the beam for the whole episode.
SUCCESS_RULES = ("band", "tracking")


def settling_time(time: np.ndarray, error: np.ndarray, band: float) -> float:
    """The last time the error is outside ``+-band`` (s), or ``inf`` if it ends outside.

    Args:
        time: (N,) s.
        error: (N,) m.
        band: half-width of the band (m).

    Returns:
        The settling time: the first sample from which ``|error| <= band`` holds to the end.
    """
    outside = np.flatnonzero(np.abs(error) > band)
    if len(outside) == 0:
        return float(time[0])
    last = outside[-1]
    return math.inf if last == len(error) - 1 else float(time[last + 1])


def total_variation_rate(time: np.ndarray, u: np.ndarray) -> float:
    """Total variation of a signal per second, ``sum |u[k+1] - u[k]| / T`` (units of u per s).

    A voltage that switches between -12 and 12 V every 20 ms has 1200 V/s; a constant one 0.

    Args:
        time: (N,) s.
        u: (N,) samples.

    Returns:
        The rate; 0 for fewer than two samples.
    """
    span = float(time[-1] - time[0]) if len(time) > 1 else 0.0
    return float(np.sum(np.abs(np.diff(u))) / span) if span > 0.0 else 0.0


def high_frequency_fraction(
    u: np.ndarray, dt: float, cutoff_hz: float = HF_CUTOFF_HZ
) -> float | None:
    """The fraction of a signal's power (its mean removed) above ``cutoff_hz``.

    From the periodogram (:func:`scipy.signal.periodogram`, boxcar window) of ``u - mean(u)``:
    ``sum of P(f) for f > cutoff / sum of P(f) for f > 0``. A motor voltage that chatters puts
    its power high; a controller that settles puts it near DC.

    Args:
        u: (N,) samples at a constant period.
        dt: the sampling period (s).
        cutoff_hz: the cut-off (Hz).

    Returns:
        The fraction in [0, 1] (0 for a constant signal), or ``None`` when the sampling cannot
        see the cut-off (``1 / (2 dt) <= cutoff_hz``) or there are fewer than 4 samples.
    """
    from scipy.signal import periodogram

    if len(u) < 4 or 0.5 / dt <= cutoff_hz:
        return None
    f, power = periodogram(np.asarray(u, dtype=np.float64) - np.mean(u), fs=1.0 / dt)
    total = float(np.sum(power[f > 0.0]))
    if total <= 0.0 or not math.isfinite(total):
        return 0.0
    return float(np.sum(power[f > cutoff_hz]) / total)


#: The columns of :func:`metrics`, in the order of ``metrics.csv``.
METRIC_COLUMNS = (
    "success", "terminated", "duration_s", "settling_time_s", "overshoot_m", "steady_state_error_m",
    "final_error_m",
    "rms_error_m", "iae", "ise", "max_abs_voltage_v", "control_energy", "voltage_tv_per_s",
    "voltage_hf_fraction", "max_abs_beam_angle_rad", "beam_rate_rms", "time_on_stop_s",
    "max_abs_f", "time_f_infeasible_s", "disturbance_peak_m", "recovery_time_s", "fallbacks",
)  # fmt: skip


def _integral(time: np.ndarray, values: np.ndarray) -> float:
    return float(np.trapezoid(values, time)) if len(time) > 1 else 0.0


def metrics(
    traj: Trajectory,
    band: float | None = None,
    steady_window_s: float = 2.0,
    success_rule: str = "band",
) -> dict[str, Any]:
    """The numbers of the scorecard and the reproduction report for one trajectory.

    * ``success``: the ball stayed on the beam for the whole episode and, by ``success_rule``
      (:data:`SUCCESS_RULES`), stays within ``+-band`` over the episode's last second, or (when
      tracking a reference) never rests on a stop. ``terminated``: the ball left the beam (or the
      state turned non-finite). ``duration_s``: the trajectory's last time (s): the episode's
      length, or the time the ball left the beam (what :func:`~ballbeam_gym.lab.cost.episode_cost`
      charges a lost ball from).
    * ``settling_time_s``: 2 % settling time, the time from which ``|x1 - y_d| <= band`` holds
      until the disturbance starts (or the end); ``band`` defaults to 2 % of the initial error,
      which is :data:`BAND_M` = 3.6 mm for the paper's cases. ``inf`` if never settled.
    * ``overshoot_m``: the largest excursion past y_d, away from the side the ball started on,
      before the disturbance.
    * ``steady_state_error_m``: mean ``|x1 - y_d|`` over the last ``steady_window_s`` s;
      ``final_error_m`` the last sample's ``|x1 - y_d|``.
    * ``rms_error_m``: the RMS of ``x1 - y_d`` from 5 s on (the tracking error; ``None`` for an
      episode that ended before).
    * ``iae``, ``ise``: integrals of ``|e|`` (m s) and ``e^2`` (m^2 s) over the episode.
    * ``max_abs_voltage_v``, ``control_energy`` (integral of u^2, V^2 s), ``voltage_tv_per_s``
      (:func:`total_variation_rate` of u, V/s) and ``voltage_hf_fraction``
      (:func:`high_frequency_fraction` of u above 10 Hz): a policy that chatters heats and wears
      a real motor and gearbox (both ``None`` for a subsampled trajectory).
    * ``max_abs_beam_angle_rad``, ``beam_rate_rms`` (RMS of x4 over the last ``steady_window_s``
      s, rad/s: how still the beam is once balanced), ``time_on_stop_s`` (time with the beam on a
      stop).
    * ``max_abs_f``, ``time_f_infeasible_s``: DSC's |f(t)| of (19) and the time with |f| > 1
      (``None`` for policies without f).
    * ``disturbance_peak_m``: the largest |e| after the disturbance starts, and
      ``recovery_time_s`` the time from its start until the error is back in the band for good
      (``None`` without a disturbance; ``inf`` if it never recovers).
    * ``fallbacks``: how often a policy that counts them (NMPC: solver failures) fell back to its
      safe law, from its state column ``fallbacks`` (``None`` for the others).

    Args:
        traj: the trajectory.
        band: half-width of the settling band (m); default 2 % of the initial error.
        steady_window_s: window of the steady-state error and of ``beam_rate_rms`` (s).
        success_rule: one of :data:`SUCCESS_RULES`.

    Returns:
        ``{column: value}`` for :data:`METRIC_COLUMNS`.
    """
    if success_rule not in SUCCESS_RULES:
        raise ValueError(f"unknown success_rule {success_rule!r}; valid are {list(SUCCESS_RULES)}")
    time, e, u = traj.time, traj.error, traj.inputs
    if band is None:
        band = 0.02 * abs(e[0]) if abs(e[0]) > 0.0 else BAND_M
    start_tick, _, force = (
        traj.info["disturbance"].ticks() if "disturbance" in traj.info else (0, 0, 0.0)
    )
    disturbed = force != 0.0 and start_tick * 1e-3 <= time[-1]
    t_dist = start_tick * 1e-3 if disturbed else math.inf
    before = time < t_dist
    settle = settling_time(time[before], e[before], band) if before.any() else math.inf
    direction = -1.0 if e[0] > 0.0 else 1.0
    overshoot = max(0.0, float(np.max(direction * e[before]))) if before.any() else 0.0
    steady = time >= time[-1] - steady_window_s
    f = traj.diagnostics.get("f")
    fallbacks = traj.diagnostics.get("fallbacks")
    after = time >= t_dist
    tracking = time >= TRACKING_FROM_S
    rms = float(np.sqrt(np.mean(e[tracking] ** 2))) if tracking.any() else None
    on_beam = bool(not traj.terminated and traj.truncated)
    full_rate = traj.info.get("record_every", 1) == 1  # subsampled voltages hide their chatter
    if success_rule == "band":
        last_second = time >= time[-1] - 1.0
        success = on_beam and float(np.max(np.abs(e[last_second]))) <= band
    else:
        success = on_beam and not bool(traj.beam_on_stop.any())
    out: dict[str, Any] = {
        "success": bool(success),
        "terminated": bool(traj.terminated),
        "duration_s": float(time[-1]),
        "settling_time_s": settle,
        "overshoot_m": overshoot,
        "steady_state_error_m": float(np.mean(np.abs(e[steady]))),
        "final_error_m": float(abs(e[-1])),
        "rms_error_m": rms,
        "iae": _integral(time, np.abs(e)),
        "ise": _integral(time, e * e),
        "max_abs_voltage_v": float(np.max(np.abs(u))),
        "control_energy": _integral(time, u * u),
        "voltage_tv_per_s": total_variation_rate(time, u) if full_rate else None,
        "voltage_hf_fraction": high_frequency_fraction(u, traj.dt) if full_rate else None,
        "max_abs_beam_angle_rad": float(np.max(np.abs(traj.states[:, 2]))),
        "beam_rate_rms": float(np.sqrt(np.mean(traj.states[steady, 3] ** 2))),
        "time_on_stop_s": float(np.sum(np.diff(time)[traj.beam_on_stop[1:]])),
        "max_abs_f": None if f is None else float(np.max(np.abs(f))),
        "time_f_infeasible_s": (
            None if f is None else float(np.sum(np.diff(time)[np.abs(f[:-1]) > 1.0]))
        ),
        "disturbance_peak_m": float(np.max(np.abs(e[after]))) if disturbed else None,
        "recovery_time_s": (settling_time(time[after], e[after], band) - t_dist)
        if disturbed
        else None,
        "fallbacks": None if fallbacks is None else int(fallbacks[-1]),
    }
    return out
