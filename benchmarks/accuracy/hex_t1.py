"""Case (d): the hexagonal inclusion through its T1s — topology-independent observables.

The runs are those of :mod:`benchmarks.accuracy.ensemble` (each integrator at dt against
``heun`` at dt/4 on the same noise path), now over the whole horizon ``t_end``, through the
central T1 (≈ 115–160 t* after activation).  Vertex and junction arrays stop being comparable
once the topologies differ, so the observables are ones that do not depend on topology:

* **cell centroids** (cells are never renumbered): per path the largest |r_C − r_C,ref| over
  all cells and all frames, and over all cells at ``t_end``;
* **ε_tot** of the 14 central cells (:mod:`t1taichi.analysis.texture`, from the start of the
  active phase, frames every ``frame_dt``): per path |Δ(ε_xx − ε_yy)| at ``t_end``;
* **T1 event sequence**: the flicker-filtered forward T1s (:func:`~t1taichi.analysis.t1stats.
  filter_flicker`) as an ordered list of (lost pair, gained pair); the fraction of paths whose
  list equals the reference's (for a run stopped by a guard, up to where it stopped), and
  the difference of the first T1's time over the paths where both have one.

Per-path errors are summarised by their RMS and their median over the paths.  The orders are
fitted to the medians: the time of a T1 is ill-conditioned on paths where the central
junction creeps towards l_T1, and those few paths dominate the RMS (and, through the T1's
time shift, the centroid error) without converging over this ladder.
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.accuracy.common import finite_or_none, fit_order, pairwise_orders


def t1_sequence(events) -> list:
    """The net (flicker-filtered) T1s of a copy as ((lost pair), (gained pair)) tuples."""
    from t1taichi.analysis.t1stats import filter_flicker

    kept = filter_flicker(events).events
    cells = np.asarray(kept["cells"], dtype=np.int64).reshape(-1, 4)
    return [(tuple(sorted(c[:2].tolist())), tuple(sorted(c[2:].tolist()))) for c in cells]


def first_t1_time(events) -> float:
    """Time of the first forward T1 (NaN if none)."""
    from t1taichi.analysis.t1stats import forward_t1s

    fwd = forward_t1s(events)
    return float(fwd["t"][0]) if len(fwd) else math.nan


def path_metrics(run: dict, ref: dict) -> dict:
    """Per-path centroid and ε errors, sequence match and first-T1 times."""
    k = ref["n_copies"]
    n = len(ref["t_frames"])
    complete = run["error"] is None and len(run["t_frames"]) == n
    nc = ref["cells_per_copy"]
    out = {"centroid": np.full(k, math.inf), "centroid_end": np.full(k, math.inf),
           "eps": np.full(k, math.inf), "match": np.zeros(k, bool),
           "t1": np.full(k, np.nan), "t1_ref": np.full(k, np.nan),
           "n_t1_ref": np.zeros(k, np.int64)}
    t_stop = run["steps"] * run["dt"]  # the last good step of a stopped run
    for i in range(k):
        out["t1_ref"][i] = first_t1_time(ref["events"][i])
        seq_ref = t1_sequence(ref["events"][i])
        out["n_t1_ref"][i] = len(seq_ref)
        if not complete:
            # a stopped run: compare the T1s made before it stopped, nothing else
            ev_r, ev_q = run["events"][i], ref["events"][i]
            out["match"][i] = t1_sequence(ev_r[ev_r["t"] <= t_stop]) == \
                t1_sequence(ev_q[ev_q["t"] <= t_stop])
            continue
        sl = slice(i * nc, (i + 1) * nc)
        d = np.linalg.norm(run["centroids"][:, sl] - ref["centroids"][:, sl], axis=-1)
        out["centroid"][i] = float(np.max(d))
        out["centroid_end"][i] = float(np.max(d[-1]))
        er, eq = run["eps"][i][-1], ref["eps"][i][-1]
        out["eps"][i] = abs((er[0, 0] - er[1, 1]) - (eq[0, 0] - eq[1, 1]))
        out["match"][i] = t1_sequence(run["events"][i]) == seq_ref
        out["t1"][i] = first_t1_time(run["events"][i])
    return out


def _over_paths(v, stat) -> float:
    """``stat`` of the per-path errors: nan for none, inf if any path failed."""
    v = np.asarray(v, dtype=np.float64)
    if len(v) == 0:
        return math.nan
    if not np.all(np.isfinite(v)):
        return math.inf
    return float(stat(v))


def _rms(v) -> float:
    return _over_paths(v, lambda a: np.sqrt(np.mean(a ** 2)))


def _median(v) -> float:
    return _over_paths(v, np.median)


def analyse(ladder: dict) -> dict:
    """Case (d) tables and orders from :func:`benchmarks.accuracy.ensemble.ladder_runs`."""
    setup, runs = ladder["setup"], ladder["runs"]
    dts = list(setup["dts"])
    integrators = [name for name in next(iter(runs.values())) if name != "ref"]
    rows, orders = [], {}
    for integ in integrators:
        series = {"centroid": [], "eps": [], "t1_time": []}
        for dt in dts:
            run, ref = runs[dt][integ], runs[dt]["ref"]
            pm = path_metrics(run, ref)
            complete = run["error"] is None
            both = np.isfinite(pm["t1"]) & np.isfinite(pm["t1_ref"])
            one = np.isfinite(pm["t1"]) != np.isfinite(pm["t1_ref"])
            diff = np.abs(pm["t1"][both] - pm["t1_ref"][both])
            row = {"integrator": integ, "dt": dt, "unstable": run["error"],
                   "stopped_at": None if complete else run["steps"] * run["dt"],
                   "wall_s_per_path": run["wall_s"] / run["n_copies"],
                   "err_centroid": finite_or_none(_rms(pm["centroid"])),
                   "err_centroid_median": finite_or_none(_median(pm["centroid"])),
                   "err_centroid_end": finite_or_none(_rms(pm["centroid_end"])),
                   "err_eps_xx_yy": finite_or_none(_rms(pm["eps"])),
                   "err_eps_xx_yy_median": finite_or_none(_median(pm["eps"])),
                   "t1_sequence_match": float(np.mean(pm["match"])),
                   "err_first_t1_time": finite_or_none(_rms(diff)),
                   "err_first_t1_time_median": finite_or_none(_median(diff)),
                   "err_first_t1_time_max": finite_or_none(diff.max()) if both.any() else None,
                   "first_t1_times": [finite_or_none(x) for x in pm["t1"]],
                   "first_t1_times_ref": [finite_or_none(x) for x in pm["t1_ref"]],
                   "paths_t1_in_one_only": int(np.count_nonzero(one)),
                   "paths_with_t1_ref": int(np.count_nonzero(np.isfinite(pm["t1_ref"]))),
                   "mean_net_t1_ref": float(np.mean(pm["n_t1_ref"])),
                   "mean_first_t1_ref": finite_or_none(np.nanmean(pm["t1_ref"]))
                   if np.isfinite(pm["t1_ref"]).any() else None}
            rows.append(row)
            # orders from the medians: a few ill-conditioned paths dominate the RMS
            series["centroid"].append(_median(pm["centroid"]))
            series["eps"].append(_median(pm["eps"]))
            series["t1_time"].append(_median(diff) if complete else math.inf)
        orders[integ] = {}
        for name, vals in series.items():
            orders[integ][name] = fit_order(dts, vals)
            orders[integ][f"{name}_local"] = pairwise_orders(dts, vals)
    return {"case": "d", "title": f"hexagonal inclusion with noise and T1s, 0–{setup['t_end']:g}"
                                  " t* of the active phase",
            "setup": setup, "rows": rows, "orders": orders}
