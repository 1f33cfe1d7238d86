"""Paper Figs. 2–3: the active T1 of the hexagonal inclusion.

β = 0.8, f_pull = 0.15, τ_v = 20, τ_m = 100 on the 158-cell patch: 1000 t* of pulling, then
activity and viscoelasticity.  Writes into ``out/hex_t1/``:

- ``trajectory.h5`` (a frame every t* once active),
- ``sequence.png``: frames around the first T1 (top row: cells by type, junctions by
  tension; bottom row: cells by activated myosin m_act, junctions by myosin), as Fig. 2C,
- ``junction_traces.png`` and the other analysis figures (Fig. 3B–C, S3),
- ``summary.json``: the run and analysis summary.

Run::

    python demos/hex_t1.py                 # the authors' script parameters (fig2_authors)
    python demos/hex_t1.py --paper         # the paper text's parameters (fig2_paper)
    python demos/hex_t1.py --t-active 300 --seed 2
    python demos/hex_t1.py --t-pull 5 --t-active 5 -o /tmp/hex   # a smoke run (no T1)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parent


def sequence_figure(traj, t_center, path, offsets=(-60, -20, 0, 20, 60)):
    """Frames at t_center + offsets (t*) in two colourings."""
    from t1taichi.render.movie import FrameRenderer

    times = np.asarray(traj.times)
    picks = [int(np.argmin(np.abs(times - (t_center + o)))) for o in offsets]
    fig = Figure(figsize=(3 * len(picks), 6.2), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(picks))
    frames = [traj[i] for i in picks]
    half = 5.0  # a window of ±5 a around the inclusion
    cen = np.array([1.5, 0.0])
    bounds = (cen[0] - half, cen[0] + half, cen[1] - half, cen[1] + half)
    for row, (fill, color) in enumerate((("type", "tension"), ("myosin", "myosin"))):
        with FrameRenderer(size=(400, 400), color=color, fill=fill, bounds=bounds,
                           backend="mpl") as r:
            for k, frame in enumerate(frames):
                ax = axes[row, k]
                ax.imshow(r.render(frame))
                ax.axis("off")
                if row == 0:
                    ax.set_title(f"t − t_T1 = {frame['t'] - t_center:+.0f} t*")
    fig.savefig(path)


def main(argv=None):
    from t1taichi.analysis.summary import analyze, run_analysis
    from t1taichi.io import open_trajectory
    from t1taichi.plots.analysis_figs import write_analysis_figures
    from t1taichi.runs import run_summary, run_to_file
    from t1taichi.scenes import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paper", action="store_true", help="the paper text's parameters")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--t-pull", type=float, default=None, help="pulling phase (t*)")
    ap.add_argument("--t-active", type=float, default=None, help="active phase (t*)")
    ap.add_argument("-o", "--out", default="out/hex_t1")
    args = ap.parse_args(argv)
    scene_file = ROOT / "scenes" / ("fig2_paper.toml" if args.paper else "fig2_authors.toml")
    over = {"run.seed": args.seed, "record.every": 100}
    if args.t_pull is not None:
        over["protocol.t_pull"] = args.t_pull
    if args.t_active is not None:
        over["protocol.t_active"] = args.t_active
    scene = load_scene(scene_file, overrides=over)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    traj_path = out / "trajectory.h5"
    sim = run_to_file(scene, traj_path, progress=True)
    summary = run_summary(sim, scene, outputs={"trajectory": str(traj_path)})
    with open_trajectory(traj_path) as traj:
        analysis = run_analysis(traj)
        summary["analysis"] = analyze(traj)
        figs = write_analysis_figures(analysis, out)
        t1 = summary["first_t1_time"]
        if t1 is not None:
            sequence_figure(traj, scene.protocol.t_pull + t1, out / "sequence.png")
            figs.append(out / "sequence.png")
    summary["figures"] = [str(f) for f in figs]
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    print(json.dumps({k: summary[k] for k in ("n_t1", "first_t1_time", "first_t1_central")}))
    print("wrote", ", ".join(summary["figures"]))


if __name__ == "__main__":
    main()
