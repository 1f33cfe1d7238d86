"""A real Dask cluster: a scheduler and two workers as separate processes, one killed mid-sweep.

The sweep runs through ``t1taichi sweep --scheduler tcp://…`` as a user would run it; once a
few points are done, one worker is killed with SIGKILL (no nanny to restart it).  The sweep
must still complete with every point exactly once, run by the workers that existed.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from t1taichi.sweep import read_table

from .conftest import env_with_repo, write_sweep

pytest.importorskip("distributed",
                    reason="dask[distributed] is not installed (pip install 't1taichi[dask]')")

#: 18 points of ≈ 1–2 s each once a worker has compiled its kernels: long enough that a
#: worker is killed while most of the sweep is still to run, even on a fast machine.
GRID = {"model.beta": [0.4, 0.8, 1.2], "model.f_pull": [0.1, 0.2]}
SEEDS = (1, 2, 3)
N_POINTS = 18
FIXED = {"protocol.t_active": 600.0, "record.every": 1000, "run.max_move": 5.0}


def _dask(*args, log):
    """Start ``dask …`` (the CLI of dask.distributed) in its own process group."""
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log,
                            stderr=subprocess.STDOUT, env=env_with_repo(),
                            start_new_session=True)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _wait_for(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _done(out):
    """Points finished so far (the lines of ``points.jsonl``, written as each point ends)."""
    path = out / "points.jsonl"
    return path.read_text().count("\n") if path.exists() else 0


@pytest.mark.slow
def test_sweep_survives_a_killed_worker(tmp_path):
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    procs = []
    try:
        procs.append(_dask("scheduler", "--scheduler-file", str(sched_file), "--port", "0",
                           "--no-dashboard", "--host", "127.0.0.1", log=log))
        _wait_for(sched_file.exists, 60, "the scheduler file")
        _wait_for(lambda: "address" in sched_file.read_text(), 10, "the scheduler address")
        address = json.loads(sched_file.read_text())["address"]
        ports = {}
        for name in ("wA", "wB"):
            ports[name] = _free_port()
            procs.append(_dask("worker", "--scheduler-file", str(sched_file), "--name", name,
                               "--nthreads", "1", "--no-nanny", "--no-dashboard",
                               "--host", "127.0.0.1", "--worker-port", str(ports[name]),
                               log=log))
        spec = write_sweep(tmp_path / "kill.toml", GRID, seeds=SEEDS, fixed=FIXED,
                           analysis=False)
        out = tmp_path / "out"
        sweep = subprocess.Popen([sys.executable, "-m", "t1taichi", "sweep", str(spec),
                                  "--scheduler", address, "-o", str(out), "--quiet"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env=env_with_repo())
        table = out / "results.csv"
        # both workers take points; kill one once the table holds a few rows
        _wait_for(lambda: _done(out) >= 3 or sweep.poll() is not None, 600,
                  "the first rows of the table")
        assert sweep.poll() is None, "the sweep ended before a worker could be killed"
        victim = procs[1]
        os.killpg(victim.pid, signal.SIGKILL)
        time.sleep(2.0)  # results the client fetched from it before its death reach the table
        done_at_kill = _done(out)
        victim.wait(30)
        stdout, stderr = sweep.communicate(timeout=600)
        assert sweep.returncode == 0, stderr
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        log.close()
    rows = read_table(table)
    ids = [r["point_id"] for r in rows]
    assert len(ids) == N_POINTS and len(set(ids)) == N_POINTS, ids  # none lost, none twice
    assert all(r["status"] == "ok" for r in rows), [r.get("error") for r in rows]
    by = {name: sum(r["worker"] == f"tcp://127.0.0.1:{port}" for r in rows)
          for name, port in ports.items()}
    assert by["wA"] <= done_at_kill  # nothing finished on the killed worker afterwards
    assert by["wA"] + by["wB"] == N_POINTS, {r["worker"] for r in rows}
