"""Robustness Monte Carlo: K sampled plants, every scenario and controller, the nominal design.

The controllers are designed on the nominal profile (their quiescent voltage included, as
on the rig); each case's twin differs from it by the ranges below, drawn from
``numpy.random.default_rng([seed, case])`` alone, so a case is the same on any worker.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controllers.errors import InvalidInputError
from heli_twin.campaigns.base import (
    KEY_COLUMNS,
    RUN_COLUMNS,
    checked_rig,
    error_text,
    nominal_rig,
    pass_rates,
    positive_int,
    run_figures,
)


@dataclasses.dataclass(frozen=True)
class Spreads:
    """How far a sampled rig's parameters lie from nominal (relative spreads, uniform)."""

    mass: float  #: m_f, m_b, m_w each within +-mass of nominal
    length: float  #: l_a, l_w, l_h each within +-length
    k_f: float  #: thrust constant K_f within +-k_f
    lag_s: tuple[float, float]  #: thrust lag time constant [s], uniform in this range


#: ``wide``: a rig nobody weighed (the default); ``realistic``: what a careful lab's
#: calibration leaves (parts weighed to 1 %, arms measured to 0.5 %, K_f to 5 %, lag 50-150 ms)
SPREADS = {"wide": Spreads(mass=0.10, length=0.02, k_f=0.10, lag_s=(0.0, 0.15)),
           "realistic": Spreads(mass=0.01, length=0.005, k_f=0.05, lag_s=(0.05, 0.15))}
DEFAULT_SPREADS = "wide"
ENCODER_COUNTS = ((1024, 2048, 4096), (1024, 2048, 4096), (2048, 4096, 8192))  #: counts/rev choices
NOISE_RANGE_DEG = (0.0, 0.05)  #: white noise on each angle, standard deviation [deg]
X0_TRAVEL_DEG = 10.0  #: initial travel within +-10 deg of the scenario's
X0_ELEVATION_DEG = 3.0  #: initial elevation within +-3 deg (runs that start off the table)
PUSH_RANGE = (0.5, 1.5)  #: the push's wrench scaled by this factor

SAMPLED = ["m_f_kg", "m_b_kg", "m_w_kg", "l_a_m", "l_w_m", "l_h_m", "k_f_n_per_v", "motor_tau_s",
           "encoder_elevation_counts", "encoder_pitch_counts", "encoder_travel_counts", "sensor_noise_deg",
           "noise_seed", "x0_eps_offset_deg", "x0_lambda_offset_deg", "push_scale"]
CONTROLLERS = ("empc", "pid", "lqr", "mpc")
MPC_CONTROLLERS = ("empc", "mpc")  #: the controllers an MPC design (``mpc_design``) applies to
#: what the controllers of a case are designed on: the nominal rig, the rig identified from the
#: case's own excitation log (heli_twin.identify), or the case's true rig (what perfect
#: identification could reach)
DESIGNS = ("nominal", "calibrated", "oracle")
IDENTIFIED = ["id_t_g_Nm", "id_k_f_n_per_v", "id_motor_tau_s", "id_c_elevation", "id_c_pitch", "id_c_travel",
              "id_t_g_err_pct", "id_gain_eps_err_pct", "id_gain_p_err_pct", "id_tau_err_pct", "id_wall_s",
              "id_error", "id_poorly_excited"]


