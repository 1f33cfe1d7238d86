"""T1 transitions: collapse, forward and backward splits, myosin bookkeeping, guards."""

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.config import CellType
from t1taichi.events import BACKWARD, COLLAPSE, FORWARD
from t1taichi.mesh import central_pair, hex_special_junctions, hexagonal_patch
from tests.arch import ARCH

FROZEN = dict(tau_m=1e12, tau_v=1e12, noise=0.0, f_pull=0.0)  # myosin and l0 stay put


def _shorten(tissue, e, length=0.01):
    """Move the ends of junction e together about its midpoint."""
    a, b = tissue.he_origin[2 * e], tissue.he_origin[2 * e + 1]
    mid = 0.5 * (tissue.x[a] + tissue.x[b])
    d = tissue.x[b] - tissue.x[a]
    d /= np.linalg.norm(d)
    tissue.x[a] = mid - 0.5 * length * d
    tissue.x[b] = mid + 0.5 * length * d


def _slack_ends(t):
    """Forces that favour the perpendicular pairing: the inclusion's end cells prefer a
    slightly longer perimeter (no perimeter tension resists a junction growing between them)
    and the shoulder junctions (the arms of the future four-fold vertex) are stretched
    springs (l0 = 0.5), which pull the vertex apart vertically."""
    P0 = np.full(t.n_cells, 6.0)
    ends = [c for c in np.flatnonzero(t.cell_type == CellType.ACTIVE)
                if c not in central_pair(t)]
    P0[ends] = 6.5
    _, shoulders = hex_special_junctions(t)
    t.l0[list(shoulders)] = 0.5
    return {"P0": P0}


def _mact(tissue):
    f = tissue.he_face
    return np.bincount(f[f >= 0], tissue.myosin[f >= 0], minlength=tissue.n_cells)


def _setup(phase=1, central_myosin=None, central_l0=None, cell_params=None, beta=0.8,
           end_myosin=None, shorten=True, engine="auto", noise=0.0):
    t = hexagonal_patch(7, 7)
    e, _ = hex_special_junctions(t)
    if shorten:
        _shorten(t, e)
    if central_myosin is not None:
        t.myosin[2 * e: 2 * e + 2] = central_myosin
    if central_l0 is not None:
        t.l0[e] = central_l0
    if end_myosin is not None:  # the end cells' sides of the junctions at the collapse point
        ends = set(t.he_face[[2 * e, 2 * e + 1]] ^ 0)
        a, b = t.he_origin[2 * e], t.he_origin[2 * e + 1]
        dest = t.he_dest()
        for h in range(len(t.he_origin)):
            f = t.he_face[h]
            if f >= 0 and f not in ends and (t.he_origin[h] in (a, b) or dest[h] in (a, b)):
                t.myosin[h] = end_myosin
    cp = {"beta": np.full(t.n_cells, beta)} if phase == 2 else None
    if cell_params:
        cp = {**(cp or {}), **cell_params(t)}
    sim = Simulation(t, ModelParams(beta=beta, **{**FROZEN, "noise": noise}), Protocol(),
                     RunOptions(arch=ARCH, validate_topology=True, max_move=5.0,
                                engine=engine, seed=3),
                     cell_params=cp)
    if phase == 2:
        sim.set_phase(2)
    return sim, e


def test_short_junction_collapses_into_fourfold_vertex():
    sim, e = _setup()
    pair = set(central_pair(sim.tissue))
    euler = sim.tissue.euler_characteristic()
    sim.run(steps=1)
    ev = sim.events.array
    assert len(ev) >= 1 and ev["kind"][0] == COLLAPSE and ev["step"][0] == 0
    assert set(ev["cells"][0][:2]) == pair
    assert np.count_nonzero(sim.tissue.vertex_degree() == 4) == 1
    assert sim.tissue.euler_characteristic() == euler
    sim.tissue.validate()


