"""The same sweep on a local Dask cluster gives the same table as local worker processes."""

from __future__ import annotations

import pytest

from t1taichi.sweep import read_table

from .conftest import strip_volatile

distributed = pytest.importorskip(
    "distributed", reason="dask[distributed] is not installed (pip install 't1taichi[dask]')")


@pytest.mark.slow
def test_dask_cluster_gives_the_local_table(local_sweep, tmp_path):
    from t1taichi.sweep.dask import run_sweep_dask

    spec, local = local_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        # by address, as `t1taichi sweep --scheduler ADDRESS` connects
        res = run_sweep_dask(spec, cluster.scheduler_address, out_dir=tmp_path / "dask",
                             progress=False)
        workers = set(cluster.scheduler_info["workers"])
    assert (res.n_ok, res.n_failed, res.n_run) == (8, 0, 8)
    rows = read_table(res.table)
    assert {r["worker"] for r in rows} <= workers
    assert strip_volatile(rows) == strip_volatile(read_table(local.table))
    again = run_sweep_dask(spec, "tcp://127.0.0.1:9", out_dir=tmp_path / "dask",
                           progress=False)  # all done: resuming needs no cluster at all
    assert (again.n_run, again.n_reused) == (0, 8)
