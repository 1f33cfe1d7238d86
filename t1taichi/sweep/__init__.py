"""Parameter sweeps and packed ensembles (SPEC §4, §8; docs/SWEEPS.md).

- :mod:`.spec` — the sweep file: scene, grid, seeds, outputs; stable point ids;
- :mod:`.point` — one point: its task, the worker function that runs it, its row;
- :mod:`.runner` — local worker processes, incremental and resumable results;
- :mod:`.dask` — the same on a Dask distributed cluster (optional ``dask`` extra);
- :mod:`.table` — the results table: its columns, ``points.jsonl`` and ``results.csv``;
- :mod:`.aggregate` — a table over seeds: one row per grid point, with intervals;
- :mod:`.reproduction` — the sweeps of the paper-reproduction demos (``demos/fig*.py``);
- :mod:`.ensemble` — n copies of a scene packed side by side in one mesh.

Examples
--------
>>> from t1taichi.sweep import load_sweep, run_sweep                   # doctest: +SKIP
>>> result = run_sweep(load_sweep("demos/sweeps/tiny.toml"), workers=2)  # doctest: +SKIP
>>> result.n_ok, result.table                                           # doctest: +SKIP
(8, PosixPath('out/sweeps/tiny/results.csv'))
"""

from t1taichi.sweep.runner import SweepResult, run_sweep
from t1taichi.sweep.spec import OutputOptions, Point, SweepSpec, load_sweep
from t1taichi.sweep.table import read_table

__all__ = ["SweepSpec", "Point", "OutputOptions", "load_sweep", "run_sweep", "run_sweep_dask",
           "SweepResult", "read_table"]


def __getattr__(name):
    if name == "run_sweep_dask":  # imports nothing of Dask until used
        from t1taichi.sweep.dask import run_sweep_dask

        return run_sweep_dask
    raise AttributeError(f"module 't1taichi.sweep' has no attribute {name!r}")
