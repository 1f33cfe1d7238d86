"""Case (e): adaptive time steps (``Protocol.dt_min``) against fixed ones.

The active phase of the authors' Fig. 2 scene from the state after their pull (as case (b)):

* **deterministic** (noise off), 0–120 t* before the T1: errors of the vertex positions, the
  central junction's length, l0 and myosin against the reference of case (b) (``heun`` at
  dt = 0.0003125), each the largest over the output times (every 2 t*); then on to 200 t* for
  the first T1 (its time against a fixed ``heun`` run at dt = 0.0025, and which cells);
* **noise** (f = 1), seeds 1–6, 0–200 t*: the first T1 of every path, against a reference on
  the same Brownian path — the ``heun`` run held at its finest level (dt_max = dt_min), which
  is a fixed step of dt_min on the path of the dyadic tree.  (A fixed-step run has its own
  path, so fixed Euler at dt = 0.01 is compared with its own reference in case (d).)

Adaptive runs: dt = 0.08 with dt_min = dt/32 = 0.0025 and dt_max = 0.01 … 0.08, and dt = 0.1
with dt_min = 0.1/32, all with ``dt_safety = 0.5``, and dt = 0.1 with ``dt_safety = 0.75``
(the bulk takes 0.1 instead of 0.05); fixed runs at 0.01, 0.02, 0.04, 0.08; each for Euler,
``exp`` and ``heun``.  Every wall time
is of the stepping after warm-up, all runs of a table in one process, one thread.  Also the
distribution of the chosen dt over each run (``Simulation.step_sizes``).
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.accuracy import common
from benchmarks.accuracy.common import finite_or_none

SAMPLE_DT = 2.0
#: Deterministic horizon before the T1 (t*), and the end of the search for it.
T_ERR, T_T1 = 120.0, 200.0
#: Adaptive rungs: (dt, dt_min, dt_max, dt_safety).
ADAPTIVE = tuple((0.08, 0.0025, m, 0.5) for m in (0.01, 0.02, 0.04, 0.08)) + \
    ((0.1, 0.003125, 0.1, 0.5), (0.1, 0.003125, 0.1, 0.75))
INTEGRATORS = ("euler", "exp", "heun")
FIXED = (0.08, 0.04, 0.02, 0.01)
SEEDS = tuple(range(1, 7))


def _protocol(rung):
    from t1taichi import Protocol

    if rung[0] == "fixed":
        return Protocol(dt=rung[1], t_pull=0.0)
    dt, dt_min, dt_max, safety = rung[1:]
    return Protocol(dt=dt, dt_min=dt_min, dt_max=dt_max, dt_safety=safety, t_pull=0.0)


def _label(rung, integrator: str) -> str:
    if rung[0] == "fixed":
        return f"{integrator} fixed {rung[1]:g}"
    safety = f", safety {rung[4]:g}" if rung[4] != 0.5 else ""
    return f"{integrator} adaptive dt_max {rung[3]:g} (dt {rung[1]:g}{safety})"


def _run(tissue, params, rung, integrator: str, seed: int, t_err: float | None,
         t_t1: float, warm: bool = True, whole: bool = False) -> dict:
    """One active-phase run: states every SAMPLE_DT up to ``t_err`` (timed), then on to the
    first topology change or ``t_t1`` (timed separately).  ``whole``: run on to ``t_t1``
    past the T1 instead, with frames every SAMPLE_DT, and return ``eps`` (ε_xx − ε_yy of
    the central cells over the run, :class:`~t1taichi.analysis.texture.TextureAccumulator`)
    and the cell ``centroids`` (C, 2) at the end."""
    from t1taichi import Simulation
    from t1taichi.analysis.links import cell_centroids, links_of_frame
    from t1taichi.analysis.regions import resolve_region
    from t1taichi.analysis.texture import TextureAccumulator
    from t1taichi.errors import SimulationError

    pr = _protocol(rung)
    opts = common.run_options(integrator).replace(seed=seed)

    def make():
        sim = Simulation(tissue, params, pr, opts)
        sim.set_phase(2)
        return sim

    if warm:
        common.warm_up(make, steps=3 * pr.ticks_per_step)
    sim = make()
    xs = [tissue.x.copy()]
    error = None
    acc, cent = None, None
    if whole:
        central = resolve_region("central", tissue.cell_type).mask
        acc = TextureAccumulator()

        def record():
            frame = sim.snapshot()
            c = cell_centroids(frame["x"], frame["cell_offsets"], frame["cell_vertices"])
            acc.add(links_of_frame(frame, central, centroids=c))
            return c

        cent = record()
    try:
        if t_err is not None:
            for _ in range(common.steps_for(t_err, SAMPLE_DT)):
                sim.run(t=SAMPLE_DT)
                sim.sync_host()
                xs.append(sim.tissue.x.copy())
        wall_err = sim.wall_time
        steps_err = sum(sim.step_sizes(2).values()) if pr.dt_min is not None else sim.step
        if whole:
            for _ in range(common.steps_for(t_t1 - sim.t, SAMPLE_DT)):
                sim.run(t=SAMPLE_DT)
                cent = record()
        while sim.t < t_t1 - 1e-9 and not len(sim.events):
            sim.run(t=1.0)
    except SimulationError as err:
        error, wall_err, steps_err = str(err), sim.wall_time, None
    ev = sim.events.array
    first = None
    if len(ev):
        # the cells of the first T1: the four around the new junction (kind 1 = split)
        splits = ev[ev["kind"] == 1]
        e0 = splits[0] if len(splits) else ev[0]
        first = {"t": float(e0["t"]), "cells": sorted(int(c) for c in e0["cells"])}
    sizes = {f"{dt:g}": n for dt, n in sorted(sim.step_sizes(2).items())}
    out = {"x": np.array(xs), "wall_err": wall_err, "steps_err": steps_err,
           "wall_total": sim.wall_time,
           "error": error, "first_t1": first, "steps": sim.step, "t_end": sim.t,
           "sizes": sizes}
    if whole and error is None:
        e = acc.result(t_from=0.0).eps_tot[-1]
        out["eps"] = float(e[0, 0] - e[1, 1])
        out["centroids"] = cent
    sim.close()
    return out


def _after_t1(run, ref) -> dict:
    """|Δ(ε_xx − ε_yy)| of the central cells and the largest centroid deviation at the end of
    the run (None where either run stopped)."""
    if "eps" not in run or "eps" not in ref:
        return {"eps": None, "centroid": None}
    return {"eps": abs(run["eps"] - ref["eps"]),
            "centroid": float(np.linalg.norm(run["centroids"] - ref["centroids"],
                                             axis=-1).max())}


def overhead(tissue, params, rounds: int = 8, steps: int = 300) -> dict:
    """µs/step of fixed ``exp`` at dt = 0.04 and of the adaptive step that takes the same steps
    (dt = 0.04, dt_min = dt/32: no limit binds in these first 96 t*, bit-identical results),
    with and without noise, stepped in round-robin, best of ``rounds``: the cost of choosing
    dt (the reductions, the choice, the tree's top-level key)."""
    from t1taichi import Protocol, Simulation

    out = {}
    for noise in (0.0, 1.0):
        p = params.replace(noise=noise)
        sims = {}
        for name, pr in (("fixed", Protocol(dt=0.04, t_pull=0.0)),
                         ("adaptive", Protocol(dt=0.04, dt_min=0.04 / 32, t_pull=0.0))):
            sim = Simulation(tissue, p, pr, common.run_options("exp", topology=True))
            sim.set_phase(2)
            sim.run(steps=3 * pr.ticks_per_step)
            sims[name] = (sim, pr.ticks_per_step)
        best = {name: math.inf for name in sims}
        for _ in range(rounds):
            for name, (sim, tps) in sims.items():
                w0 = sim.wall_time
                sim.run(steps=steps * tps)
                best[name] = min(best[name], (sim.wall_time - w0) / steps * 1e6)
        assert sims["adaptive"][0].step_sizes() == {0.04: rounds * steps + 3}
        for sim, _ in sims.values():
            sim.close()
        out["noise" if noise else "no noise"] = best
    return out


def _det_errors(run, ref, ev) -> dict:
    if run["error"] is not None and len(run["x"]) < len(ref["x"]):
        return {"x": None, "l_central": None}

    def lc(x):
        return np.linalg.norm(x[:, ev[1]] - x[:, ev[0]], axis=-1)

    return {"x": float(np.max(np.linalg.norm(run["x"] - ref["x"], axis=-1))),
            "l_central": float(np.max(np.abs(lc(run["x"]) - lc(ref["x"]))))}


def study(quick: bool = False, log=print) -> dict:
    """Case (e): JSON-ready results (see the module docstring)."""
    from benchmarks.accuracy.hex_deterministic import sample_run

    scene = common.hex_scene(noise=0.0)
    params = scene.params
    pulled = common.pulled_tissue(scene, 100.0 if quick else scene.protocol.t_pull,
                                  scene.protocol.pull_dt)
    t_err, t_t1 = (20.0, 60.0) if quick else (T_ERR, T_T1)
    ref_dt = 0.005 / (4 if quick else 16)
    log(f"case (e): reference heun at dt = {ref_dt:g}")
    ref = sample_run(pulled, params, "heun", ref_dt, 2, t_err, warm=False)
    ref_t1 = _run(pulled, params, ("fixed", 0.0025), "heun", 0, None, t_t1)["first_t1"]
    from t1taichi.mesh import hex_special_junctions

    ev = pulled.edge_vertices()[hex_special_junctions(pulled)[0]]
    rungs = [("fixed", dt) for dt in FIXED] + [("adaptive", *a) for a in ADAPTIVE]
    det = []
    for integrator in INTEGRATORS:
        for rung in rungs:
            r = _run(pulled, params, rung, integrator, 0, t_err, t_t1)
            row = {"rung": list(rung), "integrator": integrator, **_det_errors(r, ref, ev),
                   "wall_err": r["wall_err"], "steps_err": r["steps_err"],
                   "wall_total": r["wall_total"],
                   "first_t1": r["first_t1"], "error": r["error"], "sizes": r["sizes"]}
            det.append(row)
            log(f"  {_label(rung, integrator)}: x {row['x']}, T1 {r['first_t1']}, "
                f"{r['wall_err']:.2f} s")
    noisy = []
    nparams = params.replace(noise=1.0)
    seeds = SEEDS[:2] if quick else SEEDS
    for seed in seeds:
        refs = {}
        for dt, dt_min in {(a[0], a[1]) for a in ADAPTIVE}:
            refs[dt] = _run(pulled, nparams, ("adaptive", dt, dt_min, dt_min, 0.5), "heun", seed,
                            None, t_t1, warm=False, whole=True)
        # the baseline's wall time: fixed Euler at 0.01 (its own noise path, so no errors)
        r = _run(pulled, nparams, ("fixed", 0.01), "euler", seed, None, t_t1, whole=True)
        noisy.append({"seed": seed, "rung": ["fixed", 0.01], "integrator": "euler",
                      "ref": None, "first_t1": r["first_t1"], "eps": None, "centroid": None,
                      "wall_total": r["wall_total"], "error": r["error"], "sizes": r["sizes"]})
        for integrator in INTEGRATORS:
            for a in ADAPTIVE:
                r = _run(pulled, nparams, ("adaptive", *a), integrator, seed, None, t_t1,
                         whole=True)
                noisy.append({"seed": seed, "rung": ["adaptive", *a], "integrator": integrator,
                              "ref": refs[a[0]]["first_t1"], "first_t1": r["first_t1"],
                              **_after_t1(r, refs[a[0]]),
                              "wall_total": r["wall_total"], "error": r["error"],
                              "sizes": r["sizes"]})
        log(f"  noise seed {seed}: reference T1 "
            f"{ {dt: ref['first_t1'] for dt, ref in refs.items()} }")
    from t1taichi import Simulation

    probe = Simulation(pulled, params, _protocol(("adaptive", *ADAPTIVE[-1])),
                       common.run_options("exp"))
    bulk = probe._bulk_limits[1]  # the vertex limit 2ζ/λ_max that caps phase 2
    probe.close()
    cost = overhead(pulled, params, rounds=2 if quick else 8)
    log(f"  cost per step: {cost}")
    return {"case": "e", "title": "adaptive time steps", "t_err": t_err, "t_t1": t_t1,
            "cost": cost, "bulk_limit": bulk,
            "ref_dt": ref_dt, "ref_t1": ref_t1, "deterministic": det, "noise": noisy,
            "sample_dt": SAMPLE_DT}


def t1_error(row) -> float | None:
    """|Δt| of a row's first T1 against its reference (None: either has none, or the T1
    is between other cells)."""
    a, b = row["first_t1"], row.get("ref")
    if a is None or b is None or a["cells"] != b["cells"]:
        return None
    return finite_or_none(abs(a["t"] - b["t"]))


def _fmt(x, digits=3):
    if x is None:
        return "—"
    if isinstance(x, float) and (abs(x) < 1e-2 or abs(x) >= 1e4):
        return f"{x:.2e}"
    return f"{x:.{digits}g}"


def figure(res: dict, path) -> None:
    """Work–precision of the deterministic runs: max |Δx| and max |Δl_c| against the wall
    time of 0–t_err, fixed and adaptive, for each integrator."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    styles = {("fixed", "euler"): ("o-", "C0"), ("fixed", "exp"): ("s-", "C1"),
              ("fixed", "heun"): ("^-", "C4"), ("adaptive", "euler"): ("o--", "C2"),
              ("adaptive", "exp"): ("s--", "C3"), ("adaptive", "heun"): ("^--", "C5")}
    for ax, key, name in zip(axes, ("x", "l_central"), ("max |Δx| (a)", "max |Δl_c| (a)"),
                             strict=True):
        for (kind, integrator), (marker, color) in styles.items():
            rows = [r for r in res["deterministic"] if r["rung"][0] == kind
                    and r["integrator"] == integrator and r[key] is not None]
            if not rows:
                continue
            ax.plot([r["wall_err"] for r in rows], [r[key] for r in rows], marker,
                    color=color, label=f"{integrator} {kind}")
            for r in rows:
                dt = r["rung"][1] if kind == "fixed" else r["rung"][3]
                ax.annotate(f"{dt:g}", (r["wall_err"], r[key]), fontsize=7,
                            textcoords="offset points", xytext=(3, 3))
        ax.set(xscale="log", yscale="log", xlabel=f"wall time of 0–{res['t_err']:g} t* (s)",
               ylabel=name)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Adaptive against fixed steps (labels: dt, or dt_max of the adaptive step)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def modelled_ratio(row, base, per_step, overhead) -> float | None:
    """The cost of a row's 0–t_err relative to ``base`` (fixed Euler at 0.01), modelled as
    its steps times the integrator's µs/step without noise (case (t)), times the measured cost
    of choosing dt for an adaptive row: robust to the machine's noise, unlike single runs."""
    if not per_step or row.get("steps_err") is None or base.get("steps_err") is None:
        return None
    cost = row["steps_err"] * per_step[row["integrator"]]
    if row["rung"][0] == "adaptive":
        cost *= overhead
    return cost / (base["steps_err"] * per_step["euler"])


def report(res: dict, per_step: dict | None = None) -> str:
    """The Markdown tables of docs/ACCURACY.md for case (e); ``per_step``: case (t)'s µs/step
    without noise per integrator (for the modelled cost)."""
    lines = []
    cost = res["cost"]
    lines.append("**Cost of choosing dt** (µs/step, fixed `exp` at dt = 0.04 against the adaptive "
                 "step that takes exactly its steps, interleaved, best of 8 rounds of 300 steps):")
    lines.append("")
    lines.append("| | fixed | adaptive | ratio |")
    lines.append("|---|---|---|---|")
    for k, v in cost.items():
        lines.append(f"| {k} | {v['fixed']:.3g} | {v['adaptive']:.3g} | "
                     f"{v['adaptive'] / v['fixed']:.2f} |")
    lines.append("")
    base = next(r for r in res["deterministic"]
                if r["integrator"] == "euler" and r["rung"] == ["fixed", 0.01])
    ref_t1 = res["ref_t1"]
    lines.append(
        f"**Deterministic** (0–{res['t_err']:g} t*, errors against `heun` at dt = "
        f"{res['ref_dt']:g}; first T1 against fixed `heun` at dt = 0.0025, which makes it at "
        f"{_fmt(ref_t1['t'] if ref_t1 else None, 6)} t*). Cost of 0–{res['t_err']:g} t* "
        "relative to Euler at dt = 0.01: measured (the wall time of the stepping in this run) "
        "and modelled (its steps × the integrator's µs/step of the cost table (t) × the cost of "
        "choosing dt above). Chosen dt: steps per dt over the whole run, to the T1.")
    lines.append("")
    lines.append("| run | max \\|Δx\\| (a) | max \\|Δl_c\\| (a) | first T1 (t*) | same cells | "
                 "wall (s) | measured ratio | modelled ratio | chosen dt (steps) |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    overhead = cost["no noise"]["adaptive"] / cost["no noise"]["fixed"]
    for r in res["deterministic"]:
        t1 = r["first_t1"]
        same = "—" if t1 is None or ref_t1 is None else \
            ("yes" if t1["cells"] == ref_t1["cells"] else "no")
        t1s = "none" if t1 is None else _fmt(t1["t"], 6)
        if r["error"]:
            t1s += " (stopped)"
        sizes = ", ".join(f"{k}: {v}" for k, v in r["sizes"].items()) or "—"
        lines.append(f"| {_label(r['rung'], r['integrator'])} | {_fmt(r['x'])} | "
                     f"{_fmt(r['l_central'])} | {t1s} | {same} | {r['wall_err']:.3g} | "
                     f"{r['wall_err'] / base['wall_err']:.2f} | "
                     f"{_fmt(modelled_ratio(r, base, per_step, overhead))} | {sizes} |")
    lines.append("")
    seeds = ", ".join(str(s) for s in sorted({r["seed"] for r in res["noise"]}))
    lines.append(
        f"**With noise** (f = 1, seeds {seeds}, "
        f"0–{res['t_t1']:g} t*): the first T1 of each path, and ε_xx − ε_yy of the 14 central "
        f"cells and every cell's centroid at {res['t_t1']:g} t*, after the T1, against the same "
        "path's reference (the adaptive run held at dt_min: `heun`, a fixed step of dt_min on "
        "the tree's path). Wall ratio: to fixed Euler at dt = 0.01 with the same seeds (whose "
        "paths are its own: no errors shown), the paper's integrator and step.")
    lines.append("")
    lines.append("| run | paths with the reference's T1 | median \\|Δt_T1\\| (t*) | "
                 "max \\|Δt_T1\\| (t*) | median \\|Δ(ε_xx − ε_yy)\\| | "
                 "median max \\|Δ centroid\\| (a) | mean wall per path (s) | "
                 "wall ratio | chosen dt, all paths |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    keys = []
    for r in res["noise"]:
        k = (tuple(r["rung"]), r["integrator"])
        if k not in keys:
            keys.append(k)

    def median(values):
        values = [v for v in values if v is not None]
        return float(np.median(values)) if values else None

    def wall(rung, integrator):
        return np.mean([r["wall_total"] for r in res["noise"]
                        if (tuple(r["rung"]), r["integrator"]) == (rung, integrator)])

    base = next(((rung, i) for rung, i in keys if i == "euler" and rung == ("fixed", 0.01)),
                None)
    for rung, integrator in keys:
        rows = [r for r in res["noise"]
                if (tuple(r["rung"]), r["integrator"]) == (rung, integrator)]
        errs = [t1_error(r) for r in rows]
        ok = [e for e in errs if e is not None]
        total = {}
        for r in rows:
            for k, v in r["sizes"].items():
                total[k] = total.get(k, 0) + v
        n_all = sum(total.values()) or 1
        sizes = ", ".join(f"{k}: {100 * total[k] / n_all:.0f} %" if 100 * total[k] >= n_all
                          else f"{k}: {total[k]} steps"
                          for k in sorted(total, key=float) if total[k])
        ratio = wall(rung, integrator) / wall(*base) if base else None
        paths = "— (own paths)" if rung[0] == "fixed" else f"{len(ok)}/{len(rows)}"
        lines.append(f"| {_label(rung, integrator)} | {paths} | "
                     f"{_fmt(median(ok))} | {_fmt(max(ok) if ok else None)} | "
                     f"{_fmt(median(r.get('eps') for r in rows))} | "
                     f"{_fmt(median(r.get('centroid') for r in rows))} | "
                     f"{wall(rung, integrator):.3g} | {_fmt(ratio)} | {sizes or '—'} |")
    return "\n".join(lines)
