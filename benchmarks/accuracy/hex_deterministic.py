"""Case (b): the hexagonal inclusion without noise, over horizons without a T1.

Two phases of the authors' Fig. 2 scene (``demos/scenes/fig2_authors.toml``, noise off):

* **pull** — phase 1 from the regular patch: f_pull on, β = 0, l0 frozen, myosin kinetics on.
  Nothing feeds myosin back into the mechanics here (β = 0), so the vertex error shows the
  vertex integrator alone;
* **active** — phase 2 from the end of the authors' pull (1000 t* of forward Euler at
  dt = 0.1, noise off): activity and viscoelasticity on, up to just before the first T1
  (the horizon stops at 120 t*; the reference's first collapse, measured and reported, comes
  about 12 t* later).

Reference: ``heun`` at dt_min / 16 (dt_min the smallest step of the ladder).  Errors, each the
largest over the output times (every 2 t*): vertex positions max_v |x − x_ref| (a), rest
lengths and myosin (max over junctions / half-edges), and the central junction's length.
Every run has T1s enabled and must make none (checked).

The f32 comparison runs the active phase again in a subprocess
(:mod:`benchmarks.accuracy.f32_worker`): one Taichi runtime per process, one precision each.
"""

from __future__ import annotations

import math
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.accuracy import common
from benchmarks.accuracy.common import INTEGRATORS, finite_or_none, fit_order, pairwise_orders

#: Output interval of the error sampling, t*.
SAMPLE_DT = 2.0
#: Orders are fitted to errors above this (the reference's estimated error is far below).
FLOOR = 1e-11


def sample_run(tissue, params, integrator: str, dt: float, phase: int, t_end: float,
               sample_dt: float = SAMPLE_DT, precision: str = "f64",
               warm: bool = True, find_t1_until: float | None = None) -> dict:
    """One deterministic run, its state at 0, sample_dt, …, t_end, and its wall time.

    Parameters
    ----------
    tissue : Tissue
        Initial state.
    params : ModelParams
        With ``noise = 0``.
    integrator : {"euler", "exp", "heun"}
    dt : float
        Time step (t*).
    phase : {1, 2}
        Protocol phase (1: pull, β = 0, l0 frozen; 2: activity and viscoelasticity).
    t_end, sample_dt : float
        Horizon and output interval (t*).
    precision : {"f64", "f32"}
    warm : bool
        Compile first with a throw-away run, so the wall time excludes compilation.
    find_t1_until : float, optional
        After the horizon, keep running (untimed) until the first topology change or this
        time, and report when it happened (``t_first_event``, 1 t* resolution).

    Returns
    -------
    dict
        ``x`` (s, V, 2), ``l0`` (s, E), ``myosin`` (s, 2E) at the output times, ``wall_s``
        (stepping only), ``n_events`` (topology changes, expected 0), ``error`` (the
        :class:`SimulationError` message of an unstable run, else None).
    """
    from t1taichi import Simulation
    from t1taichi.errors import SimulationError

    opts = common.run_options(integrator, precision=precision)

    def make():
        sim = Simulation(tissue, params, options=opts)
        sim.set_phase(phase, dt)
        return sim

    if warm:
        common.warm_up(make)
    sim = make()
    per = common.steps_for(sample_dt, dt)
    n_samples = common.steps_for(t_end, sample_dt)
    xs, l0s, ms = [tissue.x.copy()], [tissue.l0.copy()], [tissue.myosin.copy()]
    error = None
    try:
        for _ in range(n_samples):
            sim.run(steps=per)
            sim.sync_host()
            xs.append(sim.tissue.x.copy())
            l0s.append(sim.tissue.l0.copy())
            ms.append(sim.tissue.myosin.copy())
    except SimulationError as err:
        error = str(err)
    out = {"x": np.array(xs), "l0": np.array(l0s), "myosin": np.array(ms),
           "wall_s": sim.wall_time, "n_events": len(sim.events), "error": error,
           "steps": sim.step, "t_first_event": None}
    if find_t1_until is not None and error is None and not len(sim.events):
        while sim.t < find_t1_until - 1e-9 and not len(sim.events):
            sim.run(t=1.0)
        if len(sim.events):
            out["t_first_event"] = float(sim.events.array["t"][0])
    sim.close()
    return out


def state_errors(run: dict, ref: dict, central: int, edge_vertices) -> dict:
    """Max over output times of the vertex, l0, myosin and central-length errors."""
    n = len(ref["x"])
    if run["error"] is not None or len(run["x"]) < n or run["n_events"]:
        return {k: math.inf for k in ("x", "l0", "myosin", "l_central")}
    ev = edge_vertices[central]

    def lc(x):
        return np.linalg.norm(x[:, ev[1]] - x[:, ev[0]], axis=-1)

    with np.errstate(invalid="ignore"):
        e = {"x": float(np.max(np.linalg.norm(run["x"] - ref["x"], axis=-1))),
             "l0": float(np.max(np.abs(run["l0"] - ref["l0"]))),
             "myosin": float(np.max(np.abs(run["myosin"] - ref["myosin"]))),
             "l_central": float(np.max(np.abs(lc(run["x"]) - lc(ref["x"]))))}
    return {k: (v if math.isfinite(v) else math.inf) for k, v in e.items()}


