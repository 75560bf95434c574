"""What ``identify`` prints and plots, and the report it stores in the rig file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from heli_twin.identify.fit import DERIVED, FREE, Identification


def as_dict(ident: Identification) -> dict:
    """The report as plain data (JSON-safe): estimates with intervals, correlations, validation."""
    return {"estimates": ident.estimates, "correlated_pairs": [list(c) for c in ident.correlations],
            "validation_nrmse": ident.nrmse, "fit_nrmse": ident.fit_nrmse, "windows": ident.windows,
            "measured_inputs": ident.measured, "iterations": ident.iterations, "wall_s": ident.wall_s}


def _row(name: str, e: dict) -> str:
    nominal = e["nominal"]
    change = f"{100 * (e['value'] / nominal - 1):+7.2f} %" if nominal else "        "
    half = 0.5 * (e["high"] - e["low"])
    rel = f"{100 * half / abs(e['value']):6.2f} %" if e["value"] else "       "
    return (f"  {name:16s} {e['value']:12.6g} +- {half:10.3g} ({rel})  {e['unit']:10s} "
            f"nominal {nominal:10.6g} {change}")


def text(ident: Identification) -> str:
    """The report as a table: per parameter the estimate, its 95 % interval, the nominal value."""
    lines = ["identified (95 % intervals; nominal: the rig given by --profile or --params)"]
    lines += [_row(n, ident.estimates[n]) for n in FREE]
    lines.append("derived")
    lines += [_row(n, ident.estimates[n]) for n in DERIVED]
    if ident.measured:
        lines.append("measured inputs: " + ", ".join(f"{k} = {v:g}" for k, v in ident.measured.items()))
    else:
        lines.append("measured inputs: none (the masses and K_f carry the nominal m_w's scale; the ratios "
                     "are the rig's)")
    if ident.correlations:
        pairs = ", ".join(f"{a}/{b} (rho {r:+.3f})" for a, b, r in ident.correlations)
        lines.append(f"poorly separated: {pairs}")
    w = ident.windows
    lines.append(f"fit on {w['fit']} windows of {w['samples']} samples; NRMSE on the fit: "
                 + ", ".join(f"{k} {v:.4f}" for k, v in ident.fit_nrmse.items()))
    lines.append(f"validation on {w['validation']} windows the fit did not see (the rig frozen, each "
                 "window's start fitted): NRMSE " + ", ".join(f"{k} {v:.4f}" for k, v in ident.nrmse.items()))
    lines.append(f"{ident.iterations} iterations, {ident.wall_s:.1f} s")
    return "\n".join(lines)


def plot(ident: Identification, path) -> Path:
    """Measured against simulated angles on the validation windows (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = ident.validation
    path = Path(path)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    names = (("eps", "elevation"), ("p", "pitch"), ("lambda", "travel"))
    if not v:
        fig.suptitle("no validation windows")
    else:
        t, meas, sim, win = v["t"], np.degrees(v["measured"]), np.degrees(v["simulated"]), v["window"]
        for j, (key, label) in enumerate(names):
            ax = axes[j]
            for k in range(0, len(t), win):
                seg = slice(k, k + win)
                ax.plot(t[seg], meas[seg, j], color="0.3", lw=1.0, label="measured" if k == 0 else None)
                ax.plot(t[seg], sim[seg, j], color="tab:orange", lw=1.0, ls="--",
                        label="simulated" if k == 0 else None)
            nrmse = ident.nrmse[key]
            ax.set_ylabel(f"{label} [deg]")
            ax.set_title(f"{label}: NRMSE {nrmse:.4f}" if math.isfinite(nrmse) else label, fontsize=9)
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"identified rig on the validation windows ({win} samples each, the rig frozen)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