def test_backward_split_restores_stored_myosin_and_l0():
    """Phase 1, the collapsed junction's own l0 = 1 pushes it back open: backward split."""
    sim, e = _setup(central_myosin=[0.7, 0.9], central_l0=1.0)
    pair = central_pair(sim.tissue)
    before = {c: m for c, m in zip(sim.tissue.he_face[[2 * e, 2 * e + 1]],
                                   sim.tissue.myosin[[2 * e, 2 * e + 1]], strict=True)}
    sim.run(steps=2)
    kinds = list(sim.events.array["kind"])
    assert kinds[:2] == [COLLAPSE, BACKWARD]
    frame = sim.snapshot()
    ec = frame["edge_cells"]
    back = [j for j in range(len(ec)) if set(ec[j]) == set(pair)]
    assert len(back) == 1
    j = back[0]
    assert frame["l0"][j] == 1.0
    for side in range(2):
        # restored exactly; one step of myosin kinetics follows with tau_m = 1e12, where the
        # compressed junction's F(T) ~ 5e3 moves m by ~1e-10: 1e-8 bounds it
        assert frame["myosin"][j, side] == pytest.approx(before[ec[j, side]], abs=1e-8)
    assert np.all(sim.tissue.vertex_degree() <= 3)


@pytest.mark.parametrize("end_myosin", [None, 0.1])
def test_forward_split_is_a_t1_and_conserves_myosin(end_myosin):
    """Phase 2: the central junction, with high (frozen) myosin and l0 = 0, contracts, collapses
    and splits forward — its stored myosin makes the backward split's virtual junction
    contractile (t > 0) while the forward one grows: a real T1."""
    sim, e = _setup(phase=2, central_myosin=[3.0, 3.0], central_l0=0.0,
                    end_myosin=end_myosin, shorten=False, cell_params=_slack_ends)
    t0 = sim.tissue.copy()
    pair = set(central_pair(t0))
    ns0, mact0 = t0.cell_nsides(), _mact(t0)
    for _ in range(100):
        sim.run(steps=50)
        if np.any(sim.events.array["kind"] == FORWARD):
            break
    ev = sim.events.array
    assert list(ev["kind"][:2]) == [COLLAPSE, FORWARD]
    fwd = ev[1]
    assert set(fwd["cells"][:2]) == pair
    gained = [int(c) for c in fwd["cells"][2:]]
    # the lost junction lay along x, the new one (nearly) along y
    assert min(fwd["angle_junction_lost"], np.pi - fwd["angle_junction_lost"]) < 0.2
    assert abs(fwd["angle_junction_new"] - np.pi / 2) < 0.3
    t = sim.tissue
    t.validate()
    assert t.euler_characteristic() == t0.euler_characteristic()
    ns = t.cell_nsides()
    for c in pair:
        assert ns[c] == ns0[c] - 1
    for c in gained:
        assert ns[c] == ns0[c] + 1
    assert np.array_equal(np.delete(ns, list(pair) + gained),
                          np.delete(ns0, list(pair) + gained))
    sim.sync_host()
    mact = _mact(t)
    assert np.all(t.myosin >= 0)
    ec = t.edge_cells()
    new = [j for j in range(t.n_edges) if set(ec[j]) == set(gained)]
    assert len(new) == 1
    # per-cell totals: conserved, except that a gaining cell whose neighbours held less than
    # m0/2 keeps the shortfall (2 junctions × (0.25 − 0.1) = 0.3). Frozen kinetics
    # (tau_m = 1e12) move each m by < 1e-9 over the run.
    expect = mact0.copy()
    if end_myosin is not None:
        for c in gained:
            expect[c] += 2 * (sim.params.m0 / 2 - end_myosin)
    assert np.allclose(mact, expect, atol=1e-7)


def test_new_junction_gets_split_length_and_m0():
    sim, e = _setup(phase=2, central_myosin=[3.0, 3.0], central_l0=0.0, shorten=False,
                    cell_params=_slack_ends)
    for _ in range(100):
        sim.run(steps=50)
        if np.any(sim.events.array["kind"] == FORWARD):
            break
    fwd = sim.events.array[sim.events.array["kind"] == FORWARD][0]
    gained = set(int(c) for c in fwd["cells"][2:])
    # look right after the split: rerun to that step
    sim2, _ = _setup(phase=2, central_myosin=[3.0, 3.0], central_l0=0.0, shorten=False,
                     cell_params=_slack_ends)
    sim2.run(steps=int(fwd["step"]) + 1)
    f = sim2.snapshot()
    j = [k for k in range(len(f["edge_cells"])) if set(f["edge_cells"][k]) == gained][0]
    assert f["l0"][j] == pytest.approx(1.1 * sim.params.l_T1, rel=1e-9)
    assert np.allclose(f["myosin"][j], sim.params.m0, atol=1e-9)


