"""``t1taichi.runs``: a scene's run into a file, afresh or resumed, and what is not resumable."""

import numpy as np
import pytest

from t1taichi.errors import InputError
from t1taichi.io import open_trajectory
from t1taichi.runs import NotResumable, run_to_file, start_run
from t1taichi.scenes import load_scene

SMALL = {"mesh.n_columns": 7, "mesh.n_rows": 7, "protocol.t_pull": 1.0,
         "protocol.t_active": 1.0, "record.every": 50}


def test_run_to_file_records_and_a_finished_run_resumes_to_the_same_file(tmp_path):
    scene = load_scene("hex", overrides=SMALL)
    path = tmp_path / "sub" / "hex.h5"
    sim = run_to_file(scene, path)
    assert sim.step == 200
    with open_trajectory(path) as traj:
        steps = list(traj.steps)
        last = traj.last_frame()
    assert steps == [0, 50, 100, 150, 200]
    sim, rec = start_run(scene, path, resume=True)   # nothing left to run
    assert sim.step == 200 and rec in sim.observers
    with rec:
        sim.run_protocol()
    sim.close()
    with open_trajectory(path) as traj:
        assert list(traj.steps) == steps
        assert np.array_equal(traj.last_frame()["x"], last["x"])


def test_what_cannot_be_resumed(tmp_path):
    scene = load_scene("hex", overrides=SMALL)
    with pytest.raises(NotResumable, match="no such file"):
        start_run(scene, tmp_path / "missing.h5", resume=True)
    assert issubclass(NotResumable, InputError)   # the CLI's exit status 2
    other = tmp_path / "other.h5"
    run_to_file(load_scene("hex", overrides={**SMALL, "mesh.n_columns": 9}), other)
    with pytest.raises(InputError, match="other cells"):
        start_run(scene, other, resume=True)