def sample(seed: int, case: int, nominal, spreads: str = DEFAULT_SPREADS) -> dict:
    """The sampled parameters of case ``case`` (from (seed, case) and the spreads' name alone)."""
    rng = np.random.default_rng([int(seed), int(case)])
    sp = SPREADS[spreads]

    def scale(spread):
        return float(rng.uniform(1.0 - spread, 1.0 + spread))

    out = {"m_f_kg": nominal.m_f * scale(sp.mass), "m_b_kg": nominal.m_b * scale(sp.mass),
           "m_w_kg": nominal.m_w * scale(sp.mass), "l_a_m": nominal.l_a * scale(sp.length),
           "l_w_m": nominal.l_w * scale(sp.length), "l_h_m": nominal.l_h * scale(sp.length),
           "k_f_n_per_v": nominal.k_f * scale(sp.k_f), "motor_tau_s": float(rng.uniform(*sp.lag_s))}
    for name, choices in zip(("elevation", "pitch", "travel"), ENCODER_COUNTS):
        out[f"encoder_{name}_counts"] = int(rng.choice(choices))
    out.update(sensor_noise_deg=float(rng.uniform(*NOISE_RANGE_DEG)), noise_seed=int(rng.integers(2 ** 31)),
               x0_eps_offset_deg=float(rng.uniform(-X0_ELEVATION_DEG, X0_ELEVATION_DEG)),
               x0_lambda_offset_deg=float(rng.uniform(-X0_TRAVEL_DEG, X0_TRAVEL_DEG)),
               push_scale=float(rng.uniform(*PUSH_RANGE)))
    return out


def plant_params(nominal, case: dict):
    """The case's rig: the nominal HeliParams with the sampled values."""
    return nominal.replace(
        m_f=case["m_f_kg"], m_b=case["m_b_kg"], m_w=case["m_w_kg"], l_a=case["l_a_m"], l_w=case["l_w_m"],
        l_h=case["l_h_m"], k_f=case["k_f_n_per_v"], motor_tau_s=case["motor_tau_s"],
        encoder_counts=(case["encoder_elevation_counts"], case["encoder_pitch_counts"],
                        case["encoder_travel_counts"]),
        sensor_noise_rad=math.radians(case["sensor_noise_deg"]), noise_seed=case["noise_seed"])


def calibrate(nominal, rig, case: int, experiment=None):
    """(the rig identified from the case's excitation log, its accuracy as row columns): the
    experiment (default :class:`~heli_twin.identify.experiment.Experiment` of seed ``case``)
    rehearsed on the case's twin with its sensors, the LQR designed on ``nominal``; the lengths and
    the counterweight measured (the lab's ruler and scale), the rest fitted."""
    import time

    from heli_twin.identify.experiment import Experiment, rehearse
    from heli_twin.identify.fit import DERIVED, identify

    t0 = time.perf_counter()
    try:
        reh = rehearse(experiment or Experiment(seed=int(case)), rig, design=nominal)
        start = nominal.replace(encoder_counts=rig.encoder_counts, sensor_noise_rad=rig.sensor_noise_rad)
        ident = identify(reh.log, start, measured={"m_w": rig.m_w, "l_a": rig.l_a, "l_w": rig.l_w,
                                                   "l_h": rig.l_h}, strict=False)
    except Exception as exc:  # recorded in the rows, and the campaign goes on
        return None, {"id_error": error_text(exc), "id_wall_s": time.perf_counter() - t0}
    est = ident.estimates

    def err(name, true=None):
        true = DERIVED[name][1](rig) if true is None else true
        return float(100.0 * (est[name]["value"] / true - 1.0))

    p = ident.params
    return p, {"id_t_g_Nm": p.t_g, "id_k_f_n_per_v": p.k_f, "id_motor_tau_s": p.motor_tau_s,
               "id_c_elevation": p.c_elevation, "id_c_pitch": p.c_pitch, "id_c_travel": p.c_travel,
               "id_t_g_err_pct": err("T_g"), "id_gain_eps_err_pct": err("K_f L_a / J_eps"),
               "id_gain_p_err_pct": err("K_f L_h / J_p"),
               "id_tau_err_pct": err("motor_tau_s", rig.motor_tau_s) if rig.motor_tau_s > 0 else
               100.0 * p.motor_tau_s, "id_wall_s": time.perf_counter() - t0,
               "id_error": "", "id_poorly_excited": ",".join(ident.poorly_excited)}


