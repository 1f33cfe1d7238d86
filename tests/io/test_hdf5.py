"""HDF5 trajectories: exact round trip, events, writer refusals, resume, volume, the format
doc's examples (damaged files and crash safety: test_damaged_files.py)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from t1taichi.errors import InputError
from t1taichi.events import EVENT_DTYPE
from t1taichi.io import Recorder, Trajectory, open_trajectory
from t1taichi.io.schema import SCHEMA_VERSION
from tests.io.hdf5_helpers import (
    REPO,
    assert_events_equal,
    assert_frame_equal,
    assert_one_line_naming,
    check_file_against_script,
    kw,
    record,
)

# ---------------------------------------------------------------------------------------------
# round trip


@pytest.mark.parametrize("compression", ["auto", "gzip", "lzf", None])
def test_round_trip_exact_with_changing_sizes(tmp_path, compression):
    path = tmp_path / "run.h5"
    sim = kw.FakeSim(n_cells=25, copies=True)
    record(path, range(12), sim=sim, compression=compression)
    with h5py.File(path, "r") as f:
        filters = {key: f["data"][key].compression for key in ("x", "edge_cells")}
    assert filters == {"auto": {"x": None, "edge_cells": "gzip"},
                       "gzip": {"x": "gzip", "edge_cells": "gzip"},
                       "lzf": {"x": "lzf", "edge_cells": "lzf"},
                       None: {"x": None, "edge_cells": None}}[compression]
    sizes = {kw.frame_sizes(i, 25) for i in range(12)}
    assert len({s[0] for s in sizes}) > 1 and {s[3] for s in sizes} >= {0, 1, 2}  # V, K vary

    with open_trajectory(path) as traj:
        assert isinstance(traj, Trajectory)
        assert len(traj) == 12
        for i in range(12):
            assert_frame_equal(traj[i], kw.make_frame(i, 25, copies=True), f"frame {i}")
        assert traj[3]["ff_vertex"].shape == (0,) and traj[3]["ff_cells"].shape == (0, 2)
        assert np.array_equal(traj.steps, np.arange(12) * kw.EVERY)
        assert traj.steps.dtype == np.int64 and traj.times.dtype == np.float64
        assert np.array_equal(traj.times, np.arange(12) * kw.EVERY * kw.DT)
        assert_frame_equal(traj.last_frame(), kw.make_frame(11, 25, copies=True))
        assert_frame_equal(traj[-12], kw.make_frame(0, 25, copies=True))
        assert [f["step"] for f in traj] == list(traj.steps)
        assert traj.keys == list(kw.make_frame(0, 25, copies=True))
        with pytest.raises(IndexError):
            traj[12]
        with pytest.raises(TypeError):
            traj["x"]


def test_attributes_and_config(tmp_path):
    path = tmp_path / "run.h5"
    config = kw.default_config()
    record(path, range(3), sim=kw.FakeSim(config=config),
           attrs={"note": "a test", "tags": ["a", "b"], "gain": 2.5})
    traj = open_trajectory(path)        # also usable without `with`
    try:
        assert traj.config == config
        a = traj.attrs
        assert a["schema_version"] == SCHEMA_VERSION == 1
        assert a["format"] == "t1taichi-trajectory"
        import t1taichi
        assert a["t1taichi_version"] == t1taichi.__version__
        assert a["seed"] == 7
        assert json.loads(a["scene"]) == config["scene"]
        assert json.loads(a["config"]) == config
        assert re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00$", a["created"])
        assert a["every"] == kw.EVERY
        assert (a["note"], json.loads(a["tags"]), a["gain"]) == ("a test", ["a", "b"], 2.5)
    finally:
        traj.close()
    traj.close()                        # idempotent
    with pytest.raises(ValueError, match="reserved"):
        Recorder(tmp_path / "x.h5", attrs={"schema_version": 3})


def test_constant_layout_no_four_fold_vertices(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(4), sim=kw.FakeSim(n_cells=40, vary=False))
    with open_trajectory(path) as traj:
        for i in range(4):
            frame = traj[i]
            assert_frame_equal(frame, kw.make_frame(i, 40, vary=False))
            assert len(frame["ff_l0"]) == 0


def test_events_round_trip_with_per_frame_counts(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(10))
    with open_trajectory(path) as traj:
        want_counts = np.cumsum([len(kw.events_before(i)) for i in range(10)])
        assert np.array_equal(traj.event_counts, want_counts)
        assert len(set(np.diff(want_counts))) > 1          # some frames add none, some several
        assert_events_equal(traj.events, kw.events_until(9))
        for i in range(10):
            assert_events_equal(traj.events_until(i), kw.events_until(i))
        assert_events_equal(traj.events_until(-1), kw.events_until(9))


def test_frames_are_read_on_demand(tmp_path):
    """Frame i is read from its own row range; nothing else is loaded."""
    path = tmp_path / "run.h5"
    record(path, range(6))
    with open_trajectory(path) as traj, h5py.File(path, "r") as f:
        arrays = json.loads(f.attrs["layout"])["arrays"]
        for key in traj.keys:
            if key in arrays:
                start, count = f["index"][key][4]
                chunk = f["data"][key].chunks[0]
                assert start % chunk == 0                  # frames never share a chunk
                assert np.array_equal(f["data"][key][start: start + count], traj[4][key])


# ---------------------------------------------------------------------------------------------
# writer refusals


def test_refuses_non_increasing_step_and_changed_layout(tmp_path):
    path = tmp_path / "run.h5"
    sim = kw.FakeSim()
    with Recorder(path, every=kw.EVERY) as rec:
        rec.start(sim.goto(0))
        rec(sim.goto(1))
        with pytest.raises(ValueError, match="step 10 refused"):
            rec(sim)
        frame = sim.snapshot()
        frame["x"] = frame["x"].astype(np.float32)
        sim._frame = {**frame, "step": 20}
        with pytest.raises(ValueError, match="'x'"):
            rec(sim)
        sim._frame = {**kw.make_frame(2), "extra": np.zeros(3)}
        with pytest.raises(ValueError, match="frame keys changed"):
            rec(sim)
        rec(sim.goto(2))
    with open_trajectory(path) as traj:
        assert len(traj) == 3
        assert_frame_equal(traj[2], kw.make_frame(2))


def test_recorder_misuse(tmp_path):
    with pytest.raises(ValueError):
        Recorder(tmp_path / "a.h5", every=0)
    with pytest.raises(ValueError):
        Recorder(tmp_path / "a.h5", mode="r")
    with pytest.raises(ValueError):
        Recorder(tmp_path / "a.h5", compression="zstd")
    rec = Recorder(tmp_path / "a.h5")
    with pytest.raises(RuntimeError, match="start"):
        rec(kw.FakeSim().goto(0))
    rec.start(kw.FakeSim().goto(0))
    with pytest.raises(RuntimeError, match="already"):
        rec.start(kw.FakeSim().goto(0))
    with pytest.raises(InputError, match="another Recorder"):
        Recorder(tmp_path / "a.h5").start(kw.FakeSim().goto(0))
    rec.close()
    with pytest.raises(RuntimeError, match="closed"):
        rec(kw.FakeSim().goto(1))
    with pytest.raises(InputError, match="cannot create"):
        Recorder(tmp_path / "no" / "dir" / "a.h5").start(kw.FakeSim().goto(0))
    assert not list(tmp_path.glob(".*.tmp"))


def test_stale_temporary_files_of_killed_writers_are_removed(tmp_path):
    import socket
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    host = socket.gethostname()
    stale = tmp_path / f".run.h5.{host}.{int(dead.stdout)}.tmp"
    live = tmp_path / f".run.h5.{host}.1.tmp"              # pid 1 is alive
    elsewhere = tmp_path / f".run.h5.other-host.{int(dead.stdout)}.tmp"
    for p in (stale, live, elsewhere):
        p.write_bytes(b"partial")
    record(tmp_path / "run.h5", range(2))
    assert not stale.exists() and live.exists() and elsewhere.exists()


def test_mode_w_replaces_an_existing_file(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(5))
    record(path, range(2))
    with open_trajectory(path) as traj:
        assert len(traj) == 2


# ---------------------------------------------------------------------------------------------
# resume


def read_all(path):
    with open_trajectory(path) as traj:
        return [traj[i] for i in range(len(traj))], traj.events, traj.event_counts


def assert_same_trajectory(a, b):
    frames_a, events_a, counts_a = read_all(a)
    frames_b, events_b, counts_b = read_all(b)
    assert len(frames_a) == len(frames_b)
    for i, (fa, fb) in enumerate(zip(frames_a, frames_b, strict=True)):
        assert_frame_equal(fa, fb, f"frame {i}")
    assert_events_equal(events_a, events_b)
    assert np.array_equal(counts_a, counts_b)


def test_append_continues_like_an_uninterrupted_run(tmp_path):
    whole, parts = tmp_path / "whole.h5", tmp_path / "parts.h5"
    record(whole, range(10))
    record(parts, range(5))
    record(parts, range(4, 10), mode="a")          # resumed sim starts at the last frame
    assert_same_trajectory(whole, parts)
    with open_trajectory(parts) as traj:
        assert list(traj.attrs["resumed_at_steps"]) == [40]


class ScriptedSim(kw.FakeSim):
    """A FakeSim whose frame ``i`` keeps the topology of frame ``topology[i]``: only x, l0,
    myosin and tension change from frame to frame, as between a real run's T1s."""

    def __init__(self, topology):
        super().__init__(vary=False)
        self.t1pass = topology

    def goto(self, index: int) -> ScriptedSim:
        super().goto(index)
        frame = kw.make_frame(self.t1pass[index], vary=False)
        for key in ("x", "l0", "myosin", "tension", "t", "step", "phase"):
            frame[key] = self._frame[key]
        self._frame = frame
        return self


