"""Pieces shared by the accuracy cases: order fits, run options, the hexagonal scene, runs.

Every case measures, for each integrator of ``RunOptions.integrator`` and a ladder of time
steps, an error against a reference solution and the wall time of the run after warm-up
(compilation excluded).  Orders are least-squares slopes of log(error) against log(dt).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
#: The integrators of ``RunOptions.integrator``, in the order they are reported.
INTEGRATORS = ("euler", "exp", "heun")
#: The scene of cases (b)-(d): the authors' Fig. 2 script (l_T1 = 0.05, k0 = 5, A0 = 2.598),
#: the one in which the hexagonal inclusion makes its central T1 (docs/MODEL.md).
SCENE_FILE = ROOT / "demos" / "scenes" / "fig2_authors.toml"


def fit_order(dts, errors, floor: float = 0.0) -> float | None:
    """Convergence order: least-squares slope of log(error) against log(dt).

    Parameters
    ----------
    dts, errors : (n,) array_like
        Time steps (t*) and the errors measured at them.
    floor : float
        Errors at or below this value (the reference's own accuracy, rounding) are left out,
        as are non-finite ones (unstable runs).

    Returns
    -------
    float or None
        The slope, or None with fewer than two usable points.
    """
    dts = np.asarray(dts, dtype=np.float64)
    errors = np.asarray(errors, dtype=np.float64)
    ok = np.isfinite(errors) & (errors > floor)
    if np.count_nonzero(ok) < 2:
        return None
    slope = np.polyfit(np.log(dts[ok]), np.log(errors[ok]), 1)[0]
    return float(slope)


def pairwise_orders(dts, errors) -> list:
    """Local orders log(e_i / e_{i+1}) / log(dt_i / dt_{i+1}) between neighbouring steps
    (None where an error is not finite and positive)."""
    out = []
    for i in range(len(dts) - 1):
        a, b = errors[i], errors[i + 1]
        if all(x is not None and math.isfinite(x) and x > 0 for x in (a, b)):
            out.append(math.log(a / b) / math.log(dts[i] / dts[i + 1]))
        else:
            out.append(None)
    return out


def finite_or_none(x):
    """JSON-safe float: None for NaN or infinity."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def threads() -> int | None:
    """Taichi CPU threads for this study: 1 (the machine is shared), unless the process's
    runtime is already initialised with another setting (e.g. inside the test suite)."""
    from t1taichi.engine import runtime

    cur = runtime.current()
    return 1 if cur is None else cur.threads


def run_options(integrator: str, *, substeps: int = 1, topology: bool = True,
                precision: str = "f64", max_move: float = 5.0):
    """``RunOptions`` of one accuracy run (CPU, serial engine, one thread).

    ``max_move`` is the scene's (5 l_T1): the guard should stop only a really unstable step,
    not the coarse steps of the ladder.
    """
    from t1taichi import RunOptions

    return RunOptions(arch="cpu", precision=precision, engine="serial", threads=threads(),
                      integrator=integrator, noise_substeps=substeps, topology=topology,
                      max_move=max_move)


def hex_scene(**model_overrides):
    """The hexagonal inclusion of ``SCENE_FILE`` with some model parameters replaced."""
    from t1taichi.scenes import load_scene

    scene = load_scene(SCENE_FILE)
    if model_overrides:
        scene.params = scene.params.replace(**model_overrides)
    return scene


def pulled_tissue(scene, t_pull: float, dt_pull: float):
    """The tissue after the deterministic pull phase (β = 0, l0 frozen, no noise), forward
    Euler as in the authors' script: the common initial state of the active-phase runs."""
    from t1taichi import Simulation

    sim = Simulation(scene.tissue, scene.params.replace(noise=0.0),
                     options=run_options("euler"))
    sim.set_phase(1, dt_pull)
    sim.run(steps=steps_for(t_pull, dt_pull))
    sim.sync_host()
    tissue = sim.tissue.copy()
    sim.close()
    return tissue


def warm_up(make_sim, steps: int = 3) -> None:
    """Compile the kernels a run will use (a throw-away simulation of the same features and
    the same pooled device state), so that the timed run excludes compilation."""
    sim = make_sim()
    sim.run(steps=steps)
    sim.snapshot()
    sim.close()


def steps_for(t: float, dt: float) -> int:
    """Steps to advance by t at dt (the ladders are chosen so that this is exact)."""
    n = int(round(t / dt))
    if abs(n * dt - t) > 1e-9 * max(1.0, t):
        raise ValueError(f"t = {t} is not a whole number of steps of dt = {dt}")
    return n


class Stopwatch:
    """Accumulates the wall time of the timed sections of a run."""

    def __init__(self):
        self.total = 0.0

    def __enter__(self):
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.total += time.perf_counter() - self._t0
        return False


def machine_load() -> float | None:
    """The 1-minute load average (None where unknown)."""
    try:
        import os

        return float(os.getloadavg()[0])
    except OSError:
        return None
