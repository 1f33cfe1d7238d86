"""Both step engines, thread counts, the protocol, and the stability guards."""

import hashlib
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.errors import SimulationError
from t1taichi.mesh import hexagonal_patch, random_patch
from tests.arch import ARCH


def _fingerprint(frame) -> str:
    h = hashlib.sha256()
    for key in ("x", "l0", "myosin"):
        h.update(np.ascontiguousarray(frame[key]).tobytes())
    return h.hexdigest()


def _run(engine, steps=300, **opts):
    t = random_patch(n_cells=60, seed=1)
    sim = Simulation(t, ModelParams(beta=0.8, f_pull=0.1),
                     options=RunOptions(arch=ARCH, seed=11, engine=engine, **opts))
    sim.run(steps=steps // 2)
    sim.set_phase(2)
    sim.run(steps=steps - steps // 2)
    return sim


@pytest.mark.cpu_only
@pytest.mark.parametrize("integrator", ["exp", pytest.param("heun", marks=pytest.mark.slow)])
def test_serial_and_parallel_engines_are_bit_identical(integrator):
    a = _run("serial", batch_steps=37, integrator=integrator)
    b = _run("parallel", batch_steps=50, integrator=integrator)
    assert len(a.events) == len(b.events)
    fa, fb = a.snapshot(), b.snapshot()
    for key in ("x", "l0", "myosin", "tension"):
        assert np.array_equal(fa[key], fb[key]), key


_THREAD_SCRIPT = textwrap.dedent("""
    import hashlib, sys
    import numpy as np
    from t1taichi import ModelParams, RunOptions, Simulation
    from t1taichi.mesh import random_patch
    sim = Simulation(random_patch(n_cells=60, seed=1), ModelParams(beta=0.8, f_pull=0.1),
                     options=RunOptions(arch="cpu", seed=11, engine="parallel",
                                        threads=int(sys.argv[1])))
    sim.set_phase(2)
    sim.run(steps=200)
    f = sim.snapshot()
    h = hashlib.sha256()
    for key in ("x", "l0", "myosin"):
        h.update(np.ascontiguousarray(f[key]).tobytes())
    print(h.hexdigest())
""")


_ENGINES_SCRIPT = textwrap.dedent("""
    import hashlib
    import numpy as np
    from t1taichi import ModelParams, RunOptions, Simulation
    from t1taichi.mesh import random_patch
    h = hashlib.sha256()
    for engine in ("serial", "parallel"):
        sim = Simulation(random_patch(n_cells=60, seed=1), ModelParams(beta=0.8, f_pull=0.1),
                         options=RunOptions(arch="cpu", seed=11, engine=engine))
        sim.run(steps=100)
        sim.set_phase(2)
        sim.run(steps=200)
        f = sim.snapshot()
        for key in ("x", "l0", "myosin", "tension"):
            h.update(np.ascontiguousarray(f[key]).tobytes())
    print(h.hexdigest())
""")


@pytest.mark.cpu_only
@pytest.mark.slow
def test_fast_compile_gives_the_same_bits(tmp_path):
    """The suite compiles with T1TAICHI_FAST_COMPILE (tests/conftest.py); runs compiled with
    Taichi's full optimisation, as users run by default, give the same bits (both engines,
    both phases, noise on)."""
    script = tmp_path / "engines.py"
    script.write_text(_ENGINES_SCRIPT)
    out = []
    for flag in ("0", "1"):
        env = dict(os.environ, T1TAICHI_FAST_COMPILE=flag)
        proc = subprocess.run([sys.executable, str(script)], capture_output=True,
                              text=True, timeout=900, env=env)
        assert proc.returncode == 0, proc.stderr
        out.append(proc.stdout.strip().splitlines()[-1])
    assert out[0] == out[1]


@pytest.mark.cpu_only
@pytest.mark.slow
def test_same_seed_same_bits_on_one_and_two_threads(tmp_path):
    script = tmp_path / "threads.py"
    script.write_text(_THREAD_SCRIPT)
    out = []
    for n in (1, 2):
        proc = subprocess.run([sys.executable, str(script), str(n)], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        out.append(proc.stdout.strip().splitlines()[-1])
    assert out[0] == out[1]


def test_other_seed_other_noise():
    a = _run("serial", steps=50)
    b = _run("serial", steps=50, noise_substeps=1)
    assert _fingerprint(a.snapshot()) == _fingerprint(b.snapshot())
    t = random_patch(n_cells=60, seed=1)
    c = Simulation(t, ModelParams(beta=0.8, f_pull=0.1), options=RunOptions(arch=ARCH, seed=12))
    c.run(steps=25)
    c.set_phase(2)
    c.run(steps=25)
    assert _fingerprint(a.snapshot()) != _fingerprint(c.snapshot())


def test_time_is_step_times_dt_and_protocol_phases():
    pr = Protocol(t_pull=1.0, dt_pull=0.1, t_active=0.5, dt=0.01)
    sim = Simulation(hexagonal_patch(), ModelParams(), pr, RunOptions(arch=ARCH))
    sim.run_protocol()
    assert sim.step == 10 + 50
    assert sim.phase == 2
    assert sim.t == pytest.approx(1.5, abs=1e-12)


@pytest.fixture(scope="module")
def pulled_hex():
    """Phase 1 of the hexagonal scene at f_pull = 0.15: 1000 t* with dt = 0.01."""
    sim = Simulation(hexagonal_patch(), ModelParams(beta=0.8, f_pull=0.15),
                     Protocol(), RunOptions(arch=ARCH, seed=3))
    sim.run(steps=Protocol().n_pull_steps())
    return sim


def test_pull_phase_reaches_equilibrium_with_polarised_tension(pulled_hex):
    """Paper: T_shoulder < T* < T_central for 0.1 < f_pull < 0.2 after the pull."""
    from t1taichi.mesh import hex_special_junctions

    sim = pulled_hex
    frame = sim.snapshot()
    net = sim.forces()  # includes the pull on boundary vertices
    # mechanical equilibrium: the residual force is tiny next to the applied pull
    assert np.abs(net).max() < 1e-6
    central, shoulders = hex_special_junctions(sim.tissue)
    T = frame["tension"]
    T_star = sim.params.T_star
    assert T[central] > T_star
    assert np.all(T[list(shoulders)] < T_star)


def test_guard_jump():
    sim = Simulation(hexagonal_patch(), ModelParams(f_pull=0.15),
                     Protocol(dt=1.0, dt_pull=1.0), RunOptions(arch=ARCH))
    x0 = sim.snapshot()["x"]
    with pytest.raises(SimulationError) as err:
        sim.run(steps=10)
    e = err.value
    assert e.kind == "jump" and e.step == 0
    assert "step 0" in str(e) and "vertex" in str(e) and "try dt <=" in str(e)
    assert 0 < e.suggested_dt < 1.0
    assert np.array_equal(sim.snapshot()["x"], x0)  # nothing moved


def test_guard_nan():
    sim = Simulation(hexagonal_patch(), ModelParams(), options=RunOptions(arch=ARCH))
    sim.run(steps=5)
    from t1taichi.engine.state import P_FPULL

    sim.state.par[P_FPULL] = float("nan")  # a constructed bad case
    with pytest.raises(SimulationError) as err:
        sim.run(steps=5)
    assert err.value.kind == "nan" and err.value.step == 5
    assert sim.step == 5


def test_guard_inverted_cell_keeps_last_good_state():
    """Big steps with the move guard off fold the mesh after some steps (a junction whose ends
    would cross, or an inverted cell); the run stops with the state of the step before, identical
    to a run stopped there."""
    rng = np.random.default_rng(0)
    t = hexagonal_patch()
    t.x += 0.25 * rng.standard_normal(t.x.shape)
    opts = RunOptions(arch=ARCH, max_move=1e9, batch_steps=1000)
    pr = Protocol(dt=0.6, dt_pull=0.6)
    sim = Simulation(t, ModelParams(f_pull=0.0, noise=0.0), pr, opts)
    with pytest.raises(SimulationError) as err:
        sim.run(steps=1000)
    e = err.value
    assert ((e.kind == "inverted" and "cell" in str(e))
            or (e.kind == "crossing" and "junction" in str(e)))
    good = sim.snapshot()
    assert sim.step == e.step
    areas = sim.tissue.cell_areas()
    assert np.all(areas > 0)
    ref = Simulation(t, ModelParams(f_pull=0.0, noise=0.0), pr, opts)
    ref.run(steps=e.step)
    assert np.array_equal(ref.snapshot()["x"], good["x"])


def test_guard_myosin():
    # Euler's myosin update diverges at dt >> tau_m ("exp" cannot: docs/STABILITY.md)
    sim = Simulation(hexagonal_patch(), ModelParams(tau_m=1e-4, f_pull=0.0),
                     options=RunOptions(arch=ARCH, integrator="euler"))
    with pytest.raises(SimulationError) as err:
        sim.run(steps=500)
    e = err.value
    assert e.kind == "myosin"
    assert np.all(np.isfinite(sim.snapshot()["myosin"]))
    assert e.suggested_dt < sim.dt


def test_debug_mode_is_asked_for_by_the_environment(monkeypatch):
    from t1taichi.engine import runtime

    for value, on in (("1", True), ("yes", True), ("0", False), ("", False)):
        monkeypatch.setenv("T1TAICHI_DEBUG", value)
        assert runtime.debug() is on
    monkeypatch.delenv("T1TAICHI_DEBUG")
    assert runtime.debug() is False
