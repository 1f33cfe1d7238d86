"""``[sweep] pack = K``: the seeds of a grid point as one packed simulation, rows as alone."""

from __future__ import annotations

import pytest

from t1taichi.config import ConfigError
from t1taichi.sweep import load_sweep, read_table, run_sweep
from t1taichi.sweep.point import group_tasks, make_tasks

from .conftest import GRID, strip_volatile, write_sweep


def _packed(path, pack):
    text = path.read_text().replace("[sweep]\n", f"[sweep]\npack = {pack}\n", 1)
    path.write_text(text)
    return load_sweep(path)


@pytest.mark.slow
@pytest.mark.cpu_only
def test_packed_sweep_gives_the_table_of_lone_runs(local_sweep, tmp_path):
    _, local = local_sweep
    spec = _packed(write_sweep(tmp_path / "packed.toml", GRID), pack=2)
    res = run_sweep(spec, workers=2, out_dir=tmp_path / "out", progress=False)
    assert (res.n_ok, res.n_failed, res.n_run) == (8, 0, 8)
    assert strip_volatile(read_table(res.table)) == strip_volatile(read_table(local.table))


@pytest.mark.slow
def test_a_failing_packed_group_runs_its_points_alone(tmp_path):
    """One copy's guard stops a packed run: its points then run alone, each with its row."""
    grid = {"run.max_move": [5.0, 1e-6]}  # 1e-6: the jump guard fires at the first step
    alone = run_sweep(load_sweep(write_sweep(tmp_path / "alone.toml", grid)), workers=1,
                      out_dir=tmp_path / "alone", progress=False)
    spec = _packed(write_sweep(tmp_path / "packed.toml", grid), pack=2)
    res = run_sweep(spec, workers=1, out_dir=tmp_path / "packed", progress=False)
    assert (res.n_ok, res.n_failed) == (alone.n_ok, alone.n_failed) == (2, 2)
    assert strip_volatile(read_table(res.table)) == strip_volatile(read_table(alone.table))


def test_group_tasks_packs_the_seeds_of_each_point(tmp_path):
    spec = load_sweep(write_sweep(tmp_path / "s.toml", GRID, seeds=(1, 2, 3)))
    tasks = make_tasks(spec, tmp_path)
    groups = group_tasks(tasks, 2)
    # 4 grid points x 3 seeds: a pair and a single per point, order kept
    assert [len(g.get("group", [g])) for g in groups] == [2, 1] * 4
    flat = [t for g in groups for t in g.get("group", [g])]
    assert [t["id"] for t in flat] == [t["id"] for t in tasks]
    assert group_tasks(tasks, 1) == tasks


def test_pack_is_validated(tmp_path):
    path = write_sweep(tmp_path / "bad.toml", GRID, trajectories=True)
    with pytest.raises(ConfigError, match="trajectories = false"):
        _packed(path, pack=4)
    for bad in ("0", "2.5", "true"):
        path = write_sweep(tmp_path / f"bad{bad}.toml", GRID)
        with pytest.raises(ConfigError, match="pack"):
            _packed(path, pack=bad)