def _phase_study(tissue, params, phase: int, dts, t_end: float, ref_factor: int,
                 integrators, log) -> tuple[dict, dict]:
    from t1taichi.mesh import hex_special_junctions

    central, _ = hex_special_junctions(tissue)
    edge_vertices = tissue.edge_vertices()
    dt_ref = min(dts) / ref_factor
    log(f"  phase {phase}: reference heun dt = {dt_ref:g}")
    ref = sample_run(tissue, params, "heun", dt_ref, phase, t_end,
                     find_t1_until=t_end + 100.0 if phase == 2 else None)
    if ref["error"] or ref["n_events"]:
        raise RuntimeError(f"the phase-{phase} reference failed: {ref['error']} "
                           f"({ref['n_events']} topology events)")
    rows, orders = [], {}
    for integ in integrators:
        errs = []
        for dt in dts:
            run = sample_run(tissue, params, integ, dt, phase, t_end)
            e = state_errors(run, ref, central, edge_vertices)
            errs.append(e)
            rows.append({"integrator": integ, "dt": dt, "wall_s": run["wall_s"],
                         "us_per_step": 1e6 * run["wall_s"] / max(run["steps"], 1),
                         "unstable": run["error"], "n_events": run["n_events"],
                         **{f"err_{k}": finite_or_none(v) for k, v in e.items()}})
            log(f"    {integ:5s} dt={dt:<8g} x={e['x']:.3g} l0={e['l0']:.3g} "
                f"m={e['myosin']:.3g} ({run['wall_s']:.2f} s)")
        orders[integ] = {}
        for kind in ("x", "l0", "myosin", "l_central"):
            vals = [e[kind] for e in errs]
            orders[integ][kind] = fit_order(dts, vals, FLOOR) if phase == 2 or \
                kind != "l0" else None
            orders[integ][f"{kind}_local"] = pairwise_orders(dts, vals)
    part = {"phase": phase, "dts": list(dts), "t_end": t_end, "dt_ref": dt_ref,
            "reference": {"integrator": "heun", "dt": dt_ref, "wall_s": ref["wall_s"],
                          "t_first_t1": ref["t_first_event"]},
            "rows": rows, "orders": orders}
    return part, ref


def f32_study(tissue, params, dts, t_end, ref, integrators, log) -> dict:
    """The active phase in f32 (subprocess), errors against the f64 reference."""
    from t1taichi.mesh import hex_special_junctions

    central, _ = hex_special_junctions(tissue)
    ev = tissue.edge_vertices()
    with tempfile.TemporaryDirectory() as tmp:
        job = Path(tmp) / "job.pkl"
        out = Path(tmp) / "out.pkl"
        job.write_bytes(pickle.dumps({"tissue": tissue, "params": params.to_dict(),
                                      "dts": list(dts), "t_end": t_end,
                                      "integrators": list(integrators)}))
        proc = subprocess.run([sys.executable, "-m", "benchmarks.accuracy.f32_worker",
                               str(job), str(out)], cwd=common.ROOT, capture_output=True,
                              text=True)
        if proc.returncode != 0:
            log("  f32 run failed: " + proc.stderr.strip().splitlines()[-1])
            return {"works_on_cpu": False, "error": proc.stderr.strip()[-2000:]}
        runs = pickle.loads(out.read_bytes())
    rows = []
    for r in runs:
        e = state_errors(r, ref, central, ev)
        rows.append({"integrator": r["integrator"], "dt": r["dt"], "wall_s": r["wall_s"],
                     "us_per_step": 1e6 * r["wall_s"] / max(r["steps"], 1),
                     "unstable": r["error"],
                     **{f"err_{k}": finite_or_none(v) for k, v in e.items()}})
        log(f"    f32 {r['integrator']:5s} dt={r['dt']:<8g} x={e['x']:.3g} "
            f"m={e['myosin']:.3g}")
    return {"works_on_cpu": True, "phase": 2, "rows": rows}


def study(quick: bool = False, integrators=INTEGRATORS, f32: bool = True, log=print) -> dict:
    """Case (b): errors, times and orders of the pull and active phases (and f32).

    Parameters
    ----------
    quick : bool
        Shorter horizons, three time steps and a 4× finer reference (a smoke run).
    integrators : sequence of str
    f32 : bool
        Also run the active phase in f32.
    log : callable
        Progress messages.

    Returns
    -------
    dict
        JSON-ready results.
    """
    scene = common.hex_scene(noise=0.0)
    params = scene.params
    if quick:
        pull = dict(dts=(0.1, 0.05, 0.025), t_end=20.0, ref_factor=4)
        act = dict(dts=(0.04, 0.02, 0.01), t_end=20.0, ref_factor=4)
        t_pull = 100.0
    else:
        pull = dict(dts=(0.1, 0.05, 0.025, 0.0125, 0.00625), t_end=100.0, ref_factor=16)
        act = dict(dts=(0.08, 0.04, 0.02, 0.01, 0.005), t_end=120.0, ref_factor=16)
        t_pull = scene.protocol.t_pull
    log("case (b): hexagonal inclusion, no noise")
    part_pull, _ = _phase_study(scene.tissue, params, 1, integrators=integrators, log=log,
                                **pull)
    pulled = common.pulled_tissue(scene, t_pull, scene.protocol.pull_dt)
    part_act, ref_act = _phase_study(pulled, params, 2, integrators=integrators, log=log,
                                     **act)
    result = {"case": "b", "title": "hexagonal inclusion without noise, no T1",
              "scene": str(common.SCENE_FILE.relative_to(common.ROOT)),
              "t_pull_initial": t_pull, "dt_pull_initial": scene.protocol.pull_dt,
              "sample_dt": SAMPLE_DT, "floor": FLOOR, "pull": part_pull, "active": part_act}
    if f32:
        f32_ints = [i for i in ("euler", "heun") if i in integrators]
        result["f32"] = f32_study(pulled, params, act["dts"], act["t_end"], ref_act,
                                  f32_ints, log)
    return result
