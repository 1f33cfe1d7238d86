"""Movie speed: frames per second of a 1024² MP4 (rendering and H.264 encoding), per backend.

Synthetic honeycomb frames of 158 (the hexagonal scene's count), about 10³ and 10⁴ cells (types
in bands, random myosin and tension, pulled vertices on the right edge, every vertex moving
smoothly between frames) are made into an MP4 by ``render_frames`` exactly as ``t1taichi
render`` and ``t1taichi run --movie`` do (fixed bounds, yuv420p frames piped to x264 while
the next one is drawn).  Start-up (Taichi initialisation and compilation for the raster
backend, window or figure creation) is timed separately: the first frame is rendered once
before the clock starts.  The backends are interleaved ``--repeats`` times and the best run
kept (the development machine is shared and noisy).

Run ``python -m benchmarks.render`` (``--frames N`` per case).  Prints a table and writes
``benchmarks/results/render.json``.  Targets: ≥ 50 frames/s at 158 cells and ≥ 20 frames/s at
10⁴ cells on two CPU cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.machine import machine

ROOT = Path(__file__).resolve().parents[1]

SIDE = float(np.sqrt(2.0 / (3.0 * np.sqrt(3.0))))  # hexagon of unit area


def honeycomb(nx, ny, seed=0):
    """A frame dict of ``nx`` × ``ny`` flat-topped unit-area hexagons (vectorised)."""
    s = SIDE
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    centre = np.stack([1.5 * s * i, np.sqrt(3.0) * s * (j + 0.5 * (i % 2))], axis=1)
    ang = np.pi / 3.0 * np.arange(6)
    corners = centre[:, None, :] + s * np.stack([np.cos(ang), np.sin(ang)], axis=1)[None]
    key = np.rint(corners.reshape(-1, 2) * 1e5).astype(np.int64)
    uniq, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    x = corners.reshape(-1, 2)[first]
    cells = inv.reshape(-1, 6).astype(np.int64)
    n_cells, n_vertices = len(cells), len(x)
    a = cells.ravel()
    b = np.roll(cells, -1, axis=1).ravel()
    owner = np.repeat(np.arange(n_cells), 6)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    pair, pos, einv = np.unique(lo * n_vertices + hi, return_index=True, return_inverse=True)
    n_edges = len(pair)
    edge_vertices = np.stack([a[pos], b[pos]], axis=1)
    edge_cells = np.full((n_edges, 2), -1, dtype=np.int64)
    forward = a == edge_vertices[einv, 0]
    edge_cells[einv[forward], 0] = owner[forward]
    edge_cells[einv[~forward], 1] = owner[~forward]
    rng = np.random.default_rng(seed)
    band = (3 * j // max(ny, 1)).astype(np.int8)  # bottom passive, middle buffer, top active
    pulled = x[:, 0] > x[:, 0].max() - 1e-6
    f_ext = np.zeros((n_vertices, 2))
    f_ext[pulled, 0] = 0.1
    return dict(x=x, f_ext=f_ext, vertex_pull=pulled.astype(np.int8),
                cell_offsets=np.arange(0, 6 * n_cells + 1, 6, dtype=np.int64),
                cell_vertices=cells.ravel().astype(np.int32), cell_type=band,
                edge_vertices=edge_vertices.astype(np.int32),
                edge_cells=edge_cells.astype(np.int32), l0=np.full(n_edges, s),
                myosin=np.where(edge_cells >= 0, rng.uniform(0.0, 2.0, (n_edges, 2)), 0.0),
                tension=rng.uniform(-0.2, 0.8, n_edges), t=0.0, step=0, phase=1)


def moving_frames(base, n):
    """``n`` frames: the base frame under a slowly growing smooth shear wave, time advancing.

    Every vertex moves between frames (as in a simulation), smoothly (so that the encoder
    sees a realistic movie, not noise).
    """
    x0 = base["x"]
    frames = []
    for k in range(n):
        f = dict(base)
        amp = 0.3 * k / max(n - 1, 1)
        f["x"] = x0 + amp * np.stack([np.sin(0.2 * x0[:, 1]), np.cos(0.15 * x0[:, 0])], axis=1)
        f["t"], f["step"] = 0.1 * k, 100 * k
        frames.append(f)
    return frames


def time_backend(backend, frames, size, tmp):
    """Start-up seconds and frames per second of a movie (render + encode) for one backend."""
    from t1taichi.render import FrameRenderer, render_frames
    from t1taichi.render.drawing import union_bounds

    bounds = union_bounds(frames)
    t0 = time.perf_counter()
    with FrameRenderer(size, bounds=bounds, backend=backend) as r:
        r.render(frames[0])
    startup = time.perf_counter() - t0
    path = os.path.join(tmp, f"{backend}.mp4")
    t1 = time.perf_counter()
    render_frames(frames, path, size=size, fps=10, backend=backend, bounds=bounds,
                  progress=False)
    total = time.perf_counter() - t1
    return dict(startup_s=startup, fps=len(frames) / total, ms_per_frame=1e3 * total /
                len(frames), frames=len(frames), mp4_kb_per_frame=os.path.getsize(path) /
                len(frames) / 1e3)


def main(argv=None):
    parser = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="frames per case")
    parser.add_argument("--repeats", type=int, default=2, help="best of this many runs")
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "render.json"))
    args = parser.parse_args(argv)

    from t1taichi.render import probe_vulkan
    from t1taichi.render.encode import CRF, PRESET, THREADS, X264_PARAMS

    probe = probe_vulkan()
    backends = ["raster", "mpl"] + (["ggui"] if probe.available else [])
    if not probe.available:
        print(f"GGUI skipped: offscreen Vulkan unavailable ({probe.detail})")
    size = (args.size, args.size)
    cases = {"158": (13, 13, 11), "1e3": (32, 32, 0), "1e4": (100, 100, 0)}
    load_before = list(os.getloadavg())
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, (nx, ny, drop) in cases.items():
            base = honeycomb(nx, ny)
            if drop:  # 169 - 11 = 158 cells, as the hexagonal scene
                base = _first_cells(base, nx * ny - drop)
            frames = moving_frames(base, args.frames)
            best = {}
            for _ in range(args.repeats):  # interleaved, so that all see the same load
                for backend in backends:
                    r = time_backend(backend, frames, size, tmp)
                    if backend not in best or r["fps"] > best[backend]["fps"]:
                        best[backend] = r
            for backend in backends:
                best[backend].update(case=label, cells=len(base["cell_type"]), backend=backend,
                                     repeats=args.repeats,
                                     vs_mpl=best[backend]["fps"] / best["mpl"]["fps"])
                results.append(best[backend])
    print(f"\nframes/s of a {size[0]}x{size[1]} MP4 (H.264 {PRESET}, CRF {CRF}), encoding "
          f"included, best of {args.repeats}")
    print(f"{'cells':>7} {'backend':>8} {'frames/s':>9} {'vs mpl':>7} {'kB/frame':>9} "
          f"{'start-up s':>11}")
    for r in results:
        print(f"{r['cells']:>7} {r['backend']:>8} {r['fps']:>9.1f} {r['vs_mpl']:>7.2f} "
              f"{r['mp4_kb_per_frame']:>9.1f} {r['startup_s']:>11.2f}")
    import taichi

    meta = dict(machine(), taichi=".".join(map(str, taichi.__version__)),
                numpy=np.__version__, vulkan=probe.detail, size=list(size), preset=PRESET,
                x264_params=X264_PARAMS, threads=THREADS, crf=CRF, load_before=load_before,
                load_after=list(os.getloadavg()))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(meta=meta, results=results), indent=2) + "\n")
    print(f"wrote {out}")
    return 0


def _first_cells(frame, n):
    """The frame restricted to its first ``n`` cells (vertices kept; junctions of dropped
    cells become boundary junctions or are removed)."""
    f = dict(frame)
    f["cell_offsets"] = frame["cell_offsets"][:n + 1]
    f["cell_vertices"] = frame["cell_vertices"][:frame["cell_offsets"][n]]
    f["cell_type"] = frame["cell_type"][:n]
    ec = np.where(frame["edge_cells"] < n, frame["edge_cells"], -1)
    keep = (ec >= 0).any(axis=1)
    for k in ("edge_vertices", "l0", "tension"):
        f[k] = frame[k][keep]
    f["edge_cells"] = ec[keep]
    f["myosin"] = np.where(ec[keep] >= 0, frame["myosin"][keep], 0.0)
    return f


if __name__ == "__main__":
    sys.exit(main())
