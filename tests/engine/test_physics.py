"""Kernels against closed forms, finite differences and the independent NumPy evaluation."""

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.engine import reference
from t1taichi.mesh import hexagonal_patch, random_patch
from tests.arch import ARCH


@pytest.fixture(scope="module")
def small_random():
    return random_patch(n_cells=40, seed=3)


def _perturbed(tissue, rng, amp=0.05, myo=True):
    t = tissue.copy()
    t.x += amp * rng.standard_normal(t.x.shape)
    if myo:
        inner = t.he_face >= 0
        t.myosin[inner] = 0.5 + 0.3 * rng.random(np.count_nonzero(inner))
        t.l0[:] = t.edge_lengths() * (1 + 0.2 * rng.standard_normal(t.n_edges))
    return t


def _active_sim(tissue, **kw):
    p = ModelParams(beta=0.8, f_pull=0.0, **kw)
    # all cells active so that the active term is exercised on every interior junction
    sim = Simulation(tissue, p, options=RunOptions(arch=ARCH, seed=1),
                     cell_params={"beta": np.full(tissue.n_cells, 0.8)})
    sim.set_phase(2)
    return sim


@pytest.mark.parametrize("convention", ["reference", "paper"])
def test_forces_are_minus_energy_gradient(small_random, convention):
    """Central differences of the energy (l0, myosin frozen) equal the kernels' forces.

    Tolerance: with h = 1e-6 the truncation error is O(h² E''') ~ 1e-12 and round-off
    ~ eps·|E|/h ~ 1e-9; 1e-7 of the largest force leaves a wide margin.
    """
    rng = np.random.default_rng(0)
    t = _perturbed(small_random, rng)
    sim = _active_sim(t, convention=convention)
    F = sim.forces()
    cp, p = sim.cell_params, sim.params
    h = 1e-6
    grad = np.zeros_like(t.x)
    probe = sim.tissue.copy()
    for v in range(t.n_vertices):
        for d in range(2):
            x0 = probe.x[v, d]
            probe.x[v, d] = x0 + h
            ep = reference.energy(probe, cp, p)
            probe.x[v, d] = x0 - h
            em = reference.energy(probe, cp, p)
            probe.x[v, d] = x0
            grad[v, d] = (ep - em) / (2 * h)
    assert np.max(np.abs(F + grad)) < 1e-7 * np.max(np.abs(F))


def test_tensions_forces_match_numpy(small_random):
    """Per-side Maxwell, perimeter and active terms equal the NumPy evaluation (1e-12 rel.)."""
    rng = np.random.default_rng(1)
    t = _perturbed(small_random, rng)
    sim = _active_sim(t)
    cp, p = sim.cell_params, sim.params
    st = sim.tissue
    geo = reference.geometry(st.x, st.he_origin, st.he_face, st.myosin, st.n_cells)
    T_ref = reference.tensions(geo, st.he_face, st.l0, st.myosin, cp, p)
    F_ref = reference.forces(st.n_vertices, geo, st.he_origin, st.he_face, T_ref, cp)
    T = sim.tensions()
    F = sim.forces()
    assert np.allclose(T, T_ref, rtol=0, atol=1e-12 * np.abs(T_ref).max())
    assert np.allclose(F, F_ref, rtol=0, atol=1e-12 * np.abs(F_ref).max())
    # the reference convention: junctions touching the outside or a passive cell are passive
    frame = sim.snapshot()
    boundary = (frame["edge_cells"] < 0).any(axis=1)
    T_passive = reference.tensions(geo, st.he_face, st.l0, st.myosin, cp, p, active=False)
    assert np.allclose(T[boundary], T_passive[boundary], atol=1e-14)
    assert not np.allclose(T[~boundary], T_passive[~boundary])


def test_steps_match_numpy_stepper(small_random):
    """20 Euler–Maruyama steps with noise, pull, activity, viscoelasticity: device = NumPy."""
    rng = np.random.default_rng(2)
    t = _perturbed(small_random, rng, amp=0.02)
    t.vertex_pull[:] = 0
    t.vertex_pull[:5] = -1
    t.vertex_pull[5:10] = 1
    p = ModelParams(beta=0.8, f_pull=0.1)
    # the NumPy step is the paper's forward Euler / Euler-Maruyama
    sim = Simulation(t, p, options=RunOptions(arch=ARCH, seed=5, topology=False,
                                              integrator="euler"))
    sim.set_phase(2)
    ref = reference.NumpyStepper(sim.tissue, sim.cell_params, p, dt=sim.dt, seed=5)
    sim.run(steps=20)
    ref.step(20)
    frame = sim.snapshot()
    assert np.max(np.abs(frame["x"] - ref.x)) < 1e-12
    assert np.max(np.abs(frame["myosin"].ravel() - ref.myo)) < 1e-12
    assert np.max(np.abs(frame["l0"] - ref.l0)) < 1e-12


