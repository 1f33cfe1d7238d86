"""Local sweeps: the table, failed points, kill and resume, the command line."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import time

import pytest

from t1taichi.sweep import load_sweep, read_table, run_sweep
from t1taichi.sweep.table import LAST_COLUMNS, VOLATILE_COLUMNS

from .conftest import GRID, REPO, cli, env_with_repo, strip_volatile, write_sweep


def test_local_sweep_writes_one_row_per_point(local_sweep):
    spec, res = local_sweep
    assert (res.n_points, res.n_ok, res.n_failed, res.n_run, res.n_reused) == (8, 8, 0, 8, 0)
    rows = read_table(res.table)
    assert [r["point_id"] for r in rows] == [p.id for p in spec.points()]
    cols = list(rows[0])
    assert cols[:6] == ["point_id", "index", "status", "model.beta", "model.f_pull", "seed"]
    assert cols[-len(LAST_COLUMNS) + 2:] == list(LAST_COLUMNS[2:])
    for key in ("scene", "steps", "t", "n_t1", "first_t1_time", "first_t1_time_raw",
                "analysis.eps_xx_minus_yy", "analysis.n_t1_filtered",
                "analysis.polarisation.myosin.p"):
        assert key in cols, key
    for r, p in zip(rows, spec.points(), strict=True):
        assert r["status"] == "ok" and r["error"] == "" and r["steps"] == "400"
        assert float(r["model.beta"]) == p.params["model.beta"] and int(r["seed"]) == p.seed
        assert float(r["analysis.eps_xx_minus_yy"]) == pytest.approx(
            float(r["analysis.eps_xx_minus_yy"]))  # a number
        assert float(r["wall_time_s"]) >= float(r["run_wall_time_s"]) > 0
        for key in ("n_t1", "first_t1_time", "first_t1_time_raw"):  # one meaning per name
            assert r[key] == r[f"analysis.{key}"], key
    assert len({r["worker"] for r in rows}) == 2  # both worker processes took points
    lines = (res.out_dir / "points.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["point_id"] for line in lines) == sorted(
        p.id for p in spec.points())
    assert json.loads((res.out_dir / "sweep.json").read_text())["sweep"]["name"] == "tiny"


def test_seeds_change_the_noise_and_reruns_are_identical(local_sweep, tmp_path):
    """Same point, same numbers (here in one worker, reusing its device state); another
    seed, other numbers."""
    spec, res = local_sweep
    rows = {r["point_id"]: r for r in read_table(res.table)}
    p1, p2 = spec.points()[:2]  # the same grid values, seeds 1 and 2
    assert rows[p1.id]["analysis.polarisation.myosin.p"] != rows[p2.id][
        "analysis.polarisation.myosin.p"]
    again = run_sweep(spec, workers=1, out_dir=tmp_path / "again", progress=False)
    assert strip_volatile(read_table(again.table)) == strip_volatile(read_table(res.table))


def test_a_failing_point_is_recorded_and_the_others_complete(tmp_path):
    spec = load_sweep(write_sweep(tmp_path / "bad.toml",
                                  {"model.beta": [0.5, -1.0], "protocol.dt": [0.01, 2.0]},
                                  seeds=[1]))
    res = run_sweep(spec, workers=2, out_dir=tmp_path / "out", progress=False)
    by = {(r["model.beta"], r["protocol.dt"]): r for r in read_table(res.table)}
    assert (res.n_ok, res.n_failed) == (1, 3)
    assert by["0.5", "0.01"]["status"] == "ok"
    for dt in ("0.01", "2.0"):
        err = by["-1.0", dt]["error"]
        assert by["-1.0", dt]["status"] == "failed"
        assert err.startswith("ConfigError: ") and "beta" in err and "\n" not in err
    stopped = by["0.5", "2.0"]
    assert stopped["status"] == "failed" and stopped["error"].startswith("SimulationError: ")
    assert "try dt" in stopped["error"] and stopped["steps"] != ""  # how far it got


def _rows(path):
    with open(path) as fh:
        return [json.loads(line) for line in fh if line.strip()]


@pytest.mark.slow
def test_killed_sweep_resumes_without_redoing_finished_points(tmp_path):
    # three quick points, then three slow ones (100 000 steps, ≈ 1 s each, no T1 at this low
    # activity and pull): the kill lands mid-sweep
    f = write_sweep(tmp_path / "kill.toml", {"protocol.t_active": [2.0, 1000.0]},
                    seeds=[1, 2, 3], analysis=False, name="kill",
                    fixed={"model.beta": 0.05, "model.f_pull": 0.05})
    out = tmp_path / "out"
    jsonl = out / "points.jsonl"
    proc = subprocess.Popen(cli(f, "--workers", 2, "-o", out, "--quiet"), cwd=tmp_path,
                            env=env_with_repo(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not (jsonl.exists() and jsonl.read_text().count("\n") >= 1):
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its worker processes
        proc.wait()
    first = {r["point_id"]: r for r in _rows(jsonl)}
    assert 1 <= len(first) < 6
    done = subprocess.run(cli(f, "--workers", 2, "-o", out, "--quiet"), cwd=tmp_path,
                          env=env_with_repo(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{len(first)} from an earlier run" in done.stdout
    rows = _rows(jsonl)
    ids = [r["point_id"] for r in rows]
    assert len(ids) == len(set(ids)) == 6  # nothing ran twice
    final = {r["point_id"]: r for r in read_table(out / "results.csv")}
    assert len(final) == 6 and all(r["status"] == "ok" for r in final.values())
    for pid, r in first.items():  # the same run: same worker process, same start time
        assert final[pid]["started_at"] == r["started_at"]
        assert final[pid]["worker"] == r["worker"]
    later = {final[pid]["worker"] for pid in final if pid not in first}
    assert later.isdisjoint({r["worker"] for r in first.values()})  # new processes


def test_a_half_written_last_line_is_dropped_on_resume(local_sweep, tmp_path):
    spec, res = local_sweep
    out = tmp_path / "out"
    out.mkdir()
    lines = (res.out_dir / "points.jsonl").read_text().splitlines(keepends=True)
    (out / "points.jsonl").write_text("".join(lines[:7]) + lines[7][: len(lines[7]) // 2])
    again = run_sweep(spec, workers=1, out_dir=out, progress=False)
    assert (again.n_reused, again.n_run, again.n_ok) == (7, 1, 8)
    assert strip_volatile(read_table(again.table)) == strip_volatile(read_table(res.table))
    assert len((out / "points.jsonl").read_text().splitlines()) == 8


def test_no_resume_starts_over(local_sweep, tmp_path):
    spec, res = local_sweep
    out = tmp_path / "out"
    out.mkdir()
    (out / "points.jsonl").write_bytes((res.out_dir / "points.jsonl").read_bytes())
    kept = run_sweep(spec, workers=1, out_dir=out, progress=False)
    assert (kept.n_run, kept.n_reused) == (0, 8)
    fresh = run_sweep(spec, workers=1, out_dir=out, progress=False, resume=False)
    assert (fresh.n_run, fresh.n_reused) == (8, 0)
    old = {r["point_id"]: r["started_at"] for r in read_table(res.table)}
    assert all(old[r["point_id"]] != r["started_at"] for r in read_table(fresh.table))


def test_cli_errors_are_one_line_with_status_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nscene = "hex"\n[grid]\n"model.betta" = [1.0]\n')
    r = subprocess.run(cli(bad), env=env_with_repo(), capture_output=True, text=True,
                       cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "did you mean 'beta'" in r.stderr
    ok = write_sweep(tmp_path / "ok.toml", GRID)
    r = subprocess.run(cli(ok, "--workers", 2, "--scheduler", "tcp://127.0.0.1:1"),
                       env=env_with_repo(), capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "are for local workers" in r.stderr


def test_bad_worker_and_thread_counts_are_refused(local_sweep):
    spec, _ = local_sweep
    for kw in ({"workers": -1}, {"workers": 1.5}, {"threads": 0}):
        with pytest.raises(ValueError):
            run_sweep(spec, progress=False, **kw)


def test_volatile_columns_are_the_only_differences_between_runs():
    assert set(VOLATILE_COLUMNS) == {"wall_time_s", "run_wall_time_s", "worker", "started_at",
                                     "finished_at"}
    assert (REPO / "demos" / "sweeps" / "tiny.toml").exists()


def test_trajectories_are_written_analysed_and_resumed(tmp_path):
    from t1taichi.io import open_trajectory

    spec = load_sweep(write_sweep(tmp_path / "traj.toml", {"model.beta": [0.4]}, seeds=[1, 2],
                                  trajectories=True))
    out = tmp_path / "out"
    res = run_sweep(spec, workers=1, out_dir=out, progress=False)
    rows = read_table(res.table)
    assert res.n_ok == 2
    for r in rows:
        assert r["trajectory"] == f"trajectories/{r['point_id']}.h5"
        with open_trajectory(out / r["trajectory"]) as traj:
            assert len(traj) == 5 and int(traj[len(traj) - 1]["step"]) == 400
        assert r["analysis.n_frames"] == "5" and r["note"] == ""
    # the row of point 2 is lost (killed between its last frame and its row): the rerun
    # continues its trajectory from the last frame and gives the same row
    lines = (out / "points.jsonl").read_text().splitlines(keepends=True)
    (out / "points.jsonl").write_text(lines[0])
    again = run_sweep(spec, workers=1, out_dir=out, progress=False)
    assert (again.n_reused, again.n_run) == (1, 1)
    redo = read_table(again.table)
    assert strip_volatile(redo) == strip_volatile(rows)
    assert float(redo[1]["run_wall_time_s"]) < float(rows[1]["run_wall_time_s"])  # no steps
