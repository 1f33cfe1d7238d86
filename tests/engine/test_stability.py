"""Stiff and extreme cases (SPEC §7, docs/STABILITY.md).

Each case either runs with finite, bounded values on a valid, unfolded mesh (and the per-cell
myosin pool law still holds), or stops with the documented :class:`SimulationError` — step,
element, a suggested dt — keeping the last good state, which is itself finite and valid.
Never a silent NaN or a corrupted mesh.  The last tests check the linear stability limits of
docs/STABILITY.md (``Simulation.dt_limits``) against the dt at which runs first fail.

All cases use the 7 × 7 hexagonal patch without noise (noise is additive: it does not change
the stability of any update), so each outcome is deterministic.
"""

import math
import re

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.errors import SimulationError
from t1taichi.events import COLLAPSE
from t1taichi.mesh import central_pair, hex_special_junctions, hexagonal_patch
from tests.arch import ARCH

DT = 0.01
BASE = dict(noise=0.0)  # f_pull stays at its default 0.15 unless a case changes it
FROZEN = dict(tau_m=1e12, tau_v=1e12, noise=0.0)  # myosin and l0 held fixed


def _options(**kw) -> RunOptions:
    """CPU run options; the paper's forward Euler unless ``integrator`` says otherwise (the
    cases and limits below are Euler's; "exp" is the default integrator)."""
    return RunOptions(**{"arch": ARCH, "integrator": "euler", **kw})


# --- checks -----------------------------------------------------------------------------------
def _unfolded(tissue):
    """No junction has crossed another (``Tissue.validate`` checks it on request)."""
    folded = tissue.folded_vertices()
    assert len(folded) == 0, f"folded mesh at vertices {folded[:5]}"


def _sane(sim, x_box=None):
    """The current state is finite, its mesh valid and unfolded; returns the frame."""
    frame = sim.snapshot()
    for key in ("x", "l0", "myosin", "tension"):
        assert np.all(np.isfinite(frame[key])), key
    sim.tissue.validate()
    _unfolded(sim.tissue)
    p = sim.params
    assert np.abs(frame["myosin"]).max() < sim.options.myosin_guard * max(1.0, p.M)
    if x_box is not None:
        assert np.all(np.abs(frame["x"]) < x_box)
    return frame


def _pool_law(sim):
    """One more (noise-free) step obeys each cell's pool law to 1e-12.

    Euler: m_act' = m_act + dt/τ_m [z (M − m_act) − z Σ_e m_e F(T_e)] (summed over the cell);
    exponential update, per half-edge: m' = m∞ + (m − m∞) e^{−λ dt/τ_m},
    m∞ = (M − m_act + m)/λ, λ = 1 + z F(T).
    """
    p = sim.params
    assert p.noise == 0
    f0 = sim.snapshot()
    n_events = len(sim.events.array)
    sim.run(steps=1)
    f1 = sim.snapshot()
    if len(sim.events.array) != n_events:
        return  # a topology change moves myosin between junctions (tested in test_topology)
    cells, z = f0["edge_cells"], np.diff(f0["cell_offsets"])
    inner = cells >= 0
    m0, m1 = f0["myosin"], f1["myosin"]
    mact0 = np.bincount(cells[inner], m0[inner], minlength=len(z))
    mact1 = np.bincount(cells[inner], m1[inner], minlength=len(z))
    F = (p.alpha + np.exp(-p.k0 * (f0["tension"] - p.T_star)))[:, None]
    if sim.options.integrator == "euler":
        loss = np.bincount(cells[inner], (m0 * F)[inner], minlength=len(z))
        expect = mact0 + sim.dt / p.tau_m * (z * (p.M - mact0) - z * loss)
        got = mact1
    else:
        c = np.where(inner, cells, 0)
        lam = 1 + z[c] * F
        m_inf = (p.M - mact0[c] + m0) / lam
        expect = (m_inf + (m0 - m_inf) * np.exp(-lam * sim.dt / p.tau_m))[inner]
        got = m1[inner]
    assert np.allclose(got, expect, rtol=0, atol=1e-12 * max(1.0, np.abs(expect).max()))
    # the pool is never overdrawn, nor a cell's bound myosin negative
    assert np.all(mact1 > -1e-9) and np.all(mact1 < p.M + 1e-9)


