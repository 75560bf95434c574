"""The campaigns' figures: box plots and pass rates (robustness), the Pareto front (design)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def robustness_figure(rows: list[dict], scenarios, controllers, path: Path) -> Path:
    """Per scenario: the IAE of eps and lambda per controller (box plots), and the pass rates."""
    plt = _plt()
    fig, axes = plt.subplots(3, len(scenarios), figsize=(3.4 * len(scenarios), 8.5), squeeze=False)
    for j, s in enumerate(scenarios):
        for i, (key, label) in enumerate((("eps_iae_deg_s", "IAE elevation [deg s]"),
                                          ("lam_iae_deg_s", "IAE travel [deg s]"))):
            ax = axes[i, j]
            data = [[r[key] for r in rows if r["scenario"] == s and r["controller"] == c
                     and r.get("status") == "ok" and r.get(key) is not None] for c in controllers]
            ax.boxplot([d if d else [np.nan] for d in data], tick_labels=[c.upper() for c in controllers],
                       showfliers=True)
            ax.set_yscale("log")
            ax.set_title(s if i == 0 else "")
            if j == 0:
                ax.set_ylabel(label)
        ax = axes[2, j]
        rates = []
        for c in controllers:
            mine = [r for r in rows if r["scenario"] == s and r["controller"] == c
                    and r.get("status") != "invalid_plant"]
            rates.append(100.0 * sum(bool(r.get("passed")) for r in mine) / len(mine) if mine else 0.0)
        ax.bar([c.upper() for c in controllers], rates, color="tab:green")
        ax.set_ylim(0, 100)
        for x, v in enumerate(rates):
            ax.text(x, v + 2, f"{v:.0f}%", ha="center", fontsize=8)
        if j == 0:
            ax.set_ylabel("pass rate [%]")
    n = len({r["case"] for r in rows})
    bad = len({r["case"] for r in rows if r.get("status") == "invalid_plant"})
    # two lines: on a figure of two scenarios one line is wider than the figure
    fig.suptitle(f"robustness: {n} sampled plants ({bad} no rig, left out), designs nominal\n"
                 "(pass: settles, in bounds, no clipping)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _beaten(r: dict, rows: list[dict], key: str) -> bool:
    """Whether another law has no more regions and a smaller ``key`` (or fewer and no larger)."""
    return any((o["regions"] <= r["regions"] and o[key] < r[key])
               or (o["regions"] < r["regions"] and o[key] <= r[key]) for o in rows)


def _law_label(r: dict) -> str:
    """A law's label in the figure: N, its blocks and its preview when it has them."""
    text = f"N{r['horizon']}"
    if r.get("blocks"):
        text += f" [{r['blocks']}]"
    if r.get("preview") not in (None, "", "none"):
        text += f" {r['preview']}"
    if r.get("constraint_horizon") not in (None, "", "all"):
        text += f" Nc{r['constraint_horizon']}"
    return text


def pareto_figure(rows: list[dict], path: Path) -> Path:
    """Regions against IAE for each problem, coloured by Ts, the paper's Ts = 0.5 s, N = 1 / 2 ringed."""
    plt = _plt()
    problems = sorted({r["problem"] for r in rows})
    fig, axes = plt.subplots(1, len(problems), figsize=(5.5 * len(problems), 4.4), squeeze=False)
    ts_all = sorted({r["ts_s"] for r in rows})
    cmap = plt.get_cmap("viridis")
    colour = {t: cmap(k / max(1, len(ts_all) - 1)) for k, t in enumerate(ts_all)}
    for ax, prob in zip(axes[0], problems):
        mine = [r for r in rows if r["problem"] == prob and r.get("status") == "ok"]
        key = "lam_iae_deg_s" if prob == "tracking" else "eps_iae_deg_s"
        for t in ts_all:
            pts = [(r["regions"], r[key], _law_label(r)) for r in mine if r["ts_s"] == t]
            if pts:
                ax.scatter([p[0] for p in pts], [p[1] for p in pts], color=colour[t], s=40,
                           label=f"Ts {t:g} s")
                for x, y, text in pts:
                    ax.annotate(text, (x, y), textcoords="offset points", xytext=(4, 3), fontsize=7)
        paper_n = 2 if prob == "tracking" else 1
        for r in mine:
            if (abs(r["ts_s"] - 0.5) < 1e-12 and r["horizon"] == paper_n and not r.get("blocks")
                    and r.get("preview", "none") in ("none", None, "")
                    and r.get("constraint_horizon", "all") in ("all", None, "")):
                ax.scatter([r["regions"]], [r[key]], s=180, facecolors="none", edgecolors="red",
                           linewidths=1.5, label=f"paper (Ts 0.5, N {paper_n})")
        # the Pareto front: no other law has fewer regions and a smaller IAE
        front = sorted((r["regions"], r[key]) for r in mine if not _beaten(r, mine, key))
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="grey", lw=0.8)
        limited = [r for r in rows if r["problem"] == prob and r.get("status") != "ok"]
        title = f"{prob}" + (f" ({len(limited)} not built)" if limited else "")
        axis = "travel" if prob == "tracking" else "elevation"
        ax.set(xscale="log", yscale="log", xlabel="regions", ylabel=f"IAE {axis} [deg s]", title=title)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
