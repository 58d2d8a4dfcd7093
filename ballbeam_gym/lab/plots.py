"""Figures in the paper's arrangement, every policy overlaid (needs matplotlib, extra ``plot``).

Per case and mode: ball position and velocity (the paper's Figs. 5, 9, 13, 18, 21, 24, 27), beam
angle and angular velocity (Figs. 6, 10, 14, 19, 22, 25, 28), control voltage (Figs. 7, 11, 15, 20,
23, 26, 29) and DSC's |f(t)| (Figs. 8, 12). The sweep's heat maps live here too.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .rollout import Trajectory

__all__ = ["PAPER_FIGURES", "case_figures", "success_heatmap"]

#: The paper's figure numbers per (case, mode): ball, beam, voltage, |f|.
PAPER_FIGURES: dict[tuple[int, str], tuple[int | None, ...]] = {
    (1, "sim"): (5, 6, 7, 8),
    (2, "sim"): (9, 10, 11, 12),
    (3, "sim"): (13, 14, 15, None),
    (4, "sim"): (27, 28, 29, None),
    (1, "rig"): (18, 19, 20, None),
    (2, "rig"): (21, 22, 23, None),
    (3, "rig"): (24, 25, 26, None),
    (4, "rig"): (27, 28, 29, None),
}
_MODE = {"sim": "simulation", "rig": "rig model"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Line styles after the first ten colours, so that more than ten policies stay apart.
_LINESTYLES = ("-", "--", ":", "-.")


def _style(k: int) -> dict[str, Any]:
    """The colour and line style of the k-th policy on a figure (tab10, then dashed, ...)."""
    return {"color": f"C{k % 10}", "linestyle": _LINESTYLES[(k // 10) % len(_LINESTYLES)]}


def _cf(fig: int | None) -> str:
    return f" (cf. Fig. {fig})" if fig else ""


def case_figures(
    trajectories: Mapping[str, Trajectory],
    case: int,
    mode: str,
    out: str | Path,
    x3_stop: float = 0.095,
) -> list[Path]:
    """Write the figures of one case and mode.

    Args:
        trajectories: ``{policy name: trajectory}``.
        case: the case number (for titles and file names).
        mode: ``"sim"`` or ``"rig"``.
        out: directory.
        x3_stop: the stops, drawn on the beam-angle plot (rad).

    Returns:
        The paths written.
    """
    plt = _pyplot()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = PAPER_FIGURES.get((case, mode), (None, None, None, None))
    title = f"Case {case}, {_MODE.get(mode, mode)}"
    written = []

    def finish(fig: Any, name: str) -> None:
        fig.tight_layout()
        path = out / f"case{case}_{mode}_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    def two_panels(
        columns: tuple[int, int], labels: tuple[str, str], what: str, fig_no: int | None
    ) -> Any:
        fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
        for k, (name, tr) in enumerate(trajectories.items()):
            for ax, col in zip(axes, columns, strict=True):
                ax.plot(tr.time, tr.states[:, col], label=name, lw=1.2, **_style(k))
        for ax, label in zip(axes, labels, strict=True):
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[1].set_xlabel("time (s)")
        axes[0].set_title(f"{title}: {what}{_cf(fig_no)}")
        return fig, axes

    fig, axes = two_panels(
        (0, 1), ("ball position x1 (m)", "ball velocity x2 (m/s)"), "ball", figs[0]
    )
    any_tr = next(iter(trajectories.values()))
    axes[0].plot(any_tr.time, any_tr.target, "k--", lw=0.8, label="setpoint y_d")
    axes[0].legend(fontsize=8, ncol=2)
    finish(fig, "ball")

    fig, axes = two_panels(
        (2, 3),
        ("beam angle x3 (rad)", "beam angular velocity x4 (rad/s)"),
        "beam; dotted: the stops",
        figs[1],
    )
    for stop in (-x3_stop, x3_stop):
        axes[0].axhline(stop, color="grey", ls=":", lw=0.8)
    axes[0].legend(fontsize=8, ncol=2)
    finish(fig, "beam")

    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for k, (name, tr) in enumerate(trajectories.items()):
        ax.plot(tr.time, tr.inputs, label=name, lw=1.0, **_style(k))
    ax.set_ylabel("motor voltage u (V)")
    ax.set_xlabel("time (s)")
    ax.set_title(f"{title}: control voltage{_cf(figs[2])}")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    finish(fig, "voltage")

    with_f = {n: tr for n, tr in trajectories.items() if "f" in tr.diagnostics}
    if with_f:
        fig, ax = plt.subplots(figsize=(7.5, 3.6))
        for name, tr in with_f.items():
            ax.plot(tr.time, np.abs(tr.diagnostics["f"]), label=f"{name} |f(t)|", lw=1.2)
        ax.axhline(1.0, color="r", ls="--", lw=0.8, label="feasibility limit |f| = 1")
        ax.set_ylabel("|f(t)| of (19)")
        ax.set_xlabel("time (s)")
        ax.set_title(f"{title}: DSC's arcsine argument{_cf(figs[3])}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        finish(fig, "f")
    return written


def success_heatmap(
    success: np.ndarray,
    x_edges: Sequence[float],
    y_edges: Sequence[float],
    title: str,
    path: str | Path,
    x_label: str = "ball mass (kg)",
    y_label: str = "disturbance impulse (N s)",
) -> Path:
    """A heat map of success rates over two binned parameters.

    Args:
        success: ``(len(y_edges) - 1, len(x_edges) - 1)`` rates in [0, 1] (NaN where a bin is empty).
        x_edges: bin edges along x.
        y_edges: bin edges along y.
        title: the title.
        path: the PNG to write.
        x_label: x axis label.
        y_label: y axis label.

    Returns:
        The path.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.6))
    mesh = ax.pcolormesh(
        x_edges, y_edges, np.ma.masked_invalid(success), vmin=0.0, vmax=1.0, cmap="viridis"
    )
    fig.colorbar(mesh, ax=ax, label="success rate")
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title)
    for i in range(success.shape[0]):
        for j in range(success.shape[1]):
            if np.isfinite(success[i, j]):
                ax.text((x_edges[j] + x_edges[j + 1]) / 2, (y_edges[i] + y_edges[i + 1]) / 2,
                        f"{success[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        color="w" if success[i, j] < 0.6 else "k")  # fmt: skip
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