_ELEMENT_WORD = {"jump": "vertex", "crossing": "junction", "myosin": "myosin of junction",
                 "inverted": "cell", "nan": "NaN"}


def _documented(err, sim):
    """The error has the documented content and the kept state is the last good one."""
    msg = str(err)
    assert msg.startswith(f"step {err.step} (t = ")
    assert _ELEMENT_WORD[err.kind] in msg
    kept = int(re.search(r"last good state \(step (\d+)\) is kept", msg).group(1))
    assert kept == sim.step
    assert f"try dt <= {err.suggested_dt:.3g} (now {sim.dt:g})" in msg
    assert 0 < err.suggested_dt < sim.dt
    assert "docs/STABILITY.md" in msg
    _sane(sim)


# --- scenes -----------------------------------------------------------------------------------
def _hex(a=1.0):
    return hexagonal_patch(7, 7, a=a)


def _shorten(tissue, e, length):
    a, b = tissue.he_origin[2 * e], tissue.he_origin[2 * e + 1]
    mid = 0.5 * (tissue.x[a] + tissue.x[b])
    d = tissue.x[b] - tissue.x[a]
    d /= np.linalg.norm(d)
    tissue.x[a] = mid - 0.5 * length * d
    tissue.x[b] = mid + 0.5 * length * d


def _tense_short_junction(T_act, length, beta=2.0):
    """The central junction shortened to ``length`` with frozen myosin giving it an active
    tension ``T_act`` (all cells active, l0 = its length)."""
    t = _hex()
    e, _ = hex_special_junctions(t)
    _shorten(t, e, length)
    t.l0[e] = length
    t.myosin[2 * e: 2 * e + 2] = 0.5 + T_act / beta
    return t, {"beta": np.full(t.n_cells, beta)}


def _slack_central(t):
    """The central junction compressed by its rest length (T = k_e (1 − 2.5) = −1.5 f*,
    F(T) = α + exp(k0 · 1.8) ≈ 1.6·10⁵)."""
    e, _ = hex_special_junctions(t)
    t.l0[e] = 2.5
    return t


def _simulate(params, tissue=None, *, phase1=200, phase2=300, cell_params=None, **opts):
    sim = Simulation(tissue if tissue is not None else _hex(), params,
                     Protocol(dt=DT, dt_pull=DT),
                     _options(seed=2, **opts), cell_params=cell_params)
    err = None
    try:
        if phase1:
            sim.run(steps=phase1)
        if phase2:
            sim.set_phase(2)
            sim.run(steps=phase2)
    except SimulationError as e:
        err = e
    return sim, err


# --- cases that run -------------------------------------------------------------------------
A_SMALL = 0.2
RUNS = {
    "kappa x10": dict(params=ModelParams(kappa=10.0, **BASE)),
    "k x10": dict(params=ModelParams(k=5.0, **BASE)),
    "gamma x10": dict(params=ModelParams(gamma=5.0, **BASE)),
    "tau_v = 3 dt": dict(params=ModelParams(tau_v=3 * DT, **BASE)),
    "tau_v = dt": dict(params=ModelParams(tau_v=DT, **BASE)),
    "f_pull = 0.5": dict(params=ModelParams(f_pull=0.5, **BASE), phase1=2000, phase2=1000),
    "small cells, A0 and P0 scaled": dict(
        params=ModelParams(A0=1.5 * math.sqrt(3) * A_SMALL**2, P0=6 * A_SMALL, **BASE),
        tissue=lambda: _hex(A_SMALL)),
    "slack junction, integrator exp": dict(params=ModelParams(**BASE), phase2=0,
                                           tissue=lambda: _slack_central(_hex()),
                                           integrator="exp"),
}


@pytest.mark.parametrize("case", list(RUNS))
def test_stiff_case_runs_bounded_on_a_valid_mesh(case):
    spec = dict(RUNS[case])
    make = spec.pop("tissue", _hex)
    sim, err = _simulate(tissue=make(), **spec)
    assert err is None, str(err)
    x0 = np.abs(make().x).max()
    _sane(sim, x_box=3 * x0 + 5)
    frame = sim.snapshot()
    assert np.abs(frame["tension"]).max() < 10
    assert np.all(frame["l0"] > 0)
    _pool_law(sim)
    sim.close()


