"""``identify``: a 60 s, 500 Hz excitation log of a random rig identified on one core, beside the time
of simulating that log once on the twin (the same run), and the accuracy over random rigs."""

from __future__ import annotations

import time

import numpy as np

from heli_twin.identify.experiment import Experiment, rehearse
from heli_twin.identify.fit import DERIVED, FREE, identify
from heli_twin.params import HeliParams

RIGS = 20
LAB = HeliParams.profile("lab")


def _rig(rng) -> HeliParams:
    while True:
        m = {"m_f": LAB.m_f * rng.uniform(0.9, 1.1), "m_b": LAB.m_b * rng.uniform(0.9, 1.1),
             "m_w": LAB.m_w * rng.uniform(0.9, 1.1)}
        if LAB.g * ((m["m_f"] + m["m_b"]) * LAB.l_a - m["m_w"] * LAB.l_w) > 0.3 * LAB.t_g:
            break
    return LAB.replace(**m, k_f=LAB.k_f * rng.uniform(0.9, 1.1), motor_tau_s=rng.uniform(0.03, 0.15),
                       c_elevation=LAB.c_elevation * rng.uniform(0.5, 1.5),
                       c_pitch=LAB.c_pitch * rng.uniform(0.5, 1.5),
                       c_travel=LAB.c_travel * rng.uniform(0.5, 1.5))


def main() -> None:
    rng = np.random.default_rng(20261218)
    worst: dict = {}
    inside: dict = {}
    ratios = []
    for k in range(RIGS):
        rig = _rig(rng)
        experiment = Experiment(duration_s=60.0 - 6.0, seed=100 + k)  # a 60 s log, the lift-off included
        t0 = time.perf_counter()
        reh = rehearse(experiment, rig, design=LAB)
        sim_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        ident = identify(reh.log, LAB, measured={"m_w": rig.m_w})
        fit_s = time.perf_counter() - t0
        ratios.append(fit_s / sim_s)
        for name in (*FREE, *DERIVED):
            true = getattr(rig, name) if name in FREE else DERIVED[name][1](rig)
            e = ident.estimates[name]
            err = abs(e["value"] / true - 1) if true else abs(e["value"] - true)
            worst[name] = max(worst.get(name, 0.0), err)
            inside[name] = inside.get(name, 0) + (e["low"] <= true <= e["high"])
        print(f"rig {k:2d}: {reh.log.duration_s:5.1f} s log identified in {fit_s:5.2f} s = "
              f"{fit_s / sim_s:4.2f}x simulating it once on the twin ({sim_s:.2f} s, same run); T_g err "
              f"{100 * abs(ident.estimates['T_g']['value'] / rig.t_g - 1):.3f} %", flush=True)
    print(f"identify over {RIGS} random rigs: median {np.median(ratios):.2f}x the twin's simulation of the "
          "log")
    for name in (*FREE, *DERIVED):
        unit = "%" if name != "motor offset" else "V"
        scale = 100 if unit == "%" else 1
        print(f"  {name:16s} worst error {scale * worst[name]:8.3f} {unit}, truth inside the 95 % interval "
              f"for {inside[name]} of {RIGS} rigs")
