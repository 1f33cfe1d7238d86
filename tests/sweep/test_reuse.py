"""A point gives the same row whether its worker's device state is fresh or reused.

Workers run many points; the engine's state pool hands each new simulation the device state
(and so the compiled kernels) of the previous one.  Nothing of the previous point may leak.
"""

from __future__ import annotations

from t1taichi.sweep import load_sweep, read_table, run_sweep

from .conftest import strip_volatile, write_sweep


def test_a_fresh_state_gives_the_row_of_a_reused_one(local_sweep, tmp_path):
    spec, local = local_sweep
    rows = read_table(local.table)
    # the last point to start ran on a state its worker had used for earlier points
    last = max(rows, key=lambda r: r["started_at"])
    assert sum(r["worker"] == last["worker"] for r in rows) > 1
    point = next(p for p in spec.points() if p.id == last["point_id"])
    sub = load_sweep(write_sweep(tmp_path / "one.toml",
                                 {k: [v] for k, v in point.params.items()}, seeds=[point.seed]))
    assert [p.id for p in sub.points()] == [point.id]
    fresh = run_sweep(sub, workers=1, out_dir=tmp_path / "fresh", progress=False)  # new process
    got = read_table(fresh.table)
    for r in (got[0], last):  # the position in each sweep's own order
        del r["index"]
    assert fresh.n_ok == 1 and strip_volatile(got) == strip_volatile([last])
