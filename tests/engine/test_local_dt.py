"""A fixed dt above a tense junction's local stability limit is reported, not silent.

At dt = 0.08 the shrinking central junction of the hexagonal scene crosses its limit ζ l/T
near l = 0.1 a, is thrown back and never collapses, and no guard fires (docs/ACCURACY.md,
docs/STABILITY.md); the run must say so, once.  At dt = 0.01 the same run makes its T1 with no
warning.
"""

import warnings
from pathlib import Path

import pytest

from t1taichi.errors import StabilityWarning
from t1taichi.scenes import load_scene
from tests.arch import ARCH

FIG2 = Path(__file__).resolve().parents[2] / "demos" / "scenes" / "fig2_authors.toml"


def _run(dt):
    scene = load_scene(FIG2, overrides={"protocol.dt": dt, "protocol.t_active": 150.0,
                                        "model.noise": 0.0, "run.arch": ARCH})
    sim = scene.simulation()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.run_protocol()
    sim.close()
    return sim, [w for w in caught if issubclass(w.category, StabilityWarning)]


@pytest.mark.slow
def test_dt_above_the_local_limit_warns_once_and_a_small_dt_does_not():
    sim, caught = _run(0.08)
    assert len(caught) == 1  # once per simulation, though the limit is crossed for long
    text = str(caught[0].message)
    assert "dt = 0.08" in text and "ζ l/T" in text and "docs/STABILITY.md" in text
    limit = float(text.split("down to ")[1].split(" t*")[0])
    assert 0.03 < limit < 0.08  # ≈ 0.05 at l = 0.06 a, T ≈ 1.17 (docs/ACCURACY.md)
    assert len(sim.events.array) == 0  # the outcome it warns about: no T1 at this dt
    sim, caught = _run(0.01)
    assert caught == []
    assert len(sim.events.array) > 0  # the T1 is made



def test_local_dt_error_option_stops_at_the_step_with_a_named_error():
    """RunOptions.local_dt = "error": the first step above ζ l/T stops the run, naming the
    junction; the state before it is kept.  P0 = 1 puts every junction of the regular patch
    under a tension T ≈ 2Γ(P − P0) ≈ 2.7 f*, so ζ l/T ≈ 0.23 t*."""
    import numpy as np

    from t1taichi import ModelParams, Protocol, RunOptions, Simulation
    from t1taichi.errors import SimulationError
    from t1taichi.mesh import hexagonal_patch

    params = ModelParams(noise=0.0, f_pull=0.0, l_T1=0.05, P0=1.0)
    sim = Simulation(hexagonal_patch(7, 7), params, Protocol(dt=0.35),
                     RunOptions(arch=ARCH, local_dt="error"))
    T = sim.tensions()
    limit = float(np.min(np.where(T > 0, sim.tissue.edge_lengths() / T, np.inf)))
    assert 0.1 < limit < 0.35
    x0 = sim.snapshot()["x"]
    with pytest.raises(SimulationError, match="local stability limit") as info:
        sim.run(steps=5)
    err = info.value
    assert err.kind == "local_dt" and err.step == 0 and sim.step == 0
    assert f"{limit:.3g} t* of junction {err.element}" in str(err)
    assert err.suggested_dt <= 0.9 * limit + 1e-12  # (or below a bulk limit at this state)
    np.testing.assert_array_equal(sim.snapshot()["x"], x0)
    sim.close()
