"""``identify``: 60 s, 500 Hz excitation logs of random rigs identified on one core, beside the time
of simulating each log once on the twin (the same run); then the accuracy and the intervals'
coverage of the default experiment over more random rigs."""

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
    ratios = []
    for k in range(5):  # the speed: a 60 s log, the lift-off included
        rig = _rig(rng)
        t0 = time.perf_counter()
        reh = rehearse(Experiment(duration_s=60.0 - 6.0, seed=100 + k), rig, design=LAB)
        sim_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        identify(reh.log, LAB, measured={"m_w": rig.m_w})
        fit_s = time.perf_counter() - t0
        ratios.append(fit_s / sim_s)
        print(f"rig {k}: {reh.log.duration_s:4.1f} s log identified in {fit_s:5.2f} s = "
              f"{fit_s / sim_s:4.2f}x simulating it once on the twin ({sim_s:.2f} s, same run)", flush=True)
    print(f"a 60 s log: identified in a median {np.median(ratios):.2f}x the twin's simulation of it")
    worst: dict = {}
    inside: dict = {}
    for k in range(RIGS):  # the accuracy: the default experiment on more rigs
        rig = _rig(rng)
        reh = rehearse(Experiment(seed=200 + k), rig, design=LAB)
        ident = identify(reh.log, LAB, measured={"m_w": rig.m_w})
        for name in (*FREE, *DERIVED):
            true = getattr(rig, name) if name in FREE else DERIVED[name][1](rig)
            e = ident.estimates[name]
            err = abs(e["value"] / true - 1) if true else abs(e["value"] - true)
            worst[name] = max(worst.get(name, 0.0), err)
            inside[name] = inside.get(name, 0) + (e["low"] <= true <= e["high"])
    print(f"the default experiment ({Experiment().total_s:g} s log) on {RIGS} more random rigs:")
    for name in (*FREE, *DERIVED):
        unit = "%" if name != "motor offset" else "V"
        scale = 100 if unit == "%" else 1
        print(f"  {name:16s} worst error {scale * worst[name]:8.3f} {unit}, truth inside the 95 % interval "
              f"for {inside[name]} of {RIGS} rigs")
