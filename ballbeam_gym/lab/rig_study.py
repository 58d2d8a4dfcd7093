"""The learned policies on the rig beside the classical controllers: smoothness and holdout by group.

:func:`rig_study` runs each policy (any policy spec, :mod:`ballbeam_gym.lab.resolve`) with the
project's evaluation (:func:`ballbeam_gym.lab.runner.evaluate`, on the local process pool or Ray)
on the ``paper`` suite (simulation and the default rig model), on two variants of its rig
episodes, ``paper-noise`` (the rig's position noise on) and ``paper-consistent`` (the
power-consistent plant under the default rig: the plant mismatch every controller designed on
(7) meets), and on the ``holdout`` suite (its rig-with-noise and motor-mismatch episodes
included). Its tables: per case, the smoothness bars below (:func:`bar_checks`), TV, ∫u² dt,
the beam's rate after settling; and success by holdout group. ``ballbeam-report`` renders it as
its section on the learned policies.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.runner import EpisodeResult, evaluate, run_episodes
from ballbeam_gym.lab.stats import mcnemar, success_interval
from ballbeam_gym.lab.suites import Suite, get_suite

__all__ = [
    "BEAM_RATE_BAR_RAD_S",
    "CLASSICAL_POLICIES",
    "ENERGY_FACTOR",
    "SMOOTHNESS_COLUMNS",
    "TV_BAR_V_PER_S",
    "RigStudy",
    "band_holds",
    "bar_checks",
    "default_policies",
    "paper_variants",
    "rig_study",
]

#: The rig study's smoothness bars (also the agents' ``rig`` quality bar, :mod:`ballbeam_gym.agents.quality`).
#: The largest voltage total variation of the classical controllers in case 1 under the default
#: rig (SMC's; V/s).
TV_BAR_V_PER_S = 38.0
#: ∫u² dt with the rig's noise on, at most this times TSFADSC's in the same case.
ENERGY_FACTOR = 1.5
#: The beam's angular velocity after settling with the noise on, RMS (rad/s).
BEAM_RATE_BAR_RAD_S = 0.1


def band_holds(traj: Any, from_s: float = 8.0, band: float = BAND_M) -> dict[str, Any]:
    """Whether one trajectory stays in the band from ``from_s`` on, never on a stop, to its end.

    Returns:
        ``{"holds", "max_error_after_m", "time_on_stop_s", "terminated"}``.
    """
    after = traj.time >= from_s
    worst = float(np.max(np.abs(traj.error[after]))) if after.any() else float("inf")
    on_stop = float(np.sum(np.diff(traj.time)[traj.beam_on_stop[1:]]))
    holds = bool(traj.truncated and not traj.terminated and worst <= band and on_stop == 0.0)
    return {
        "holds": holds,
        "max_error_after_m": worst,
        "time_on_stop_s": on_stop,
        "terminated": traj.terminated,
    }


def bar_checks(
    noise: bool,
    band: bool,
    voltage_tv_per_s: float,
    control_energy: float,
    beam_rate_settled_rms: float,
    reference_energy: float,
) -> dict[str, bool]:
    """The bar's checks for one case in one setting.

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


#: The classical controllers (their defaults) that the learned policies are set beside.
CLASSICAL_POLICIES = ("tsfadsc", "smc", "lqr", "nmpc")


def default_policies() -> tuple[str, ...]:
    """The rig study's policies: :data:`CLASSICAL_POLICIES` and every registered agent family."""
    from . import registry

    return CLASSICAL_POLICIES + tuple(registry.families())


SMOOTHNESS_COLUMNS = (
    "policy", "setting", "case", "holds_band", "max_error_after_mm", "time_on_stop_s",
    "voltage_tv_per_s", "control_energy", "beam_rate_settled_rms", "beam_rate_rms",
    "voltage_hf_fraction", "settling_time_s", "steady_state_error_mm",
)  # fmt: skip


