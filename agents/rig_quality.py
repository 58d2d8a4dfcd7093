"""The quality bar of the rig agents: smooth, still and in the band on the paper's cases under the rig.

Measured with the project's own evaluation (:func:`ballbeam_gym.lab.runner.run_episodes` on the
``paper`` suite's rig episodes, :mod:`ballbeam_gym.lab.metrics`), in two rig settings:

* ``"rig"``, the suite's own default rig model (noise off): the voltage's total variation per
  second at most :data:`TV_BAR_V_PER_S`, the largest of the classical controllers' in case 1
  (SMC's 38 V/s; TSFADSC's is 10, LQR's 37);
* ``"noise"``, the same episodes with the rig's position noise on (``RigWrapper(noise=True)``):
  ∫u² dt at most :data:`ENERGY_FACTOR` times TSFADSC's in the same case, and the beam's angular
  velocity, RMS over the settled part (from 8 s on, 18 s in case 4), at most
  :data:`BEAM_RATE_BAR_RAD_S`;

and in both: the ball within ±3.6 mm of y_d from 8 s on (18 s in case 4, after the disturbance),
the beam never on a stop, no early end (:func:`ballbeam_gym.agents.quality.bar_holds`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.runner import run_episodes
from ballbeam_gym.lab.suites import Episode, get_suite

from .quality import bar_holds

__all__ = [
    "BEAM_RATE_BAR_RAD_S",
    "ENERGY_FACTOR",
    "TV_BAR_V_PER_S",
    "bar_checks",
    "paper_rig_episodes",
    "rig_bar",
    "rig_metrics",
]

#: The largest voltage total variation of the classical controllers in case 1 under the default
#: rig (SMC's; V/s).
TV_BAR_V_PER_S = 38.0
#: ∫u² dt with the rig's noise on, at most this times TSFADSC's in the same case.
ENERGY_FACTOR = 1.5
#: The beam's angular velocity after settling with the noise on, RMS (rad/s).
BEAM_RATE_BAR_RAD_S = 0.1


def bar_checks(
    noise: bool,
    band: bool,
    voltage_tv_per_s: float,
    control_energy: float,
    beam_rate_settled_rms: float,
    reference_energy: float,
) -> dict[str, bool]:
    """The checks of the bar (module docstring) for one case in one setting.

    Args:
        noise: the rig's position noise on (the ``"noise"`` setting) or off (``"rig"``).
        band: the ball in the band from the settling time on, never on a stop, no early end.
        voltage_tv_per_s: the voltage's total variation per second (V/s).
        control_energy: ∫u² dt (V² s).
        beam_rate_settled_rms: the beam's angular velocity after settling, RMS (rad/s).
        reference_energy: TSFADSC's ∫u² dt in the same case with the noise on (V² s).

    Returns:
        ``{"band", "tv"}`` with the noise off, ``{"band", "energy", "beam_rate"}`` with it on.
    """
    if not noise:
        return {"band": bool(band), "tv": bool(voltage_tv_per_s <= TV_BAR_V_PER_S)}
    return {
        "band": bool(band),
        "energy": bool(control_energy <= ENERGY_FACTOR * reference_energy),
        "beam_rate": bool(beam_rate_settled_rms <= BEAM_RATE_BAR_RAD_S),
    }


def paper_rig_episodes(noise: bool) -> list[Episode]:
    """The ``paper`` suite's rig episodes (cases 1-4), with the rig's position noise on or off."""
    episodes = [e for e in get_suite("paper").episodes if e.rig is not None]
    if noise:
        episodes = [dataclasses.replace(e, rig={**e.rig, "noise": True}) for e in episodes]
    return episodes


def rig_metrics(policy: Any, noise: bool) -> dict[int, dict[str, Any]]:
    """Per case: the metrics, the band bar's numbers and the beam's rate after settling.

    Args:
        policy: anything with a batched ``predict`` at 1 ms.
        noise: the rig's position noise on.

    Returns:
        ``{case: {**metrics, **bar_holds, "settled_from_s", "beam_rate_settled_rms"}}``.
    """
    episodes = paper_rig_episodes(noise)
    results = run_episodes(policy, episodes, record=True)
    out = {}
    for e, r in zip(episodes, results, strict=True):
        traj = r.trajectory
        assert traj is not None
        settled = 18.0 if e.case == 4 else 8.0
        after = traj.time >= settled
        row = dict(metrics(traj, band=BAND_M))
        row.update(bar_holds(traj, from_s=settled))
        row["settled_from_s"] = settled
        row["beam_rate_settled_rms"] = (
            float(np.sqrt(np.mean(traj.states[after, 3] ** 2))) if after.any() else float("inf")
        )
        out[int(e.case)] = row
    return out


def rig_bar(policy: Any, reference: dict[int, dict[str, Any]] | None = None) -> dict[str, Any]:
    """The bar of the module docstring, per case and setting.

    Args:
        policy: the agent (batched ``predict`` at 1 ms).
        reference: TSFADSC's :func:`rig_metrics` with the noise on (computed when ``None``).

    Returns:
        ``{"rig": {case: {...}}, "noise": {case: {...}}, "holds": bool}``; each case's dict has its
        numbers and ``"checks"``, ``{check: bool}``.
    """
    if reference is None:
        from ballbeam_gym.controllers import TSFADSC

        reference = rig_metrics(TSFADSC(), noise=True)
    out: dict[str, Any] = {}
    holds = True
    for setting, noise in (("rig", False), ("noise", True)):
        per_case = rig_metrics(policy, noise)
        for case, row in per_case.items():
            checks = bar_checks(
                noise,
                row["holds"],
                row["voltage_tv_per_s"],
                row["control_energy"],
                row["beam_rate_settled_rms"],
                reference[case]["control_energy"],
            )
            row["checks"] = checks
            holds &= all(checks.values())
        out[setting] = per_case
    out["holds"] = bool(holds)
    return out