def test_buffered_frames_are_committed_together(tmp_path):
    path, sim = tmp_path / "buffered.h5", kw.FakeSim()
    with Recorder(path, every=kw.EVERY, commit_interval=3600.0) as rec:
        rec.start(sim.goto(0))
        assert (rec.n_frames, rec.n_recorded) == (1, 1)   # the first frame is on file at once
        for i in range(1, 6):
            rec(sim.goto(i))
        assert (rec.n_frames, rec.n_recorded) == (1, 6)
        with open_trajectory(path) as traj:
            assert len(traj) == 1                          # a reader sees committed frames
        rec.flush()
        assert rec.n_frames == 6
        with open_trajectory(path) as traj:
            assert len(traj) == 6
            assert_frame_equal(traj[5], kw.make_frame(5), "frame 5")
        for i in range(6, 9):
            rec(sim.goto(i))
    assert rec.n_frames == 9                               # close() commits the rest
    assert check_file_against_script(path, 9, sim.n_cells) == 9


@pytest.mark.parametrize("interval", [0.0, 3600.0])
def test_unchanged_arrays_share_rows_and_resume(tmp_path, interval):
    topology = [0, 0, 0, 1, 1, 0, 0, 0, 2, 2, 2, 2]
    path = tmp_path / "shared.h5"
    record(path, range(7), sim=ScriptedSim(topology), commit_interval=interval)
    record(path, range(6, 12), mode="a", sim=ScriptedSim(topology), commit_interval=interval)
    with open_trajectory(path) as traj:
        assert len(traj) == 12
        for i in range(12):
            assert_frame_equal(traj[i], ScriptedSim(topology).goto(i).snapshot(), f"frame {i}")
    with h5py.File(path, "r") as f:
        starts = f["index/cell_vertices"][:, 0]
        # the topology is written once per change (and once more after the resume)
        assert len(np.unique(starts)) == 5
        assert np.array_equal(starts[:3], [starts[0]] * 3)
        assert len(np.unique(f["index/x"][:, 0])) == 12    # positions change every frame
        width = f["data/cell_vertices"].chunks[0]
        assert f["data/cell_vertices"].shape[0] <= 5 * width * 2


