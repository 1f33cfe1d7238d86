"""Copies packed in one mesh evolve exactly as they do alone (SPEC §4 ensembles)."""

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.mesh import Tissue, hex_special_junctions, hexagonal_patch
from t1taichi.sweep.ensemble import unpack_frame
from tests.arch import ARCH


def _pack(tissues, shift=0.0):
    """Cells, vertices and junctions in copy order. The copies share no element, so they may
    overlap in space; shift = 0 keeps every coordinate (and so every rounding) as alone."""
    parts = {k: [] for k in ("x", "org", "face", "next", "che", "ct", "pull", "l0", "m")}
    nv = nh = nc = 0
    copy = []
    for i, t in enumerate(tissues):
        parts["x"].append(t.x + [i * shift, 0.0])
        parts["org"].append(t.he_origin + nv)
        parts["face"].append(np.where(t.he_face >= 0, t.he_face + nc, -1))
        parts["next"].append(t.he_next + nh)
        parts["che"].append(t.cell_he + nh)
        parts["ct"].append(t.cell_type)
        parts["pull"].append(t.vertex_pull)
        parts["l0"].append(t.l0)
        parts["m"].append(t.myosin)
        copy.append(np.full(t.n_cells, i))
        nv, nh, nc = nv + t.n_vertices, nh + len(t.he_origin), nc + t.n_cells
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    packed = Tissue(cat["x"], cat["org"], cat["face"], cat["next"], cat["che"], cat["ct"],
                    cat["pull"], cat["l0"], cat["m"])
    return packed, np.concatenate(copy)


@pytest.mark.cpu_only
def test_packed_copies_equal_lone_runs_through_t1s():
    base = hexagonal_patch(7, 7)
    e, shoulders = hex_special_junctions(base)
    base.l0[e] = 0.0  # a contractile central junction: T1s happen within the run
    base.myosin[2 * e: 2 * e + 2] = 2.0
    seeds = [3, 8]
    params = ModelParams(beta=0.8, f_pull=0.05)
    pr = Protocol(t_pull=0.0)
    lone = []
    for s in seeds:
        sim = Simulation(base, params, pr, RunOptions(arch=ARCH, seed=s, max_move=5.0))
        sim.set_phase(2)
        sim.run(steps=4000)
        lone.append(sim)
    packed, cell_copy = _pack([base, base])
    ens = Simulation(packed, params, pr, RunOptions(arch=ARCH, max_move=5.0),
                     copies=(cell_copy, np.array(seeds)))
    ens.set_phase(2)
    ens.run(steps=4000)
    assert any(len(s.events) > 0 for s in lone)
    ens.sync_host()
    t = ens.tissue
    off, cv = t.cell_csr()
    ev = ens.events.array
    for i, sim in enumerate(lone):
        sim.sync_host()
        cells = np.flatnonzero(cell_copy == i)
        # cells are never renumbered: each cell's corners (from its first half-edge on) agree
        # bit for bit
        lo, lcv = sim.tissue.cell_csr()
        mine_x = t.x[cv[off[cells[0]]:off[cells[-1] + 1]]]
        assert np.array_equal(mine_x, sim.tissue.x[lcv])
        mine = ev[np.isin(ev["cells"][:, 0], cells)]
        ref = sim.events.array
        assert np.array_equal(mine["step"], ref["step"])
        assert np.array_equal(mine["kind"], ref["kind"])
        assert np.array_equal(mine["cells"] - cells[0], ref["cells"])
    assert len(ev) == sum(len(s.events) for s in lone) > 0
    # a packed snapshot says which copy each cell belongs to, so it unpacks by itself
    frame = ens.snapshot()
    assert np.array_equal(frame["cell_copy"], cell_copy)
    assert "cell_copy" not in lone[0].snapshot()
    one = unpack_frame(frame, 1)
    assert np.array_equal(one["cell_type"], lone[1].snapshot()["cell_type"])