def test_passive_relaxation_never_increases_energy():
    """Overdamped gradient flow: E non-increasing (β = 0, no noise, no pull, l0 frozen)."""
    rng = np.random.default_rng(4)
    t = _perturbed(hexagonal_patch(), rng, amp=0.08, myo=False)
    sim = Simulation(t, ModelParams(beta=0.0, noise=0.0, f_pull=0.0),
                     options=RunOptions(arch=ARCH))
    energies = [sim.energy()]
    for _ in range(40):
        sim.run(steps=25)
        energies.append(sim.energy())
    e = np.array(energies)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 0.5 * e[0]


def test_myosin_relaxes_to_closed_form_steady_state():
    """Regular patch at rest (T = 0 on every junction): m → M / (z (1 + F(0)))."""
    p = ModelParams(beta=0.0, noise=0.0, f_pull=0.0, tau_m=10.0)
    sim = Simulation(hexagonal_patch(), p, protocol=Protocol(dt=0.01),
                     options=RunOptions(arch=ARCH))
    sim.run(t=400.0)
    frame = sim.snapshot()
    assert np.max(np.abs(frame["tension"])) < 1e-12
    F0 = p.alpha + np.exp(p.k0 * p.T_star)
    z = np.diff(frame["cell_offsets"])
    cells = frame["edge_cells"]
    for side in range(2):
        c = cells[:, side]
        inner = c >= 0
        expect = p.M / (z[c[inner]] * (1 + F0))
        assert np.allclose(frame["myosin"][inner, side], expect, rtol=1e-9)


def test_pool_law_per_cell(small_random):
    """Over one step each cell's m_act changes by dt/τ_m [z (M − m_act) − Σ z m F(T)] plus
    the noise increments of its sides (noise off here): checked to 1e-12."""
    rng = np.random.default_rng(6)
    t = _perturbed(small_random, rng, amp=0.02)
    p = ModelParams(beta=0.8, noise=0.0, f_pull=0.0)
    # the Euler form of the pool law (the "exp" integrator solves each side's update exactly)
    sim = Simulation(t, p, options=RunOptions(arch=ARCH, topology=False, integrator="euler"))
    sim.set_phase(2)
    f0 = sim.snapshot()
    sim.run(steps=1)
    f1 = sim.snapshot()
    cells, z = f0["edge_cells"], np.diff(f0["cell_offsets"])
    inner = cells >= 0
    mact0 = np.bincount(cells[inner], f0["myosin"][inner], minlength=len(z))
    mact1 = np.bincount(cells[inner], f1["myosin"][inner], minlength=len(z))
    F = p.alpha + np.exp(-p.k0 * (f0["tension"] - p.T_star))
    loss = np.bincount(cells[inner], (f0["myosin"] * F[:, None])[inner], minlength=len(z))
    expect = mact0 + sim.dt / p.tau_m * (z * (p.M - mact0) - z * loss)
    assert np.allclose(mact1, expect, rtol=0, atol=1e-12)


def test_int_power_is_repeated_squaring_for_every_exponent():
    """``physics.int_power`` (the exact myosin step's q**z) equals the plain square-and-multiply
    loop bit for bit, below and above its unrolled range, and q**n to round-off (a product of
    ≤ 2 log2(n) factors, each rounded once: 1e-14 relative)."""
    import taichi as ti

    from t1taichi.engine import physics, runtime

    runtime.init(ARCH)
    qs = np.array([0.0, 1e-3, 0.3, 0.97, 1.0, 1.01])
    ns = np.arange(0, 2 ** physics.POW_BITS + 40, dtype=np.int32)

    @ti.kernel
    def powers(q: ti.types.ndarray(), n: ti.types.ndarray(), out: ti.types.ndarray()):
        for i, j in ti.ndrange(q.shape[0], n.shape[0]):
            out[i, j] = physics.int_power(q[i], n[j])

    out = np.zeros((len(qs), len(ns)))
    powers(qs, ns, out)
    for i, q in enumerate(qs):
        for j, n in enumerate(ns):
            r, b, k = 1.0, float(q), int(n)
            while k:
                if k & 1:
                    r *= b
                b *= b
                k >>= 1
            assert out[i, j] == r, (q, n)
            assert out[i, j] == pytest.approx(float(q) ** int(n), rel=1e-14, abs=1e-300)
