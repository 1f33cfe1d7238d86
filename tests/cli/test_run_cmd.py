"""`t1taichi run`, `render`, `info`: end to end, resume bit for bit, kill safety, errors."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from t1taichi.cli import main
from t1taichi.io import open_trajectory

SMALL = ["--set", "mesh.n_columns=7", "--set", "mesh.n_rows=7"]


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "t1taichi", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_run_json_summary_and_trajectory(tmp_path, capsys):
    out = tmp_path / "hex.h5"
    code = main(["run", "hex", *SMALL, "--t-pull", "2", "--t-active", "2", "--every", "50",
                 "-o", str(out), "--json", "--quiet"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("steps", "wall_time_s", "n_t1", "first_t1_time", "first_t1_central",
                "outputs"):
        assert key in summary
    assert summary["steps"] == 400 and summary["outputs"]["trajectory"] == str(out)
    with open_trajectory(out) as traj:
        assert len(traj) == 9 and list(traj.steps) == list(range(0, 401, 50))
        assert traj.config["model"]["beta"] == 0.8
        assert traj[0]["phase"] == 1 and traj[-1]["phase"] == 2


def test_last_state_of_each_phase_is_recorded(tmp_path):
    """Phases of 150 and 230 steps with a frame every 100 steps still end on file."""
    out = tmp_path / "ends.h5"
    assert main(["run", "hex", *SMALL, "--t-pull", "1.5", "--t-active", "2.3", "--every",
                 "100", "-o", str(out), "--quiet"]) == 0
    with open_trajectory(out) as traj:
        assert list(traj.steps) == [0, 100, 150, 200, 300, 380]
        assert [int(traj[i]["phase"]) for i in range(len(traj))] == [1, 1, 1, 2, 2, 2]


def test_adaptive_steps_from_the_command_line(tmp_path):
    """--dt-min: the step counter counts ticks of dt_min, --every steps of dt, and frames
    land on exact times."""
    out = tmp_path / "adaptive.h5"
    assert main(["run", "hex", *SMALL, "--t-pull", "1.6", "--t-active", "1.6", "--dt", "0.08",
                 "--dt-min", "0.01", "--every", "5", "-o", str(out), "--quiet"]) == 0
    with open_trajectory(out) as traj:
        assert list(traj.steps) == list(range(0, 321, 40))
        times = [float(traj[i]["t"]) for i in range(len(traj))]
        assert traj.config["protocol"]["dt_min"] == 0.01
    np.testing.assert_allclose(times, 0.4 * np.arange(9), rtol=0, atol=1e-12)


def test_a_json_mesh_runs_as_a_scene(tmp_path, capsys):
    from t1taichi.mesh import hexagonal_patch, write_ajm_json

    mesh = tmp_path / "small.json"
    write_ajm_json(hexagonal_patch(n_columns=7, n_rows=7), mesh)
    out = tmp_path / "small.h5"
    assert main(["run", str(mesh), "--t-pull", "1", "--t-active", "1", "-o", str(out),
                 "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    with open_trajectory(out) as traj:
        assert len(traj[-1]["cell_type"]) == 46 and summary["steps"] == 200


def _frames(path):
    with open_trajectory(path) as traj:
        return [traj[i] for i in range(len(traj))], traj.events


@pytest.mark.cpu_only
@pytest.mark.slow
def test_killed_run_is_readable_and_resume_is_bit_identical(tmp_path):
    args = ["run", "hex", *SMALL, "--t-pull", "10", "--t-active", "30", "--every", "20",
            "--seed", "4", "--quiet", "--json"]
    full = tmp_path / "full.h5"
    assert _cli(*args, "-o", str(full)).returncode == 0
    ref_frames, ref_events = _frames(full)
    part = tmp_path / "part.h5"
    proc = subprocess.Popen([sys.executable, "-m", "t1taichi", *args, "-o", str(part)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    n = 0
    while time.time() < deadline and proc.poll() is None:
        if part.exists():
            try:
                with open_trajectory(part) as traj:
                    n = len(traj)
            except Exception:  # noqa: BLE001 - the file may be mid-creation
                n = 0
            if n >= 20:
                break
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.skip("the run finished before it could be killed (machine too fast)")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed, _ = _frames(part)  # readable up to its last complete frame
    assert 20 <= len(killed) < len(ref_frames)
    for a, b in zip(killed, ref_frames, strict=False):
        assert np.array_equal(a["x"], b["x"])
    res = _cli(*args, "--resume", str(part))
    assert res.returncode == 0, res.stderr
    frames, events = _frames(part)
    assert len(frames) == len(ref_frames)
    for a, b in zip(frames, ref_frames, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            assert np.array_equal(a[key], b[key]), (a["step"], key)
    assert events.tobytes() == ref_events.tobytes()


def test_render_movie_and_vtk(tmp_path):
    out = tmp_path / "r.h5"
    assert main(["run", "hex", *SMALL, "--t-pull", "1", "--t-active", "1", "--every", "50",
                 "-o", str(out), "--quiet"]) == 0
    movie = tmp_path / "m.mp4"
    assert main(["render", str(out), "-o", str(movie), "--size", "256", "--backend", "mpl",
                 "--vtk", str(tmp_path / "vtk"), "--quiet"]) == 0
    assert movie.stat().st_size > 1000
    assert (tmp_path / "vtk" / "r_cells.pvd").exists()


@pytest.mark.parametrize("args, words", [
    (["run", "nosuchscene"], "neither a built-in scene"),
    (["run", "hex", "--beta", "-1"], "beta = -1.0 is out of range"),
    (["run", "hex", "--set", "model.tau_mm=3"], "did you mean 'tau_m'"),
    (["run", "hex", "--set", "modle.beta=3"], "did you mean 'model'"),
    (["render", "/nonexistent/x.h5", "-o", "x.mp4"], "no such file"),
])
def test_bad_input_exits_2_with_one_line(args, words):
    res = _cli(*args)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and "cuda" not in ln
             and "[Taichi]" not in ln]
    assert len(lines) == 1 and words in lines[0], res.stderr


def test_bad_scene_files(tmp_path):
    cases = {
        "unknown.toml": ("[model]\nbetta = 1\n", "did you mean 'beta'"),
        "type.toml": ("[model]\nbeta = \"big\"\n", "wrong type"),
        "range.toml": ("[protocol]\ndt = -1\n", "dt = -1.0 is out of range"),
        "mesh.toml": ("[mesh]\nsource = \"json\"\npath = \"missing.json\"\n", "not found"),
        "syntax.toml": ("[model\n", "invalid TOML"),
        "empty.toml": ("", "empty scene file"),
        "authors.toml": ("[mesh]\nsource = \"json\"\npath = \"data/ajm_random_40x40.json\"\n",
                         "eLife/Figure6/random_40x40_patch.json from "
                         "https://github.com/sknepneklab/ActiveJunctionModel (GPL-2.0"),
        "empty.json": ("", "empty file, not a mesh"),
        "nocells.json": ('{"mesh": {"vertices": [], "faces": []}}', "the mesh has no cells"),
    }
    for name, (text, words) in cases.items():
        (tmp_path / name).write_text(text)
        res = _cli("run", str(tmp_path / name), "-o", str(tmp_path / "o.h5"))
        assert res.returncode == 2, name
        assert words in res.stderr and "Traceback" not in res.stderr, (name, res.stderr)
        assert name in res.stderr, (name, res.stderr)


def test_corrupt_trajectory_is_refused(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not an hdf5 file at all")
    res = _cli("render", str(bad), "-o", str(tmp_path / "m.mp4"))
    assert res.returncode == 2 and "not an HDF5 file" in res.stderr


def test_info_json():
    res = _cli("info", "--json")
    assert res.returncode == 0
    facts = json.loads(res.stdout)
    assert facts["taichi"] == "1.7.4" and "x64" in facts["taichi_archs"]
    assert isinstance(facts["offscreen_rendering"], bool)