def test_high_tension_at_the_t1_threshold_collapses_cleanly():
    """T = 2.5 f* on a junction of 1.05 l_T1: its ends close by less than its length, so it
    collapses at the next step; the mesh is valid and unfolded after every step."""
    t, cp = _tense_short_junction(2.5, 1.05 * 0.02)
    sim = Simulation(t, ModelParams(beta=2.0, **FROZEN), Protocol(dt=DT),
                     _options(validate_topology=True), cell_params=cp)
    sim.set_phase(2)
    for _ in range(5):
        sim.run(steps=1)
        _sane(sim)
    assert COLLAPSE in list(sim.events.array["kind"])
    sim.close()


# --- cases that stop with the documented error ----------------------------------------------
def test_junction_at_threshold_under_higher_tension_collapses_before_its_ends_cross():
    """T = 3 f* on a junction of 1.05 l_T1: each end moves less than max_move·l_T1, but
    together they would carry the junction through zero length (a folded mesh for one step,
    which the move guard alone let through).  It reaches zero length within the step, so it
    collapses in that step (docs/MODEL.md, "Short junctions") instead of moving."""
    t, cp = _tense_short_junction(3.0, 1.05 * 0.02)
    sim = Simulation(t, ModelParams(beta=2.0, **FROZEN), Protocol(dt=DT),
                     _options(validate_topology=True), cell_params=cp)
    sim.set_phase(2)
    pair = set(central_pair(sim.tissue))
    sim.run(steps=1)
    ev = sim.events.array
    assert ev["kind"][0] == COLLAPSE and ev["step"][0] == 0
    assert set(ev["cells"][0][:2]) == pair
    for _ in range(5):
        sim.run(steps=1)
        _sane(sim)
    sim.close()


def test_contracting_junction_without_t1s_stops_when_its_ends_would_cross():
    """With T1s off a contracting junction reaches zero length at any dt; before the guard
    it then flipped back and forth silently (folded mesh, no error)."""
    t, cp = _tense_short_junction(1.0, 1.05 * 0.02)
    sim = Simulation(t, ModelParams(beta=2.0, **FROZEN), Protocol(dt=DT),
                     _options(topology=False), cell_params=cp)
    sim.set_phase(2)
    with pytest.raises(SimulationError) as info:
        sim.run(steps=200)
    err = info.value
    assert err.kind == "crossing"
    assert "shorter than l_T1 and may not collapse" in str(err)
    _documented(err, sim)
    sim.close()