def test_balanced_fourfold_vertex_stays():
    """Arms without tension (their springs cancel the end cells' perimeter tension) and a
    positive tension of either virtual junction: g <= 0 for both pairings."""
    def params(t):
        e, _ = hex_special_junctions(t)
        P0 = t.cell_perimeters()
        ends = [c for c in np.flatnonzero(t.cell_type == CellType.ACTIVE)
                if c not in central_pair(t)]
        P0[ends] -= 1.0  # perimeter tension Γ(P − P0) = 0.5 in the end cells
        ec = t.edge_cells()
        for j in range(t.n_edges):
            if j != e and set(ec[j]) & set(ends):
                t.l0[j] = t.edge_lengths()[j] + 0.5 / (2 * 0.5)  # k_e (l − l0) = −0.5
        return {"P0": P0}

    sim, e = _setup(phase=2, central_myosin=[3.0, 3.0], central_l0=0.01, cell_params=params)
    sim.run(steps=5)
    kinds = list(sim.events.array["kind"])
    assert kinds == [COLLAPSE]
    sim.device.settle()  # the device's collapse, performed on the host mirror
    assert len(sim.t1pass.records) == 1


@pytest.mark.parametrize("ends", [(3, 3), (2, 3)])
def test_short_boundary_junction_collapses(ends):
    """On the boundary (t1taichi.mesh.rules): between three-fold ends into a four-fold vertex
    on the boundary, which the four-fold test then handles; with a two-fold corner end into a
    plain three-fold vertex (no four-fold record).  The run goes on with a valid mesh."""
    t = hexagonal_patch(7, 7)
    ev, deg = t.edge_vertices(), t.vertex_degree()
    e = [j for j in np.flatnonzero(t.edge_boundary())
         if sorted(deg[ev[j]].tolist()) == list(ends)][0]
    _shorten(t, int(e))
    sim = Simulation(t, ModelParams(**FROZEN),
                     options=RunOptions(arch=ARCH, max_move=5.0, validate_topology=True))
    sim.run(steps=1)
    ev = sim.events.array
    assert list(ev["kind"]) == [COLLAPSE] and -1 in ev["cells"][0][:2]
    assert len(sim.t1pass.records) == (1 if ends == (3, 3) else 0)
    sim.run(steps=200)
    sim.tissue.validate()


def test_short_junction_at_a_fourfold_vertex_resolves_it():
    """A junction shorter than l_T1 ending at a stable four-fold vertex (t1taichi.mesh.rules
    RESOLVE): the vertex splits although neither pairing grows, and the short junction then
    collapses in a later step; no vertex ever has degree > 4 and the run does not stop."""
    def params(t):
        e, _ = hex_special_junctions(t)
        P0 = t.cell_perimeters()
        ends = [c for c in np.flatnonzero(t.cell_type == CellType.ACTIVE)
                if c not in central_pair(t)]
        P0[ends] -= 1.0
        ec = t.edge_cells()
        for j in range(t.n_edges):
            if j != e and set(ec[j]) & set(ends):
                t.l0[j] = t.edge_lengths()[j] + 0.5 / (2 * 0.5)
        return {"P0": P0}

    sim, e = _setup(phase=2, central_myosin=[3.0, 3.0], central_l0=0.01, cell_params=params)
    sim.run(steps=5)
    assert list(sim.events.array["kind"]) == [COLLAPSE]  # stable, as in the test above
    t = sim.tissue  # the device's collapse, performed on the host mirror
    v = sim.t1pass.records[0].vertex
    sim.sync_host()
    arm = int(t.vertex_outgoing_rows([v])[0][0])
    far = int(t.he_origin[arm ^ 1])
    u = (t.x[far] - t.x[v]) / np.linalg.norm(t.x[far] - t.x[v])
    t.x[far] = t.x[v] + 0.5 * sim.params.l_T1 * u
    sim.state.x.from_numpy(np.pad(t.x, ((0, sim.state.vcap - t.n_vertices), (0, 0))))
    sim.run(steps=1)
    kinds = list(sim.events.array["kind"][1:])
    assert kinds[0] in (FORWARD, BACKWARD)  # the forced split
    sim.run(steps=100)
    assert sim.tissue.vertex_degree().max() <= 4
    assert COLLAPSE in list(sim.events.array["kind"][2:])  # the short junction, afterwards


