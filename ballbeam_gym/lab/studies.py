"""The studies behind the full reproduction report (``scripts/report.py``).

* :func:`role_rows`: the paper's cases with chosen policies in the roles of the claims
  (``tsfadsc``, ``dsc``, ``smc``), on a chosen plant and disturbance: the table a
  :mod:`~ballbeam_gym.lab.report` check reads.
* :func:`sensitivity_axes`: the claims re-checked along the SMC's sliding poles, the size of
  case 4's pulse, TSFADSC's boundary layer, and defaults against tuned variants.
* :func:`gain_ablation`: how much of case 1's gap between TSFADSC and DSC is the gain, and how
  much the T-S model and the adaptation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from ..disturbances import CASE4_DISTURBANCE
from .executors import Executor, SerialExecutor
from .report import CLAIMS, Sensitivity, sensitivity
from .runner import evaluate
from .suites import Episode, Suite, disturbance_as_dict

__all__ = [
    "DEFAULT_ROLES",
    "effective_gains",
    "gain_ablation",
    "paper_episodes",
    "role_rows",
    "sensitivity_axes",
]

#: The policies that play the claims' roles by default.
DEFAULT_ROLES = {"tsfadsc": "tsfadsc", "dsc": "dsc", "smc": "smc"}


def paper_episodes(
    modes: Sequence[str] = ("sim",),
    model: str | None = None,
    pulse_scale: float = 1.0,
    seconds: float = 20.0,
) -> list[Episode]:
    """The paper's cases 1-4, with another plant or a scaled case-4 pulse.

    Args:
        modes: ``"sim"`` and/or ``"rig"`` (the default rig model).
        model: the plant's model (None: (7)).
        pulse_scale: case 4's pulse magnitude times this.
        seconds: episode length (s).

    Returns:
        The episodes, indexed in order.
    """
    pulse = disturbance_as_dict(
        replace(CASE4_DISTURBANCE, magnitude=CASE4_DISTURBANCE.magnitude * pulse_scale)
    )
    episodes = []
    for mode in modes:
        for case in (1, 2, 3, 4):
            episodes.append(
                Episode(
                    index=len(episodes),
                    case=case,
                    model=model,
                    rig=None if mode == "sim" else {},
                    disturbance=pulse if case == 4 and pulse_scale != 1.0 else None,
                    seconds=seconds,
                    tags=(f"case {case}",),
                )
            )
    return episodes


def role_rows(
    roles: Mapping[str, str],
    episodes: Sequence[Episode],
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Metrics rows ``{controller: role, case, mode, ...}`` for the policies in the claims' roles.

    Args:
        roles: ``{role: policy spec}``, e.g. ``{"smc": "smc:pole=4", ...}``.
        episodes: from :func:`paper_episodes`.
        executor: where the episodes run.

    Returns:
        One row per role and episode.
    """
    suite = Suite("paper-variant", "-", "a variant of the paper's cases", "band", tuple(episodes))
    results = evaluate(
        list(dict.fromkeys(roles.values())), [suite], executor=executor or SerialExecutor()
    )
    rows = []
    for role, spec in roles.items():
        for r in results[(spec, suite.name)]:
            e = episodes[r.index]
            rows.append({"controller": role, "case": e.case, "mode": e.mode, **r.metrics})
    return rows


