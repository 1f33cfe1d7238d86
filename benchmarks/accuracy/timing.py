"""Cost per step of each integrator, measured interleaved (robust to a shared machine).

The wall times in the case tables come from single runs and follow the machine's load.  Here
the three integrators step the same state of the hexagonal inclusion (phase 2, T1s on, one
thread) in round-robin: every round runs each integrator for ``steps`` steps, and the best
round of each is kept, so a burst of load on the shared cores hits all three alike and the
ratios are meaningful.  Two feature sets: noise off (case b) and noise on with one noise draw
per step (``noise_substeps = 1``, the production setting).
"""

from __future__ import annotations

import time

from benchmarks.accuracy import common
from benchmarks.accuracy.common import INTEGRATORS


def per_step_costs(rounds: int = 5, steps: int = 2000, integrators=INTEGRATORS,
                   log=print) -> dict:
    """Best-of-``rounds`` µs per step of every integrator, noise off and on.

    Returns
    -------
    dict
        JSON-ready: ``{"noise_off": {integrator: µs}, "noise_on": {...}, "ratio_to_euler":
        {...}}`` plus the set-up.
    """
    from t1taichi import Simulation

    scene = common.hex_scene()
    pulled = common.pulled_tissue(scene, scene.protocol.t_pull, scene.protocol.pull_dt)
    out = {"rounds": rounds, "steps": steps, "dt": 0.01, "cells": pulled.n_cells}
    for label, noise in (("noise_off", 0.0), ("noise_on", scene.params.noise)):
        params = scene.params.replace(noise=noise)
        best = {integ: float("inf") for integ in integrators}
        for _ in range(rounds):
            for integ in integrators:
                # one simulation at a time, so all of them reuse one pooled device state and
                # its compiled kernels
                sim = Simulation(pulled, params, options=common.run_options(integ))
                sim.set_phase(2, 0.01)
                sim.run(steps=10)  # compiles on the first round
                t0 = time.perf_counter()
                sim.run(steps=steps)
                best[integ] = min(best[integ], (time.perf_counter() - t0) / steps * 1e6)
                sim.close()
        out[label] = best
        base = best.get("euler")
        out[f"{label}_ratio_to_euler"] = {i: v / base for i, v in best.items()} if base else {}
        log(f"  µs/step ({label}): " + ", ".join(f"{i} {v:.1f}" for i, v in best.items()))
    out["load_after"] = common.machine_load()
    return out
