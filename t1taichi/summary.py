"""Run summaries: the numbers ``t1taichi run --json`` prints and sweeps tabulate."""

from __future__ import annotations

import numpy as np

from t1taichi.events import BACKWARD, COLLAPSE, FORWARD
from t1taichi.mesh import central_pair

__all__ = ["run_summary"]


def run_summary(sim, scene=None, wall_time=None, outputs=None) -> dict:
    """Summary of a finished run.

    Keys: ``steps``, ``t``, ``wall_time_s``, ``n_t1`` (forward T1s), ``n_collapse``,
    ``n_backward``, ``first_t1_time`` (time of the first forward T1 after activation, t*, or
    None), ``first_t1_central`` (whether it was the central junction of a hexagonal inclusion;
    None when there was no T1 or the scene has no central junction), ``seed``, ``outputs``.
    """
    ev = sim.events.array
    fwd = ev[ev["kind"] == FORWARD]
    t_act = sim.protocol.t_pull
    after = fwd[fwd["t"] >= t_act] if sim.phase == 2 else fwd[:0]
    first_time = float(after["t"][0] - t_act) if len(after) else None
    central = None
    pair = central_pair(scene.tissue if scene is not None else sim.tissue)
    if pair is not None and len(after):
        central = bool(set(int(c) for c in after["cells"][0][:2]) == set(pair))
    return {
        "scene": scene.name if scene is not None else None,
        "steps": int(sim.step),
        "t": float(sim.t),
        "wall_time_s": float(wall_time if wall_time is not None else sim.wall_time),
        "n_t1": int(len(fwd)),
        "n_collapse": int(np.count_nonzero(ev["kind"] == COLLAPSE)),
        "n_backward": int(np.count_nonzero(ev["kind"] == BACKWARD)),
        "first_t1_time": first_time,
        "first_t1_central": central,
        "seed": int(sim.options.seed),
        "outputs": dict(outputs or {}),
    }