def test_junction_about_to_cross_collapses_whatever_its_length():
    """A junction longer than l_T1 whose ends would cross within the step (strong frozen
    myosin: it closes by more than its length) collapses in that step instead of stopping
    the run on the crossing guard (t1taichi.engine.physics.crossing_guard)."""
    sim, e = _setup(phase=2, central_myosin=[7.0, 7.0], central_l0=0.0, shorten=False)
    t = sim.tissue
    _shorten(t, e, length=1.5 * sim.params.l_T1)
    sim.state.x.from_numpy(np.pad(t.x, ((0, sim.state.vcap - t.n_vertices), (0, 0))))
    f = sim.forces()
    a, b = t.he_origin[2 * e], t.he_origin[2 * e + 1]
    closing = -(sim.dt * (f[b] - f[a])) @ (t.x[b] - t.x[a]) / np.linalg.norm(t.x[b] - t.x[a])
    assert closing > 1.5 * sim.params.l_T1  # the move would carry it through zero
    pair = set(central_pair(t))
    sim.run(steps=1)
    ev = sim.events.array
    assert len(ev) == 1 and ev["kind"][0] == COLLAPSE and ev["step"][0] == 0
    assert set(ev["cells"][0][:2]) == pair


def test_one_change_per_vertex_per_step():
    """Two short junctions sharing a vertex: only one collapses (the other would make a
    five-fold vertex)."""
    t = hexagonal_patch(7, 7)
    e, shoulders = hex_special_junctions(t)
    a = t.he_origin[2 * e]
    other = [j for j in range(t.n_edges) if j != e and a in t.edge_vertices()[j]
             and not t.edge_boundary()[j]][0]
    _shorten(t, e)
    b_other = [v for v in t.edge_vertices()[other] if v != a][0]
    t.x[b_other] = t.x[a] + 0.01 * (t.x[b_other] - t.x[a]) / np.linalg.norm(
        t.x[b_other] - t.x[a])
    sim = Simulation(t, ModelParams(**FROZEN),
                     options=RunOptions(arch=ARCH, validate_topology=True, max_move=5.0))
    sim.run(steps=1)
    ev = sim.events.array
    assert np.count_nonzero(ev["kind"] == COLLAPSE) == 1
    assert sim.tissue.vertex_degree().max() == 4


def test_topology_off_means_no_t1():
    t = hexagonal_patch(7, 7)
    e, _ = hex_special_junctions(t)
    _shorten(t, e)
    sim = Simulation(t, ModelParams(**FROZEN), options=RunOptions(arch=ARCH, topology=False,
                                                                  max_move=5.0))
    sim.run(steps=5)
    assert len(sim.events) == 0


@pytest.mark.slow
def test_engines_agree_through_t1s():
    """Serial and parallel engines give the same bits and events through collapses and
    splits (the parallel engine's flags are read between loops, not raced within one)."""
    out = []
    for engine in ("serial", "parallel"):
        sim, _ = _setup(phase=2, central_myosin=[3.0, 3.0], central_l0=0.0, shorten=False,
                        cell_params=_slack_ends, engine=engine, noise=1.0)
        sim.run(steps=3000)
        out.append((sim.snapshot(), sim.events.array.copy()))
    (fa, ea), (fb, eb) = out
    assert len(ea) >= 2 and np.any(ea["kind"] == FORWARD)
    assert ea.tobytes() == eb.tobytes()  # bitwise (NaN angles included)
    for key in ("x", "l0", "myosin", "edge_vertices", "cell_vertices"):
        assert np.array_equal(fa[key], fb[key]), key
