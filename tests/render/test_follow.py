"""A movie drawn while its run goes on: the stepped view, restarts, the same bytes as after."""

import contextlib
import os
import queue
import threading
import time

import numpy as np
import pytest

from t1taichi.errors import InputError
from t1taichi.io import Trajectory, open_trajectory
from t1taichi.render import FrameRenderer, render_frames
from t1taichi.render.drawing import VIEW_STEP, MovieView, frame_bounds, movie_bounds
from t1taichi.render.follow import FollowedMovie, follow_run
from t1taichi.render.job import MovieProcess
from t1taichi.runs import start_run
from t1taichi.scenes import load_scene
from tests.render.test_render import moving_frames

SIZE = (160, 120)


def test_the_view_grows_only_on_the_side_passed_by_a_step():
    view = MovieView()
    assert view.add((0.0, 10.0, -2.0, 2.0)) and view.bounds == (0.0, 10.0, -2.0, 2.0)
    # inside: nothing changes, however long
    assert not any(view.add((1.0, 9.0, -1.0, 1.0)) for _ in range(5))
    assert view.add((-0.1, 9.0, -2.0, 2.5))         # passes the left and the top
    pad = VIEW_STEP * 10.0                          # of the larger extent, before growing
    assert view.bounds == pytest.approx((-0.1 - pad, 10.0, -2.0, 2.5 + pad))
    assert not view.add((-0.1 - 0.9 * pad, 10.0, -2.0, 2.5))  # within the step: no change


def test_movie_bounds_cover_every_frame_tight_where_none_passed():
    frames = moving_frames(12)                      # moves right by 0.1 a a frame
    bounds = np.array([frame_bounds(f) for f in frames])
    x0, x1, y0, y1 = movie_bounds(frames)
    assert x0 <= bounds[:, 0].min() and x1 >= bounds[:, 1].max()
    assert (x0, y0, y1) == (bounds[0, 0], bounds[:, 2].min(), bounds[:, 3].max())
    assert 0 < x1 - bounds[:, 1].max() <= VIEW_STEP * (x1 - x0)   # at most a step wider


def movie_bytes(frames, out, arrivals):
    """A FollowedMovie fed with the frames in the groups ``arrivals``, drawing as far as it
    can after each; returns the movie's bytes and the number of restarts."""
    with FrameRenderer(SIZE, backend="raster") as r:
        movie = FollowedMovie(out, r, fps=5)
        done = 0
        for n in arrivals:
            movie.see(frames[done:n])
            done = n
            movie.draw(frames[movie.drawn:n])
        movie.finish()
    return out.read_bytes(), movie.restarts


def test_a_followed_movie_is_the_movie_drawn_afterwards_byte_for_byte(tmp_path):
    """Frames arriving in groups (the view growing after some were drawn, so they are drawn
    again) make the same MP4 as render_frames of them all (in a folder it makes), and leave
    no other file."""
    frames = moving_frames(30)
    after = render_frames(frames, tmp_path / "after.mp4", size=SIZE, fps=5, backend="raster",
                          progress=False).read_bytes()
    followed, restarts = movie_bytes(frames, tmp_path / "new" / "followed.mp4",
                                     [3, 10, 11, 25, 30])
    assert restarts >= 1
    assert followed == after
    assert sorted(p.name for p in tmp_path.iterdir()) == ["after.mp4", "new"]
    assert [p.name for p in (tmp_path / "new").iterdir()] == ["followed.mp4"]


def test_a_discarded_movie_leaves_nothing(tmp_path):
    frames = moving_frames(4)
    with FrameRenderer(SIZE, backend="raster") as r:
        movie = FollowedMovie(tmp_path / "m.mp4", r, fps=5)
        movie.see(frames)
        movie.draw(frames)
        movie.discard()
    assert list(tmp_path.iterdir()) == []


