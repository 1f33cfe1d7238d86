"""Case (c): the hexagonal inclusion with myosin noise — strong and weak errors.

The runs are those of :mod:`benchmarks.accuracy.ensemble` (K noise paths of the active phase,
each integrator at dt with the reference ``heun`` at dt/4 on the same Brownian path).  At
``t_strong`` (before any T1) each path's state is compared with its reference:

* **strong error**: root mean square over the paths of max_v |x − x_ref| (a), and likewise of
  the myosin and l0 max-norms;
* **weak error of mean myosin**: φ = the mean myosin over the half-edges of the 14 central
  (active + buffer) cells; weak error |E[φ] − E[φ_ref]|, estimated on the coupled paths as the
  mean of φ − φ_ref (the coupling makes its standard error, also reported, small).

A path whose run and reference differ in topology before ``t_strong`` (a T1 in one only) is
left out of both and counted.
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.accuracy.common import finite_or_none, fit_order, pairwise_orders

_KINDS = ("x", "l0", "myosin")


def _same_events(a, b, t_max) -> bool:
    a = a[a["t"] <= t_max + 1e-9]
    b = b[b["t"] <= t_max + 1e-9]
    return len(a) == len(b) and bool(np.all(a["kind"] == b["kind"])) and \
        bool(np.all(a["cells"] == b["cells"]))


def _central_myosin(frame) -> float:
    """Mean myosin over the sides of the central (active + buffer) cells of one copy."""
    ec = np.asarray(frame["edge_cells"])
    my = np.asarray(frame["myosin"])
    central = np.asarray(frame["cell_type"]) > 0
    side = (ec >= 0) & central[np.maximum(ec, 0)]
    return float(my[side].mean())


def path_errors(run: dict, ref: dict, t_strong: float) -> dict:
    """Per-path strong errors and weak observables at ``t_strong``."""
    k = ref["n_copies"]
    out = {name: np.full(k, np.nan) for name in _KINDS}
    out["phi"] = np.full(k, np.nan)
    out["phi_ref"] = np.full(k, np.nan)
    out["excluded"] = 0
    for i in range(k):
        fr, fq = run["strong_frame"][i], ref["strong_frame"][i]
        if fq is None:
            raise RuntimeError(f"the reference stopped before t_strong: {ref['error']}")
        if fr is None:
            continue  # the run stopped (unstable): NaN, reported as such
        if not _same_events(run["events"][i], ref["events"][i], t_strong) or \
                len(fr["x"]) != len(fq["x"]):
            out["excluded"] += 1
            continue
        out["x"][i] = np.max(np.linalg.norm(fr["x"] - fq["x"], axis=1))
        out["l0"][i] = np.max(np.abs(fr["l0"] - fq["l0"]))
        out["myosin"][i] = np.max(np.abs(fr["myosin"] - fq["myosin"]))
        out["phi"][i] = _central_myosin(fr)
        out["phi_ref"][i] = _central_myosin(fq)
    return out


def analyse(ladder: dict) -> dict:
    """Case (c) tables and orders from :func:`benchmarks.accuracy.ensemble.ladder_runs`."""
    setup, runs = ladder["setup"], ladder["runs"]
    dts = list(setup["dts"])
    integrators = [name for name in next(iter(runs.values())) if name != "ref"]
    rows, orders = [], {}
    for integ in integrators:
        series = {name: [] for name in ("x", "l0", "myosin", "weak")}
        for dt in dts:
            run, ref = runs[dt][integ], runs[dt]["ref"]
            pe = path_errors(run, ref, setup["t_strong"])
            unstable = run["error"] is not None and run["strong_frame"][0] is None
            row = {"integrator": integ, "dt": dt, "substeps": run["substeps"],
                   "wall_s_per_path": run["wall_s"] / run["n_copies"],
                   "us_per_path_step": 1e6 * run["wall_s"] / run["n_copies"]
                   / max(run["steps"], 1),
                   "ref_wall_s_per_path": ref["wall_s"] / ref["n_copies"],
                   "unstable": run["error"], "excluded_paths": pe["excluded"]}
            for name in _KINDS:
                v = pe[name][np.isfinite(pe[name])]
                rms = math.inf if unstable or len(v) == 0 else float(np.sqrt(np.mean(v ** 2)))
                row[f"strong_{name}"] = finite_or_none(rms)
                series[name].append(rms)
            d = (pe["phi"] - pe["phi_ref"])[np.isfinite(pe["phi"])]
            if unstable or len(d) == 0:
                weak, se = math.inf, math.nan
            else:
                weak = float(abs(d.mean()))
                se = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan
            row["weak_myosin"] = finite_or_none(weak)
            row["weak_myosin_stderr"] = finite_or_none(se)
            row["mean_myosin_ref"] = finite_or_none(np.nanmean(pe["phi_ref"]))
            series["weak"].append(weak)
            rows.append(row)
        orders[integ] = {}
        for name, vals in series.items():
            key = "weak_myosin" if name == "weak" else f"strong_{name}"
            orders[integ][key] = fit_order(dts, vals)
            orders[integ][f"{key}_local"] = pairwise_orders(dts, vals)
    refs = [{"dt": dt / setup["ratio"],
             "wall_s_per_path": runs[dt]["ref"]["wall_s"] / runs[dt]["ref"]["n_copies"]}
            for dt in dts]
    return {"case": "c", "title": "hexagonal inclusion with noise: strong and weak errors at "
                                  f"t = {setup['t_strong']:g} t* of the active phase",
            "setup": setup, "rows": rows, "orders": orders, "references": refs}
