"""The noisy runs behind cases (c) and (d): many noise paths of the active phase at once.

K copies of the pulled hexagonal inclusion are packed into one mesh
(:mod:`t1taichi.sweep.ensemble`); copy i has noise seed i + 1 and evolves exactly as a lone run
with that seed.  Every copy starts from the same deterministic pulled state
(:func:`benchmarks.accuracy.common.pulled_tissue`); only the active phase is noisy.

**Same Brownian path at different dt.**  The engine's noise is a pure function of (seed, fine
step, cell pair) (:mod:`t1taichi.engine.rng`); with ``RunOptions(noise_substeps=r)`` a step of
dt sums the r increments of the fine grid dt/r.  So a run at dt with r = 4 and the reference
(``heun``) at dt/4 with r = 1 integrate the *same* path, and their difference is a strong
error.  Each rung of the ladder has its own fine grid dt/4, hence its own paths: the error is
the difference to the reference on the rung's path, a standard fixed-ratio estimator (the
reference's own error, ≈ 1/4 of the rung's for a first-order scheme, is included; for
``heun`` against ``heun`` the estimate is (1 − 4^{−p}) of its true error).  A ratio larger than
4 would need ``noise_substeps`` ≥ 8, which the engine unrolls at compile time (≈ 2 min of
compilation for r = 16 here), so it is not used.

What a run keeps, per copy: the canonical frame (:func:`~t1taichi.sweep.ensemble.
canonical_frame`) at ``t_strong`` (before any T1) for the strong and weak errors of case (c);
the cell centroids and the texture series (ε_tot from t = 0, the start of the active phase) at
every ``frame_dt`` up to ``t_end``, and the event log, for case (d).
"""

from __future__ import annotations

import numpy as np

from benchmarks.accuracy import common

#: Refinement ratio between a rung and its reference (``noise_substeps`` of the rung).
RATIO = 4


def run_ensemble(pulled, params, seeds, integrator: str, dt: float, substeps: int,
                 t_strong: float, t_end: float, frame_dt: float, warm: bool = True) -> dict:
    """K noise paths of the active phase as one packed simulation.

    Parameters
    ----------
    pulled : Tissue
        Initial state of every copy.
    params : ModelParams
        Noise on.
    seeds : sequence of int
        One per copy.
    integrator : {"euler", "exp", "heun"}
    dt : float
        Time step (t*).
    substeps : int
        ``noise_substeps`` (the fine noise grid is dt / substeps).
    t_strong, t_end, frame_dt : float
        Time of the case-(c) comparison, horizon, frame interval (t*).
    warm : bool
        Compile first with a throw-away run (the wall time then excludes compilation).

    Returns
    -------
    dict
        ``wall_s`` (stepping only, all copies), ``steps``, ``error`` (a
        :class:`SimulationError` message, else None), ``t_frames`` (n,),
        ``centroids`` (n, C, 2) of the packed cells, and per copy (lists of length K):
        ``strong_frame`` (canonical frame at t_strong, or None), ``events`` (log up to
        ``t_end`` with local cell ids), ``eps`` (n, 2, 2) ε_tot of the central region.
    """
    from t1taichi import Simulation
    from t1taichi.analysis.links import cell_centroids, links_of_frame
    from t1taichi.analysis.regions import resolve_region
    from t1taichi.analysis.texture import TextureAccumulator
    from t1taichi.errors import SimulationError
    from t1taichi.sweep.ensemble import canonical_frame, pack, split_events, unpack_frame

    seeds = np.asarray(seeds, dtype=np.int64)
    k = len(seeds)
    packed, cell_copy, _ = pack([pulled] * k)
    opts = common.run_options(integrator, substeps=substeps)

    def make():
        sim = Simulation(packed, params, options=opts, copies=(cell_copy, seeds))
        sim.set_phase(2, dt)
        return sim

    if warm:
        common.warm_up(make)
    sim = make()
    central = resolve_region("central", pulled.cell_type).mask
    masks = [np.zeros(packed.n_cells, bool) for _ in range(k)]
    for i in range(k):
        masks[i][i * pulled.n_cells:(i + 1) * pulled.n_cells] = central
    accs = [TextureAccumulator() for _ in range(k)]
    per = common.steps_for(frame_dt, dt)
    n_frames = common.steps_for(t_end, frame_dt)
    strong_at = common.steps_for(t_strong, frame_dt)
    t_frames, cents = [], []
    strong = [None] * k
    error = None

    def record(frame):
        cent = cell_centroids(frame["x"], frame["cell_offsets"], frame["cell_vertices"])
        t_frames.append(frame["t"])
        cents.append(cent)
        for i in range(k):
            accs[i].add(links_of_frame(frame, masks[i], centroids=cent))

    record(sim.snapshot())
    try:
        for j in range(1, n_frames + 1):
            sim.run(steps=per)
            frame = sim.snapshot()
            record(frame)
            if j == strong_at:
                strong = [canonical_frame(unpack_frame(frame, i, cell_copy))
                          for i in range(k)]
    except SimulationError as err:
        error = str(err)
    events = [split_events(sim.events.array, i, cell_copy) for i in range(k)]
    eps = [acc.result(t_from=0.0).eps_tot if len(t_frames) > 1 else None for acc in accs]
    out = {"wall_s": sim.wall_time, "steps": sim.step, "error": error,
           "t_frames": np.array(t_frames), "centroids": np.array(cents),
           "strong_frame": strong, "events": events, "eps": eps, "n_copies": k,
           "cells_per_copy": pulled.n_cells, "integrator": integrator, "dt": dt,
           "substeps": substeps}
    sim.close()
    return out


