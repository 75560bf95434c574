"""Figures in the paper's style: eps, p, lambda (with references) and both voltages over time.

Plot functions take ``axes=None`` (they make a figure) and return the axes; files are PNG.
Figures are made with ``matplotlib.figure.Figure`` (no pyplot state, no backend switch), so
importing this module changes nothing in a notebook and needs no display.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from controllers.errors import ArtifactError

LABELS = ("elevation [deg]", "pitch [deg]", "travel [deg]")


def plot_trajectory(traj, axes=None, title: str | None = None, color: str = "C0"):
    """Four stacked axes: eps, p, lambda (+ reference, dashed) and U_f, U_b (V, relative to V_op)."""
    if axes is None:
        axes = Figure(figsize=(6, 8)).subplots(4, 1, sharex=True)
    t = traj.t
    for i, ax in enumerate(axes[:3]):
        ax.plot(t, np.degrees(traj.x[:, i]), color=color, lw=1.3, label="twin" if i == 0 else None)
        if i != 1:
            ax.plot(t, np.degrees(traj.ref[:, i]), "k--", lw=0.9, label="reference" if i == 0 else None)
        ax.set_ylabel(LABELS[i])
        ax.grid(alpha=0.3)
    axes[3].plot(t, traj.u[:, 0], color="C2", lw=1.0, label="U_f")
    axes[3].plot(t, traj.u[:, 1], color="C3", lw=1.0, label="U_b")
    axes[3].set_ylabel("voltage - V_op [V]")
    axes[3].set_xlabel("time [s]")
    axes[3].grid(alpha=0.3)
    axes[3].legend(loc="upper right", fontsize=8)
    for ev in traj.meta.get("events", []):
        for ax in axes:
            ax.axvline(ev["t"], color="0.5", lw=0.8, ls=":")
    if title:
        axes[0].set_title(title, fontsize=10)
    return axes


def plot_comparison(trajs: dict, path: str | Path | None = None, suptitle: str = ""):
    """Side by side (one column per controller, e.g. EMPC and PID), shared y ranges per row."""
    fig = Figure(figsize=(5.2 * len(trajs), 8.5))
    axes = fig.subplots(4, len(trajs), sharex=True, squeeze=False)
    for j, (name, traj) in enumerate(trajs.items()):
        plot_trajectory(traj, axes[:, j], title=name, color=f"C{j}")
    for i in range(4):
        lo = min(ax.get_ylim()[0] for ax in axes[i])
        hi = max(ax.get_ylim()[1] for ax in axes[i])
        for ax in axes[i]:
            ax.set_ylim(lo, hi)
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    fig.tight_layout()
    if path is not None:
        save(fig, path)
    return fig


def save(fig, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` (folders made); the path, or ArtifactError where it cannot be written."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise ArtifactError(f"cannot write the plot {path}: {exc.strerror}") from None
    return path
