"""The paper's published behaviour on the full protocol (slow: a few minutes in all).

The hexagonal runs use the authors' Fig. 2 script parameters (demos/scenes/fig2_authors.toml),
which produced the published figures; docs/MODEL.md lists how the paper text's parameters
behave.
"""

from pathlib import Path

import numpy as np
import pytest

from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.analysis.summary import analyze, run_analysis
from t1taichi.events import FORWARD
from t1taichi.io import Recorder, open_trajectory
from t1taichi.runs import run_summary
from t1taichi.scenes import load_scene
from tests.arch import ARCH
from tests.shared_data import need

pytestmark = pytest.mark.slow
SCENES = Path(__file__).resolve().parents[1] / "demos" / "scenes"


def _run(tmp_path, name, **over):
    scene = load_scene(SCENES / "fig2_authors.toml", overrides=over)
    path = tmp_path / f"{name}.h5"
    sim = scene.simulation()
    with Recorder(path, every=100) as rec:
        sim.add_observer(rec)
        sim.run_protocol()
    return sim, scene, path


def test_passive_patch_makes_no_t1_and_extends_along_the_pull(tmp_path):
    sim, scene, path = _run(tmp_path, "passive", **{"model.beta": 0.0,
                                                     "protocol.t_active": 1600.0})
    assert run_summary(sim, scene)["n_t1"] == 0
    with open_trajectory(path) as traj:
        a = analyze(traj)
    assert a["eps_xx_minus_yy_400"] > 0


@pytest.fixture(scope="module")
def active_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("active")
    return [_run(tmp, f"seed{s}", **{"run.seed": s, "protocol.t_active": 420.0})
            for s in (1, 2, 3)]


def test_active_t1_of_the_central_junction(active_runs):
    central, times = 0, []
    for sim, scene, _ in active_runs:
        s = run_summary(sim, scene)
        if s["first_t1_central"]:
            central += 1
            times.append(s["first_t1_time"])
        ev = sim.events.array
        first = ev[(ev["kind"] == FORWARD) & (ev["t"] >= scene.protocol.t_pull)][:1]
        if len(first):
            lost, new = first["angle_junction_lost"][0], first["angle_junction_new"][0]
            # the lost junction lies along the pull (x), the new one across it
            assert min(lost, np.pi - lost) < np.radians(30)
            assert abs(new - np.pi / 2) < np.radians(35)
    assert central >= 2  # "in most seeds"
    # of the order of tau_v = 20 and tau_m = 100 after activation (paper: ~120 t*)
    assert all(20 < t < 400 for t in times)


def test_convergence_extension_and_strain_balance(active_runs):
    eps = []
    for _, _, path in active_runs:
        with open_trajectory(path) as traj:
            a = analyze(traj)
            series = run_analysis(traj).texture
        eps.append(a["eps_xx_minus_yy_400"])
        # V ≈ DU/Dt + P: the residual is small next to the plastic strain (Graner et al.)
        resid = np.abs(series.balance_residual()[-1]).max()
        plastic = np.abs(series.int_P[-1]).max()
        assert resid < 0.05 * max(plastic, 0.02) + 2e-3
    assert np.mean(eps) < 0  # converges along the pull, extends across it (paper ≈ −0.3)


def test_many_topology_changes_keep_the_mesh_valid():
    """The authors' random patch (per-face A0) at β = 0.6, f_pull = 0.2 with l_T1 = 0.05:
    about a thousand collapses and splits with validate() after every change."""
    from t1taichi.mesh import read_ajm_json

    data = need("ajm_random_40x40.json")
    t, extras = read_ajm_json(data, return_extras=True)
    t.l0[:] = t.edge_lengths()
    sim = Simulation(t, ModelParams(beta=0.6, f_pull=0.2, l_T1=0.05, k0=5.0),
                     Protocol(t_pull=30.0, t_active=100.0),
                     RunOptions(arch=ARCH, seed=1, validate_topology=True),
                     cell_params={"A0": extras["A0"], "P0": extras["P0"]})
    sim.run_protocol()
    assert len(sim.events) > 500
    sim.tissue.validate()
    f = sim.snapshot()
    assert np.all(np.isfinite(f["myosin"])) and np.all(np.isfinite(f["x"]))
    mact = np.bincount(f["edge_cells"][f["edge_cells"] >= 0],
                       f["myosin"][f["edge_cells"] >= 0], minlength=t.n_cells)
    # the pool bounds m_act near M = 6; the noise (sqrt(f dt)/tau_m per step) adds ~0.1
    assert mact.max() < sim.params.M + 1.0