def paper_variants() -> dict[str, Suite]:
    """The ``paper`` suite and its rig episodes with the noise on and with the consistent plant."""
    paper = get_suite("paper")
    rig = [e for e in paper.episodes if e.rig is not None]
    noise = tuple(
        dataclasses.replace(e, index=i, rig={**(e.rig or {}), "noise": True})
        for i, e in enumerate(rig)
    )
    consistent = tuple(
        dataclasses.replace(e, index=i, model="consistent") for i, e in enumerate(rig)
    )
    return {
        "paper": paper,
        "paper-noise": Suite(
            "paper-noise", f"{paper.version}-noise",
            "the paper's cases 1-4 under the rig model with its position noise on (0.5 mm rms)",
            "band", noise,
        ),
        "paper-consistent": Suite(
            "paper-consistent", f"{paper.version}-consistent",
            "the paper's cases 1-4 on the power-consistent plant under the default rig model",
            "band", consistent,
        ),
    }  # fmt: skip


def _smoothness(
    label: str, suite: Suite, results: list[EpisodeResult], setting: str
) -> list[dict[str, Any]]:
    rows = []
    for r in results:
        e = suite.episodes[r.index]
        traj = r.trajectory
        assert traj is not None
        settled = 18.0 if e.case == 4 else 8.0
        after = traj.time >= settled
        bar = band_holds(traj, from_s=settled)
        m = metrics(traj, band=BAND_M)
        rows.append({
            "policy": label, "setting": setting, "case": e.case, "holds_band": bar["holds"],
            "max_error_after_mm": 1e3 * bar["max_error_after_m"],
            "time_on_stop_s": bar["time_on_stop_s"], "voltage_tv_per_s": m["voltage_tv_per_s"],
            "control_energy": m["control_energy"],
            "beam_rate_settled_rms": float(np.sqrt(np.mean(traj.states[after, 3] ** 2)))
            if after.any() else float("inf"),
            "beam_rate_rms": m["beam_rate_rms"], "voltage_hf_fraction": m["voltage_hf_fraction"],
            "settling_time_s": m["settling_time_s"],
            "steady_state_error_mm": 1e3 * m["steady_state_error_m"],
        })  # fmt: skip
    return rows


def _successes(results: Sequence[EpisodeResult]) -> tuple[int, int]:
    return sum(bool(r.metrics["success"]) for r in results), len(results)


def row_checks(row: Mapping[str, Any], reference: Mapping[int, float]) -> dict[str, bool]:
    """The bar's checks (:func:`bar_checks`) of one smoothness row.

    The ``"consistent"`` setting has no bar of its own: only its band is checked.

    Args:
        row: a row of :attr:`RigStudy.smoothness`.
        reference: TSFADSC's ∫u² dt with the noise on, per case (V² s).
    """
    if row["setting"] == "consistent":
        return {"band": bool(row["holds_band"])}
    return bar_checks(
        row["setting"] == "noise",
        row["holds_band"],
        row["voltage_tv_per_s"],
        row["control_energy"],
        row["beam_rate_settled_rms"],
        reference[row["case"]],
    )