def scenario_for(sc, case: dict, elevation_min_rad: float):
    """The scenario as the case runs it: initial state spread, push scaled."""
    x0 = list(sc.x0)
    if x0[0] > elevation_min_rad + 1e-9:  # off the table: the elevation may start elsewhere
        x0[0] += math.radians(case["x0_eps_offset_deg"])
    x0[2] += math.radians(case["x0_lambda_offset_deg"])
    push = sc.push
    if push is not None:
        push = dataclasses.replace(push, torque_nm=tuple(case["push_scale"] * v for v in push.torque_nm))
    return dataclasses.replace(sc, x0=tuple(x0), push=push)


class RobustnessCampaign:
    """``cases`` sampled plants x ``scenarios`` x ``controllers`` on the twin, designs nominal."""

    name = "robustness"
    columns = KEY_COLUMNS + ["design", "mpc_design"] + SAMPLED + IDENTIFIED + RUN_COLUMNS

    def __init__(self, cases: int = 100, seed: int = 0, profile: str = "lab", scenarios=None,
                 controllers=None, duration_s: float | None = None, spreads: str = DEFAULT_SPREADS,
                 rig: dict | None = None, designs=("nominal",), mpc_design: dict | None = None) -> None:
        from heli_twin import baselines
        from heli_twin import scenarios as registry
        from heli_twin.params import PROFILES

        cases = positive_int(cases, "the number of cases (--cases)")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InvalidInputError(f"--seed must be a whole number >= 0, got {seed!r}")
        if profile not in PROFILES:
            raise InvalidInputError(f"unknown profile {profile!r}; profiles: {', '.join(PROFILES)}")
        scenarios = list(scenarios or registry.SCENARIOS.names())
        controllers = list(controllers or CONTROLLERS)
        for s in scenarios:
            registry.get(s)
        for c in controllers:
            baselines.CONTROLLERS.get(c)
        designs = list(designs)
        if not designs or any(d not in DESIGNS for d in designs):
            raise InvalidInputError(f"designs must be some of {', '.join(DESIGNS)}, got {designs}")
        if spreads not in SPREADS:
            raise InvalidInputError(f"unknown spreads {spreads!r}; choose one of {', '.join(SPREADS)}")
        if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
            raise InvalidInputError(f"duration_s must be a positive number of seconds, got {duration_s!r}")
        self.options = {"cases": cases, "seed": seed, "profile": profile, "scenarios": scenarios,
                        "controllers": controllers, "duration_s": duration_s, "spreads": spreads,
                        "rig": checked_rig(rig), "designs": designs, "mpc_design": None}
        self.options["mpc_design"] = _checked_mpc_design(mpc_design, scenarios, self.nominal)

    def mpc_design(self, scenario):
        """The design of the MPC laws (``empc``, ``mpc``) on ``scenario``: the project's default, or
        the campaign's ``mpc_design`` (its preview on the tracking scenarios only)."""
        from heli_twin import baselines
        from heli_twin.design_cli import for_scenario

        fields = self.options["mpc_design"]
        if fields is None:
            return baselines.DEFAULT_DESIGN
        return for_scenario(_design_from(fields), scenario.tracking)

    @property
    def nominal(self):
        return nominal_rig(self.options)

    def cases(self) -> list[dict]:
        o, nominal = self.options, self.nominal
        return [{"case": i, "seed": o["seed"], **sample(o["seed"], i, nominal, o["spreads"])}
                for i in range(o["cases"])]

    def prepare(self) -> None:
        """Solve every explicit law of the nominal design once, into the shared cache."""
        from heli_twin import baselines, scenarios

        if "empc" in self.options["controllers"]:
            for s in self.options["scenarios"]:
                sc = scenarios.get(s)
                baselines.make("empc", sc, params=self.nominal, design=self.mpc_design(sc))

    def run_case(self, case: dict) -> list[dict]:
        """Every scenario x controller on the case's twin; a run that raises is a row with its error."""
        import warnings

        from heli_twin import baselines, loop, scenarios

        o, nominal = self.options, self.nominal
        try:
            rig = plant_params(nominal, case)
        except InvalidInputError as exc:  # e.g. a counterweight side heavier than the helicopter's
            return [{**row, "status": "invalid_plant", "error": str(exc), "passed": None}
                    for row in self._skeletons(case)]
        rows = []
        designs = {"nominal": nominal, "oracle": rig}
        calibration = {}
        if "calibrated" in o["designs"]:
            designs["calibrated"], calibration = calibrate(nominal, rig, case["case"])
        for row in self._skeletons(case):
            row.update(calibration)
            design = designs[row["design"]]
            if design is None:
                row.update(status="error", error=f"identification failed: {calibration['id_error']}",
                           passed=False)
                rows.append(row)
                continue
            try:
                sc = scenarios.get(row["scenario"])
                mpc = row["controller"] in MPC_CONTROLLERS
                ctrl = baselines.make(row["controller"], sc, params=design,
                                      design=self.mpc_design(sc) if mpc else None)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # outside-partition warnings: counted in the row
                    run_sc = scenario_for(sc, case, rig.elevation_min_rad)
                    traj = loop.run(run_sc, ctrl, plant="twin", profile=rig, duration_s=o["duration_s"],
                                    controller_name=row["controller"])
                row.update(status="ok", error="", **run_figures(traj, rig))
            except Exception as exc:  # recorded, and the campaign goes on
                row.update(status="error", error=error_text(exc), passed=False)
            rows.append(row)
        return rows

    def _skeletons(self, case: dict) -> list[dict]:
        """The case's rows before any run: its keys and sampled parameters, one per scenario x
        controller."""
        o = self.options
        runs = [(d, s, c) for d in o["designs"] for s in o["scenarios"] for c in o["controllers"]]
        sampled = {k: case[k] for k in SAMPLED}
        return [{"case": case["case"], "row": i, "rows_in_case": len(runs), "seed": case["seed"],
                 "scenario": s, "controller": c, "design": d,
                 "mpc_design": self._design_label(s) if c in MPC_CONTROLLERS else "", **sampled}
                for i, (d, s, c) in enumerate(runs)]

    def _design_label(self, scenario_name: str) -> str:
        """The row's MPC design in a few words ("default", or e.g. "N6 o1+2+3 Nc2 ramp")."""
        from heli_twin import scenarios

        if self.options["mpc_design"] is None:
            return "default"
        return design_label(self.mpc_design(scenarios.get(scenario_name)))

    def error_rows(self, case: dict, exc: BaseException) -> list[dict]:
        return [{**row, "status": "error", "error": error_text(exc), "passed": False}
                for row in self._skeletons(case)]

    def summary(self, rows: list[dict]) -> dict:
        rows = [{**r, "controller": _label(r, self.options["designs"])} for r in rows]
        by_scenario = {}
        for s in self.options["scenarios"]:
            by_scenario[s] = pass_rates([r for r in rows if r["scenario"] == s])
        medians = {}
        for c in sorted({r["controller"] for r in rows}):
            mine = [r for r in rows if r["controller"] == c and r["status"] == "ok"]
            keys = ("eps_iae_deg_s", "lam_iae_deg_s", "eps_final_err_deg", "lam_final_err_deg")
            medians[c] = {k: float(np.median([r[k] for r in mine])) if mine else None for k in keys}
        invalid = sorted({r["case"] for r in rows if r["status"] == "invalid_plant"})
        identified: dict = {}
        cal = {r["case"]: r for r in rows if r.get("design") == "calibrated"}
        if cal:
            for k in (k for k in IDENTIFIED if k.endswith("_err_pct")):
                vals = [abs(r[k]) for r in cal.values() if isinstance(r.get(k), (int, float)) and
                        not (isinstance(r.get(k), float) and math.isnan(r[k]))]
                identified[k] = {"median": float(np.median(vals)) if vals else None,
                                 "max": float(np.max(vals)) if vals else None}
            identified["failed"] = sum(1 for r in cal.values() if r.get("id_error"))
            walls = [r["id_wall_s"] for r in cal.values() if isinstance(r.get("id_wall_s"), (int, float))]
            identified["wall_s_median"] = float(np.median(walls)) if walls else None
        return {"pass_rate": pass_rates(rows), "pass_rate_by_scenario": by_scenario, "medians": medians,
                "designs": self.options["designs"], "identification": identified,
                "mpc_design": {n: self._design_label(n) for n in self.options["scenarios"]},
                "calibrated_of_oracle": _kept(rows),
                "invalid_plant_cases": len(invalid),
                "spreads": self.options["spreads"],
                "ranges": {**dataclasses.asdict(SPREADS[self.options["spreads"]]),
                           "encoder_counts": ENCODER_COUNTS,
                           "noise_deg": NOISE_RANGE_DEG,
                           "x0_travel_deg": X0_TRAVEL_DEG, "x0_elevation_deg": X0_ELEVATION_DEG,
                           "push_scale": PUSH_RANGE}}

    def table(self, summary: dict) -> str:
        scen = self.options["scenarios"]
        head = (f"{'controller':16s} {'passed':>10s} " + " ".join(f"{s:>14s}" for s in scen)
                + f" | {'settled':>7s} {'bounds':>7s} {'<=24 V':>7s}")
        lines = [head, "-" * len(head)]
        labels = summary.get("mpc_design") or {}
        if any(v != "default" for v in labels.values()):
            lines.insert(0, "MPC laws (empc, mpc): " + "; ".join(f"{s} {v}" for s, v in labels.items()))
        for c, d in summary["pass_rate"].items():
            cells = []
            for s in scen:
                e = summary["pass_rate_by_scenario"][s].get(c)
                cells.append(f"{e['passed']:>5d}/{e['runs']:<4d}{100 * e['pass_rate']:3.0f}%" if e else "")
            crit = " ".join(f"{100 * d[k] / max(d['runs'], 1):6.0f}%"
                            for k in ("settled", "in_bounds", "volts_ok"))
            lines.append(f"{c:16s} {d['passed']:>4d}/{d['runs']:<4d}  " + " ".join(f"{x:>14s}" for x in cells)
                         + f" | {crit}")
        if len(summary.get("designs", ())) > 1:
            lines += ["", _side_by_side(summary)]
        n_invalid = summary.get("invalid_plant_cases", 0)
        if n_invalid:
            lines.append(f"({n_invalid} sampled plants are no rig, T_g <= 0: left out)")
        return "\n".join(lines)

    def plots(self, rows: list[dict], folder) -> list:
        rows = [r for r in rows if r.get("design", "nominal") == self.options["designs"][0]]
        from heli_twin.campaigns.plots import robustness_figure

        return [robustness_figure(rows, self.options["scenarios"], self.options["controllers"],
                                  folder / "robustness.png")]