def ladder_runs(quick: bool = False, integrators=common.INTEGRATORS, log=print) -> dict:
    """Every run of cases (c) and (d): for each dt of the ladder, the reference (``heun`` at
    dt / RATIO on the fine grid) and each integrator at dt with ``noise_substeps = RATIO``.

    Returns
    -------
    dict
        ``setup`` (JSON-ready description) and ``runs``: ``{dt: {"ref": run, integrator:
        run}}`` of :func:`run_ensemble` results.
    """
    scene = common.hex_scene()
    params = scene.params
    if quick:
        setup = dict(n_paths=2, dts=(0.04, 0.02), t_strong=20.0, t_end=40.0, frame_dt=2.0,
                     t_pull=100.0)
    else:
        setup = dict(n_paths=12, dts=(0.08, 0.04, 0.02, 0.01), t_strong=80.0, t_end=200.0,
                     frame_dt=2.0, t_pull=scene.protocol.t_pull)
    seeds = list(range(1, setup["n_paths"] + 1))
    pulled = common.pulled_tissue(scene, setup["t_pull"], scene.protocol.pull_dt)
    log(f"cases (c, d): {len(seeds)} noise paths, dt ladder {setup['dts']}, "
        f"reference heun at dt/{RATIO}")
    # a throw-away run through the whole horizon compiles the T1 pass as well
    run_ensemble(pulled, params, seeds, integrators[0], max(setup["dts"]), RATIO,
                 setup["t_strong"], setup["t_end"], setup["frame_dt"])
    runs = {}
    for dt in setup["dts"]:
        rung = {"ref": run_ensemble(pulled, params, seeds, "heun", dt / RATIO, 1,
                                    setup["t_strong"], setup["t_end"], setup["frame_dt"])}
        log(f"  dt={dt:g}: reference {rung['ref']['wall_s']:.1f} s")
        for integ in integrators:
            rung[integ] = run_ensemble(pulled, params, seeds, integ, dt, RATIO,
                                       setup["t_strong"], setup["t_end"], setup["frame_dt"])
            log(f"    {integ:5s} {rung[integ]['wall_s']:.1f} s"
                + (f" (stopped: {rung[integ]['error']})" if rung[integ]["error"] else ""))
        runs[dt] = rung
    setup.update(scene=str(common.SCENE_FILE.relative_to(common.ROOT)), seeds=seeds,
                 ratio=RATIO, reference="heun at dt/4 on the same fine noise grid",
                 noise=params.noise, dt_pull_initial=scene.protocol.pull_dt)
    return {"setup": setup, "runs": runs}
