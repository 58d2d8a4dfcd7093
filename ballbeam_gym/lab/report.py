"""The reproduction report: the paper's statements, each listed once, checked against measured metrics.

Each :class:`Claim` is one statement of the paper's Section V with where the paper supports it
(simulation, experiment or both) and a check: a function of a metrics table (one row per role,
case and mode, the columns of :data:`~ballbeam_gym.lab.metrics.METRIC_COLUMNS`) that returns
whether the numbers support the statement and the numbers that decide it. The project's evidence
comes in separate columns: **simulation** (the plant as the paper models it, (7)), **simulated
rig** (the same plant behind the rig's sensor and actuator model; a simulated rig is not an
experiment) and, where measured, **consistent plant** (this project's power-consistent model with
the controllers still designed on (7)/(8): model mismatch).

:func:`sensitivity` re-checks a claim across a range of settings (the SMC's sliding poles, the
size of case 4's pulse, TSFADSC's boundary layer, defaults against tuned variants): a claim that
holds at every tested setting is **robust** there, one that flips inside the range is
**fragile**, with the settings where it holds.

Nothing here runs a simulation: feed it any table (the tests feed it contradicting numbers) and
it says what those numbers support. ``scripts/report.py`` runs everything the full report needs;
``scripts/compare.py`` writes the simulation and simulated-rig columns of its own run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .metrics import BAND_M

__all__ = [
    "CLAIMS",
    "EXPLANATIONS",
    "Claim",
    "Sensitivity",
    "Verdict",
    "check_claims",
    "index",
    "metrics_table",
    "render_report",
    "sensitivity",
]

Row = Mapping[str, Any]
Table = Mapping[tuple[str, int, str], Row]

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
NOT_EVALUATED = "not evaluated"
ROBUST = "robust"
FRAGILE = "fragile"
FAILS = "fails throughout"


@dataclass(frozen=True)
class Verdict:
    """The outcome of one claim on one table.

    Attributes:
        claim: the claim's id.
        status: ``"reproduced"``, ``"not reproduced"`` or ``"not evaluated"`` (a needed run is missing).
        evidence: the numbers that decide it, in words.
    """

    claim: str
    status: str
    evidence: str


@dataclass(frozen=True)
class Claim:
    """One statement of the paper.

    Attributes:
        id: short id, e.g. ``"case2-dsc-infeasible"``.
        text: the statement, close to the paper's words.
        source: where the paper supports it (``"simulation (Figs. 5-8); experiment (Figs. 18-20)"``).
        check: ``check(table, mode) -> (holds, evidence)`` on the rows of that mode; raises
            ``KeyError`` when a needed row is missing.
    """

    id: str
    text: str
    source: str
    check: Callable[[Table, str], tuple[bool, str]]


def _fmt(value: Any, unit: str = "", scale: float = 1.0, digits: int = 2) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    return f"{value * scale:.{digits}f}{unit}"


def _mm(v: Any) -> str:
    return _fmt(v, " mm", 1000.0, 1)


def _s(v: Any) -> str:
    return _fmt(v, " s")


def _transient(t: Table, mode: str) -> tuple[bool, str]:
    tsf, dsc = t[("tsfadsc", 1, mode)], t[("dsc", 1, mode)]
    holds = bool(tsf["success"] and dsc["success"] and tsf["settling_time_s"] < dsc["settling_time_s"]
                 and tsf["iae"] < dsc["iae"])  # fmt: skip
    return holds, (
        f"both balance: TSFADSC {tsf['success']}, DSC {dsc['success']}; settling time "
        f"TSFADSC {_s(tsf['settling_time_s'])} vs DSC {_s(dsc['settling_time_s'])}; IAE "
        f"{tsf['iae']:.3f} vs {dsc['iae']:.3f} m s; overshoot {_mm(tsf['overshoot_m'])} vs "
        f"{_mm(dsc['overshoot_m'])}"
    )


def _case2_infeasible(t: Table, mode: str) -> tuple[bool, str]:
    dsc = t[("dsc", 2, mode)]
    holds = bool(dsc["max_abs_f"] is not None and dsc["max_abs_f"] > 1.0)
    return holds, (
        f"DSC's peak |f(t)| = {_fmt(dsc['max_abs_f'], digits=3)} (infeasible above 1; time with "
        f"|f| > 1: {_s(dsc['time_f_infeasible_s'])}); DSC balances: {dsc['success']}"
    )


def _case2_tsfadsc(t: Table, mode: str) -> tuple[bool, str]:
    tsf = t[("tsfadsc", 2, mode)]
    return bool(tsf["success"]), (
        f"TSFADSC: success {tsf['success']}, settling {_s(tsf['settling_time_s'])}, steady-state "
        f"error {_mm(tsf['steady_state_error_m'])}, time on a stop {_s(tsf['time_on_stop_s'])}"
    )


def _case3(t: Table, mode: str) -> tuple[bool, str]:
    tsf, dsc = t[("tsfadsc", 3, mode)], t[("dsc", 3, mode)]
    holds = bool(
        dsc["steady_state_error_m"] > BAND_M >= tsf["steady_state_error_m"] and tsf["success"]
    )
    text = (
        f"steady-state error (mean |e| over the last 2 s) DSC {_mm(dsc['steady_state_error_m'])} vs "
        f"TSFADSC {_mm(tsf['steady_state_error_m'])} against this project's 3.6 mm band: TSFADSC "
        "ends inside the band with a residual error, not at zero"
    )
    if ("dsc", 4, mode) in t:
        text += (
            f"; DSC in case 4 (same small ball): {_mm(t[('dsc', 4, mode)]['steady_state_error_m'])}"
        )
    return holds, text


def _case4_numbers(t: Table, mode: str) -> tuple[dict[str, Any], dict[str, Any], str]:
    rows = {name: t[(name, 4, mode)] for name in ("tsfadsc", "smc", "dsc")}
    rec = {k: r["recovery_time_s"] for k, r in rows.items()}
    peak = {k: r["disturbance_peak_m"] for k, r in rows.items()}
    text = (
        f"recovery time TSFADSC {_s(rec['tsfadsc'])}, SMC {_s(rec['smc'])}, DSC {_s(rec['dsc'])}; "
        f"peak deviation after the disturbance TSFADSC {_mm(peak['tsfadsc'])}, SMC {_mm(peak['smc'])}, "
        f"DSC {_mm(peak['dsc'])}"
    )
    return rec, peak, text


def _case4_recovery(t: Table, mode: str) -> tuple[bool, str]:
    rec, _peak, text = _case4_numbers(t, mode)
    if any(v is None for v in rec.values()):
        return False, "no disturbance in these runs (episodes shorter than 10 s?)"
    return bool(rec["tsfadsc"] < min(rec["smc"], rec["dsc"])), text


def _case4_overshoot(t: Table, mode: str) -> tuple[bool, str]:
    _rec, peak, text = _case4_numbers(t, mode)
    if any(v is None for v in peak.values()):
        return False, "no disturbance in these runs (episodes shorter than 10 s?)"
    return bool(peak["tsfadsc"] < min(peak["smc"], peak["dsc"])), text


CLAIMS: list[Claim] = [
    Claim("case1-transient", "Case 1: both DSC and TSFADSC balance the ball; the transient of TSFADSC is better than DSC's.",
          "simulation (Figs. 5-8); experiment (Figs. 18-20)", _transient),
    Claim("case2-dsc-infeasible", "Case 2: |f(t)| <= 1 is violated, so the conventional DSC cannot be performed.",
          "simulation (Figs. 9-12)", _case2_infeasible),
    Claim("case2-tsfadsc", "Case 2: TSFADSC balances the ball from x3(0) = -0.0873 rad.",
          "simulation (Figs. 9-11); experiment (Figs. 21-23)", _case2_tsfadsc),
    Claim("case3-steady-state", "Case 3 (small ball): TSFADSC converges to y_d while DSC keeps a steady-state error (and so does DSC in case 4, Fig. 27).",
          "simulation (Figs. 13-15); experiment (Figs. 24-27)", _case3),
    Claim("case4-recovery", "Case 4: after the disturbance TSFADSC recovers fastest; SMC converges relatively slowly.",
          "experiment only (Fig. 27)", _case4_recovery),
    Claim("case4-overshoot", "Case 4: the overshoot of TSFADSC is the smallest of the three.",
          "experiment only (Fig. 27)", _case4_overshoot),
]  # fmt: skip


#: What the numbers mean, per claim, printed under its row. They state what this project found
#: when it looked for the reason a claim does or does not reproduce.
EXPLANATIONS: dict[str, str] = {
    "case2-dsc-infeasible": (
        "Why: f(t) = (A x1 x4^2 - x2d' + k2 S2) / (A g) of (19). With the paper's gains (k1 = 0.5, "
        "k2 = 1, tau2 = 0.1 s) the virtual velocity x̄2 = -k1 S1 is at most 0.09 m/s, so S2 and x2d' "
        "stay far below A g = 6.94 m/s^2, and the centripetal term A x1 x4^2 reaches A g only for "
        "|x4| > sqrt(g / x1) = 5 rad/s at x1 = 0.38 m, while the motor's back-EMF damping limits the "
        "beam to about 2.3 rad/s at 12 V. The beam angle of case 2 (-0.0873 rad) does not enter f at "
        "all. Raising the supply to 24 V (peak voltage 19.6 V) gives |f| = 0.27; no supply or stop "
        "model we tried brings |f| near 1 in case 2 with these gains. The paper's Fig. 12 cannot be "
        "derived from its own model and gains; it may reflect other gains or a different f."
    ),
    "case3-steady-state": (
        "Remark 5 promises asymptotic convergence; with the boundary layer that TSFADSC needs to "
        "work at all (see the README) it keeps about 0.9 mm with the small ball. It ends inside "
        "this project's band, which is what 'reproduced' means here, not at zero. DSC's case-4 "
        "error is this same small-ball offset, not an effect of the pulse."
    ),
    "case4-recovery": (
        "The paper gives neither the SMC's equations nor the disturbance's size, so both are this "
        "project's choices (ballbeam_gym.controllers.SMC, ballbeam_gym.disturbances.CASE4_DISTURBANCE) and the "
        "ranking holds for them only; the sensitivity table shows how far. In the paper this is an "
        "experiment; a simulated rig is not one."
    ),
    "case4-overshoot": (
        "The margin over SMC is small and rests on the same two choices as the recovery time: the "
        "SMC's tuning and the pulse's size (see the sensitivity table)."
    ),
}


def index(rows: Iterable[Row]) -> dict[tuple[str, int, str], Row]:
    """A metrics table keyed by ``(controller, case, mode)``."""
    return {(str(r["controller"]), int(r["case"]), str(r["mode"])): r for r in rows}


def check_claims(
    rows: Iterable[Row], mode: str = "sim", claims: Sequence[Claim] | None = None
) -> list[Verdict]:
    """Check every claim against the rows of one mode of a metrics table.

    Args:
        rows: one mapping per (controller, case, mode) with ``controller``, ``case``, ``mode`` and
            the metric columns; the controllers named ``tsfadsc``, ``dsc``, ``smc`` play the roles.
        mode: ``"sim"`` or ``"rig"``.
        claims: the claims (default :data:`CLAIMS`).

    Returns:
        One verdict per claim.
    """
    table = index(rows)
    out = []
    for claim in claims or CLAIMS:
        try:
            holds, evidence = claim.check(table, mode)
        except KeyError as missing:
            out.append(Verdict(claim.id, NOT_EVALUATED, f"needs the run {missing.args[0]}"))
            continue
        out.append(Verdict(claim.id, REPRODUCED if holds else NOT_REPRODUCED, evidence))
    return out


@dataclass(frozen=True)
class Sensitivity:
    """A claim re-checked across the settings of one axis.

    Attributes:
        claim: the claim's id.
        axis: what varies (``"SMC's sliding poles p (rad/s)"``).
        settings: the settings' labels, in order.
        holds: per setting, whether the claim held (None: not evaluated).
        status: ``"robust"`` (held at every evaluated setting), ``"fragile"`` (held at some,
            not at others) or ``"fails throughout"``.
        evidence: per setting, the deciding numbers.
    """

    claim: str
    axis: str
    settings: tuple[str, ...]
    holds: tuple[bool | None, ...]
    status: str
    evidence: tuple[str, ...] = field(default_factory=tuple)

    def summary(self) -> str:
        """One line: the status and the settings where the claim holds."""
        held = [s for s, h in zip(self.settings, self.holds, strict=True) if h]
        failed = [s for s, h in zip(self.settings, self.holds, strict=True) if h is False]
        if self.status == ROBUST:
            return f"robust over {', '.join(self.settings)}"
        if self.status == FAILS:
            return f"fails at every setting ({', '.join(self.settings)})"
        return f"fragile: holds at {', '.join(held)}, not at {', '.join(failed)}"


def sensitivity(
    claim_id: str, axis: str, variants: Sequence[tuple[str, Iterable[Row]]], mode: str = "sim"
) -> Sensitivity:
    """Re-check one claim at each setting of an axis.

    Args:
        claim_id: the claim.
        axis: what varies.
        variants: ``[(setting label, metrics rows)]`` in the axis' order.
        mode: the rows' mode.

    Returns:
        The claim's robustness along the axis.
    """
    claim = next(c for c in CLAIMS if c.id == claim_id)
    holds: list[bool | None] = []
    evidence = []
    for _, rows in variants:
        (v,) = check_claims(rows, mode, [claim])
        holds.append(None if v.status == NOT_EVALUATED else v.status == REPRODUCED)
        evidence.append(v.evidence)
    evaluated = [h for h in holds if h is not None]
    status = ROBUST if evaluated and all(evaluated) else (FAILS if not any(evaluated) else FRAGILE)
    return Sensitivity(
        claim_id, axis, tuple(label for label, _ in variants), tuple(holds), status, tuple(evidence)
    )


def metrics_table(rows: Iterable[Row], keys: bool = True) -> list[str]:
    """A metrics table in Markdown, one line per row (the report's and ``compare.py``'s).

    Args:
        rows: mappings with ``controller``, ``case``, ``mode`` and the metric columns.
        keys: include the case and mode columns.

    Returns:
        The table's lines.
    """
    head = "| policy | " + ("case | mode | " if keys else "")
    lines = [
        head + "success | settling | overshoot | steady-state error | IAE (m s) | peak \\|u\\| | TV (V/s) | peak \\|x3\\| | on stop | peak \\|f\\| | after disturbance: peak / recovery |",
        "|---|" + ("---|---|" if keys else "") + "---|" * 11,
    ]  # fmt: skip
    for r in rows:
        g = r.get
        dist = (
            "-"
            if g("disturbance_peak_m") is None
            else f"{_mm(g('disturbance_peak_m'))} / {_s(g('recovery_time_s'))}"
        )
        where = f"{g('case')} | {g('mode')} | " if keys else ""
        lines.append(
            f"| {g('controller')} | {where}{'yes' if g('success') else 'no'} | {_s(g('settling_time_s'))} | "
            f"{_mm(g('overshoot_m'))} | {_mm(g('steady_state_error_m'))} | {_fmt(g('iae'), digits=3)} | "
            f"{_fmt(g('max_abs_voltage_v'), ' V', digits=1)} | {_fmt(g('voltage_tv_per_s'), digits=0)} | "
            f"{_fmt(g('max_abs_beam_angle_rad'), ' rad', digits=4)} | "
            f"{_s(g('time_on_stop_s'))} | {_fmt(g('max_abs_f'), digits=3)} | {dist} |"
        )
    return lines


def _policy_table(rows: Iterable[Row], case: int, mode: str) -> list[str]:
    selected = [r for r in rows if int(r["case"]) == case and r["mode"] == mode]
    return metrics_table(selected, keys=False) if selected else []


_MARK = {REPRODUCED: "holds", NOT_REPRODUCED: "**does not hold**", NOT_EVALUATED: "not evaluated"}


def render_report(
    columns: Mapping[str, Sequence[Verdict]],
    rows: Sequence[Row] = (),
    notes: Mapping[str, str] | None = None,
    header: str = "",
    sensitivities: Sequence[Sensitivity] = (),
    sections: Sequence[tuple[str, str]] = (),
) -> str:
    """The reproduction report in Markdown.

    Args:
        columns: ``{column title: verdicts}``, e.g. ``{"simulation": ..., "simulated rig": ...}``;
            each claim appears once, with one evidence column per entry.
        rows: the metrics table of the paper suite, for the per-case tables.
        notes: per claim id, what the numbers mean.
        header: text under the title (how the runs were made).
        sensitivities: robustness of the claims (from :func:`sensitivity`).
        sections: further ``(title, Markdown)`` sections (ablations, sweeps, ...).

    Returns:
        The report.
    """
    notes = notes or {}
    titles = list(columns)
    by_column = {c: {v.claim: v for v in vs} for c, vs in columns.items()}
    out = ["# Reproduction report", ""]
    if header:
        out += [header, ""]
    first = titles[0] if titles else None
    if first:
        verdicts = list(by_column[first].values())
        counts = {s: sum(v.status == s for v in verdicts) for s in (REPRODUCED, NOT_REPRODUCED)}
        out += [
            f"The paper makes {len(CLAIMS)} distinct statements in Section V; in {first} "
            f"{counts[REPRODUCED]} hold and {counts[NOT_REPRODUCED]} "
            f"{'does' if counts[NOT_REPRODUCED] == 1 else 'do'} not. Each is listed once: "
            "where the paper supports it, then this project's evidence in separate columns.",
            "",
        ]
    out += [
        "| statement | paper's evidence | " + " | ".join(titles) + " | robustness |",
        "|---|---|" + "---|" * len(titles) + "---|",
    ]
    for claim in CLAIMS:
        cells = [
            _MARK[by_column[c][claim.id].status] if claim.id in by_column[c] else "-"
            for c in titles
        ]
        robust = [s for s in sensitivities if s.claim == claim.id]
        rob = "; ".join(f"{s.axis}: {s.status}" for s in robust) or "-"
        text = claim.text.replace("|", "\\|")
        out.append(f"| {text} | {claim.source} | " + " | ".join(cells) + f" | {rob} |")
    out += ["", "## The statements and their numbers", ""]
    for claim in CLAIMS:
        out += [f"### {claim.text}", "", f"*Paper:* {claim.source}.", ""]
        for c in titles:
            v = by_column[c].get(claim.id)
            if v is not None:
                out += [f"* *{c}:* {_MARK[v.status]}. {v.evidence}."]
        for s in (s for s in sensitivities if s.claim == claim.id):
            out += [f"* *{s.axis}:* {s.summary()}."]
        out.append("")
        if claim.id in notes:
            out += [notes[claim.id], ""]
    if sensitivities:
        out += [
            "## Sensitivity",
            "",
            "| statement | axis | " + "setting: holds? | " * 1 + "verdict |",
            "|---|---|---|---|",
        ]
        for s in sensitivities:
            cells = ", ".join(
                f"{label}: {'yes' if h else ('no' if h is False else 'n/a')}"
                for label, h in zip(s.settings, s.holds, strict=True)
            )
            out.append(f"| {s.claim} | {s.axis} | {cells} | {s.status} |")
        out.append("")
    for title, text in sections:
        out += [f"## {title}", "", text, ""]
    if rows:
        out += ["## Every policy per case, learned agents beside the classical controllers", ""]
        for mode in ("sim", "rig"):
            for case in (1, 2, 3, 4):
                lines = _policy_table(rows, case, mode)
                if lines:
                    name = (
                        "simulation"
                        if mode == "sim"
                        else "simulated rig (sensor and actuator model)"
                    )
                    out += [f"### Case {case}, {name}", "", *lines, ""]
    return "\n".join(out)