@pytest.mark.parametrize("read_bytes", [1, 3000, 1 << 30])
def test_iterating_reads_the_frames_that_indexing_does(tmp_path, monkeypatch, read_bytes):
    """Frames read a group at a time (one frame, a few, all twelve) equal frames read one by
    one: shared topology rows, sizes that change between frames."""
    monkeypatch.setattr(Trajectory, "READ_BYTES", read_bytes)
    shared, sizes = tmp_path / "shared.h5", tmp_path / "sizes.h5"
    record(shared, range(12), sim=ScriptedSim([0, 0, 0, 1, 1, 0, 0, 0, 2, 2, 2, 2]))
    record(sizes, range(12), sim=kw.FakeSim(n_cells=25, copies=True))
    for path in (shared, sizes):
        with open_trajectory(path) as traj:
            frames = list(traj)
            assert len(frames) == 12
            for i, frame in enumerate(frames):
                assert list(frame) == list(traj[i])
                assert_frame_equal(frame, traj[i], f"{path.name} frame {i}")
            for start, stop in ((0, 12), (5, 9), (11, 12), (7, 7)):
                part = list(traj.frames(start, stop))
                assert len(part) == stop - start
                for i, frame in enumerate(part, start):
                    assert_frame_equal(frame, traj[i], f"{path.name} frame {i} of a range")
            with pytest.raises(IndexError, match="not within the 12 complete frames"):
                traj.frames(3, 13)


