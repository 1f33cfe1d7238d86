"""Adaptive time steps (``Protocol.dt_min``, :mod:`t1taichi.engine.adaptive`).

Closed forms and invariants: an adaptive run whose limits never bind is the fixed-step run bit
for bit; the noise of any sequence of levels is one Brownian path (the increments of a
partition of a step of dt sum to that step's increment, to round-off); the chosen dt stays
below the stability limits of the state; frames and the phase switch land on exact times; the
choice has no memory (replays, resumed runs and both engines agree exactly).
"""

import math

import numpy as np
import pytest
import taichi as ti

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.config import ConfigError
from t1taichi.engine import rng
from t1taichi.mesh import hexagonal_patch
from tests.arch import ARCH

HEX = dict(beta=0.8, f_pull=0.15)


def _sim(protocol, params=None, **options):
    options.setdefault("seed", 3)
    return Simulation(hexagonal_patch(), params or ModelParams(**HEX), protocol,
                      RunOptions(arch=ARCH, **options))


def _both_phases(sim, t_pull, t_active):
    sim.run(t=t_pull)
    sim.set_phase(2)
    sim.run(t=t_active)
    return sim.snapshot()


def test_config_accepts_powers_of_two_and_names_what_is_wrong():
    pr = Protocol(dt=0.08, dt_min=0.01, dt_max=0.04)
    assert (pr.levels, pr.max_level, pr.ticks_per_step) == (3, 2, 8)
    assert pr.tick(2) == 0.01 and pr.n_active_steps(ModelParams()) == round(1600 / 0.01)
    with pytest.raises(ConfigError, match="dt / dt_min = 3 must be a power of two"):
        Protocol(dt=0.03, dt_min=0.01)
    with pytest.raises(ConfigError, match="dt_max = 0.005 is out of range"):
        Protocol(dt=0.08, dt_min=0.01, dt_max=0.005)
    with pytest.raises(ConfigError, match="dt_max = 0.04 needs an adaptive step"):
        Protocol(dt=0.08, dt_max=0.04)
    with pytest.raises(ConfigError, match="noise_substeps"):
        _sim(Protocol(dt=0.08, dt_min=0.01), noise_substeps=2)
    tissue = hexagonal_patch()
    with pytest.raises(ConfigError, match="cannot run a packed ensemble"):
        Simulation(tissue, ModelParams(), Protocol(dt=0.08, dt_min=0.01),
                   RunOptions(arch=ARCH), copies=(np.zeros(tissue.n_cells, int), [1]))


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["exp", "heun"])
def test_unbound_adaptive_run_is_the_fixed_run_bit_for_bit(integrator):
    """dt = 0.04 is below every limit of this scene (bulk ≈ 0.14, dt_safety 0.5): the
    adaptive run takes the top level at every step, with the fixed run's noise."""
    fixed = _both_phases(_sim(Protocol(dt=0.04), integrator=integrator), 8.0, 8.0)
    sim = _sim(Protocol(dt=0.04, dt_min=0.005), integrator=integrator)
    ad = _both_phases(sim, 8.0, 8.0)
    assert sim.step_sizes(1) == {0.04: 200} and sim.step_sizes(2) == {0.04: 200}
    assert ad["step"] == 8 * fixed["step"] and ad["t"] == fixed["t"]
    for key in ("x", "l0", "myosin"):
        np.testing.assert_array_equal(ad[key], fixed[key])


@ti.kernel
def _increments(s: ti.template(), e: ti.i32, steps: ti.types.ndarray(), levels: ti.i32,
                level: ti.i32, out: ti.types.ndarray()):
    for i in range(steps.shape[0]):
        a, b = rng.tree_pair(s, e, steps[i], levels, level, False)
        out[i, 0] = a
        out[i, 1] = b


def _tree(sim, steps, levels, level):
    """(n, 2) unit increments of junction 5's two sides over the steps of 2**level ticks."""
    steps = np.asarray(steps, np.int64)
    out = np.zeros((len(steps), 2))
    _increments(sim.state, 5, steps, levels, level, out)
    return out


def test_noise_tree_partitions_sum_to_the_step_of_dt():
    """W over a step of dt = Σ √(2**k) u over any dyadic partition of it (ticks of dt_min),
    and the top level is the fixed-step run's draw."""
    sim = _sim(Protocol(dt=0.04))
    K = 4

    def w(starts, level):
        return math.sqrt(2**level) * _tree(sim, starts, K, level).sum(axis=0)

    for top in (0, 7, 123):
        base = top << K
        whole = w([base], K)
        np.testing.assert_array_equal(_tree(sim, [top], 0, 0), _tree(sim, [base], K, K))
        for level in range(K):
            parts = w(base + 2**level * np.arange(2 ** (K - level)), level)
            np.testing.assert_allclose(parts, whole, rtol=0, atol=1e-12)
        mixed = (w([base], 3) + w([base + 8], 2) + w([base + 12], 1)
                 + w([base + 14, base + 15], 0))
        np.testing.assert_allclose(mixed, whole, rtol=0, atol=1e-12)
    sim.close()


