"""Packed ensembles, host side: pack, unpack, split events, canonical numbering, noise keys.

No engine runs here; topology changes are made with the mesh primitives the T1 pass uses, so
renumbering across copies (swap-removal) is exercised as in a packed simulation.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from t1taichi.config import Protocol
from t1taichi.engine.rng import normal_pair_np
from t1taichi.events import BACKWARD, COLLAPSE, EVENT_DTYPE, FORWARD, EventLog
from t1taichi.mesh import (
    MeshError,
    Tissue,
    central_pair,
    collapse_edge,
    fourfold_arms,
    hex_special_junctions,
    hexagonal_patch,
    pairing_cells,
    split_vertex,
)
from t1taichi.sweep import ensemble as ens
from tests.arch import ARCH


def strip(n: int) -> Tissue:
    """n unit squares in a row (no interior vertex), one pulled on each side."""
    x = np.array([[i, j] for i in range(n + 1) for j in (0, 1)], float)
    cells = [[2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1] for i in range(n)]
    pull = np.zeros(len(x), np.int8)
    pull[:2], pull[-2:] = -1, 1
    return Tissue.from_polygons(x, cells, cell_type=np.arange(n) % 3, vertex_pull=pull)


def frame_of(t: Tissue, rng=None, t_now=3.5) -> dict:
    """A snapshot-format frame of a host tissue (tension made up)."""
    rng = rng or np.random.default_rng(0)
    offsets, verts = t.cell_csr()
    f_ext = np.zeros((t.n_vertices, 2))
    f_ext[:, 0] = 0.1 * t.vertex_pull
    return {"x": t.x.copy(), "f_ext": f_ext, "vertex_pull": t.vertex_pull.copy(),
            "cell_offsets": offsets, "cell_vertices": verts, "cell_type": t.cell_type.copy(),
            "edge_vertices": t.edge_vertices(), "edge_cells": t.edge_cells(), "l0": t.l0.copy(),
            "myosin": t.myosin.reshape(-1, 2).copy(), "tension": t.edge_lengths() * 0.3,
            "ff_vertex": np.zeros(0, np.int32), "ff_cells": np.zeros((0, 2), np.int32),
            "ff_myosin": np.zeros((0, 2)), "ff_l0": np.zeros(0), "t": t_now, "step": 350,
            "phase": 2}


def assert_frames_equal(a: dict, b: dict):
    assert sorted(a) == sorted(b)
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.shape == y.shape and np.array_equal(x, y), k


@pytest.fixture(scope="module")
def copies():
    rng = np.random.default_rng(4)
    ts = [hexagonal_patch(n_columns=7, n_rows=7), strip(3), hexagonal_patch(n_columns=5,
                                                                           n_rows=5)]
    for t in ts:  # distinct l0 and myosin, so that mixing copies would show
        t.l0 = t.l0 * rng.uniform(0.9, 1.1, t.n_edges)
        t.myosin = np.where(t.he_face >= 0, rng.uniform(0.2, 0.8, len(t.myosin)), 0.0)
    return ts


def test_pack_concatenates_and_unpack_gives_each_copy_back(copies):
    packed, cc, off = ens.pack(copies)
    assert off.n_copies == 3
    assert off.cells.tolist() == [0, 46, 49, 72]
    assert packed.n_vertices == sum(t.n_vertices for t in copies)
    assert cc.dtype == np.int32 and np.array_equal(np.bincount(cc), [46, 3, 23])
    ens.check_packed(packed, cc)
    packed.validate()  # one outside loop per copy
    bad = packed.copy()
    bad.myosin[np.flatnonzero(bad.he_face[: 2 * off.edges[2]] < 0)[-1]] = 1.0  # in copy 1
    with pytest.raises(MeshError, match="copy 1: half-edge"):
        ens.check_packed(bad, cc)
    for i, t in enumerate(copies):
        back = ens.unpack_tissue(packed, i, cc)
        for name in ("x", "he_origin", "he_face", "he_next", "cell_he", "cell_type",
                     "vertex_pull", "l0", "myosin"):
            assert np.array_equal(getattr(back, name), getattr(t, name)), (i, name)


def test_unpack_frame_is_the_lone_frame_bit_for_bit(copies):
    packed, cc, _ = ens.pack(copies)
    frame = frame_of(packed)
    frame["cell_copy"] = cc
    for i, t in enumerate(copies):
        assert_frames_equal(ens.unpack_frame(frame, i), frame_of(t))
    del frame["cell_copy"]
    with pytest.raises(ValueError, match="cell_copy"):
        ens.unpack_frame(frame, 0)
    with pytest.raises(ValueError, match="copy 3 has no cells"):
        ens.unpack_frame(frame, 3, cc)


def test_unpack_refuses_a_junction_between_copies(copies):
    packed, cc, off = ens.pack(copies[:2])
    frame = frame_of(packed)
    boundary = np.flatnonzero(frame["edge_cells"][:, 1] < 0)[0]
    frame["edge_cells"][boundary, 1] = off.cells[1]  # now touches a cell of copy 1
    with pytest.raises(ValueError, match="joins cells of copies 0 and 1"):
        ens.unpack_frame(frame, 0, cc)


def _forward_t1(t: Tissue, e: int, a_cells=None):
    """Collapse junction e and split the four-fold vertex forward (a real T1), with the cells
    ``a_cells`` on the side moved to +y (default: whatever side pairing order puts there).

    Returns (the two cells of the new junction, the cells on the +y side), global ids."""
    res = collapse_edge(t, e)
    v = res.vertex
    arms = fourfold_arms(t, v)
    f = [int(c) for c in t.he_face[arms]]
    k = next(k for k in (0, 1) if not set(pairing_cells(t, v, k)[0]) & set(res.cells_lost))
    gain = pairing_cells(t, v, k)[0]
    side_a = {f[k], f[(k + 1) % 4]}
    d = (0.0, 1.0) if a_cells is None or side_a == set(a_cells) else (0.0, -1.0)
    split_vertex(t, v, k, d, 0.022, 0.022, {gain[0]: 0.5, gain[1]: 0.5})
    return set(gain), side_a if d[1] > 0 else set(f) - side_a


def test_canonical_frames_match_a_lone_copy_after_t1s_that_renumber_other_copies():
    proto = hexagonal_patch(n_columns=7, n_rows=7)
    central, _ = hex_special_junctions(proto)
    pair = np.sort(proto.edge_cells()[central])
    lone = [proto.copy() for _ in range(3)]
    packed, cc, off = ens.pack(lone)
    # copy 0's T1 moves copy 2's last junction and vertex into copy 0's freed slots
    for i in (0, 2):
        gain, up = _forward_t1(lone[i], central)
        c0 = int(off.cells[i])
        e = int(np.flatnonzero((np.sort(packed.edge_cells(), axis=1) == pair + c0)
                               .all(axis=1))[0])
        gain_p, up_p = _forward_t1(packed, e, {c + c0 for c in up})
        assert {c - c0 for c in gain_p} == gain and {c - c0 for c in up_p} == up
    ens.check_packed(packed, cc)
    frame = frame_of(packed)
    for i, t in enumerate(lone):
        mine = ens.unpack_frame(frame, i, cc)
        assert_frames_equal(ens.canonical_frame(mine), ens.canonical_frame(frame_of(t)))
    # the renumbering is real: copy 2's raw numbering no longer matches its lone run
    assert not np.array_equal(ens.unpack_frame(frame, 2, cc)["edge_vertices"],
                              frame_of(lone[2])["edge_vertices"])


def test_canonical_frame_ignores_numbering_and_orientation():
    rng = np.random.default_rng(7)
    t = hexagonal_patch(n_columns=7, n_rows=7)
    f = frame_of(t)
    f["ff_vertex"] = np.array([10, 3], np.int32)
    f["ff_cells"] = np.array([[1, 2], [3, 4]], np.int32)
    f["ff_myosin"] = np.array([[0.1, 0.2], [0.3, 0.4]])
    f["ff_l0"] = np.array([0.01, 0.02])
    nv, ne = len(f["x"]), len(f["l0"])
    vp, ep = rng.permutation(nv), rng.permutation(ne)
    inv = np.empty(nv, np.int64)
    inv[vp] = np.arange(nv)
    g = dict(f)
    for k in ("x", "f_ext", "vertex_pull"):
        g[k] = f[k][vp]
    for k in ("edge_vertices", "edge_cells", "l0", "myosin", "tension"):
        g[k] = f[k][ep].copy()
    g["edge_vertices"] = inv[g["edge_vertices"]].astype(np.int32)
    flip = rng.random(ne) < 0.5
    for k in ("edge_vertices", "edge_cells", "myosin"):
        g[k][flip] = g[k][flip][:, ::-1]
    g["cell_vertices"] = inv[f["cell_vertices"]].astype(np.int32)
    g["ff_vertex"] = inv[f["ff_vertex"][::-1]].astype(np.int32)
    for k in ("ff_cells", "ff_myosin", "ff_l0"):
        g[k] = f[k][::-1]
    assert_frames_equal(ens.canonical_frame(g), ens.canonical_frame(f))
    assert not np.array_equal(g["x"], f["x"])


def test_split_events_gives_local_cells_in_log_order(copies):
    packed, cc, off = ens.pack(copies)
    log = EventLog()
    c2 = int(off.cells[2])
    log.append(step=5, t=0.05, kind=COLLAPSE, vertex=200, cells=(c2 + 1, c2 + 2, c2 + 3, -1))
    log.append(step=6, t=0.06, kind=COLLAPSE, vertex=7, cells=(1, 2, 3, 4))
    log.append(step=9, t=0.09, kind=FORWARD, vertex=201, cells=(c2 + 1, c2 + 2, c2 + 4, c2 + 5),
               angle_junction_lost=0.5)
    e2 = ens.split_events(log.array, 2, cc)
    assert e2.dtype == EVENT_DTYPE and e2["step"].tolist() == [5, 9]
    assert e2["cells"].tolist() == [[1, 2, 3, -1], [1, 2, 4, 5]]
    assert e2["vertex"].tolist() == [-1, -1] and e2["angle_junction_lost"][1] == 0.5
    assert ens.split_events(log.array, 1, cc).size == 0
    assert ens.split_events(log.array, 0, cc)["cells"].tolist() == [[1, 2, 3, 4]]


def test_noise_keys_of_each_copy_are_those_of_its_lone_run(copies):
    packed, cc, off = ens.pack(copies)
    seeds = [7, 123456, 2**31 - 1]
    inputs = ens.engine_inputs(cc, seeds)
    assert inputs["copy_off"].tolist() == off.cells[:-1].tolist()
    seed, lo, hi = ens.noise_keys(packed.edge_cells(), inputs)
    for i, t in enumerate(copies):
        sl = slice(off.edges[i], off.edges[i + 1])
        ec = t.edge_cells()
        assert np.all(seed[sl] == seeds[i])
        assert np.array_equal(lo[sl], ec.min(axis=1)) and np.array_equal(hi[sl], ec.max(axis=1))
        got = normal_pair_np(seeds[i], 4321, lo[sl], hi[sl])
        want = normal_pair_np(seeds[i], 4321, ec.min(axis=1), ec.max(axis=1))
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    lone = ens.engine_inputs(np.zeros(5, np.int32), [9])
    assert lone["copy_seed"].tolist() == [9] and lone["copy_off"].tolist() == [0]
    with pytest.raises(ValueError, match="2 seeds for 3 copies"):
        ens.engine_inputs(cc, [1, 2])


def test_pack_scene_and_per_copy_summaries():
    hexa = hexagonal_patch(n_columns=7, n_rows=7)
    scene = SimpleNamespace(name="hex", tissue=hexa, cell_params={"A0": np.full(46, 2.5)})
    e = ens.pack_scene(scene, [3, 4])
    assert e.n_copies == 2 and e.seeds == (3, 4) and e.cell_params["A0"].shape == (92,)
    pair = central_pair(hexa)
    log = EventLog()
    log.append(step=10, t=1.0, kind=COLLAPSE, vertex=1, cells=(pair[0] + 46, pair[1] + 46, 0, 1))
    log.append(step=20, t=12.0, kind=FORWARD, vertex=1,
               cells=(pair[0] + 46, pair[1] + 46, 2 + 46, 3 + 46))
    log.append(step=30, t=13.0, kind=BACKWARD, vertex=2, cells=(5, 6, 7, 8))
    sim = SimpleNamespace(events=log, protocol=Protocol(t_pull=10.0), phase=2, step=40, t=14.0,
                          wall_time=2.0)
    s0, s1 = ens.copy_summaries(sim, e, scene)
    assert (s0["seed"], s0["n_t1"], s0["n_backward"], s0["first_t1_time"]) == (3, 0, 1, None)
    assert (s1["seed"], s1["n_t1"], s1["n_collapse"]) == (4, 1, 1)
    assert s1["first_t1_time"] == 2.0 and s1["first_t1_central"] is True


def test_pack_cell_params_and_layout():
    assert ens.pack_cell_params([None, None], [2, 3]) is None
    p = ens.pack_cell_params([{"beta": [1, 2]}, {"beta": [3, 4, 5]}], [2, 3])
    assert p["beta"].tolist() == [1, 2, 3, 4, 5]
    with pytest.raises(ValueError, match="same per-cell"):
        ens.pack_cell_params([{"beta": [1, 2]}, None], [2, 3])
    shifts = ens.layout_offsets([strip(2), strip(3)], gap=1.0)
    assert shifts.tolist() == [[0.0, 0.0], [3.0, 0.0]]


@pytest.mark.cpu_only
def test_packed_scene_reports_every_copy_as_its_lone_run():
    """With the engine (Simulation(copies=...)): frames, events and summaries per copy equal
    lone runs bit for bit, through T1s."""
    from t1taichi.runs import run_summary
    from t1taichi.scenes import load_scene

    ov = {"mesh.n_columns": 7, "mesh.n_rows": 7, "protocol.t_pull": 0.0,
          "protocol.t_active": 40.0, "model.beta": 0.8, "model.f_pull": 0.05,
          "run.arch": ARCH, "run.max_move": 5.0}

    def scene_for(seed):
        sc = load_scene("hex", overrides=dict(ov, **{"run.seed": seed}))
        e, _ = hex_special_junctions(sc.tissue)
        sc.tissue.l0[e] = 0.0  # a contractile central junction: T1s within 4000 steps
        sc.tissue.myosin[2 * e: 2 * e + 2] = 2.0
        return sc

    seeds = [3, 8]
    lone = []
    for s in seeds:
        sc = scene_for(s)
        sim = sc.simulation()
        sim.run_protocol()
        lone.append((sim.snapshot(), sim.events.array.copy(), run_summary(sim, sc)))
        sim.close()
    scene = scene_for(0)
    e = ens.pack_scene(scene, seeds)
    sim = e.simulation(scene)
    sim.run_protocol()
    frame = sim.snapshot()
    summaries = ens.copy_summaries(sim, e, scene)
    sim.close()
    assert sum(len(ev) for _, ev, _ in lone) == len(sim.events) > 0
    for i, (lf, lev, lsum) in enumerate(lone):
        assert_frames_equal(ens.canonical_frame(e.unpack_frame(frame, i)),
                            ens.canonical_frame(lf))
        mine = e.split_events(sim.events.array, i)
        lev["vertex"] = -1
        assert len(mine) == len(lev)
        for name in EVENT_DTYPE.names:
            assert np.array_equal(mine[name], lev[name], equal_nan=True), name
        assert {k: v for k, v in summaries[i].items() if k != "wall_time_s"} == {
            k: v for k, v in lsum.items() if k != "wall_time_s"}