def test_drawing_a_frame_not_seen_is_refused(tmp_path):
    frames = moving_frames(2)
    with FrameRenderer(SIZE, backend="raster") as r:
        movie = FollowedMovie(tmp_path / "m.mp4", r, fps=5)
        movie.see(frames[:1])
        with pytest.raises(RuntimeError, match="not yet seen"):
            movie.draw(frames)
        movie.discard()


SMALL = {"mesh.n_columns": 7, "mesh.n_rows": 7, "protocol.t_pull": 2.0,
         "protocol.t_active": 2.0, "record.every": 10}


def run(scene, out):
    sim, rec = start_run(scene, out)
    with rec:
        sim.run_protocol()
    sim.close()


def test_a_movie_process_following_a_run_makes_the_movie_drawn_afterwards(tmp_path):
    """... and not of the older trajectory at the same path, though this process wrote it."""
    out, movie = tmp_path / "run.h5", tmp_path / "run.mp4"
    run(load_scene("hex", overrides=dict(SMALL, **{"protocol.t_pull": 1.0})), out)
    scene = load_scene("hex", overrides=SMALL)
    with MovieProcess(movie, size=(128, 128), follow=out, progress=False) as job:
        time.sleep(3)                   # the child is looking at the path (if warm)
        run(scene, out)
        job.render(out)
        job.wait()
    with open_trajectory(out) as traj:
        after = render_frames(traj, tmp_path / "after.mp4", size=(128, 128), progress=False)
    assert movie.read_bytes() == after.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["after.mp4", "run.h5", "run.mp4"]


def test_render_must_name_the_trajectory_followed(tmp_path):
    job = MovieProcess(tmp_path / "m.mp4", follow=tmp_path / "a.h5")
    with pytest.raises(ValueError, match="follows"):
        job.render(tmp_path / "b.h5")
    job.cancel()


def test_a_cancelled_following_movie_writes_nothing(tmp_path):
    """Cancelled while it follows a run that has written frames: no movie, no part file."""
    out, movie = tmp_path / "run.h5", tmp_path / "run.mp4"
    scene = load_scene("hex", overrides=SMALL)
    job = MovieProcess(movie, size=(128, 128), follow=out, progress=False)
    run(scene, out)
    job.cancel()
    assert job._proc.returncode is not None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


@pytest.mark.parametrize("fails", [False, True])
def test_follow_run_draws_the_file_it_follows(tmp_path, monkeypatch, fails):
    """The loop of the movie process, in this process, on a file this process wrote: it
    opens the file, draws it a batch at a time and finishes after the parent's line; if the
    file cannot be read while it is followed, the movie is drawn after the run instead."""
    out = tmp_path / "run.h5"
    run(load_scene("hex", overrides=SMALL), out)
    if fails:
        def refresh(self):
            raise InputError(f"{self.path}: corrupt trajectory: refresh failed")
        monkeypatch.setattr(Trajectory, "refresh", refresh)
    with open_trajectory(out) as traj:
        n = len(traj)
    messages, bars = queue.Queue(), []

    def progress(initial, total):
        bars.append((initial, total))
        return contextlib.nullcontext()

    def end_of_run():            # once every frame is drawn (or at once, if the file fails)
        deadline = time.monotonic() + (0.5 if fails else 120)
        while movie.drawn < n and time.monotonic() < deadline:
            time.sleep(0.01)
        messages.put(f'{{"trajectory": "{out}"}}\n')

    with FrameRenderer(SIZE, backend="raster") as r:
        movie = FollowedMovie(tmp_path / "followed.mp4", r, fps=10)
        threading.Thread(target=end_of_run, daemon=True).start()
        assert follow_run(out, os.getpid(), movie, messages, progress)
    with open_trajectory(out) as traj:
        after = render_frames(traj, tmp_path / "after.mp4", size=SIZE, backend="raster",
                              progress=False)
    assert (tmp_path / "followed.mp4").read_bytes() == after.read_bytes()
    # drawn while "the run went on", unless the file failed
    assert bars == [(0 if fails else n, n)]
