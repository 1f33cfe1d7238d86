"""Damaged, foreign and half-written HDF5 files: one-line refusals naming the problem, and
what a writer killed at any moment leaves (readable to its last complete frame)."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from t1taichi.errors import InputError
from t1taichi.io import Recorder, open_trajectory
from tests.io.hdf5_helpers import (
    WRITER,
    assert_events_equal,
    assert_frame_equal,
    assert_one_line_naming,
    check_file_against_script,
    env_with_repo,
    kw,
    record,
)

# ---------------------------------------------------------------------------------------------
# bad files


def test_refuses_to_replace_what_is_not_a_regular_file(tmp_path):
    (tmp_path / "dir.h5").mkdir()
    for path in (Path("/dev/null"), tmp_path / "dir.h5"):
        with pytest.raises(InputError) as err:
            Recorder(path, every=kw.EVERY).start(kw.FakeSim().goto(0))
        assert_one_line_naming(err, path, "not a regular file")
    assert Path("/dev/null").is_char_device()


def test_missing_directory_and_garbage_files(tmp_path):
    with pytest.raises(InputError) as err:
        open_trajectory(tmp_path / "nope.h5")
    assert_one_line_naming(err, tmp_path / "nope.h5", "no such file")
    with pytest.raises(InputError) as err:
        open_trajectory(tmp_path)
    assert_one_line_naming(err, tmp_path, "directory")
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(InputError) as err:
        open_trajectory(garbage)
    assert_one_line_naming(err, garbage, "not an HDF5 file")
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    with pytest.raises(InputError) as err:
        open_trajectory(empty)
    assert_one_line_naming(err, empty, "not an HDF5 file")


def test_corrupt_hdf5_body(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(4))
    data = bytearray(path.read_bytes())
    data[48:] = np.random.default_rng(1).bytes(len(data) - 48)   # keep only the superblock
    path.write_bytes(bytes(data))
    with pytest.raises(InputError) as err:
        open_trajectory(path)
    assert_one_line_naming(err, path, "corrupt")


@pytest.mark.parametrize("keep", [0.999, 0.6, 0.1, 30 / 1e9])
def test_truncated_file(tmp_path, keep):
    path = tmp_path / "run.h5"
    record(path, range(6))
    size = path.stat().st_size
    with path.open("r+b") as fh:
        fh.truncate(max(20, int(size * keep)))
    with pytest.raises(InputError) as err:
        open_trajectory(path)
    assert_one_line_naming(err, path, "truncated")


def test_truncated_file_left_by_a_killed_writer(tmp_path):
    """A killed SWMR writer's file skips HDF5's own truncation check; ours still applies."""
    path = tmp_path / "run.h5"
    proc = subprocess.Popen([sys.executable, str(WRITER), str(path), "--frames", "50"],
                            stdout=subprocess.PIPE, text=True, env=env_with_repo())
    for _ in range(5):
        proc.stdout.readline()
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    with path.open("r+b") as fh:
        fh.truncate(path.stat().st_size // 2)
    with pytest.raises(InputError) as err:
        open_trajectory(path)
    assert_one_line_naming(err, path, "truncated")


def test_hdf5_files_that_are_not_trajectories(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(InputError) as err:
        open_trajectory(other)
    assert_one_line_naming(err, other, "not a t1taichi trajectory")
    future = tmp_path / "future.h5"
    record(future, range(2))
    with h5py.File(future, "r+") as f:
        f.attrs["schema_version"] = 2
    with pytest.raises(InputError) as err:
        open_trajectory(future)
    assert_one_line_naming(err, future, "schema version 2 is not supported")
    broken = tmp_path / "broken.h5"
    record(broken, range(2))
    with h5py.File(broken, "r+") as f:
        del f["index/x"]
    with pytest.raises(InputError) as err:
        open_trajectory(broken)
    assert_one_line_naming(err, broken, "missing dataset")


# ---------------------------------------------------------------------------------------------
# crash safety


def test_sigkill_at_random_moments_leaves_a_readable_file(tmp_path):
    """Kill a writer (new or resuming) with SIGKILL at random moments, 10 times.

    Each kill lands either at a random time after launch (possibly while the file is being
    set up) or at a random time after the writer reported its first committed frame.  Every
    time, the file must hold at least the frames the writer had reported, each equal to what
    was written, and the resumed writers must have continued exactly where the file ended.
    """
    path, n_cells = tmp_path / "killed.h5", 150
    rng = random.Random(2024)
    kills = []
    for attempt in range(10):
        resume = path.exists() and attempt % 3 != 0
        cmd = [sys.executable, str(WRITER), str(path), "--cells", str(n_cells)]
        proc = subprocess.Popen(cmd + (["--resume"] if resume else []),
                                stdout=subprocess.PIPE, text=True, env=env_with_repo())
        after_commit = attempt % 2 == 1
        if after_commit:
            assert proc.stdout.readline().startswith("committed")
            time.sleep(rng.uniform(0.0, 0.25))
        else:
            time.sleep(rng.uniform(0.0, 1.0))
        proc.send_signal(signal.SIGKILL)
        out, _ = proc.communicate()
        assert proc.returncode == -signal.SIGKILL
        reported = [int(line.split()[1]) for line in out.splitlines() if line.strip()]
        committed = reported[-1] if reported else (1 if after_commit else 0)
        if not path.exists():                              # killed before its first frame
            assert committed == 0 and not resume
            kills.append((resume, None))
            continue
        kills.append((resume, check_file_against_script(path, committed, n_cells)))
    assert len(kills) == 10
    assert sum(n is not None for _, n in kills) >= 5
    assert any(resume for resume, _ in kills)
    print(f"\nSIGKILL test: {kills} (resumed?, complete frames)")


def test_readable_while_being_written(tmp_path):
    path = tmp_path / "live.h5"
    proc = subprocess.Popen([sys.executable, str(WRITER), str(path), "--sleep", "0.005",
                             "--frames", "150", "--commit-interval", "0.02"],
                            stdout=subprocess.PIPE, text=True, env=env_with_repo())
    try:
        for _ in range(3):
            proc.stdout.readline()
        with open_trajectory(path) as traj:
            first = len(traj)
            assert first >= 3
            for i in range(first):
                assert_frame_equal(traj[i], kw.make_frame(i), f"frame {i}")
            time.sleep(0.05)
            assert len(traj) == first      # a snapshot until refreshed
            seen = [first]
            while proc.poll() is None and len(seen) < 40:
                with open_trajectory(path) as other:   # readers come and go as it writes
                    n = len(other)
                    assert n >= seen[-1]
                    assert_frame_equal(other.last_frame(), kw.make_frame(n - 1))
                    assert len(other.events) == int(other.event_counts[-1])
                now = traj.refresh()
                assert now >= n
                assert_frame_equal(traj[now - 1], kw.make_frame(now - 1))
                seen.append(now)
            assert seen[-1] > first
            assert_events_equal(traj.events, kw.events_until(seen[-1] - 1))
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0
    assert check_file_against_script(path, 150, kw.FakeSim().n_cells) == 150


def test_refuses_to_take_over_a_file_a_live_writer_holds(tmp_path):
    path = tmp_path / "live.h5"
    proc = subprocess.Popen([sys.executable, str(WRITER), str(path), "--sleep", "0.05",
                             "--frames", "200"],
                            stdout=subprocess.PIPE, text=True, env=env_with_repo())
    try:
        proc.stdout.readline()
        for mode in ("a", "w"):
            with pytest.raises(InputError) as err:
                Recorder(path, every=kw.EVERY, mode=mode).start(kw.FakeSim().goto(0))
            assert_one_line_naming(err, path, f"process {proc.pid}")
    finally:
        proc.kill()
        proc.communicate()
    record(path, range(3), mode="w")       # once the writer is gone the file can be replaced