def test_append_to_missing_file_writes_a_new_one(tmp_path):
    path = tmp_path / "new.h5"
    record(path, range(3), mode="a")
    with open_trajectory(path) as traj:
        assert len(traj) == 3


def test_append_truncates_what_a_crash_left_after_the_last_frame(tmp_path):
    whole, parts = tmp_path / "whole.h5", tmp_path / "parts.h5"
    record(whole, range(10))
    record(parts, range(5))
    # What a writer killed inside frame 5 leaves: rows and events past the committed ones.
    with h5py.File(parts, "r+") as f:
        for name in ("x", "edge_cells", "ff_l0"):
            ds = f["data"][name]
            ds.resize(ds.shape[0] + 3 * ds.chunks[0], axis=0)
            ds[-5:] = 7
            f["index"][name].resize(6, axis=0)
            f["index"][name][5] = (ds.shape[0] - 5, 5)
        f["frame"]["step"].resize((6,))
        f["frame"]["step"][5] = 999
        f["events"].resize((f["events"].shape[0] + 4,))
        f["events"][-4:] = np.zeros(4, EVENT_DTYPE)
        assert f["n_frames"][0] == 5
    with open_trajectory(parts) as traj:
        assert len(traj) == 5 and len(traj.events) == len(kw.events_until(4))
    record(parts, range(4, 10), mode="a")
    assert_same_trajectory(whole, parts)


def test_append_refuses_a_changed_config(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(3))
    config = kw.default_config()
    config["model"]["beta"] = 0.9
    with pytest.raises(InputError) as err:
        record(path, range(2, 4), mode="a", sim=kw.FakeSim(config=config))
    assert_one_line_naming(err, path, "model.beta", "0.8", "0.9")
    config = kw.default_config()
    del config["run"]["integrator"]
    with pytest.raises(InputError) as err:
        record(path, range(2, 4), mode="a", sim=kw.FakeSim(config=config))
    assert_one_line_naming(err, path, "run.integrator", "<absent>")
    with open_trajectory(path) as traj:                    # the file is untouched
        assert len(traj) == 3