def test_noise_tree_increments_are_standard_normal_and_independent():
    sim = _sim(Protocol(dt=0.04))
    u = _tree(sim, np.arange(4000), 3, 0)
    sim.close()
    # 4000 draws per side: the standard error of the mean is 0.016, of the variance 0.022
    assert np.all(np.abs(u.mean(axis=0)) < 0.07) and np.all(np.abs(u.var(axis=0) - 1) < 0.1)
    for side in (0, 1):  # siblings and cousins are not correlated, nor are the two sides
        assert abs(np.corrcoef(u[:-1, side], u[1:, side])[0, 1]) < 0.07
    assert abs(np.corrcoef(u[:, 0], u[:, 1])[0, 1]) < 0.07


@pytest.mark.slow  # Lanczos at 4 states of 2 stiff cases
@pytest.mark.parametrize("changes", [{"kappa": 10.0}, {"gamma": 5.0}],
                         ids=["kappa x10", "gamma x10"])
def test_chosen_dt_stays_below_the_limits_of_stiff_cases(changes):
    """With dt = 0.32 above every limit, the chosen steps stay below dt_safety times the vertex
    limit 2ζ/λ_max (Lanczos) of the states the run goes through."""
    params = ModelParams(noise=0.0, **HEX, **changes)
    sim = _sim(Protocol(dt=0.32, dt_min=0.32 / 64), params=params)
    sim.set_phase(2)
    for _ in range(4):
        before = dict(sim.step_sizes())
        sim.run(t=3.2)
        limit = sim.dt_limits()["vertex"]
        largest = max(dt for dt, n in sim.step_sizes().items() if n > before.get(dt, 0))
        assert 0.25 * limit <= largest <= 0.5 * limit, (largest, limit)  # levels: factors of 2
    sim.close()


def test_frames_and_the_phase_switch_land_on_exact_times():
    seen = []

    class Times:
        every = 10 * 32  # ten steps of dt, in ticks

        def start(self, sim):
            seen.append(sim.t)

        def __call__(self, sim):
            seen.append(sim.t)

        def close(self):
            pass

    pr = Protocol(dt=0.32, dt_min=0.01, t_pull=9.6, t_active=6.4)
    sim = _sim(pr)
    sim.add_observer(Times())
    sim.run_protocol()
    assert sim.t == pytest.approx(16.0, abs=1e-12)
    assert sim.step == pr.n_pull_steps() + pr.n_active_steps(sim.params)
    assert max(sim.step_sizes(2)) < pr.dt  # frames every 3.2 t* fall between steps of dt
    np.testing.assert_allclose(seen, [0.0, 3.2, 6.4, 9.6, 12.8, 16.0], atol=1e-12)


@pytest.mark.slow  # compiles the parallel engine's adaptive kernel
def test_replay_resume_and_engines_choose_the_same_steps():
    pr = Protocol(dt=0.32, dt_min=0.01, t_pull=3.2)
    params = ModelParams(**HEX, kappa=10.0)

    def run(engine, split):
        sim = _sim(pr, params=params, engine=engine)
        sim.run(t=3.2)
        sim.set_phase(2)
        sim.run(t=3.2)
        if split:  # resume from a snapshot in a new simulation
            frame = sim.snapshot()
            sim.close()
            sim = _sim(pr, params=params, engine=engine)
            sim.restore(frame)
        sim.run(t=3.2)
        out = sim.snapshot()
        sim.close()
        return out

    ref = run("serial", False)
    for engine, split in (("serial", True), ("parallel", False)):
        out = run(engine, split)
        for key in ("x", "l0", "myosin"):
            np.testing.assert_array_equal(out[key], ref[key], err_msg=f"{engine} {split}")


@pytest.mark.slow  # the authors' pull, then two active phases to the T1
def test_a_collapse_lands_within_a_step_of_dt_min():
    """Deterministic Fig. 2 scene from the authors' pulled state: the adaptive step shrinks
    towards the central junction's collapse (``adaptive.aim_at_collapse``), so the T1 lands on
    a step of dt_min although the bulk takes steps 32× longer.  Tolerance: heun's error of the
    central length at dt = 0.1 (≈ 9e-5 a, case (e) of docs/ACCURACY.md) at its shrinking rate
    ≈ 0.007 a/t* moves the crossing by ≈ 0.013 t*, plus a step of dt_min in each run; 0.05 t* is
    2.5× that, and the bulk step's own quantisation (an unaimed run) misses it (0.07 t*)."""
    from benchmarks.accuracy import common

    scene = common.hex_scene(noise=0.0)
    pulled = common.pulled_tissue(scene, scene.protocol.t_pull, scene.protocol.pull_dt)

    def first_t1(protocol):
        sim = Simulation(pulled, scene.params, protocol,
                         RunOptions(arch=ARCH, integrator="heun"))
        sim.set_phase(2)
        while not len(sim.events) and sim.t < 200.0:
            sim.run(t=1.0)
        assert len(sim.events), "no T1 within 200 t*"
        t, sizes = float(sim.events.array["t"][0]), sim.step_sizes(2)
        sim.close()
        return t, sizes

    dt_min = 0.1 / 32
    t_ref, _ = first_t1(Protocol(dt=dt_min, t_pull=0.0))
    t_ad, sizes = first_t1(Protocol(dt=0.1, dt_min=dt_min, dt_safety=0.75, t_pull=0.0))
    assert sizes.get(0.1, 0) > 0.7 * sum(sizes.values())  # the bulk takes the top level
    assert sizes.get(dt_min, 0) >= 1
    assert abs(t_ad - t_ref) <= 0.05, (t_ad, t_ref, sizes)
