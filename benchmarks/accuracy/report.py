"""docs/ACCURACY.md and docs/figures/accuracy_*.png from benchmarks/results/accuracy.json.

    python3 -m benchmarks.accuracy.report            # after python3 -m benchmarks.accuracy.run

The tables, orders and figures are generated from the JSON; the discussion and the
recommendation are the hand-written ``benchmarks/accuracy/NOTES.md``, included verbatim.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from benchmarks.accuracy.common import INTEGRATORS, ROOT

DEFAULT_JSON = ROOT / "benchmarks" / "results" / "accuracy.json"
DEFAULT_MD = ROOT / "docs" / "ACCURACY.md"
DEFAULT_FIGDIR = ROOT / "docs" / "figures"
NOTES = Path(__file__).with_name("NOTES.md")
COLORS = {"euler": "#1b6ca8", "exp": "#e07b00", "heun": "#2a9d4b"}
MARKERS = {"euler": "o", "exp": "s", "heun": "^"}


# --- formatting -------------------------------------------------------------------------------
def _g(x, digits: int = 2) -> str:
    if x is None:
        return "unstable"
    if isinstance(x, float) and not math.isfinite(x):
        return "—"
    if x == 0:
        return "0"
    return f"{x:.{digits}e}" if abs(x) < 1e-2 or abs(x) >= 1e4 else f"{x:.{digits + 1}g}"


def _o(x) -> str:
    return "—" if x is None else f"{x:.2f}"


def _pivot(rows, metrics, dts, time_key=None, time_scale=1.0, time_label="s") -> list[str]:
    """Markdown table: one row per dt, per metric one column per integrator."""
    ints = [i for i in INTEGRATORS if any(r["integrator"] == i for r in rows)]
    head = ["dt"]
    for label, _ in metrics:
        head += [f"{label} {i}" for i in ints]
    if time_key:
        head += [f"{time_label} {i}" for i in ints]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by = {(r["integrator"], r["dt"]): r for r in rows}
    for dt in dts:
        cells = [f"{dt:g}"]
        for _, key in metrics:
            cells += [_g(by[(i, dt)].get(key)) if (i, dt) in by else "" for i in ints]
        if time_key:
            for i in ints:
                t = by.get((i, dt), {}).get(time_key)
                cells.append("" if t is None else f"{t * time_scale:.3g}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _orders_table(orders, keys) -> list[str]:
    head = ["integrator"] + [label for label, _ in keys]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for integ in INTEGRATORS:
        if integ in orders:
            lines.append("| " + " | ".join([integ] + [_o(orders[integ].get(k))
                                                       for _, k in keys]) + " |")
    return lines


def _local_table(orders, key, dts) -> list[str]:
    """Local orders between neighbouring dt (shows where the asymptotic range starts)."""
    head = ["integrator"] + [f"{a:g}→{b:g}" for a, b in zip(dts[:-1], dts[1:], strict=True)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for integ in INTEGRATORS:
        if integ in orders:
            vals = orders[integ].get(f"{key}_local") or []
            lines.append("| " + " | ".join([integ] + [_o(v) for v in vals]) + " |")
    return lines


# --- figures ----------------------------------------------------------------------------------
def _figure(panels, path: Path, title: str, ncols: int | None = None) -> None:
    """Log-log panels: each (ax title, xlabel, {integrator: (xs, ys)}, slopes, ylabel)."""
    from matplotlib import rc_context
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter

    from t1taichi.plots.style import BASE_STYLE

    ncols = ncols or min(len(panels), 4)
    nrows = math.ceil(len(panels) / ncols)
    with rc_context(BASE_STYLE):
        fig = Figure(figsize=(2.55 * ncols, 2.3 * nrows + 0.35), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        for ax, panel in zip(axes, panels, strict=False):
            kind = panel.get("kind", "loglog")
            for integ, (xs, ys) in panel["series"].items():
                pts = [(x, y) for x, y in zip(xs, ys, strict=True)
                       if x is not None and y is not None and (y > 0 or kind == "linx")]
                if not pts:
                    continue
                ax.plot(*zip(*pts, strict=True), marker=MARKERS[integ], ms=3.5,
                        color=COLORS[integ], label=integ)
            if kind == "loglog":
                ax.set_xscale("log")
                ax.set_yscale("log")
                for slope in panel.get("slopes", ()):
                    _guide(ax, panel["series"], slope)
            else:
                ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
            if panel["xlabel"].startswith("dt"):
                xs = sorted({x for xs_, _ in panel["series"].values() for x in xs_
                             if x is not None})
                ax.xaxis.set_major_locator(FixedLocator(xs))
                ax.xaxis.set_major_formatter(FixedFormatter([f"{x:g}" for x in xs]))
                ax.tick_params(axis="x", labelrotation=45 if len(xs) > 5 else 0)
            ax.set_xlabel(panel["xlabel"])
            ax.set_ylabel(panel["ylabel"])
            ax.set_title(panel["title"])
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        axes[0].legend(loc="best")
        fig.suptitle(title)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)


def _guide(ax, series, slope: float) -> None:
    """A dashed line of the given slope through the smallest-x point of the first series."""
    for xs, ys in series.values():
        pts = sorted((x, y) for x, y in zip(xs, ys, strict=True)
                     if x is not None and y is not None and y > 0)
        if len(pts) >= 2:
            (x0, y0), x1 = pts[0], pts[-1][0]
            ax.plot([x0, x1], [y0 * 0.5, y0 * 0.5 * (x1 / x0) ** slope], ls="--", lw=0.8,
                    color="0.5")
            ax.annotate(f"slope {slope:g}", (x1, y0 * 0.5 * (x1 / x0) ** slope),
                        fontsize=6.5, color="0.4", ha="right", va="top")
            return


def _series(rows, xkey, ykey, xscale=1.0):
    out = {}
    for integ in INTEGRATORS:
        rs = [r for r in rows if r["integrator"] == integ]
        if rs:
            out[integ] = ([None if r.get(xkey) is None else r[xkey] * xscale for r in rs],
                          [r.get(ykey) for r in rs])
    return out


def figures(data: dict, figdir: Path) -> list[Path]:
    """Write one figure per case present; returns the paths."""
    cases = data["cases"]
    paths = []
    t = cases.get("t", {})
    off, on = t.get("noise_off"), t.get("noise_on")
    cost_label = "cost (s, modelled)" if t else "wall time (s)"
    if "b" in cases:
        b = cases["b"]
        kb_p = add_model_cost(b["pull"]["rows"], b["pull"]["t_end"], off) or "wall_s"
        kb_a = add_model_cost(b["active"]["rows"], b["active"]["t_end"], off) or "wall_s"
    k_cd = "wall_s_per_path"
    for key, horizon in (("c", "t_strong"), ("d", "t_end")):
        if key in cases:
            k_cd = add_model_cost(cases[key]["rows"], cases[key]["setup"][horizon], on) or k_cd
    if "a" in cases:
        a = cases["a"]
        p = figdir / "accuracy_junction.png"
        _figure([
            {"title": "trajectory (l, l0, m)", "xlabel": "dt (t*)", "ylabel": "max error",
             "series": _series(a["rows"], "dt", "err_state"), "slopes": (1,)},
            {"title": "collapse (T1) time", "xlabel": "dt (t*)", "ylabel": "|Δt_c| (t*)",
             "series": _series(a["rows"], "dt", "err_t_collapse"), "slopes": (1,)},
            {"title": "trajectory vs cost", "xlabel": "wall time (s, NumPy)",
             "ylabel": "max error", "series": _series_xy(a["rows"], "wall_s", "err_state")},
            {"title": "collapse time vs cost", "xlabel": "wall time (s, NumPy)",
             "ylabel": "|Δt_c| (t*)", "series": _series_xy(a["rows"], "wall_s",
                                                          "err_t_collapse")},
        ], p, "(a) single junction, Fig. 1C, against scipy LSODA rtol 1e-10")
        paths.append(p)
    if "b" in cases:
        b = cases["b"]
        p = figdir / "accuracy_hex_deterministic.png"
        pr, ar = b["pull"]["rows"], b["active"]["rows"]
        _figure([
            {"title": "pull: vertices", "xlabel": "dt (t*)", "ylabel": "max |Δx| (a)",
             "series": _series(pr, "dt", "err_x"), "slopes": (1, 2)},
            {"title": "pull: myosin", "xlabel": "dt (t*)", "ylabel": "max |Δm|",
             "series": _series(pr, "dt", "err_myosin"), "slopes": (1,)},
            {"title": "active: vertices", "xlabel": "dt (t*)", "ylabel": "max |Δx| (a)",
             "series": _series(ar, "dt", "err_x"), "slopes": (1,)},
            {"title": "active: myosin", "xlabel": "dt (t*)", "ylabel": "max |Δm|",
             "series": _series(ar, "dt", "err_myosin"), "slopes": (1,)},
            {"title": "pull: vertices vs cost", "xlabel": cost_label,
             "ylabel": "max |Δx| (a)", "series": _series_xy(pr, kb_p, "err_x")},
            {"title": "active: central junction", "xlabel": "dt (t*)",
             "ylabel": "max |Δl_c| (a)", "series": _series(ar, "dt", "err_l_central"),
             "slopes": (1,)},
            {"title": "active: vertices vs cost", "xlabel": cost_label,
             "ylabel": "max |Δx| (a)", "series": _series_xy(ar, kb_a, "err_x")},
            {"title": "active: myosin vs cost", "xlabel": cost_label,
             "ylabel": "max |Δm|", "series": _series_xy(ar, kb_a, "err_myosin")},
        ], p, "(b) hexagonal inclusion, no noise, no T1 (reference: heun at dt_min/16)")
        paths.append(p)
    if "c" in cases:
        c = cases["c"]
        p = figdir / "accuracy_hex_noise.png"
        r = c["rows"]
        _figure([
            {"title": "strong: vertices", "xlabel": "dt (t*)", "ylabel": "RMS max |Δx| (a)",
             "series": _series(r, "dt", "strong_x"), "slopes": (1,)},
            {"title": "strong: myosin", "xlabel": "dt (t*)", "ylabel": "RMS max |Δm|",
             "series": _series(r, "dt", "strong_myosin"), "slopes": (1,)},
            {"title": "weak: mean central myosin", "xlabel": "dt (t*)",
             "ylabel": "|E[φ] − E[φ_ref]|", "series": _series(r, "dt", "weak_myosin"),
             "slopes": (1,)},
            {"title": "strong: vertices vs cost", "xlabel": cost_label + ", per path",
             "ylabel": "RMS max |Δx| (a)",
             "series": _series_xy(r, k_cd, "strong_x")},
        ], p, "(c) with noise: same Brownian path, reference heun at dt/4")
        paths.append(p)
    if "d" in cases:
        d = cases["d"]
        p = figdir / "accuracy_hex_t1.png"
        r = d["rows"]
        _figure([
            {"title": "cell centroids", "xlabel": "dt (t*)",
             "ylabel": "median max |Δr_C| (a)",
             "series": _series(r, "dt", "err_centroid_median"), "slopes": (1,)},
            {"title": "ε_xx − ε_yy at the end", "xlabel": "dt (t*)", "ylabel": "median |Δε|",
             "series": _series(r, "dt", "err_eps_xx_yy_median"), "slopes": (1,)},
            {"title": "first T1 time", "xlabel": "dt (t*)",
             "ylabel": "median |Δt_T1| (t*)",
             "series": _series(r, "dt", "err_first_t1_time_median"), "slopes": (1,)},
            {"title": "T1 sequence matches", "xlabel": "dt (t*)",
             "ylabel": "fraction of paths", "kind": "linx",
             "series": _series(r, "dt", "t1_sequence_match")},
            {"title": "centroids vs cost", "xlabel": cost_label + ", per path",
             "ylabel": "median max |Δr_C| (a)",
             "series": _series_xy(r, k_cd, "err_centroid_median")},
        ], p, "(d) with noise and T1s: topology-independent observables", ncols=5)
        paths.append(p)
    if "e" in cases:
        from benchmarks.accuracy import adaptive

        p = figdir / "accuracy_adaptive.png"
        adaptive.figure(cases["e"], p)
        paths.append(p)
    return paths


def _series_xy(rows, xkey, ykey):
    return _series(rows, xkey, ykey)


def add_model_cost(rows, t_end: float, per_step: dict | None) -> str:
    """Give every row ``model_s`` = (t_end / dt) steps × the interleaved best µs/step of its
    integrator (case t), the cost in production settings on a less noisy clock; returns the
    row key to plot cost with (``model_s``, or the measured wall time without case t)."""
    if not per_step:
        return ""
    for r in rows:
        us = per_step.get(r["integrator"])
        r["model_s"] = None if us is None else t_end / r["dt"] * us * 1e-6
    return "model_s"


# --- markdown ---------------------------------------------------------------------------------
def markdown(data: dict, fig_rel: str) -> str:
    cases = data["cases"]
    m = data.get("machine", {})
    lr = data.get("last_run", {})
    lines = [
        "# Accuracy: error against run time of the integrators",
        "",
        "Generated by `python3 -m benchmarks.accuracy.report` from "
        "`benchmarks/results/accuracy.json`; regenerate everything (runs, JSON, figures, this "
        f"page) with `{data.get('command', 'python3 -m benchmarks.accuracy.run')}` from the "
        f"repository root (the runs behind this page took {_study_minutes(cases):.1f} min).",
        "",
        f"Machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, Python "
        f"{m.get('python', '?')}, Taichi {m.get('taichi', '?')} CPU backend (x64), "
        f"{data.get('threads')} thread, f64 unless stated. Load average during the last run "
        f"{_g(lr.get('load_before'))} → {_g(lr.get('load_after'))}: the machine's 2 cores were "
        "shared with other jobs, so absolute times are inflated and noisy (compare ratios "
        "within a table). Every wall time is after warm-up (compilation excluded).",
        "",
    ]
    runs = [(k, c["study"].get("date", "?"), c["study"].get("cpu") or "an unrecorded CPU")
            for k, c in sorted(cases.items()) if isinstance(c, dict) and "study" in c]
    if len({(date[:10], cpu) for _, date, cpu in runs}) > 1:
        lines += ["The cases come from different runs (the machine above is the last run's; "
                  "ratios within one table come from one run): "
                  + "; ".join(f"({k}) {date} on {cpu}" for k, date, cpu in runs) + ".", ""]
    if NOTES.exists():
        lines += [NOTES.read_text().strip(), ""]
    lines += ["## The integrators (`RunOptions.integrator`)", "",
              "| name | vertices | myosin | rest length |", "|---|---|---|---|",
              "| `euler` | forward Euler x += dt F/ζ | Euler–Maruyama | forward Euler towards "
              "the new length |",
              "| `exp` | forward Euler | exact Ornstein–Uhlenbeck step with the step-start "
              "tension and pool | exact relaxation towards the new length |",
              "| `heun` | predictor–corrector (Heun) with l0, m of the step start | as `exp`, "
              "step-start tension | as `exp` |", "",
              "All three keep the reference code's order within a step (SPEC §7): tensions at "
              "the step start, vertices, then myosin with those tensions and l0 with the new "
              "lengths. That splitting is first order, whatever the vertex integrator.", ""]
    if "t" in cases:
        lines += _case_t(cases["t"])
    if "a" in cases:
        lines += _case_a(cases["a"], fig_rel)
    if "b" in cases:
        lines += _case_b(cases["b"], fig_rel)
    if "c" in cases:
        lines += _case_c(cases["c"], fig_rel)
    if "d" in cases:
        lines += _case_d(cases["d"], fig_rel)
    if "e" in cases:
        from benchmarks.accuracy import adaptive

        e = cases["e"]
        bulk = e.get("bulk_limit")
        cap = "" if bulk is None else (
            f"; the host's cap is `dt_safety` × the vertex limit 2ζ/λ_max of the initial "
            f"(pulled) tissue, {bulk:.3g} t*, so with `dt_safety = 0.5` no step here exceeds "
            f"{0.5 * bulk:.3g} t* (dt_max = 0.08 takes 0.04 in the bulk, dt = 0.1 takes 0.05) "
            f"and with 0.75 none exceeds {0.75 * bulk:.3g} t* (dt = 0.1 takes 0.1)")
        lines += ["## (e) Adaptive time steps", "",
                  "`benchmarks/accuracy/adaptive.py` (`Protocol.dt_min`, "
                  "`t1taichi/engine/adaptive.py`): the active phase of the scene of (b) from "
                  "the same pulled state. Adaptive rungs: dt = 0.08 with "
                  "dt_min = 0.0025 and dt_max = 0.01 … 0.08, and dt = 0.1 with dt_min = "
                  "0.003125, at `dt_safety = 0.5`, and dt = 0.1 at `dt_safety = 0.75`"
                  f"{cap}. The wall times are single runs of 0.05–0.5 s on the shared "
                  "2-core machine (±20 %); the cost table is the ratio to trust.", "",
                  f"![adaptive]({fig_rel}/accuracy_adaptive.png)", "",
                  adaptive.report(cases["e"], cases.get("t", {}).get("noise_off")), ""]
    lines += ["## Regenerating", "", "```sh",
              "nice -n 5 python3 -m benchmarks.accuracy.run            # everything",
              "nice -n 5 python3 -m benchmarks.accuracy.run --cases b  # one case, merged into "
              "the JSON",
              "python3 -m benchmarks.accuracy.report                   # figures and this page "
              "from the JSON",
              "python3 -m benchmarks.accuracy.run --quick              # smoke run into a temp "
              "dir",
              "```", "",
              "Per case in the last runs: "
              + ", ".join(f"({k}) {c['study']['wall_s']:.0f} s" for k, c in sorted(cases.items())
                          if "study" in c)
              + " ((c) and (d) share their runs), with a warm Taichi offline cache; a cold one "
              "adds 2–4 minutes of compilation (mostly the `noise_substeps = 4` kernels of "
              "(c, d)).", ""]
    return "\n".join(lines) + "\n"


def _study_minutes(cases) -> float:
    """Wall time of the runs behind the cases, (c) and (d) counted once (shared runs)."""
    total = sum(c["study"]["wall_s"] for k, c in cases.items() if "study" in c and k != "d")
    if "d" in cases and "c" not in cases and "study" in cases["d"]:
        total += cases["d"]["study"]["wall_s"]
    return total / 60.0


def _case_t(t) -> list[str]:
    ints = [i for i in INTEGRATORS if i in t["noise_on"]]
    rows = ["## Cost per step", "",
            f"`benchmarks/accuracy/timing.py`: the hexagonal inclusion ({t['cells']} cells, "
            "phase 2, T1 checks on, serial engine, one thread), the integrators stepped in "
            f"round-robin, best of {t['rounds']} rounds of {t['steps']} steps each, so that "
            "load on the shared cores hits all alike. The \"cost (s, modelled)\" axes of "
            "the figures are (steps of a run) × these µs/step: noise off for (b), noise on "
            "with one draw per step (production; the (c, d) runs themselves use 4 draws per step "
            "to share the fine noise grid) for (c, d).", "",
            "| | " + " | ".join(ints) + " |", "|---|" + "---|" * len(ints)]
    for label, key in (("µs/step, noise off", "noise_off"), ("µs/step, noise on", "noise_on")):
        rows.append(f"| {label} | " + " | ".join(f"{t[key][i]:.1f}" for i in ints) + " |")
        ratio = t[f"{key}_ratio_to_euler"]
        rows.append(f"| ratio to euler ({key.replace('_', ' ')}) | "
                    + " | ".join(f"{ratio[i]:.2f}" for i in ints) + " |")
    return rows + [""]


def _case_a(a, fig_rel) -> list[str]:
    dts = a["dts"]
    fit = a.get("fit_dts", dts)
    ref = a["reference"]
    return [
        "## (a) Single junction (Fig. 1C)", "",
        f"`benchmarks/accuracy/junction.py`. B = {', '.join(f'{b:g}' for b in a['B_values'])}, "
        f"T_ext = {a['params']['T_ext']:g}, β = {a['params']['beta']:g}, "
        f"τ_v = τ_m = {a['params']['tau_v']:g}, from (l, l0, m) = (1, 1, m0). Reference: "
        f"scipy `{ref['method']}` at rtol {ref['rtol']:g}, atol {ref['atol']:g} "
        f"({ref['wall_s']:.2f} s for all B); collapse times "
        + ", ".join(f"{t:.4f}" for t in ref["t_collapse"] if t is not None)
        + f" t*. Error: the largest |Δl|, |Δl0|, |Δm| over t = 0, 1, …, {a['t_h']:g} t* and "
        "over B (\"state\"), and the largest collapse-time error. The integrators are the "
        "engine's update formulas transcribed to the 1-D model (NumPy); times are of that "
        "transcription, not of Taichi. \"unstable\": the state overflowed.", "",
        f"![junction]({fig_rel}/accuracy_junction.png)", "",
        *_pivot(a["rows"], [("state", "err_state"), ("t_c", "err_t_collapse")], dts,
                time_key="wall_s", time_scale=1e3, time_label="ms"), "",
        *_pivot(a["rows"], [("l", "err_l"), ("l0", "err_l0"), ("m", "err_m")], dts), "",
        f"Orders, least-squares fit over dt ≤ {max(fit):g}:", "",
        *_orders_table(a["orders"], [("l", "l"), ("l0", "l0"), ("m", "m"), ("state", "state"),
                                     ("collapse time", "t_collapse")]), "",
        "Local orders of the state error between neighbouring dt:", "",
        *_local_table(a["orders"], "state", dts), "",
    ]


def _case_b(b, fig_rel) -> list[str]:
    pull, act = b["pull"], b["active"]
    out = [
        "## (b) Hexagonal inclusion without noise, no T1", "",
        f"`benchmarks/accuracy/hex_deterministic.py`, scene `{b['scene']}` with noise 0. "
        f"**Pull**: phase 1 from the regular patch for {pull['t_end']:g} t* (β = 0, l0 frozen; "
        "myosin does not act back on the mechanics). **Active**: phase 2 for "
        f"{act['t_end']:g} t* from the state after the authors' pull ({b['t_pull_initial']:g} "
        f"t* of Euler at dt = {b['dt_pull_initial']:g}), stopping before the first T1 (the "
        f"reference's first collapse comes at {_g(act['reference'].get('t_first_t1'))} t*). "
        "Reference: `heun` at "
        f"dt = {pull['dt_ref']:g} (pull) and {act['dt_ref']:g} (active), i.e. dt_min/16. "
        f"Errors: the largest over the output times (every {b['sample_dt']:g} t*) of "
        "max_v |Δx| (a), max |Δl0|, max |Δm| and of the central junction's length. Every run "
        "has T1s on and made none. In the pull phase `euler` and `exp` move the vertices "
        "identically (myosin does not act back), so their vertex errors coincide.", "",
        f"![hex deterministic]({fig_rel}/accuracy_hex_deterministic.png)", "",
        "**Pull phase**", "",
        *_pivot(pull["rows"], [("x", "err_x"), ("m", "err_myosin")], pull["dts"],
                time_key="wall_s"), "",
        *_orders_table(pull["orders"], [("x", "x"), ("myosin", "myosin")]), "",
        "**Active phase**", "",
        *_pivot(act["rows"], [("x", "err_x"), ("m", "err_myosin")], act["dts"],
                time_key="wall_s"), "",
        *_pivot(act["rows"], [("l0", "err_l0"), ("l_c", "err_l_central")], act["dts"],
                time_key="us_per_step", time_label="µs/step"), "",
        *_orders_table(act["orders"], [("x", "x"), ("l0", "l0"), ("myosin", "myosin"),
                                       ("central length", "l_central")]), "",
        "Local orders of the vertex error (active):", "",
        *_local_table(act["orders"], "x", act["dts"]), "",
    ]
    f32 = b.get("f32")
    if f32:
        if not f32.get("works_on_cpu"):
            out += ["**f32**: `precision=\"f32\"` failed on the CPU:", "", "```",
                    f32.get("error", "")[-800:], "```", ""]
        else:
            f64 = {(r["integrator"], r["dt"]): r for r in act["rows"]}
            out += ["**f32 against f64** (active phase, same reference; `precision=\"f32\"` "
                    "works on the CPU backend, no GPU was available)", "",
                    "| integrator | dt | max \\|Δx\\| f32 | f64 | max \\|Δm\\| f32 | f64 | "
                    "µs/step f32 | f64 |", "|---|---|---|---|---|---|---|---|"]
            for r in f32["rows"]:
                q = f64.get((r["integrator"], r["dt"]), {})
                out.append(f"| {r['integrator']} | {r['dt']:g} | {_g(r['err_x'])} | "
                           f"{_g(q.get('err_x'))} | {_g(r['err_myosin'])} | "
                           f"{_g(q.get('err_myosin'))} | {r['us_per_step']:.1f} | "
                           f"{q.get('us_per_step', float('nan')):.1f} |")
            out.append("")
    return out


def _case_c(c, fig_rel) -> list[str]:
    s = c["setup"]
    dts = s["dts"]
    return [
        "## (c) With noise: strong and weak errors", "",
        f"`benchmarks/accuracy/hex_noise.py` on the runs of `benchmarks/accuracy/ensemble.py`: "
        f"{s['n_paths']} noise paths (seeds {s['seeds'][0]}–{s['seeds'][-1]}, packed in one "
        f"mesh) of the active phase from the deterministic pulled state, noise f = "
        f"{s['noise']:g}. **Same Brownian path**: each integrator runs at dt with "
        f"`noise_substeps = {s['ratio']}`, its reference is `heun` at dt/{s['ratio']} with "
        "`noise_substeps = 1`; the counter-based generator gives both the same fine-grid "
        "increments, so the difference is a strong error (each rung of the ladder has its own "
        "fine grid and paths). The estimate includes the reference's own error (≈ 1/4 of "
        "the rung's for a first-order method; heun against heun reads (1 − 4^−p) of its "
        f"true error). Compared at t = {s['t_strong']:g} t* (no T1 in any path yet): strong "
        "error = RMS over paths of max_v |Δx| and of max |Δm|; weak error of φ = mean myosin "
        "of the 14 central cells' sides, |mean over paths of φ − φ_ref| (± its standard "
        "error).", "",
        f"![hex noise]({fig_rel}/accuracy_hex_noise.png)", "",
        *_pivot(c["rows"], [("strong x", "strong_x"), ("strong m", "strong_myosin")], dts,
                time_key="wall_s_per_path", time_label="s/path"), "",
        *_weak_table(c["rows"], dts), "",
        *_orders_table(c["orders"], [("strong x", "strong_x"), ("strong l0", "strong_l0"),
                                     ("strong m", "strong_myosin"),
                                     ("weak ⟨m⟩", "weak_myosin")]), "",
        "Reference cost per path: "
        + ", ".join(f"dt = {r['dt']:g}: {r['wall_s_per_path']:.1f} s" for r in c["references"])
        + ".", "",
    ]


def _weak_table(rows, dts) -> list[str]:
    lines = ["| dt | " + " | ".join(f"weak ⟨m⟩ {i}" for i in INTEGRATORS) + " |",
             "|---|---|---|---|"]
    by = {(r["integrator"], r["dt"]): r for r in rows}
    for dt in dts:
        cells = []
        for i in INTEGRATORS:
            r = by.get((i, dt))
            cells.append("" if r is None else
                         f"{_g(r['weak_myosin'])} ± {_g(r['weak_myosin_stderr'], 1)}")
        lines.append(f"| {dt:g} | " + " | ".join(cells) + " |")
    return lines


def _case_d(d, fig_rel) -> list[str]:
    s = d["setup"]
    dts = s["dts"]
    refs = {r["dt"]: r for r in d["rows"] if r["integrator"] == d["rows"][0]["integrator"]}
    with_t1 = sorted({r["paths_with_t1_ref"] for r in refs.values()})
    net = sorted({r["mean_net_t1_ref"] for r in refs.values()})
    return [
        "## (d) With T1s: topology-independent observables", "",
        f"`benchmarks/accuracy/hex_t1.py`: the runs of (c) over 0–{s['t_end']:g} t* of the "
        f"active phase (frames every {s['frame_dt']:g} t*). In the references of the rungs, "
        f"{'–'.join(str(n) for n in with_t1)} of {s['n_paths']} paths make a T1 "
        f"({'–'.join(f'{n:.2f}' for n in net)} net T1s per path on average). Errors per "
        "path: the largest centroid deviation over all cells and frames, and over all cells "
        "at the end; |Δ(ε_xx − ε_yy)| of the 14 central cells at the end; the first T1's time "
        "(paths where both have one). **Match**: the fraction of paths whose flicker-filtered "
        "sequence of T1s (lost pair, gained pair, in order) equals the reference's.", "",
        f"![hex T1]({fig_rel}/accuracy_hex_t1.png)", "",
        "RMS over paths:", "",
        *_pivot(d["rows"], [("centroid", "err_centroid"), ("centroid at end", "err_centroid_end"),
                            ("ε", "err_eps_xx_yy")], dts), "",
        "Median over paths (the orders below are fitted to these):", "",
        *_pivot(d["rows"], [("centroid", "err_centroid_median"),
                            ("ε", "err_eps_xx_yy_median")], dts), "",
        "First T1: RMS, median and largest |Δt_T1| (t*) over the paths, and the fraction of "
        "paths whose T1 sequence matches:", "",
        *_pivot(d["rows"], [("RMS", "err_first_t1_time"),
                            ("median", "err_first_t1_time_median"),
                            ("max", "err_first_t1_time_max")], dts), "",
        *_pivot(d["rows"], [("match", "t1_sequence_match")],
                dts, time_key="wall_s_per_path", time_label="s/path"), "",
        *_stopped(d["rows"]),
        f"For scale: the reference first-T1 times spread over {_spread(d['rows'])} t* between "
        "paths (the noise), against errors of order 0.01–0.1 t* from the time step.", "",
        f"Orders, fitted to the medians over the {s['n_paths']} paths of the rungs that ran "
        "to the end:", "",
        *_orders_table(d["orders"], [("centroids", "centroid"), ("ε", "eps"),
                                     ("first T1 time", "t1_time")]), "",
    ]


def _stopped(rows) -> list[str]:
    out = [f"- `{r['integrator']}` at dt = {r['dt']:g} stopped at t = {r['stopped_at']:.1f} t*: "
           f"{r['unstable'].split(';')[0]}" for r in rows if r.get("stopped_at") is not None]
    if out:
        out = ["Runs stopped by a stability guard (their errors are shown as \"unstable\"; "
               "the match counts the T1s before the stop):", ""] + out + [""]
    return out


def _spread(rows) -> str:
    import numpy as np

    times = [t for r in rows for t in r.get("first_t1_times_ref", []) if t is not None]
    if not times:
        return "—"
    return f"{min(times):.1f}–{max(times):.1f} (standard deviation {np.std(times):.1f})"


def write(json_path: Path = DEFAULT_JSON, md: Path = DEFAULT_MD,
          figdir: Path = DEFAULT_FIGDIR) -> None:
    """Figures and the markdown page from a results JSON."""
    data = json.loads(Path(json_path).read_text())
    paths = figures(data, Path(figdir))
    try:
        fig_rel = Path(figdir).resolve().relative_to(Path(md).resolve().parent).as_posix()
    except ValueError:
        fig_rel = Path(figdir).resolve().as_posix()
    Path(md).write_text(markdown(data, fig_rel or "."))
    print(f"wrote {md} and {len(paths)} figures in {figdir}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(DEFAULT_JSON))
    ap.add_argument("--md", default=str(DEFAULT_MD))
    ap.add_argument("--figdir", default=str(DEFAULT_FIGDIR))
    args = ap.parse_args(argv)
    write(Path(args.json), Path(args.md), Path(args.figdir))


if __name__ == "__main__":
    main()
