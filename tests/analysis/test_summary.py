"""``analyze()`` on synthetic trajectories (t1taichi/analysis/summary.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import expm

from t1taichi.analysis import analyze, run_analysis
from t1taichi.config import CellType
from t1taichi.errors import InputError

from .synthetic import FORWARD, FakeTrajectory, central_cells, events, honeycomb

DOCUMENTED = {"eps_xx_minus_yy", "eps_xx_minus_yy_400", "n_t1", "n_t1_filtered",
              "first_t1_time", "central_t1", "central_t1_any", "tau_c", "n_t1_active",
              "n_t1_active_filtered", "region", "t_pull", "balance_residual", "polarisation",
              "t1_histogram", "n_collapse", "n_backward", "eps_tot", "U", "int_P"}
T_PULL = 20.0
G_RATE = -2e-4          # ε_xx − ε_yy grows as 2 g (t − t_pull): convergence–extension


def _frames(t_end, dt=10.0):
    patch = honeycomb(3, 2)
    step = expm(np.diag([G_RATE, -G_RATE]) * dt)
    frames = []
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        frames.append(patch.frame(t, step=int(round(100 * t)), phase=1 if t < T_PULL else 2))
        patch.x = patch.x @ step.T
    return frames, central_cells(patch)


def _events(cells):
    a, b, c, d = cells
    return events([
        (30.0, FORWARD, (7, 8, 9, 10)),                  # flickers: cancelled
        (30.02, FORWARD, (9, 10, 7, 8)),
        (141.0, FORWARD, (a, b, c, d)),                   # the central T1, first net one
        (200.0, FORWARD, (11, 12, 13, 14)),
    ])


def test_analyze_keys_and_values():
    frames, cells = _frames(500.0)
    s = analyze(frames, _events(cells), t_pull=T_PULL)
    assert DOCUMENTED <= s.keys()
    json.dumps(s, allow_nan=False)                        # JSON-ready
    assert s["region"] == "central" and s["n_region_cells"] == 14
    # affine flow: ε is exact up to the Cayley rate, relative error (g Δt)²/12 ≈ 3e-7
    assert s["eps_xx_minus_yy"] == pytest.approx(2 * G_RATE * (500.0 - T_PULL), rel=1e-5)
    assert s["eps_xx_minus_yy_400"] == pytest.approx(2 * G_RATE * 400.0, rel=1e-5)
    assert (s["n_t1"], s["n_t1_filtered"]) == (4, 2)
    assert s["first_t1_time"] == pytest.approx(121.0)
    assert s["first_t1_time_raw"] == pytest.approx(10.0)
    assert s["central_t1"] is True and s["central_t1_any"] is True
    assert s["tau_c"] == pytest.approx(121.0)
    # no T1 in the frames, no rotation: only the Cayley rate's relative (g Δt)²/12 ≈ 3e-7 of ε
    assert s["balance_residual"] < 1e-7
    assert s["polarisation"]["texture"]["angle_deg"] == pytest.approx(90.0)  # narrower in x


def test_first_t1_elsewhere_is_not_central_and_short_run_has_no_400():
    frames, cells = _frames(400.0)
    a, b, c, d = cells
    ev = events([(100.0, FORWARD, (7, 8, 9, 10)), (150.0, FORWARD, (a, b, c, d))])
    s = analyze(frames, ev, t_pull=T_PULL)
    assert s["eps_xx_minus_yy_400"] is None              # 380 t* after activation only
    assert s["central_t1"] is False and s["central_t1_any"] is True
    assert s["tau_c"] == pytest.approx(130.0)
    s = analyze(frames, None, t_pull=T_PULL)
    assert s["central_t1"] is False and s["first_t1_time"] is None and s["n_t1"] == 0


def test_t_pull_from_config_then_phase():
    frames, _ = _frames(100.0)
    traj = FakeTrajectory(frames, events([]), {"protocol": {"t_pull": 40.0}})
    a = run_analysis(traj)
    assert (a.t_pull, a.t_pull_source) == (40.0, "config")
    assert a.texture.eps_tot[4] == pytest.approx(np.zeros((2, 2)), abs=1e-15)   # t = 40
    b = run_analysis(frames)
    assert (b.t_pull, b.t_pull_source) == (T_PULL, "phase")
    assert run_analysis(frames, t_pull=0.0).t_pull_source == "argument"


def test_random_patch_like_tissue_has_no_central_t1():
    frames, _ = _frames(30.0)
    for f in frames:
        f["cell_type"] = np.where(f["cell_type"] > CellType.PASSIVE, CellType.ACTIVE,
                                  CellType.PASSIVE).astype(np.int8)   # 14 active
    s = analyze(frames, t_pull=0.0)
    assert s["region"] == "active" and s["central_t1"] is None and s["central_pair"] is None


def test_bad_input():
    frames, _ = _frames(10.0)
    with pytest.raises(InputError, match="at least two"):
        analyze(frames[:1])
    with pytest.raises(InputError, match="not after"):
        analyze([frames[1], frames[0]])


def test_run_summary_names_mean_what_they_mean_in_analyze():
    """One definition of the T1 numbers (t1_summary): ``first_t1_time`` is flicker-filtered
    in the run summary as in ``analyze``, ``first_t1_time_raw`` is not."""
    from types import SimpleNamespace

    from t1taichi.config import Protocol
    from t1taichi.events import EventLog
    from t1taichi.runs import run_summary

    frames, cells = _frames(300.0)
    ev = _events(cells)
    s = analyze(frames, ev, t_pull=T_PULL)
    # the synthetic patch is no Tissue: its central pair comes from the frames
    sim = SimpleNamespace(events=EventLog(ev), protocol=Protocol(t_pull=T_PULL), step=30000,
                          t=300.0, wall_time=1.0, options=SimpleNamespace(seed=5),
                          central_pair=lambda tissue=None: tuple(cells[:2]))
    r = run_summary(sim, SimpleNamespace(name="fake", tissue=None))
    for key in ("n_t1", "n_collapse", "n_backward", "first_t1_time", "first_t1_time_raw"):
        assert r[key] == s[key], key
    assert r["first_t1_time"] == pytest.approx(121.0)
    assert r["first_t1_time_raw"] == pytest.approx(10.0)
    assert r["first_t1_central"] is True and s["central_t1"] is True
