"""Subprocess of case (b): the active phase in f32 (Taichi has one precision per process).

    python -m benchmarks.accuracy.f32_worker JOB.pkl OUT.pkl

``JOB.pkl`` holds the initial tissue, the parameters, the time steps, the horizon and the
integrators; ``OUT.pkl`` receives one :func:`~benchmarks.accuracy.hex_deterministic.sample_run`
result per (integrator, dt), with the states converted to float64.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path


def main(argv=None) -> None:
    from benchmarks.accuracy.hex_deterministic import sample_run
    from t1taichi.config import ModelParams

    job_path, out_path = (argv or sys.argv[1:])[:2]
    job = pickle.loads(Path(job_path).read_bytes())
    params = ModelParams.from_dict(job["params"])
    runs = []
    for integ in job["integrators"]:
        for dt in job["dts"]:
            r = sample_run(job["tissue"], params, integ, dt, 2, job["t_end"],
                           precision="f32")
            r.update(integrator=integ, dt=dt)
            runs.append(r)
    Path(out_path).write_bytes(pickle.dumps(runs))


if __name__ == "__main__":
    main()
