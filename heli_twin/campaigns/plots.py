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
    if _short(r):
        text += f" Nc{r['constraint_horizon']}"
    return text


MARKERS = {"none": "o", "window": "s", "ramp": "^"}  #: a law's marker: its preview
KINDS = {"": ("one move per stage", "C0"), "moves": ("moves held in blocks", "C1"),
         "offsets": ("offsets from LQR held in blocks", "C2")}  #: a law's colour: its blocking


def _kind(r: dict) -> str:
    """The KINDS key of a law's blocking ("o1+2+3": offsets, see design.offsets_of)."""
    from heli_twin.campaigns.design import offsets_of

    blocks = str(r.get("blocks") or "")
    return "" if not blocks else ("offsets" if offsets_of(blocks) else "moves")


def _short(r: dict) -> bool:
    """Whether a law bounds fewer stages than its horizon (a constraint horizon)."""
    return r.get("constraint_horizon") not in (None, "", "all")


def _legend(mine: list[dict], paper_n: int, ts_all: list, cmap) -> list:
    """The legend's handles: the paper's law, the colours (Ts, or the blockings), the previews'
    markers and the hollow constraint-horizon marker, each only where the laws have it."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="red", marker="o", ls="", mfc="none", ms=10,
                      label=f"paper (Ts 0.5, N {paper_n})")]
    if len(ts_all) > 1:
        handles += [Line2D([], [], color=cmap(k / max(1, len(ts_all) - 1)), marker="o", ls="",
                           label=f"Ts {t:g} s") for k, t in enumerate(ts_all)]
    else:
        handles += [Line2D([], [], color=KINDS[k][1], marker="o", ls="", label=KINDS[k][0])
                    for k in sorted({_kind(r) for r in mine})]
    previews = sorted({str(r.get("preview") or "none") for r in mine})
    if previews != ["none"]:
        handles += [Line2D([], [], color="grey", marker=MARKERS.get(p, "o"), ls="", label=f"preview {p}")
                    for p in previews]
    if any(_short(r) for r in mine):
        handles.append(Line2D([], [], color="grey", marker="o", mfc="none", ls="",
                              label="bounds over the first N_c stages"))
    return handles


def pareto_figure(rows: list[dict], path: Path) -> Path:
    """Regions against IAE for each problem, the paper's Ts = 0.5 s, N = 1 / 2 ringed. Colour: Ts
    when the grid has several, else the blocking; marker: the preview; hollow: a constraint
    horizon shorter than N. The front's laws are labelled."""
    plt = _plt()
    problems = sorted({r["problem"] for r in rows})
    fig, axes = plt.subplots(1, len(problems), figsize=(6.2 * len(problems), 4.8), squeeze=False)
    ts_all = sorted({r["ts_s"] for r in rows})
    cmap = plt.get_cmap("viridis")
    by_ts = len(ts_all) > 1

    def colour(r):
        return cmap(ts_all.index(r["ts_s"]) / max(1, len(ts_all) - 1)) if by_ts else KINDS[_kind(r)][1]

    for ax, prob in zip(axes[0], problems):
        mine = [r for r in rows if r["problem"] == prob and r.get("status") == "ok"]
        key = "lam_iae_deg_s" if prob == "tracking" else "eps_iae_deg_s"
        for r in mine:
            c = colour(r)
            mark = MARKERS.get(str(r.get("preview") or "none"), "o")
            ax.scatter([r["regions"]], [r[key]], s=46, marker=mark, facecolors="none" if _short(r) else c,
                       edgecolors=c, linewidths=1.4)
        paper_n = 2 if prob == "tracking" else 1
        for r in mine:
            if (abs(r["ts_s"] - 0.5) < 1e-12 and r["horizon"] == paper_n and not r.get("blocks")
                    and r.get("preview", "none") in ("none", None, "") and not _short(r)):
                ax.scatter([r["regions"]], [r[key]], s=200, facecolors="none", edgecolors="red",
                           linewidths=1.5)
        # the Pareto front: no other law has fewer regions and a smaller IAE; its laws labelled
        front = sorted((r for r in mine if not _beaten(r, mine, key)),
                       key=lambda r: (r["regions"], r[key]))
        if front:
            ax.step([r["regions"] for r in front], [r[key] for r in front], where="post", color="grey",
                    lw=0.8)
        for r in front:
            ax.annotate(_law_label(r) + (f", Ts {r['ts_s']:g}" if by_ts else ""), (r["regions"], r[key]),
                        textcoords="offset points", xytext=(5, 4), fontsize=7)
        limited = [r for r in rows if r["problem"] == prob and r.get("status") != "ok"]
        title = f"{prob}: {len(mine)} laws" + (f" ({len(limited)} over the limits)" if limited else "")
        axis = "travel" if prob == "tracking" else "elevation"
        ax.set(xscale="log", xlabel="regions", ylabel=f"IAE {axis} [deg s]", title=title)
        ax.legend(handles=_legend(mine, paper_n, ts_all, cmap), fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
