"""Large patches: generate, run and record 10³ … 10⁶ cells.

Run from the repository root::

    python -m benchmarks.large                    # random patches of 10^3, 10^4, 10^5 cells
    python -m benchmarks.large --cells 1000 10000 # a subset
    python -m benchmarks.large --tol 5e-5 5e-5 1e-3   # a looser CVT for 10^5
    python -m benchmarks.large --cells 10000 100000 1000000 --method newton newton tiles \
        --tol 5e-5 1e-3 1e-2 --workers 2              # 10^6 by random_patch(method="tiles")
    python -m benchmarks.large --mesh hex --cells 10000 100000 1000000

``--mesh hex`` takes hexagonal patches (:func:`t1taichi.mesh.hexagonal_patch`, about 1.2 times
as wide as high) instead of centroidal Voronoi patches: they build in seconds at 10⁶ cells and
make no T1 (a regular lattice), so their rows measure the step alone at every size; the random
patches' rows include the T1s those make.

Each size runs in its own fresh process (so its peak memory is its own) and measures:

- ``generate_s``: building the centroidal Voronoi patch (:func:`t1taichi.mesh.random_patch`
  by ``--method`` to ``--tol``, default Newton to 5e-5 a as SPEC §4 asks, its tiles solved
  by ``--workers`` processes), with ``shift`` its largest point–centroid distance (a);
- ``setup_s``: ``Simulation(...)`` and its first step (device allocation, upload, and the
  kernels' compilation for this size's device state, with Taichi's offline cache as it is);
- ``us_per_step`` without recording, then ``us_per_step_recorded`` over as many steps with a
  :class:`~t1taichi.io.Recorder` attached, writing a gzip frame every ``--every`` steps, both
  in the active phase (activity, viscoelasticity, noise, pulling and T1s on; the patch was
  pulled for ``--pull`` t* first, unrecorded, so it starts near mechanical equilibrium);
- ``us_per_step_input_layout``: where the default numbering renumbered the mesh
  (``layout``: "spatial", above 20 000 cells, :mod:`t1taichi.mesh.layout`), the unrecorded
  step of the same run in the generator's numbering, measured after the others, up to
  ``--input-layout-max`` cells (default 2·10⁵: at 10⁶ that run pulls for ≈ 10 min; the step
  table's shuffled rows, :mod:`benchmarks.step`, show the numbering's cost there);
- ``frame_bytes_per_cell``: HDF5 file growth per frame divided by the number of cells;
- ``device_bytes_per_cell`` (:meth:`DeviceState.nbytes`), ``peak_rss_bytes_per_cell``
  (the process's peak resident memory over cells, Python and Taichi included) and
  ``tissue_bytes_per_cell`` (the host half-edge mesh).

Writes ``benchmarks/results/large.json`` (``large_hex.json`` with ``--mesh hex``);
:mod:`benchmarks.report` puts them into ``docs/PERFORMANCE.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import resource
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from benchmarks.machine import machine

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "large.json"


def _tissue_bytes(t) -> int:
    return sum(v.nbytes for v in vars(t).values() if hasattr(v, "nbytes"))


def hex_dims(n_cells: int) -> tuple[int, int]:
    """Columns (odd) and rows of a hexagonal patch of about ``n_cells`` cells."""
    rows = max(3, round(math.sqrt(n_cells / 1.22)))
    rows += rows % 2 == 0
    columns = max(3, round(n_cells / rows))
    return columns + (columns % 2 == 0), rows


def measure(n_cells: int, steps: int, every: int, t_pull: float, tol: float,
            mesh: str = "random", method: str = "newton", workers: int = 1,
            input_layout_max: int = 200_000) -> dict:
    """One size, in the calling process (call it in a fresh one)."""
    from t1taichi import ModelParams, Protocol, RunOptions, Simulation
    from t1taichi.io import Recorder
    from t1taichi.mesh import hexagonal_patch, random_patch

    row = {"tol": tol, "mesh": mesh}
    t0 = time.perf_counter()
    if mesh == "hex":
        tissue = hexagonal_patch(*hex_dims(n_cells))
    else:
        tissue = random_patch(n_cells, seed=0, tol=tol, method=method, workers=workers)
        row.update(method=method, workers=workers, shift=tissue.lloyd_shift)
    row["generate_s"] = time.perf_counter() - t0
    n_cells = row["cells"] = tissue.n_cells
    row["vertices"], row["junctions"] = tissue.n_vertices, tissue.n_edges
    row["tissue_bytes_per_cell"] = _tissue_bytes(tissue) / n_cells
    params = ModelParams(beta=0.6, f_pull=0.1)
    protocol = Protocol(t_pull=t_pull, dt_pull=0.01, t_active=1e6, dt=0.01)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "large.h5"
        t0 = time.perf_counter()
        sim = Simulation(tissue, params, protocol, RunOptions(seed=1))
        sim.run(steps=1)
        row["setup_s"] = time.perf_counter() - t0
        row["engine"] = sim.engine
        row["layout"] = "input" if sim.renumbering is None else "spatial"
        row["device_bytes_per_cell"] = sim.state.nbytes() / n_cells
        sim.run(steps=protocol.n_pull_steps() - 1)
        sim.set_phase(2)
        sim.run(steps=every)  # compile the phase-2 step kernel outside the timings
        # unrecorded first (a snapshot settles the device's collapses onto the host, whose
        # later backward splits then cost host entries: the recorded run's frames would
        # leave the unrecorded one more of them)
        t0 = time.perf_counter()
        sim.run(steps=steps)
        row["us_per_step"] = (time.perf_counter() - t0) / steps * 1e6
        # recorded: a recorder attached now, a frame every `every` steps
        rec = Recorder(path, every=every)
        sim.add_observer(rec)
        rec.flush()
        size0, frames0 = path.stat().st_size, rec.n_frames
        t0 = time.perf_counter()
        sim.run(steps=steps)
        rec.flush()  # commit the buffered frames inside the timing
        wall_rec = time.perf_counter() - t0
        rec_frames = rec.n_frames - frames0
        row["frame_bytes_per_cell"] = ((path.stat().st_size - size0) / max(rec_frames, 1)
                                       / n_cells)
        row["frames"] = rec_frames
        row["us_per_step_recorded"] = wall_rec / steps * 1e6
        row["t1_events"] = len(sim.events.array)
        row["host_entries"] = sim.t1pass.host_entries
        rec.close()
        sim.close()
    row["record_overhead"] = row["us_per_step_recorded"] / row["us_per_step"]
    row["us_per_cell_step"] = row["us_per_step"] / n_cells
    row["peak_rss_bytes_per_cell"] = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                                      * 1024 / n_cells)
    if row["layout"] == "spatial" and n_cells <= input_layout_max:
        # the same run in the mesh's own numbering, for the ratio
        sim = Simulation(tissue, params, protocol, RunOptions(seed=1, layout="input"))
        sim.run(steps=protocol.n_pull_steps())
        sim.set_phase(2)
        sim.run(steps=every)
        t0 = time.perf_counter()
        sim.run(steps=steps)
        row["us_per_step_input_layout"] = (time.perf_counter() - t0) / steps * 1e6
        sim.close()
    return row


def _child(args):
    return measure(*args)


def main(argv=None):
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--every", type=int, default=100, help="steps between recorded frames")
    ap.add_argument("--pull", type=float, default=5.0, help="t* of pulling first")
    ap.add_argument("--tol", type=float, nargs="+", default=[5e-5],
                    help="CVT tolerance (a), one for all sizes or one per size")
    ap.add_argument("--method", nargs="+", default=["newton"],
                    choices=("newton", "lloyd", "tiles"),
                    help="random_patch method, one for all sizes or one per size")
    ap.add_argument("--workers", type=int, default=1, help="processes solving the CVT tiles")
    ap.add_argument("--mesh", choices=("random", "hex"), default="random")
    ap.add_argument("--input-layout-max", type=int, default=200_000,
                    help="largest patch also run in its input numbering")
    ap.add_argument("--out", default=None, help="default benchmarks/results/large.json "
                                                  "(large_hex.json for --mesh hex)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else OUT.with_name("large_hex.json" if args.mesh == "hex"
                                                       else "large.json")
    load0 = os.getloadavg()
    rows = []
    ctx = mp.get_context("spawn")
    tols = args.tol * len(args.cells) if len(args.tol) == 1 else args.tol
    methods = (args.method * len(args.cells) if len(args.method) == 1 else args.method)
    for name, values in (("--tol", tols), ("--method", methods)):
        if len(values) != len(args.cells):
            ap.error(f"{name}: give 1 or {len(args.cells)} values")
    for n, tol, method in zip(args.cells, tols, methods, strict=True):
        steps = max(200, min(5000, int(2e7 / n)))  # ~ the same cell-steps per size
        steps -= steps % args.every
        # a fresh process per size (not a multiprocessing.Pool: its daemonic workers could
        # not start the CVT's tile workers)
        with ProcessPoolExecutor(1, mp_context=ctx) as pool:
            row = pool.submit(_child, (n, steps, args.every, args.pull, tol, args.mesh,
                                       method, args.workers,
                                       args.input_layout_max)).result()
        row["steps"] = steps
        rows.append(row)
        print(json.dumps(row), flush=True)
    res = {"machine": machine(), "load_before": load0, "load_after": os.getloadavg(),
           "every": args.every, "mesh": args.mesh, "rows": rows}
    out.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