def _label(row: dict, designs) -> str:
    """The controller's name in the summary: with its design when the campaign compares several."""
    return f"{row['controller']}/{row.get('design', 'nominal')}" if len(designs) > 1 else row["controller"]


def _kept(rows: list[dict]) -> dict:
    """Per controller: of the runs (case, scenario) its oracle design passes, how many its calibrated
    design passes too."""
    passed = {(r["controller"], r["case"], r["scenario"]): bool(r.get("passed")) for r in rows}
    out: dict = {}
    for (label, case, scen), ok in passed.items():
        name, _, design = label.partition("/")
        if design != "oracle" or not ok:
            continue
        d = out.setdefault(name, {"oracle_passed": 0, "calibrated_passed": 0})
        d["oracle_passed"] += 1
        d["calibrated_passed"] += passed.get((f"{name}/calibrated", case, scen), False)
    for d in out.values():
        d["share"] = d["calibrated_passed"] / d["oracle_passed"] if d["oracle_passed"] else None
    return out


def _side_by_side(summary: dict) -> str:
    """Pass rates of each controller per design, in columns, and the calibrated share of the oracle's."""
    designs = summary["designs"]
    rates = summary["pass_rate"]
    names = sorted({label.partition("/")[0] for label in rates})
    head = f"{'controller':10s} " + " ".join(f"{d:>16s}" for d in designs) + "   calibrated/oracle"
    lines = [head, "-" * len(head)]
    for n in names:
        cells = []
        for d in designs:
            e = rates.get(f"{n}/{d}")
            cells.append(f"{e['passed']:>4d}/{e['runs']:<4d}({100 * e['pass_rate']:3.0f}%)" if e else "")
        kept = summary.get("calibrated_of_oracle", {}).get(n)
        share = (f"{kept['calibrated_passed']}/{kept['oracle_passed']} ({100 * kept['share']:.0f}%)"
                 if kept and kept["share"] is not None else "")
        lines.append(f"{n:10s} " + " ".join(f"{c:>16s}" for c in cells) + f"   {share}")
    return "\n".join(lines)


