"""The quality bar an agent must meet to be shipped, measured with the project's own evaluation.

One check, two bars (a config's ``quality`` names its bar):

* ``"plain"``: in each of the paper's cases 1-4 on the plant, and in the six
  :data:`OFF_CASE_SCENARIOS` (starts, setpoints and balls outside the cases, inside the training
  distribution), the ball within +-3.6 mm of y_d from t = 8 s on (from 18 s on in case 4, after
  the disturbance at 10 s), the beam never on a stop, no early end;
* ``"rig"``: the paper's cases under the default rig model (noise off) with the same band, and
  the voltage's total variation at most
  :data:`~ballbeam_gym.lab.rig_study.TV_BAR_V_PER_S` (SMC's in case 1; TSFADSC's is
  10 V/s, LQR's 37); and with the rig's position noise on, the band, ∫u² dt at most
  :data:`ENERGY_FACTOR` times TSFADSC's in the same case, and the beam's angular velocity after
  settling at most :data:`BEAM_RATE_BAR_RAD_S` RMS.

:func:`check` returns every check's verdict and numbers; :meth:`Quality.at_least` is how
``--ship`` compares a new agent with the one it would replace on the same check: it must hold the
bar and pass at least as many checks, with no larger mean error after settling when the counts
tie.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.rig_study import (
    BEAM_RATE_BAR_RAD_S,
    ENERGY_FACTOR,
    TV_BAR_V_PER_S,
    band_holds,
)
from ballbeam_gym.lab.runner import run_episodes
from ballbeam_gym.lab.suites import Episode, get_suite

__all__ = [
    "BARS",
    "BEAM_RATE_BAR_RAD_S",
    "ENERGY_FACTOR",
    "OFF_CASE_SCENARIOS",
    "TV_BAR_V_PER_S",
    "Quality",
    "band_holds",
    "check",
    "paper_episodes",
]

#: The bars by name.
BARS = ("plain", "rig")
#: Starts, setpoints and balls outside the paper's cases (reset options), for the plain bar.
OFF_CASE_SCENARIOS: list[dict[str, Any]] = [
    {"x0": [0.05, 0.0, 0.0, 0.0], "target": 0.3},
    {"x0": [0.35, 0.05, 0.05, 0.0], "target": 0.12},
    {"x0": [0.2, -0.1, -0.06, 0.2], "target": 0.25},
    {"x0": [0.03, 0.0, 0.08, 0.0], "target": 0.15, "ball": {"mass": 0.03, "radius": 0.0098}},
    {"x0": [0.3, 0.0, -0.05, 0.0], "target": 0.2, "ball": {"mass": 0.019, "radius": 0.0082}},
    {"x0": [0.38, 0.0, 0.0, 0.0], "target": 0.28, "ball": {"mass": 0.025, "radius": 0.009}},
]


def paper_episodes(rig: bool, noise: bool = False) -> list[Episode]:
    """The ``paper`` suite's cases 1-4 on the plant, or under the rig (its noise on or off)."""
    episodes = [e for e in get_suite("paper").episodes if (e.rig is not None) == rig]
    if rig and noise:
        episodes = [dataclasses.replace(e, rig={**(e.rig or {}), "noise": True}) for e in episodes]
    return episodes


def _off_case_episodes() -> list[Episode]:
    return [
        Episode(
            index=i,
            x0=tuple(s["x0"]),
            target=s["target"],
            ball=s.get("ball"),
            seed=i,
            tags=("off-case",),
        )
        for i, s in enumerate(OFF_CASE_SCENARIOS)
    ]


def _rows(policy: Any, episodes: list[Episode], name: str) -> dict[str, dict[str, Any]]:
    out = {}
    for e, r in zip(episodes, run_episodes(policy, episodes, record=True), strict=True):
        traj = r.trajectory
        assert traj is not None
        settled = 18.0 if e.case == 4 else 8.0
        after = traj.time >= settled
        row = dict(metrics(traj, band=BAND_M))
        row.update(band_holds(traj, from_s=settled))
        row["beam_rate_settled_rms"] = (
            float(np.sqrt(np.mean(traj.states[after, 3] ** 2))) if after.any() else float("inf")
        )
        label = f"case {e.case}" if e.case is not None else f"scenario {e.index}"
        out[f"{name} {label}"] = row
    return out


