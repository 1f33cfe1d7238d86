"""A simulation in the spatial numbering (RunOptions.layout, t1taichi.mesh.layout)."""

import numpy as np
import pytest

from t1taichi import ModelParams, RunOptions, Simulation
from t1taichi.errors import ConfigError
from t1taichi.mesh import random_patch
from tests.arch import ARCH

PARAMS = ModelParams(beta=0.8, f_pull=0.1, noise=0.0)


def _run(layout, steps=300, **kw):
    sim = Simulation(random_patch(60, seed=1), PARAMS,
                     options=RunOptions(arch=ARCH, layout=layout), **kw)
    sim.run(steps=steps // 2)
    sim.set_phase(2)
    sim.run(steps=steps - steps // 2)
    return sim


@pytest.mark.slow
def test_a_renumbered_run_is_the_same_run():
    # noise off: the numbering changes only the order of floating-point sums
    a, b = _run("input"), _run("spatial")
    assert a.renumbering is None
    order = b.renumbering
    assert not np.array_equal(order.cells, np.arange(len(order.cells)))
    assert len(a.events) == len(b.events)
    fa, fb = a.snapshot(), b.snapshot()
    assert np.allclose(fb["x"], fa["x"][order.vertices], rtol=0, atol=1e-9)
    assert np.allclose(fb["l0"], fa["l0"][order.junctions], rtol=0, atol=1e-9)
    assert np.allclose(fb["myosin"], fa["myosin"][order.junctions], rtol=0, atol=1e-9)
    a.close()
    b.close()


def test_auto_renumbers_large_meshes_only(monkeypatch):
    import t1taichi.engine.device as device

    t = random_patch(60, seed=1)
    opts = RunOptions(arch=ARCH)
    small = Simulation(t, PARAMS, options=opts)
    assert small.renumbering is None
    small.close()
    monkeypatch.setattr(device, "SERIAL_MAX_CELLS", 50)
    large = Simulation(t, PARAMS, options=opts)
    assert large.renumbering is not None
    assert np.array_equal(large.tissue.cell_type, t.cell_type[large.renumbering.cells])
    large.close()
    kept = Simulation(t, PARAMS, options=RunOptions(arch=ARCH, layout="input"))
    assert kept.renumbering is None
    kept.close()


def test_per_cell_parameters_follow_the_cells():
    t = random_patch(60, seed=1)
    beta = np.linspace(0.1, 0.9, t.n_cells)
    sim = Simulation(t, PARAMS, options=RunOptions(arch=ARCH, layout="spatial"),
                     cell_params={"beta": beta})
    assert np.array_equal(sim.cell_params["beta"], beta[sim.renumbering.cells])
    sim.close()
    with pytest.raises(ValueError, match=r"cell_params\['beta'\] must be 60"):
        Simulation(t, PARAMS, options=RunOptions(arch=ARCH, layout="spatial"),
                   cell_params={"beta": beta[:10]})


def test_a_packed_ensemble_keeps_its_numbering():
    t = random_patch(60, seed=1)
    copies = (np.zeros(t.n_cells, np.int32), np.array([3]))
    with pytest.raises(ConfigError, match="packed ensemble"):
        Simulation(t, PARAMS, options=RunOptions(arch=ARCH, layout="spatial"), copies=copies)


def test_the_central_pair_is_found_in_the_new_numbering():
    from t1taichi.mesh import central_pair, hexagonal_patch

    t = hexagonal_patch()
    sim = Simulation(t, PARAMS, options=RunOptions(arch=ARCH, layout="spatial"))
    pair = sim.central_pair(t)
    assert pair == central_pair(sim.tissue) and pair != central_pair(t)
    assert np.array_equal(sim.renumbering.cells[list(pair)], central_pair(t))
    sim.close()
