"""`run --movie`: the movie made by a child process started with the run, and its errors."""

import subprocess
import sys
import time

import numpy as np
import pytest

from t1taichi.cli import main
from t1taichi.errors import InputError
from t1taichi.io import open_trajectory
from t1taichi.render import FrameRenderer
from t1taichi.render.drawing import movie_bounds
from t1taichi.render.job import MovieError, MovieProcess

SMALL = ["--set", "mesh.n_columns=7", "--set", "mesh.n_rows=7", "--t-pull", "1",
         "--t-active", "1", "--every", "25"]


def decoded(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def test_run_movie_has_a_frame_per_recorded_frame_drawn_as_rendered(tmp_path, capsys):
    out, movie = tmp_path / "run.h5", tmp_path / "run.mp4"
    assert main(["run", "hex", *SMALL, "-o", str(out), "--movie", str(movie), "--set",
                 "render.size=256", "--quiet"]) == 0
    assert str(movie) in capsys.readouterr().out
    with open_trajectory(out) as traj:
        frames = list(traj)
    pictures = decoded(movie)
    assert len(pictures) == len(frames) == 9
    with FrameRenderer((256, 256), bounds=movie_bounds(frames), backend="raster") as r:
        drawn = r.render(frames[-1]).astype(int)
    err = np.abs(pictures[-1].astype(int) - drawn).max(axis=2)
    # H.264 at CRF 18 is lossy along sharp edges only (see test_render's MP4 checks)
    assert np.median(err) <= 6 and np.mean(err > 40) < 0.05


@pytest.mark.parametrize("kwargs, words", [
    (dict(out="movie.avi"), "must be a .mp4 file or a directory"),
    (dict(out="m.mp4", size=(101, 100)), "even width and height"),
    (dict(out="m.mp4", color="pink"), "color must be one of"),
    (dict(out="m.mp4", fps=0), "fps must be positive"),
])
def test_bad_options_are_refused_before_any_process_starts(kwargs, words, tmp_path):
    kwargs["out"] = tmp_path / kwargs["out"]
    with pytest.raises(InputError, match=words):
        MovieProcess(**kwargs)


def test_bad_movie_path_stops_the_run_before_it_starts(tmp_path):
    out = tmp_path / "r.h5"
    res = subprocess.run([sys.executable, "-m", "t1taichi", "run", "hex", *SMALL, "-o",
                          str(out), "--movie", str(tmp_path / "m.webm")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 2 and "must be a .mp4 file or a directory" in res.stderr
    assert not out.exists()


def test_a_cancelled_movie_writes_nothing(tmp_path):
    """A run that fails stops the child (told to, or killed if it is still starting after
    10 s, as with a cold kernel cache): it has exited and written nothing."""
    movie = tmp_path / "m.mp4"
    t0 = time.perf_counter()
    with pytest.raises(KeyError), MovieProcess(movie) as job:
        raise KeyError("the run failed")
    assert job._proc.returncode is not None and not movie.exists()
    assert time.perf_counter() - t0 < 60


def test_a_failed_movie_says_so(tmp_path, capfd):
    job = MovieProcess(tmp_path / "m.mp4")
    job.render(tmp_path / "missing.h5")
    with pytest.raises(MovieError, match="exited with status 2"):
        job.wait()
    err = capfd.readouterr().err
    assert "t1taichi movie: error:" in err and "missing.h5" in err
    assert "Traceback" not in err


def test_the_child_exits_when_its_parent_goes_away(tmp_path):
    """A parent killed during the run closes the child's input: it exits, writing nothing."""
    movie = tmp_path / "m.mp4"
    job = MovieProcess(movie)
    job._proc.stdin.close()                      # what the end of a killed parent leaves
    assert job._proc.wait(timeout=300) == 0
    assert not movie.exists()
