"""The paper's Ts / N trade-off (Remark 16), measured: a grid of explicit laws, their size and
offline cost, their evaluation time, and their closed loop on the twin.

One case per (problem, Ts, N, blocking, preview, constraint horizon): the law of the default
design (offset-free, LQR terminal cost) is solved within ``limit_s`` seconds and ``max_regions``
regions, or recorded as ``status = "limit"`` with the reason; then its search tree is built, timed
over sampled parameters, and the scenario of its problem runs on the twin with the law held Ts.

Blockings: ``none`` (a move per stage), ``first`` (the first move its own, the rest of the
horizon one held move: blocks (1, N - 1)), or a pattern such as ``1+2+3`` (the cases of the horizon
it sums to); an ``o`` before it (``ofirst``, ``o1+2+3``) holds the moves' offsets from the LQR
feedback instead of the moves (MPCDesign.block_offsets).  Previews (tracking only): ``none``,
``window``, ``ramp`` (MPCDesign.preview).  Constraint horizons: ``all`` (the bounds at every
stage) or a number of stages N_c (the cases of the horizons longer than N_c;
MPCDesign.constraint_horizon).
"""

from __future__ import annotations

import math
import time

import numpy as np

from controllers.errors import InvalidInputError, RegionLimitError
from heli_twin.baselines import PREVIEWS as MPC_PREVIEWS
from heli_twin.campaigns.base import (
    KEY_COLUMNS,
    RUN_COLUMNS,
    checked_rig,
    error_text,
    nominal_rig,
    positive_int,
    run_figures,
)

TS_GRID_S = (0.1, 0.2, 0.5, 1.0)  #: the sampling times of the grid [s]
HORIZONS = (1, 2, 3)  #: the prediction horizons N
PROBLEMS = {"regulation": "regulation", "tracking": "tracking"}  #: problem -> scenario that runs it
LIMIT_S = 300.0  #: a law whose solve takes longer is recorded as not built
MAX_REGIONS = 25_000  #: ... and one with more regions (its search tree would take minutes more)
TREE_POINTS = 2000  #: sampled parameters the tree evaluation is timed over
TREE_MAX_REGIONS = 6000  #: larger laws run with the sequential search (their trees take minutes)

BLOCKINGS = ("none",)  #: the default blocking axis
PREVIEWS = ("none",)  #: the default preview axis
CONSTRAINT_HORIZONS = ("all",)  #: the default constraint-horizon axis

DESIGN = ["problem", "ts_s", "horizon", "blocks", "preview", "constraint_horizon", "regions", "n_theta",
          "solve_wall_s", "tree_build_wall_s", "tree_eval_median_us", "limit_reason"]


def offsets_of(blocking: str) -> bool:
    """Whether ``blocking`` holds the moves' offsets from the LQR feedback (``o`` before it)."""
    return str(blocking).startswith("o") and str(blocking) != "o"


def blocks_of(blocking: str, horizon: int) -> tuple[int, ...] | None:
    """The blocks of ``blocking`` at ``horizon`` (None: one move per stage); InvalidInputError for a
    name that is none of none, first, or a pattern like 1+2+3 (each with an ``o`` before it)."""
    if offsets_of(blocking):
        blocking = blocking[1:]
    if blocking == "none":
        return None
    if blocking == "first":
        return (1, horizon - 1) if horizon > 1 else None
    try:
        return tuple(int(w) for w in blocking.split("+"))
    except ValueError:
        raise InvalidInputError(f"a blocking is none, first, or stages per move joined by + (e.g. 1+2+3), "
                                f"with o before it for offset blocking (ofirst, o1+2+3), got "
                                f"{blocking!r}") from None


def constraint_horizon_of(text: str) -> int | None:
    """The constraint horizon of an axis entry: None for ``all``, else a number of stages >= 1."""
    if str(text) == "all":
        return None
    try:
        return positive_int(int(str(text)), "a constraint horizon")
    except (ValueError, InvalidInputError):
        raise InvalidInputError(f"a constraint horizon is all or a number of stages >= 1, got "
                                f"{text!r}") from None


