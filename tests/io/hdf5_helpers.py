"""What the HDF5 tests share: frame and event comparisons, a recording of fake frames,
one-line error checks, and the writer script ``kill_writer.py`` loaded as a module."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

from t1taichi.events import EVENT_DTYPE
from t1taichi.io import Recorder, open_trajectory

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
WRITER = HERE / "kill_writer.py"

_spec = importlib.util.spec_from_file_location("t1taichi_tests_kill_writer", WRITER)
kw = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(kw)



def assert_frame_equal(got: dict, want: dict, where: str = "") -> None:
    assert list(got) == list(want), where
    for key, value in want.items():
        value, read = np.asarray(value), np.asarray(got[key])
        assert read.dtype == value.dtype, f"{where} {key}: {read.dtype} != {value.dtype}"
        assert read.shape == value.shape, f"{where} {key}: {read.shape} != {value.shape}"
        assert np.array_equal(read, value), f"{where} {key} differs"


def assert_events_equal(got: np.ndarray, want: np.ndarray) -> None:
    assert got.dtype == EVENT_DTYPE
    assert len(got) == len(want)
    for name in EVENT_DTYPE.names:
        assert np.array_equal(got[name], want[name], equal_nan=got[name].dtype.kind == "f"), name


def record(path, indices, mode="w", sim=None, **kwargs) -> Recorder:
    """Record frames ``indices`` of a FakeSim (the first through ``start``)."""
    sim = sim or kw.FakeSim()
    indices = list(indices)
    with Recorder(path, every=kw.EVERY, mode=mode, **kwargs) as rec:
        rec.start(sim.goto(indices[0]))
        for i in indices[1:]:
            rec(sim.goto(i))
    return rec


def env_with_repo() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def assert_one_line_naming(err: pytest.ExceptionInfo, path: Path, *words: str) -> None:
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(str(path)), message
    for word in words:
        assert word in message, message


def check_file_against_script(path: Path, at_least: int, n_cells: int) -> int:
    """Check that every frame and event of ``path`` is the writer script's; return the number
    of frames (at least ``at_least``, and at least one)."""
    with open_trajectory(path) as traj:
        n = len(traj)
        assert n >= max(1, at_least), (n, at_least)
        assert np.array_equal(traj.steps, np.arange(n) * kw.EVERY)
        for i in range(n):
            assert_frame_equal(traj[i], kw.make_frame(i, n_cells), f"frame {i}")
        assert_events_equal(traj.events, kw.events_until(n - 1))
        assert np.array_equal(traj.event_counts,
                              np.cumsum([len(kw.events_before(i)) for i in range(n)]))
    return n