def sensitivity_axes(
    executor: Executor | None = None,
    poles: Sequence[float] = (2.0, 3.0, 4.0, 5.0),
    pulse_scales: Sequence[float] = (0.5, 1.0, 2.0, 3.0),
    boundary_scales: Sequence[float] = (0.5, 1.0, 2.0),
    tuned: Mapping[str, str] | None = None,
) -> list[Sensitivity]:
    """Every claim along the axes where its verdict may hang on a choice (simulation, plant (7)).

    Args:
        executor: where the episodes run.
        poles: the SMC's sliding poles p (rad/s); the default design has 3.
        pulse_scales: multiples of case 4's pulse (0.03 N for 0.1 s).
        boundary_scales: multiples of TSFADSC's boundary layer (0.05, 0.05, 0.05, 0.5).
        tuned: ``{role: tuned spec}`` (e.g. ``{"smc": "smc-tuned"}``) to compare defaults with
            tuned variants; None skips that axis.

    Returns:
        One :class:`~ballbeam_gym.lab.report.Sensitivity` per (claim, axis) that the axis touches.
    """
    out: list[Sensitivity] = []
    episodes = paper_episodes()
    base = role_rows(DEFAULT_ROLES, episodes, executor)

    def variants(
        roles_by_label: Mapping[str, Mapping[str, str]], eps: Any = None
    ) -> list[tuple[str, list]]:
        found = []
        for label, roles in roles_by_label.items():
            if dict(roles) == DEFAULT_ROLES and eps is None:
                found.append((label, base))
            else:
                found.append((label, role_rows(roles, eps or episodes, executor)))
        return found

    smc = variants({f"p = {p:g}": {**DEFAULT_ROLES, "smc": f"smc:pole={p}"} for p in poles})
    for claim in ("case4-recovery", "case4-overshoot"):
        out.append(sensitivity(claim, "SMC's sliding poles", smc))
    pulses = [
        (
            f"{s:g}x",
            base if s == 1.0 else role_rows(DEFAULT_ROLES, paper_episodes(pulse_scale=s), executor),
        )
        for s in pulse_scales
    ]
    for claim in ("case4-recovery", "case4-overshoot"):
        out.append(sensitivity(claim, "case 4's pulse (0.03 N x 0.1 s times)", pulses))
    layer = (0.05, 0.05, 0.05, 0.5)
    phis = variants(
        {
            f"{s:g}x": {
                **DEFAULT_ROLES,
                "tsfadsc": "tsfadsc:boundary_layer=" + repr(tuple(s * v for v in layer)),
            }
            for s in boundary_scales
        }
    )
    for claim in (
        "case1-transient",
        "case2-tsfadsc",
        "case3-steady-state",
        "case4-recovery",
        "case4-overshoot",
    ):
        out.append(sensitivity(claim, "TSFADSC's boundary layer phi", phis))
    if tuned:
        tuned_rows = variants({"defaults": DEFAULT_ROLES, "tuned": {**DEFAULT_ROLES, **tuned}})
        for claim in CLAIMS:
            out.append(
                sensitivity(
                    claim.id, "defaults vs tuned (" + ", ".join(tuned.values()) + ")", tuned_rows
                )
            )
    return out


def effective_gains(
    trajectory: Any, at_s: float, k: Sequence[float], phi: Sequence[float]
) -> tuple[float, ...]:
    """TSFADSC's gains as a DSC would see them: ``k_i + rho_i(t) / phi_i`` at time ``at_s``.

    Inside its boundary layers TSFADSC's switching terms ``rho_i sat(S_i / phi_i)`` are linear in
    S_i, so the loop behaves like DSC's with the gain ``k_i + rho_i / phi_i``.

    Args:
        trajectory: a TSFADSC trajectory with the ``rho1..rho4`` diagnostics.
        at_s: the time (s).
        k: its gains.
        phi: its boundary layers.

    Returns:
        ``(k1_eff, ..., k4_eff)``.
    """
    i = int(min(range(len(trajectory.time)), key=lambda j: abs(trajectory.time[j] - at_s)))
    return tuple(float(k[n] + trajectory.diagnostics[f"rho{n + 1}"][i] / phi[n]) for n in range(4))


def gain_ablation(at_s: float = 2.0) -> dict[str, Any]:
    """DSC with TSFADSC's effective gains in case 1: how much of the gap is the gain.

    Args:
        at_s: when TSFADSC's effective gains are read (s); 2 s is about its settling time.

    Returns:
        ``{"effective_gains", "settling": {variant: s}, "iae": {variant: m s}}`` for TSFADSC,
        DSC, DSC with all effective gains, and DSC with only k1 matched.
    """
    from . import registry
    from .metrics import BAND_M, metrics
    from .rollout import rollout

    tsf = registry.make("tsfadsc")
    dsc = registry.make("dsc")
    traj = rollout(tsf, case=1)
    k_eff = effective_gains(traj, at_s, tsf.k, tsf.boundary_layer)
    runs = {
        "tsfadsc": traj,
        "dsc": rollout(dsc, case=1),
        "dsc, all four effective gains": rollout(registry.make("dsc", k=k_eff), case=1),
        "dsc, effective k1 only": rollout(registry.make("dsc", k=(k_eff[0], *dsc.k[1:])), case=1),
    }
    m = {name: metrics(t, band=BAND_M) for name, t in runs.items()}
    return {
        "effective_gains": k_eff,
        "at_s": at_s,
        "settling": {n: v["settling_time_s"] for n, v in m.items()},
        "iae": {n: v["iae"] for n, v in m.items()},
        "success": {n: v["success"] for n, v in m.items()},
    }


def gap_share(ablation: Mapping[str, Any]) -> tuple[float, float]:
    """Of case 1's settling gap between DSC and TSFADSC: the share the gain explains, and the rest.

    Returns:
        ``(gain share, remainder share)``, fractions of the gap (NaN when DSC never settles).
    """
    s = ablation["settling"]
    gap = s["dsc"] - s["tsfadsc"]
    matched = s["dsc, all four effective gains"]
    if not (math.isfinite(gap) and math.isfinite(matched)) or gap == 0.0:
        return math.nan, math.nan
    return (s["dsc"] - matched) / gap, (matched - s["tsfadsc"]) / gap