def _grid_point(problem: str, horizon: int, blocking: str, preview: str, nc: str = "all") -> bool:
    """Whether (blocking, preview, constraint horizon) makes a law of its own at this problem and
    horizon."""
    blocks = blocks_of(blocking, horizon)
    if blocking != "none" and (blocks is None or sum(blocks) != horizon or max(blocks) == 1):
        return False  # no blocking ("first" at N = 1 or 2), or a pattern of another horizon
    if offsets_of(blocking) and (blocks is None or blocks[0] != 1):
        return False  # offset blocking: the first block is the applied move's own
    stages = constraint_horizon_of(nc)
    if stages is not None and stages >= horizon:
        return False  # the bounds at every stage: the "all" case
    if preview == "ramp" and horizon < 2:
        return False  # a line through one set point (MPCDesign refuses it)
    return preview == "none" or PROBLEMS[problem] == "tracking"


class DesignCampaign:
    """Explicit laws over a Ts x N grid for each problem, on ``profile``'s twin."""

    name = "design"
    columns = KEY_COLUMNS + DESIGN + RUN_COLUMNS

    def __init__(self, ts_s=TS_GRID_S, horizons=HORIZONS, problems=None, profile: str = "paper",
                 limit_s: float = LIMIT_S, max_regions: int = MAX_REGIONS, duration_s: float | None = None,
                 seed: int = 0, cases: int | None = None, rig: dict | None = None, blockings=BLOCKINGS,
                 previews=PREVIEWS, constraint_horizons=CONSTRAINT_HORIZONS) -> None:
        from heli_twin.params import PROFILES

        ts_s = [float(t) for t in ts_s]
        if not ts_s or any(not (math.isfinite(t) and t > 0) for t in ts_s):
            raise InvalidInputError(f"the sampling times must be positive seconds, got {ts_s}")
        horizons = [positive_int(n, "a horizon N") for n in horizons]
        problems = list(problems or PROBLEMS)
        for p in problems:
            if p not in PROBLEMS:
                raise InvalidInputError(f"unknown problem {p!r}; problems: {', '.join(PROBLEMS)}")
        if profile not in PROFILES:
            raise InvalidInputError(f"unknown profile {profile!r}; profiles: {', '.join(PROFILES)}")
        if not (math.isfinite(limit_s) and limit_s > 0):
            raise InvalidInputError(f"the solve limit must be a positive number of seconds, got {limit_s!r}")
        positive_int(max_regions, "max_regions")
        blockings, previews = [str(b) for b in blockings], [str(p) for p in previews]
        for b in blockings:
            blocks_of(b, 1)
        for pv in previews:
            if pv != "none" and pv not in MPC_PREVIEWS:
                raise InvalidInputError(f"a preview is none, window or ramp, got {pv!r}")
        ncs = [str(c) for c in constraint_horizons]
        for c in ncs:
            constraint_horizon_of(c)
        self._axes = {"blockings": blockings, "previews": previews, "constraint_horizons": ncs}
        n = len(self._grid(problems, ts_s, horizons))
        if cases is not None and positive_int(cases, "the number of cases (--cases)") < n:
            n = cases  # the first cases of the grid (problem, then Ts, then N)
        self.options = {"ts_s": ts_s, "horizons": horizons, "problems": problems, "profile": profile,
                        "limit_s": float(limit_s), "max_regions": int(max_regions), "duration_s": duration_s,
                        "seed": int(seed), "cases": n, "rig": checked_rig(rig), **self._axes}

    def _grid(self, problems, ts_s, horizons) -> list[tuple]:
        axes = self._axes
        return [(p, t, n, b, pv, nc) for p in problems for t in ts_s for n in horizons
                for b in axes["blockings"] for pv in axes["previews"] for nc in axes["constraint_horizons"]
                if _grid_point(p, n, b, pv, nc)]

    def cases(self) -> list[dict]:
        o = self.options
        grid = self._grid(o["problems"], o["ts_s"], o["horizons"])
        return [{"case": i, "seed": o["seed"], "problem": p, "ts_s": t, "horizon": n, "blocking": b,
                 "preview": pv, "constraint_horizon": nc}
                for i, (p, t, n, b, pv, nc) in enumerate(grid[:o["cases"]])]

    def prepare(self) -> None:
        """Nothing shared: each case's law is its own (solved once, into the cache, by its worker)."""

    def run_case(self, case: dict) -> list[dict]:
        import warnings

        from controllers.explicit import ExplicitMPC
        from heli_twin import baselines, loop, scenarios
        from heli_twin.cache import cache_dir

        o = self.options
        sc = scenarios.get(PROBLEMS[case["problem"]])
        params = nominal_rig(o)
        blocks = blocks_of(case.get("blocking", "none"), case["horizon"])
        preview = case.get("preview", "none")
        nc = str(case.get("constraint_horizon", "all"))
        offsets = offsets_of(case.get("blocking", "none")) and blocks is not None
        # every law at the case's Ts, the set-point laws included (hold_ts_s None)
        design = baselines.MPCDesign(ts_s=case["ts_s"], hold_ts_s=None, horizon=case["horizon"],
                                     blocks=blocks, block_offsets=offsets,
                                     preview=None if preview == "none" else preview,
                                     constraint_horizon=constraint_horizon_of(nc))
        row = {"case": case["case"], "row": 0, "rows_in_case": 1, "seed": case["seed"], "scenario": sc.name,
               "controller": "empc", "problem": case["problem"], "ts_s": case["ts_s"],
               "horizon": case["horizon"], "blocks": blocks_text(blocks, offsets), "preview": preview,
               "constraint_horizon": constraint_horizon_of(nc), "limit_reason": ""}
        try:
            dparams = baselines.design_params(sc, params)
            period = design.period_of(sc.tracking)
            spec, ref, obs = baselines.law_parts(sc, dparams, period, design)
            t0 = time.perf_counter()
            ctrl = ExplicitMPC(spec, ref, cache_dir=cache_dir(), period_s=period, observer=obs,
                               search="sequential",
                               limits={"time_limit_s": o["limit_s"], "max_regions": o["max_regions"]})
            sol = ctrl.solution
            if len(sol) > o["max_regions"]:  # a law from the cache: the same limit as a fresh solve
                raise RegionLimitError(f"the partition has more than max_regions={o['max_regions']} regions "
                                       f"({len(sol)}, from the cache)")
            row.update(regions=len(sol), n_theta=sol.problem.p,
                       solve_wall_s=float(sol.info.get("solve_time_s", time.perf_counter() - t0)))
            if len(sol) <= TREE_MAX_REGIONS:
                tree = ctrl.use_tree()
                row.update(tree_build_wall_s=float(tree.stats.get("build_time_s", 0.0)),
                           tree_eval_median_us=_tree_eval_us(ctrl, case["seed"]))
            else:
                row["limit_reason"] = (f"no search tree above {TREE_MAX_REGIONS} regions: the loop used the "
                                       "sequential search")
            baselines.equip(ctrl, dparams, design, mpc=True)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                traj = loop.run(sc, ctrl, plant="twin", profile=params, duration_s=o["duration_s"],
                                controller_name="empc")
            row.update(status="ok", error="", **run_figures(traj, traj.params))
        except RegionLimitError as exc:  # too large or too slow to build: recorded as such
            row.update(status="limit", error="", limit_reason=str(exc), passed=False)
        except Exception as exc:
            row.update(status="error", error=error_text(exc), passed=False)
        return [row]

    def error_rows(self, case: dict, exc: BaseException) -> list[dict]:
        return [{"case": case["case"], "row": 0, "rows_in_case": 1, "seed": case["seed"],
                 "scenario": PROBLEMS[case["problem"]], "controller": "empc", "problem": case["problem"],
                 "ts_s": case["ts_s"], "horizon": case["horizon"],
                 "blocks": blocks_text(blocks_of(case.get("blocking", "none"), case["horizon"]),
                                        offsets_of(case.get("blocking", "none"))),
                 "preview": case.get("preview", "none"),
                 "constraint_horizon": constraint_horizon_of(str(case.get("constraint_horizon", "all"))),
                 "status": "error",
                 "error": error_text(exc), "passed": False}]

    def summary(self, rows: list[dict]) -> dict:
        keys = ("problem", "ts_s", "horizon", "blocks", "preview", "constraint_horizon", "status", "regions",
                "solve_wall_s",
                "eps_iae_deg_s", "lam_iae_deg_s", "passed", "limit_reason")
        laws = [{k: r.get(k) for k in keys} for r in rows]
        return {"laws": laws, "built": sum(r["status"] == "ok" for r in rows),
                "limited": sum(r["status"] == "limit" for r in rows),
                "errors": sum(r["status"] == "error" for r in rows),
                "limits": {"solve_s": self.options["limit_s"], "max_regions": self.options["max_regions"]}}

    def table(self, summary: dict) -> str:
        head = (f"{'problem':10s} {'Ts s':>5s} {'N':>2s} {'blocks':>8s} {'preview':>7s} {'N_c':>3s} "
                f"{'status':>6s} "
                f"{'regions':>8s} {'solve s':>8s} {'IAE eps':>8s} {'IAE lam':>8s} {'pass':>5s}")
        lines = [head, "-" * len(head)]

        def f(v, fmt):
            return format(v, fmt) if isinstance(v, (int, float)) and not isinstance(v, bool) else "-"

        for law in summary["laws"]:
            lines.append(f"{law['problem']:10s} {law['ts_s']:5.2f} {law['horizon']:2d} "
                         f"{str(law.get('blocks') or '-'):>8s} {str(law.get('preview') or 'none'):>7s} "
                         f"{str(law.get('constraint_horizon') or 'all'):>3s} {law['status']:>6s} "
                         f"{f(law['regions'], '8d'):>8s} {f(law['solve_wall_s'], '8.1f'):>8s} "
                         f"{f(law['eps_iae_deg_s'], '8.1f'):>8s} {f(law['lam_iae_deg_s'], '8.1f'):>8s} "
                         f"{'yes' if law['passed'] else 'no':>5s}")
        return "\n".join(lines)

    def plots(self, rows: list[dict], folder) -> list:
        from heli_twin.campaigns.plots import pareto_figure

        return [pareto_figure(rows, folder / "design_pareto.png")]


def blocks_text(blocks, offsets: bool = False) -> str:
    """A row's blocks: "1+5" ("o1+5" with offset blocking), or "" for a move per stage."""
    return "" if blocks is None else ("o" if offsets else "") + "+".join(str(b) for b in blocks)


def _tree_eval_us(ctrl, seed: int) -> float:
    """Median Python search-tree evaluation [us] over parameters sampled inside the partition."""
    prob = ctrl.solution.problem
    rng = np.random.default_rng(seed)
    pts: list = []
    for _ in range(50):
        cand = rng.uniform(prob.theta_lb, prob.theta_ub, size=(4000, prob.p))
        pts.extend(th for th in cand if ctrl.tree.locate(th) >= 0)
        if len(pts) >= TREE_POINTS:
            break
    if not pts:
        return float("nan")
    times = []
    for th in pts[:TREE_POINTS]:
        t0 = time.perf_counter_ns()
        ctrl.tree.evaluate(th)
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times) / 1e3)