def _design_from(fields: dict):
    """The MPCDesign of a campaign's ``mpc_design`` option (plain values, as JSON keeps them)."""
    from heli_twin.baselines import MPCDesign

    fields = dict(fields)
    if fields.get("blocks") is not None:
        fields["blocks"] = tuple(int(b) for b in fields["blocks"])
    return MPCDesign(**fields)


def _checked_mpc_design(fields: dict | None, scenario_names, nominal) -> dict | None:
    """``fields`` as plain values (a worker rebuilds the design from them), checked: every field an
    MPCDesign field, and the law of each scenario specified (not solved) on the nominal rig."""
    from heli_twin import baselines, scenarios

    if fields is None:
        return None
    known = {f.name for f in dataclasses.fields(baselines.MPCDesign)}
    if not isinstance(fields, dict) or set(fields) - known:
        extra = sorted(set(fields) - known) if isinstance(fields, dict) else fields
        raise InvalidInputError(f"mpc_design takes MPCDesign fields ({', '.join(sorted(known))}), "
                                f"not {extra}")
    try:
        design = _design_from(fields)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"mpc_design: {exc}") from None
    from heli_twin.design_cli import for_scenario

    for name in scenario_names:
        sc = scenarios.get(name)
        law = for_scenario(design, sc.tracking)
        baselines.mpc_spec(sc, baselines.design_params(sc, nominal), law)
    out = dataclasses.asdict(design)
    if out["blocks"] is not None:
        out["blocks"] = list(out["blocks"])
    return out