ERRORS = {
    # τ_m a few dt: Euler myosin needs dt < 2τ_m/λ ≈ τ_m/25.5 at rest (F(0) = 7.49)
    "tau_m = 3 dt": dict(params=ModelParams(tau_m=3 * DT, **BASE), kind="myosin",
                         continues=True),
    "tau_m = dt": dict(params=ModelParams(tau_m=DT, **BASE), kind="myosin", continues=True),
    # slack junction: F(T) ≈ 1.6·10⁵, Euler myosin needs dt < 2·10⁻⁴
    "slack junction, Euler": dict(params=ModelParams(**BASE), phase2=0,
                                  tissue=lambda: _slack_central(_hex()), kind="myosin",
                                  continues=True, exp_works=True),
    # β ten times the default: active tension β (m − m0) < 0 makes junctions slack and F(T)
    # huge as soon as activity starts (step 200)
    "beta x10": dict(params=ModelParams(beta=8.0, **BASE), kind="myosin", step=200,
                     exp_hint=True),
    # τ_v below dt/2: the rest-length update oscillates with growing amplitude
    "tau_v = 0.4 dt": dict(params=ModelParams(tau_v=0.4 * DT, **BASE),
                           kind=("jump", "crossing", "inverted"), hint="rest length dt < 0.008"),
    # very small cells with the default A0 = 2.6 a²: pressure moves vertices 1.4 l_T1 at once
    "small cells, default A0": dict(params=ModelParams(**BASE), tissue=lambda: _hex(A_SMALL),
                                    kind="jump", step=0, exp_hint=True),
    # dt above the vertex limit 2ζ/λ_max ≈ 0.146
    "dt = 0.2": dict(params=ModelParams(**BASE), dt=0.2, kind=("jump", "crossing"),
                     continues=True),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_unstable_case_stops_with_documented_error(case):
    spec = dict(ERRORS[case])
    make = spec.pop("tissue", _hex)
    kind = spec.pop("kind")
    step = spec.pop("step", None)
    continues = spec.pop("continues", False)
    exp_works = spec.pop("exp_works", False)
    exp_hint = spec.pop("exp_hint", exp_works)
    hint = spec.pop("hint", None)
    dt = spec.pop("dt", DT)
    params = spec.pop("params")
    sim = Simulation(make(), params, Protocol(dt=dt, dt_pull=dt),
                     _options(seed=2))
    with pytest.raises(SimulationError) as info:
        sim.run(steps=spec.get("phase1", 200))
        if spec.get("phase2", 300):
            sim.set_phase(2)
            sim.run(steps=spec.get("phase2", 300))
    err = info.value
    assert err.kind in ((kind,) if isinstance(kind, str) else kind), str(err)
    if step is not None:
        assert err.step == step
    _documented(err, sim)
    if hint:
        assert hint in str(err)
    if exp_hint:
        assert "integrator='exp'" in str(err)
    if continues:  # the suggested dt works from the kept state
        sim.set_phase(sim.phase, dt=err.suggested_dt)
        sim.run(steps=300)
        _sane(sim)
    sim.close()
    if exp_works:
        again, e2 = _simulate(params, make(), integrator="exp", **spec)
        assert e2 is None, str(e2)
        _sane(again)
        again.close()


@pytest.mark.cpu_only
def test_kept_state_after_myosin_error_is_a_replay_of_the_good_steps():
    """The myosin guard fires after the update (post-commit): the state kept is the one a
    fresh run stopped at that step reaches, bit for bit."""
    p = ModelParams(tau_m=0.2, **BASE)  # a little below the limit 0.2547 (at dt = 0.01)
    t = _hex()
    sim = Simulation(t, p, Protocol(dt=DT), _options(batch_steps=7))
    with pytest.raises(SimulationError) as info:
        sim.run(steps=100)
    err = info.value
    assert err.kind == "myosin" and err.step > 7  # not in the first batch
    kept = sim.snapshot()
    sim.close()  # (its device state then serves the reference run: no recompilation)
    ref = Simulation(t, p, Protocol(dt=DT), _options())
    ref.run(steps=err.step)
    again = ref.snapshot()
    for key in ("x", "myosin", "l0"):
        assert np.array_equal(kept[key], again[key]), key
    ref.close()


# --- the documented dt limits against measured ones ------------------------------------------
#: The measured stability threshold lies within this factor of the documented limit (it is
#: within 0.2 % on these cases, docs/STABILITY.md).
FACTOR = 1.03


def _fails(tissue, params, dt, steps, *, phase2=False, cell_params=None, **opts):
    sim = Simulation(tissue, params, Protocol(dt=dt, dt_pull=dt),
                     _options(topology=False, **opts), cell_params=cell_params)
    if phase2:
        sim.set_phase(2)
    try:
        sim.run(steps=steps)
        _sane(sim)
        return None
    except SimulationError as err:
        _sane(sim)
        return err.kind
    finally:
        sim.close()


def _perturbed(amp=1e-3):
    t = _hex()
    t.x += amp * np.random.default_rng(0).standard_normal(t.x.shape)
    return t


@pytest.mark.parametrize("changes", [{}, {"kappa": 10.0}, {"k": 5.0}],
                         ids=["default", "kappa x10", "k x10"])
def test_vertex_limit_is_two_zeta_over_lambda_max(changes):
    """Forward Euler on the vertices is stable for dt < 2ζ/λ_max (Hessian of the energy)."""
    p = ModelParams(f_pull=0.0, **BASE, **changes)
    t = _perturbed()
    sim = Simulation(t, p, options=_options())
    limit = sim.dt_limits()["vertex"]
    sim.close()
    assert _fails(t, p, limit / FACTOR, 1000) is None
    assert _fails(t, p, limit * FACTOR, 1000) in ("jump", "crossing", "inverted")


def test_vertex_limit_closed_form_on_the_regular_patch():
    """At rest λ_max ≈ c_A κ a² + c_P Γ + 3 k_e: 3 k_e exactly (honeycomb optical mode); on
    the 7 × 7 patch c_A = 6.546, c_P = 8.728 (docs/STABILITY.md)."""
    def lam(**kw):
        sim = Simulation(_hex(), ModelParams(f_pull=0.0, **BASE, **kw),
                         options=_options())
        out = 2 / sim.dt_limits()["vertex"]
        sim.close()
        return out

    assert lam(kappa=0.0, gamma=0.0, k=0.5) == pytest.approx(3.0, rel=1e-6)
    assert lam(gamma=0.0, k=0.0, kappa=1.0) == pytest.approx(6.546, rel=1e-3)
    assert lam(kappa=0.0, k=0.0, gamma=1.0) == pytest.approx(8.728, rel=1e-3)
    full = lam()
    assert full == pytest.approx(13.745, rel=1e-3)
    assert full <= 6.546 + 0.5 * 8.728 + 3.0  # the sum bounds it (within 1.2 % here)


def test_myosin_limit_euler():
    """Euler myosin: dt < 2τ_m / λ_max(𝟙𝟙ᵀ + z diag F); at rest F = α + e^{k0 T*} = 7.49,
    λ = z (1 + F) = 50.9: at dt = 0.01 the threshold is τ_m = 0.2547."""
    p = ModelParams(f_pull=0.0, **BASE)
    t = _hex()
    sim = Simulation(t, p.replace(tau_m=1.0), options=_options())
    per_tau = sim.dt_limits()["myosin"]  # the limit scales with τ_m
    sim.close()
    F0 = p.alpha + math.exp(p.k0 * p.T_star)
    assert per_tau == pytest.approx(2 / (6 * (1 + F0)), rel=1e-9)
    tau_star = DT / per_tau
    assert _fails(t, p.replace(tau_m=tau_star * FACTOR), DT, 3000) is None
    assert _fails(t, p.replace(tau_m=tau_star / FACTOR), DT, 3000) == "myosin"


def test_myosin_limit_exp_at_high_tension():
    """The exponential myosin update is unconditionally stable where F ≥ (z − 2)/z; at high
    tension (all cells with P0 = 5, T ≈ 0.5–0.9, F ≈ α) its pool mode limits it, at
    dt ≈ 0.42 τ_m (Euler: 0.25 τ_m)."""
    t = _hex()
    cp = {"P0": np.full(t.n_cells, 5.0)}
    p = ModelParams(f_pull=0.0, kappa=10.0, **BASE)
    sim = Simulation(t, p.replace(tau_m=1.0), Protocol(dt=DT),
                     _options(topology=False, integrator="exp"), cell_params=cp)
    sim.run(steps=1000)  # settle: the tensions (so F) barely change afterwards
    per_tau = sim.dt_limits()["myosin"]
    sim.close()
    assert 0.3 < per_tau < 0.5
    tau_star = DT / per_tau
    # from the unsettled start, so that the unstable pool mode is excited
    for tau, outcome in ((tau_star * FACTOR, None), (tau_star / FACTOR, "myosin")):
        assert _fails(t, p.replace(tau_m=tau), DT, 4000, cell_params=cp,
                      integrator="exp") == outcome


def test_rest_length_limit_is_two_tau_v():
    """Euler rest lengths: dt < 2 τ_v (the coupling to the vertices cannot tighten it)."""
    t = _hex()
    t.l0 *= 1 + 0.1 * np.random.default_rng(0).standard_normal(t.n_edges)
    p = ModelParams(f_pull=0.0, **BASE)
    sim = Simulation(t, p.replace(tau_v=1.0), options=_options())
    sim.set_phase(2)
    assert sim.dt_limits()["rest_length"] == 2.0
    sim.close()
    tau_star = DT / 2
    assert _fails(t, p.replace(tau_v=tau_star * FACTOR), DT, 3000, phase2=True) is None
    assert _fails(t, p.replace(tau_v=tau_star / FACTOR), DT, 3000, phase2=True) is not None
