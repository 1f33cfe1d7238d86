"""Fake frames and a fake simulation for the HDF5 tests; run as a script, a writer to kill.

Frame ``i`` and the events logged before it are pure functions of ``i`` (and of the patch
size), so a test can check any frame it reads back without having seen it written.

As a script::

    python kill_writer.py PATH [--cells N] [--resume] [--sleep S] [--frames M]
                          [--commit-interval S]

writes frames 0, 1, 2, ... of ``make_frame`` to PATH in a loop (``--resume``: continues the
trajectory already at PATH from its last frame, mode "a"), printing ``committed <n>`` each time
the recorder's count of committed frames grows, until it is killed or has written ``--frames``
frames.  ``--commit-interval``: the recorder's (default: the recorder's default).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from t1taichi.events import EVENT_DTYPE, EventLog

EVERY = 10
DT = 0.01


def frame_sizes(index: int, n_cells: int, vary: bool = True) -> tuple[int, int, int, int]:
    """(V, E, C, K) of frame ``index``: counts change from frame to frame when ``vary``."""
    c = n_cells + (index % 3 if vary else 0)
    v = 2 * c + (index % 5 if vary else 0)
    e = 3 * c + (index % 4 if vary else 0)
    k = index % 3 if vary else 0
    return v, e, c, k


def make_frame(index: int, n_cells: int = 30, vary: bool = True, copies: bool = False) -> dict:
    """Snapshot dict of frame ``index`` (random arrays of the simulation's shapes and dtypes)."""
    rng = np.random.default_rng([1234, index, n_cells])
    v, e, c, k = frame_sizes(index, n_cells, vary)
    sides = rng.integers(4, 9, c)
    offsets = np.concatenate([[0], np.cumsum(sides)]).astype(np.int64)
    f_ext = np.zeros((v, 2))
    pull = rng.integers(-1, 2, v).astype(np.int8)
    f_ext[:, 0] = 0.15 * pull
    step = index * EVERY
    frame = {
        "x": rng.normal(scale=10.0, size=(v, 2)),
        "f_ext": f_ext,
        "vertex_pull": pull,
        "cell_offsets": offsets,
        "cell_vertices": rng.integers(0, v, offsets[-1]).astype(np.int32),
        "cell_type": rng.integers(0, 3, c).astype(np.int8),
        "edge_vertices": rng.integers(0, v, (e, 2)).astype(np.int32),
        "edge_cells": rng.integers(-1, c, (e, 2)).astype(np.int32),
        "l0": rng.random(e),
        "myosin": rng.random((e, 2)),
        "tension": rng.normal(size=e),
        "ff_vertex": rng.integers(0, v, k).astype(np.int32),
        "ff_cells": rng.integers(0, c, (k, 2)).astype(np.int32),
        "ff_myosin": rng.random((k, 2)),
        "ff_l0": rng.random(k),
        "t": step * DT,
        "step": step,
        "phase": 1 if index < 5 else 2,
    }
    if copies:
        frame["cell_copy"] = (np.arange(c) % 2).astype(np.int32)
    return frame


def events_before(index: int, per_frame: int | None = None) -> np.ndarray:
    """Events logged after frame ``index - 1`` and up to frame ``index`` (EVENT_DTYPE)."""
    n = (index * 7) % 5 if per_frame is None else per_frame
    if index == 0:
        n = min(n, 1)
    rng = np.random.default_rng([99, index])
    out = np.zeros(n, EVENT_DTYPE)
    out["step"] = index * EVERY - np.arange(n)[::-1] % EVERY
    out["t"] = out["step"] * DT
    out["kind"] = rng.integers(0, 3, n)
    out["vertex"] = rng.integers(0, 100, n)
    out["cells"] = rng.integers(0, 60, (n, 4))
    out["angle_junction_lost"] = rng.uniform(0, np.pi, n)
    out["angle_junction_new"] = np.where(out["kind"] == 0, np.nan, rng.uniform(0, np.pi, n))
    out["angle_link_lost"] = rng.uniform(0, np.pi, n)
    out["angle_link_new"] = np.where(out["kind"] == 2, np.nan, rng.uniform(0, np.pi, n))
    return out


def events_until(index: int, per_frame: int | None = None) -> np.ndarray:
    """All events up to and including frame ``index``."""
    return np.concatenate([events_before(j, per_frame) for j in range(index + 1)])


class FakeSim:
    """What a :class:`~t1taichi.io.Recorder` needs of a simulation, with scripted frames."""

    def __init__(self, n_cells: int = 30, vary: bool = True, copies: bool = False,
                 config: dict | None = None, events_per_frame: int | None = None):
        self.n_cells, self.vary, self.copies = n_cells, vary, copies
        self.events_per_frame = events_per_frame
        self.events = EventLog()
        self.index = -1
        self._config = config if config is not None else default_config()

    def goto(self, index: int) -> FakeSim:
        """Jump to frame ``index`` (logging its events); a fresh sim may start anywhere."""
        if self.index < 0 and index > 0:
            self.events = EventLog(events_until(index - 1, self.events_per_frame))
            self.index = index - 1
        for j in range(self.index + 1, index + 1):
            for rec in events_before(j, self.events_per_frame):
                self.events.append(**{name: rec[name] for name in EVENT_DTYPE.names})
        self.index = index
        self._frame = make_frame(index, self.n_cells, self.vary, self.copies)
        return self

    @property
    def step(self) -> int:
        return self._frame["step"]

    @property
    def t(self) -> float:
        return self._frame["t"]

    def snapshot(self) -> dict:
        return dict(self._frame)

    def config_dict(self) -> dict:
        return self._config


def default_config() -> dict:
    return {
        "model": {"beta": 0.8, "f_pull": 0.15, "tau_m": 100.0, "type_overrides": {}},
        "protocol": {"t_pull": 1000.0, "t_active": None, "dt": DT},
        "run": {"arch": os.environ.get("T1TAICHI_TEST_ARCH", "cpu"), "seed": 7,
                "integrator": "euler"},
        "seed": 7,
        "scene": {"name": "fake", "n_cells": 30},
    }


def main(argv=None) -> int:
    from t1taichi.io import Recorder, open_trajectory

    parser = argparse.ArgumentParser()
    parser.add_argument("path", type=Path)
    parser.add_argument("--cells", type=int, default=30)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--sleep", type=float, default=0.0)
    parser.add_argument("--frames", type=int, default=10**9)
    parser.add_argument("--commit-interval", type=float)
    args = parser.parse_args(argv)
    sim = FakeSim(args.cells)
    start = 0
    if args.resume and args.path.exists():
        with open_trajectory(args.path) as traj:
            start = int(traj.steps[-1]) // EVERY
    sim.goto(start)
    interval = {} if args.commit_interval is None else {"commit_interval": args.commit_interval}
    with Recorder(args.path, every=EVERY, mode="a" if args.resume else "w", **interval) as rec:
        rec.start(sim)
        print(f"committed {rec.n_frames}", flush=True)
        reported = rec.n_frames
        for index in range(start + 1, start + args.frames):
            rec(sim.goto(index))
            if rec.n_frames > reported:
                reported = rec.n_frames
                print(f"committed {reported}", flush=True)
            if args.sleep:
                time.sleep(args.sleep)
    return 0


if __name__ == "__main__":
    sys.exit(main())