@dataclasses.dataclass(frozen=True)
class Quality:
    """The verdict of a bar.

    Attributes:
        bar: ``"plain"`` or ``"rig"``.
        checks: ``{"<setting> <episode>": {check name: passed}}``.
        numbers: the same keys: the episode's metrics and :func:`band_holds`' numbers.
    """

    bar: str
    checks: Mapping[str, Mapping[str, bool]]
    numbers: Mapping[str, Mapping[str, Any]]

    @property
    def holds(self) -> bool:
        """Every check passed."""
        return all(all(c.values()) for c in self.checks.values())

    @property
    def passed(self) -> int:
        """How many checks passed."""
        return sum(sum(c.values()) for c in self.checks.values())

    @property
    def total(self) -> int:
        """How many checks there are."""
        return sum(len(c) for c in self.checks.values())

    @property
    def mean_error_after_m(self) -> float:
        """The mean over episodes of the largest error after settling (m)."""
        return float(np.mean([n["max_error_after_m"] for n in self.numbers.values()]))

    def at_least(self, other: Quality) -> bool:
        """Whether this holds the bar and is at least as good as ``other`` on the same check."""
        if self.bar != other.bar:
            raise ValueError(f"bars differ: {self.bar!r} and {other.bar!r}")
        if not self.holds or self.passed < other.passed:
            return False
        return self.passed > other.passed or self.mean_error_after_m <= other.mean_error_after_m

    def summary(self) -> str:
        """One line: the bar, the checks passed, the failures."""
        failed = [f"{k}: {c}" for k, cs in self.checks.items() for c, ok in cs.items() if not ok]
        return (
            f"{self.bar} bar {'holds' if self.holds else 'fails'}: {self.passed}/{self.total} "
            f"checks, mean error after settling {1e3 * self.mean_error_after_m:.2f} mm"
            + (f"; failed {', '.join(failed)}" if failed else "")
        )


def check(policy: Any, bar: str = "plain", reference: Any = None) -> Quality:
    """Measure ``policy`` against ``bar`` (see the module docstring).

    Args:
        policy: anything with a batched ``predict`` at 1 ms.
        bar: ``"plain"`` or ``"rig"``.
        reference: the rig bar's reference for ∫u² dt (default: TSFADSC, from the registry).

    Raises:
        ValueError: for an unknown bar.
    """
    if bar not in BARS:
        raise ValueError(f"unknown bar {bar!r}; valid are {list(BARS)}")
    checks: dict[str, dict[str, bool]] = {}
    if bar == "plain":
        numbers = {
            **_rows(policy, paper_episodes(rig=False), "plant"),
            **_rows(policy, _off_case_episodes(), "plant"),
        }
        checks = {k: {"band": bool(n["holds"])} for k, n in numbers.items()}
        return Quality(bar, checks, numbers)
    if reference is None:
        from ballbeam_gym.lab import registry

        reference = registry.make("tsfadsc")
    quiet = _rows(policy, paper_episodes(rig=True), "rig")
    noisy = _rows(policy, paper_episodes(rig=True, noise=True), "noise")
    energy = {
        k.split(" ", 1)[1]: n["control_energy"]
        for k, n in _rows(reference, paper_episodes(rig=True, noise=True), "noise").items()
    }
    for k, n in quiet.items():
        checks[k] = {"band": bool(n["holds"]), "tv": bool(n["voltage_tv_per_s"] <= TV_BAR_V_PER_S)}
    for k, n in noisy.items():
        checks[k] = {
            "band": bool(n["holds"]),
            "energy": bool(n["control_energy"] <= ENERGY_FACTOR * energy[k.split(" ", 1)[1]]),
            "beam_rate": bool(n["beam_rate_settled_rms"] <= BEAM_RATE_BAR_RAD_S),
        }
    return Quality(bar, checks, {**quiet, **noisy})
