"""Rendering speed: milliseconds per 1024² frame, MP4 encoding included, GGUI vs matplotlib.

Synthetic honeycomb frames of about 10³ and 10⁴ cells (types in bands, random myosin and
tension, pulled vertices on the right edge, every vertex moving smoothly between frames)
are rendered by both backends in the same run into an H.264 MP4 through imageio-ffmpeg,
exactly as ``render_frames`` does.  The first frame of each backend (window
creation, font loading) is timed separately as start-up and excluded from the per-frame time.
Each case is run ``--repeats`` times, the backends interleaved, and the best run is kept (the
development machine is shared and noisy).

Run ``python benchmarks/bench_render.py`` (``--frames N`` to change the count).  Prints a
table and writes ``benchmarks/results/render.json``.  The target is at most 100 ms per frame
at 10³ cells.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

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


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def time_backend(backend, frames, size, tmp):
    """Start-up seconds and per-frame milliseconds (render + encode) for one backend."""
    from t1taichi.render import FrameRenderer
    from t1taichi.render.movie import open_mp4_writer
    from t1taichi.render.scene import union_bounds

    bounds = union_bounds(frames)
    path = os.path.join(tmp, f"{backend}.mp4")
    t0 = time.perf_counter()
    renderer = FrameRenderer(size, color="myosin", fill="type", bounds=bounds, backend=backend)
    writer = open_mp4_writer(path, size, fps=10.0)
    writer.send(renderer.render(frames[0]))
    startup = time.perf_counter() - t0
    render_s = 0.0
    t1 = time.perf_counter()
    for f in frames[1:]:
        r0 = time.perf_counter()
        img = renderer.render(f)
        render_s += time.perf_counter() - r0
        writer.send(img)
    writer.close()  # flushing the encoder is part of the cost
    total = time.perf_counter() - t1
    renderer.close()
    n = len(frames) - 1
    return dict(startup_s=startup, ms_per_frame=1e3 * total / n,
                render_ms_per_frame=1e3 * render_s / n, frames=n,
                mp4_bytes=os.path.getsize(path))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=31, help="frames per case (first is "
                        "start-up)")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "render.json"))
    args = parser.parse_args(argv)

    from t1taichi.render import probe_vulkan

    probe = probe_vulkan()
    backends = ["ggui", "mpl"] if probe.available else ["mpl"]
    if not probe.available:
        print(f"GGUI skipped: offscreen Vulkan unavailable ({probe.detail})")
    size = (args.size, args.size)
    cases = {"1e3": (32, 32), "1e4": (100, 100)}
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, (nx, ny) in cases.items():
            base = honeycomb(nx, ny)
            frames = moving_frames(base, args.frames)
            best = {}
            for _ in range(args.repeats):  # interleaved, so that both see the same load
                for backend in backends:
                    r = time_backend(backend, frames, size, tmp)
                    if backend not in best or r["ms_per_frame"] < best[backend]["ms_per_frame"]:
                        best[backend] = r
            for backend in backends:
                best[backend].update(case=label, cells=len(base["cell_type"]), backend=backend,
                                     repeats=args.repeats)
                results.append(best[backend])
    print(f"\nms per {size[0]}x{size[1]} frame, MP4 (H.264) encoding included, best of "
          f"{args.repeats}")
    print(f"{'cells':>7} {'backend':>8} {'ms/frame':>9} {'render ms':>10} {'start-up s':>11}")
    for r in results:
        print(f"{r['cells']:>7} {r['backend']:>8} {r['ms_per_frame']:>9.1f} "
              f"{r['render_ms_per_frame']:>10.1f} {r['startup_s']:>11.2f}")
    import taichi

    meta = dict(machine=platform.machine(), processor=_cpu_model(),
                cpus=os.cpu_count(), python=platform.python_version(),
                taichi=".".join(map(str, taichi.__version__)), numpy=np.__version__,
                vulkan=probe.detail, size=list(size), target_ms_at_1e3=100.0,
                load_average_at_end=list(os.getloadavg()))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(meta=meta, results=results), indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
