"""Cost of T1 handling: µs/step with T1s happening versus the same run with T1s impossible.

    python -m benchmarks.topology

Hexagonal scene (the authors' Fig. 2 parameters): the first 300 t* after activation, which
contain the central junction's collapse, its T1 and the flicker around it.  Random patch (the
authors' 615-cell mesh with its per-face A0, β = 0.6, f_pull = 0.2, l_T1 = 0.05): 100 t* of
heavy four-fold flicker.  Both start from the same pulled state; "off" runs with
``RunOptions(topology=False)`` (detection compiled out); "on" with T1s handled as shipped
(collapses and backward splits of interior junctions in the kernels), "on_host" with every
topology change a host pass (``device_t1=False``), all three in the same process, timed in
interleaved chunks of the same steps.  Events
and host entries are counted over the timed steps only.  ``host_entry_ms`` is the extra time
per host entry of the shipped path, (on − off) µs/step × steps / entries: the T1 pass itself,
the redone step and the restarted kernel (null below 100 entries: noise).  Writes
``benchmarks/results/topology.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from benchmarks.machine import machine
from t1taichi import ModelParams, Protocol, RunOptions, Simulation
from t1taichi.mesh import read_ajm_json
from t1taichi.scenes import load_scene

ROOT = Path(__file__).resolve().parents[1]

#: host_entry_ms is given only for runs with at least this many host entries.
MIN_ENTRIES = 100


def timed(make, steps, chunks=5):
    """µs/step of the three configurations over the same ``steps`` from the same state, run
    in interleaved chunks (so that the machine's load drifts alike for all three)."""
    configs = (("on", True, True), ("on_host", True, False), ("off", False, True))
    sims, start, wall = {}, {}, {}
    for label, topo, device in configs:
        sim = make(topo, device)
        sim.run(steps=200)  # compile
        sim.warm_up_topology()
        sims[label] = sim
        start[label] = (len(sim.events), sim.t1pass.host_entries)
        wall[label] = 0.0
    for _ in range(chunks):
        for label, sim in sims.items():
            t0 = time.perf_counter()
            sim.run(steps=steps // chunks)
            wall[label] += time.perf_counter() - t0
    n = chunks * (steps // chunks)
    out = {label: {"us_per_step": wall[label] / n * 1e6,
                   "events": len(sim.events) - start[label][0],
                   "host_entries": sim.t1pass.host_entries - start[label][1]}
           for label, sim in sims.items()}
    out["overhead"] = out["on"]["us_per_step"] / out["off"]["us_per_step"]
    out["overhead_host_path"] = out["on_host"]["us_per_step"] / out["off"]["us_per_step"]
    entries = out["on"]["host_entries"]
    extra_us = (out["on"]["us_per_step"] - out["off"]["us_per_step"]) * n
    # with a handful of entries the difference is timing noise, not their cost
    out["host_entry_ms"] = extra_us / entries / 1e3 if entries >= MIN_ENTRIES else None
    return out


def hex_case(topo, device):
    scene = load_scene(ROOT / "demos" / "scenes" / "fig2_authors.toml",
                       overrides={"run.topology": topo, "run.device_t1": device})
    sim = scene.simulation()
    sim.run(steps=scene.protocol.n_pull_steps())
    sim.set_phase(2)
    return sim


def random_case(topo, device):
    t, ex = read_ajm_json(ROOT.parent / "shared" / "data" / "ajm_random_40x40.json",
                          return_extras=True)
    t.l0[:] = t.edge_lengths()
    sim = Simulation(t, ModelParams(beta=0.6, f_pull=0.2, l_T1=0.05, k0=5.0),
                     Protocol(), RunOptions(arch="cpu", seed=1, topology=topo, device_t1=device),
                     cell_params={"A0": ex["A0"], "P0": ex["P0"]})
    sim.run(t=30.0)
    sim.set_phase(2)
    return sim


def main(argv=None):
    ap = argparse.ArgumentParser(prog=f"python -m {__spec__.name}",
                                 description=__doc__.splitlines()[0])
    ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    res = {"hex_300t": timed(hex_case, 30_000), "random615_100t": timed(random_case, 10_000)}
    res["machine"] = {**machine(), "load_before": load0, "load_after": os.getloadavg()[0]}
    out = ROOT / "benchmarks" / "results" / "topology.json"
    out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