def test_append_refuses_changed_layout_lagging_sim_and_foreign_log(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(5))
    with pytest.raises(InputError) as err:
        record(path, range(4, 6), mode="a", sim=kw.FakeSim(copies=True))
    assert_one_line_naming(err, path, "cell_copy")
    with pytest.raises(InputError) as err:
        record(path, range(2, 6), mode="a")
    assert_one_line_naming(err, path, "step 20", "step 40")
    sim = kw.FakeSim().goto(4)
    sim.events = type(sim.events)()                        # a log that lost the old events
    with pytest.raises(InputError) as err:
        record(path, [4, 5], mode="a", sim=sim)
    assert_one_line_naming(err, path, "event log")


def test_append_refuses_another_schema_version(tmp_path):
    path = tmp_path / "run.h5"
    record(path, range(2))
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = 2
    with pytest.raises(InputError) as err:
        record(path, range(1, 3), mode="a")
    assert_one_line_naming(err, path, "schema version 2")


# ---------------------------------------------------------------------------------------------
# volume (SPEC §5: 10^4-3x10^4 raw T1 records per run)


def test_volume_600_cells_200_frames_30000_events(tmp_path):
    path = tmp_path / "volume.h5"
    per_frame = 151                                       # 30 050 events in all
    frames = [kw.make_frame(i, 600, vary=False) for i in range(3)]
    v, e, c, _ = kw.frame_sizes(0, 600, vary=False)
    assert (v, e, c) == (1200, 1800, 600)
    sim = kw.FakeSim(n_cells=600, vary=False, events_per_frame=per_frame)
    t0 = time.perf_counter()
    with Recorder(path, every=kw.EVERY) as rec:
        rec.start(sim.goto(0))
        for i in range(1, 200):
            rec(sim.goto(i))
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    with open_trajectory(path) as traj:
        t_open = time.perf_counter() - t0
        t0 = time.perf_counter()
        read = [traj[i] for i in range(len(traj))]
        t_frames = time.perf_counter() - t0
        t0 = time.perf_counter()
        events = traj.events
        t_events = time.perf_counter() - t0
        t0 = time.perf_counter()
        traj[137]
        t_one = time.perf_counter() - t0
    assert len(read) == 200 and len(events) == 1 + 199 * per_frame >= 30_000
    for i in (0, 1, 2):
        assert_frame_equal(read[i], frames[i])
    assert_events_equal(events, kw.events_until(199, per_frame))
    raw = sum(np.asarray(v).nbytes for v in frames[0].values()) * 200 + events.nbytes
    size = path.stat().st_size
    t0 = time.perf_counter()
    record(path, [199, 200], mode="a",
           sim=kw.FakeSim(600, vary=False, events_per_frame=per_frame))
    t_resume = time.perf_counter() - t0
    print(f"\nvolume: 200 frames (V={v}, E={e}, C={c}) + {len(events)} events: "
          f"write {t_write:.2f} s ({1e3 * t_write / 200:.1f} ms/frame), open {t_open:.3f} s, "
          f"read all frames {t_frames:.2f} s, one frame {1e3 * t_one:.1f} ms, "
          f"events {1e3 * t_events:.1f} ms, resume (copy) {t_resume:.2f} s; "
          f"file {size / 2**20:.1f} MiB for {raw / 2**20:.1f} MiB of raw data")


# ---------------------------------------------------------------------------------------------
# docs/FORMAT.md examples run


def test_format_doc_examples_run(tmp_path, monkeypatch):
    doc = REPO / "docs" / "FORMAT.md"
    blocks = re.findall(r"```python\n(.*?)```", doc.read_text(), flags=re.S)
    assert blocks, "docs/FORMAT.md has no python examples"
    monkeypatch.chdir(tmp_path)
    record(tmp_path / "run.h5", range(6))
    shutil.copy(tmp_path / "run.h5", tmp_path / "run-copy.h5")
    for block in blocks:
        exec(compile(block, str(doc), "exec"), {"__name__": "format_doc"})