def design_label(design) -> str:
    """An MPC design in a few words: horizon, blocking (o: offsets), constraint horizon, preview,
    sampling time where not the default's ("default" for the project's own)."""
    from heli_twin.baselines import DEFAULT_DESIGN

    if design == DEFAULT_DESIGN:
        return "default"
    from heli_twin.campaigns.design import blocks_text

    words = [f"N{design.horizon}"] if design.horizon is not None else []
    if design.blocks is not None:
        words.append(blocks_text(design.blocks, design.block_offsets))
    if design.constraint_horizon is not None:
        words.append(f"Nc{design.constraint_horizon}")
    if design.preview_of(True) != DEFAULT_DESIGN.preview_of(True) and design.offset_free:
        words.append(design.preview_of(True) or "no preview")
    periods = (design.period_of(True), design.period_of(False))
    if periods != (DEFAULT_DESIGN.period_of(True), DEFAULT_DESIGN.period_of(False)):
        track, hold = periods
        words.append(f"Ts {track:g} s" if track == hold else f"Ts {track:g}/{hold:g} s")
    if design.offset_free != DEFAULT_DESIGN.offset_free:
        words.append("paper")
    if design.soft_states is not None:
        words.append("soft" if design.soft_states else "hard")
    if design.offset_free and not design.ads_model:
        words.append("no ADS model")
    if design.offset_free and design.r_diff != DEFAULT_DESIGN.r_diff:
        words.append(f"r_diff {design.r_diff:g}")
    return " ".join(words) or "custom"