def _render_smoothness(
    rows: list[dict[str, Any]], reference: dict[int, float], level: int = 1
) -> str:
    h = "#" * level
    out = [
        f"{h} Smoothness on the paper's cases under the rig model",
        "",
        f"Bars: ball within ±3.6 mm from 8 s on (18 s in case 4), never on a stop; with the noise "
        f"off TV ≤ {TV_BAR_V_PER_S:g} V/s; with it on ∫u² dt ≤ {ENERGY_FACTOR:g} × TSFADSC's and "
        f"the beam's rate, RMS from 8 s on (18 s in case 4), ≤ {BEAM_RATE_BAR_RAD_S:g} rad/s. "
        "'×' marks a miss.",
        "",
    ]
    settings = {
        "rig": "default rig model (noise off)",
        "noise": "rig model, position noise on",
        "consistent": "power-consistent plant, default rig",
    }
    for setting, title in settings.items():
        table = [r for r in rows if r["setting"] == setting]
        if not table:
            continue
        out += [
            f"{h}# {title}",
            "",
            "| policy | case | band from 8 s: max \\|e\\| (mm) | TV (V/s) | ∫u² dt (V² s) | beam rate after settling (rad/s) | power > 10 Hz | settling (s) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in table:
            checks = row_checks(r, reference)
            miss = {k: "" if ok else " ×" for k, ok in checks.items()}
            band = f"{r['max_error_after_mm']:.2f}" + miss["band"]
            tv = f"{r['voltage_tv_per_s']:.0f}" + miss.get("tv", "")
            energy = f"{r['control_energy']:.0f}" + miss.get("energy", "")
            rate = f"{r['beam_rate_settled_rms']:.3f}" + miss.get("beam_rate", "")
            hf = r["voltage_hf_fraction"]
            out.append(
                f"| {r['policy']} | {r['case']} | {band} | {tv} | {energy} | {rate} | "
                f"{'-' if hf is None else f'{hf:.3f}'} | {r['settling_time_s']:.2f} |"
            )
        out.append("")
    return "\n".join(out)


def _render_holdout(
    per_policy: dict[str, list[EpisodeResult]], suite: Suite, level: int = 1
) -> str:
    groups = {
        "all": lambda tags: True,
        "simulation, Table I motor": lambda tags: "mismatch" not in tags and "rig" not in tags,
        "motor mismatch (K_t, K_b, R_a ±15 %)": lambda tags: "mismatch" in tags,
        "rig model, noise on": lambda tags: "rig" in tags,
    }
    out = [
        f"{'#' * level} Holdout: success by episode group",
        "",
        "Success: the ball on the beam for 20 s and within ±3.6 mm over the last second; 95 % "
        "Wilson intervals (continuity-corrected).",
        "",
        "| policy | " + " | ".join(groups) + " |",
        "|---|" + "---|" * len(groups),
    ]
    for label, results in per_policy.items():
        cells = []
        for select in groups.values():
            ok = [
                bool(r.metrics["success"]) for r in results if select(suite.episodes[r.index].tags)
            ]
            low, high = success_interval(sum(ok), len(ok))
            cells.append(f"{sum(ok)}/{len(ok)} [{low:.3f}, {high:.3f}]")
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


@dataclasses.dataclass
class RigStudy:
    """What :func:`rig_study` measured.

    Attributes:
        labels: ``{spec: label}``, in the order given.
        suites: the suites run, by name.
        results: ``{(label, suite name): results}`` (trajectories dropped).
        smoothness: one row per policy, setting and case (:data:`SMOOTHNESS_COLUMNS`).
        smoothness_md: the smoothness tables in Markdown, misses marked.
        holdout_md: success on the holdout suite by episode group ("" without the holdout).
        reference: TSFADSC's ∫u² dt with the noise on, per case (V² s): the energy bar's base.
    """

    labels: dict[str, str]
    suites: dict[str, Suite]
    results: dict[tuple[str, str], list[EpisodeResult]]
    smoothness: list[dict[str, Any]]
    smoothness_md: str
    holdout_md: str
    reference: dict[int, float]

    def verdicts(self, learned: Sequence[str], classical: Sequence[str]) -> str:
        """Per learned policy, in words and numbers: the holdout target and the smoothness bar.

        Args:
            learned: labels of the learned policies.
            classical: labels of the classical controllers; the best of them on the holdout
                suite (most successes) is the reference of a paired McNemar test on the same
                episodes (not an overlap of intervals).

        Returns:
            A Markdown list, one item per learned policy.
        """
        lines = []
        best = None
        if "holdout" in self.suites:
            wins = {c: _successes(self.results[(c, "holdout")]) for c in classical}
            best = max(wins, key=lambda c: wins[c][0]) if wins else None
        for label in learned:
            parts = []
            if best is not None:
                mine = [bool(r.metrics["success"]) for r in self.results[(label, "holdout")]]
                theirs = [bool(r.metrics["success"]) for r in self.results[(best, "holdout")]]
                test = mcnemar(mine, theirs)
                below = test["p"] < 0.05 and test["b_only"] > test["a_only"]
                parts.append(
                    f"holdout success {sum(mine)}/{len(mine)} against {best}'s "
                    f"{sum(theirs)}/{len(theirs)} (paired: {test['a_only']} episodes only it "
                    f"balanced, {test['b_only']} only {best}, McNemar p = {test['p']:.3g}): "
                    + ("significantly below" if below else "not significantly below")
                )
            for setting, title in (("rig", "default rig"), ("noise", "rig with noise")):
                rows = [
                    r for r in self.smoothness if r["policy"] == label and r["setting"] == setting
                ]
                if not rows:
                    continue
                missed = {}
                for r in rows:
                    failed = [k for k, v in row_checks(r, self.reference).items() if not v]
                    if failed:
                        missed[r["case"]] = failed
                held = len(rows) - len(missed)
                text = f"{title}: bar met in {held}/{len(rows)} cases"
                if missed:
                    text += (
                        " (missed: "
                        + "; ".join(f"case {c} {', '.join(f)}" for c, f in sorted(missed.items()))
                        + ")"
                    )
                parts.append(text)
            lines.append(f"- **{label}**: " + "; ".join(parts) + ".")
        return "\n".join(lines)


def rig_study(
    specs: Sequence[str],
    labels: Mapping[str, str] | None = None,
    *,
    holdout: bool = True,
    executor: Any = None,
    level: int = 1,
) -> RigStudy:
    """Every policy on the paper suite, its noise and consistent-plant variants and the holdout.

    Args:
        specs: policy specs (:mod:`ballbeam_gym.lab.resolve`).
        labels: ``{spec: row label}`` (default: the specs).
        holdout: run the holdout suite too.
        executor: where the episodes run (:mod:`ballbeam_gym.lab.executors`; default here).
        level: the Markdown heading level of the tables' titles.

    Returns:
        The :class:`RigStudy`.
    """
    labels = {spec: (labels or {}).get(spec, spec) for spec in specs}
    suites = paper_variants()
    if holdout:
        suites["holdout"] = get_suite("holdout")
    by_spec = evaluate(
        list(specs), list(suites.values()), executor=executor, record=lambda n: n != "holdout"
    )
    settings = {"paper": "rig", "paper-noise": "noise", "paper-consistent": "consistent"}
    results: dict[tuple[str, str], list[EpisodeResult]] = {}
    smooth: list[dict[str, Any]] = []
    for spec in specs:
        for name, suite in suites.items():
            res = by_spec[(spec, name)]
            if name in settings:
                rig = [r for r in res if suite.episodes[r.index].rig is not None]
                smooth += _smoothness(labels[spec], suite, rig, settings[name])
                for r in res:
                    r.trajectory = None
            results[(labels[spec], name)] = res
    reference = {
        r["case"]: r["control_energy"]
        for r in smooth
        if r["policy"] == labels.get("tsfadsc") and r["setting"] == "noise"
    }
    if not reference:
        from . import registry

        noisy = run_episodes(registry.make("tsfadsc"), suites["paper-noise"].episodes, record=True)
        reference = {
            r["case"]: r["control_energy"]
            for r in _smoothness("tsfadsc", suites["paper-noise"], noisy, "noise")
        }
    holdout_md = ""
    if holdout:
        per_policy = {labels[s]: results[(labels[s], "holdout")] for s in specs}
        holdout_md = _render_holdout(per_policy, suites["holdout"], level)
    smoothness_md = _render_smoothness(smooth, reference, level)
    return RigStudy(labels, suites, results, smooth, smoothness_md, holdout_md, reference)
