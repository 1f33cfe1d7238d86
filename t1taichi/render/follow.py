"""A run's MP4 drawn while its trajectory is written, equal to the one drawn after the run.

A movie's view is fixed over the whole movie (:class:`~t1taichi.render.drawing.MovieView`):
it covers every frame and grows in steps, so it changes only when the tissue has grown by a
step.  :class:`FollowedMovie` draws and encodes the frames as they are committed, with the
view of the frames so far, and starts again from the first frame whenever the view grows;
after the run it draws the rest.  The movie is the same, frame for frame and byte for byte,
as :func:`~t1taichi.render.movie.render_frames` makes from the finished trajectory, and most
of it is made while the run steps, on the core the run leaves free.

:func:`follow_run` is the loop of the movie process (:mod:`t1taichi.render.job`): it waits for
the trajectory that the parent process starts writing, follows it (SWMR reads,
:meth:`~t1taichi.io.trajectory.Trajectory.refresh`) until the parent says that the run has
ended, and then finishes the movie.

Examples
--------
>>> with FrameRenderer((1024, 1024)) as r:                             # doctest: +SKIP
...     movie = FollowedMovie("run.mp4", r, fps=10)
...     movie.see(frames)                # the frames committed so far
...     movie.draw(frames[movie.drawn:]) # what is not drawn with the view so far
...     movie.finish()
"""

from __future__ import annotations

import os
import queue
import socket
from pathlib import Path

from t1taichi.errors import InputError
from t1taichi.render.drawing import MovieView, frame_bounds
from t1taichi.render.encode import Mp4Writer

__all__ = ["FollowedMovie", "follow_run"]

#: Seconds between looks for new frames while the movie has drawn every committed frame.
POLL_S = 0.05
#: Frames drawn between looks for new frames.
BATCH = 8


class FollowedMovie:
    """An MP4 made from frames that arrive in order while it is drawn.

    Parameters
    ----------
    out : str or path
        The ``.mp4``; written to a hidden file beside it and renamed by :meth:`finish`.
    renderer : FrameRenderer
        Draws the frames; its ``bounds`` are set to the view.
    fps : float

    Attributes
    ----------
    seen : int
        Frames taken into the view.
    drawn : int
        Frames drawn with the current view (the first ``drawn`` of them).
    restarts : int
        Times the view grew after frames had been drawn.
    """

    def __init__(self, out, renderer, fps):
        self.out = Path(out)
        self._part = self.out.with_name(f".{self.out.name}.{os.getpid()}.part")
        self._renderer = renderer
        self._fps = fps
        self._view = MovieView()
        self._writer = None
        self.seen = self.drawn = self.restarts = 0

    def see(self, frames):
        """Take the next frames into the view; if it grows, what was drawn is dropped."""
        grew = False
        for frame in frames:
            grew |= self._view.add(frame_bounds(frame))
            self.seen += 1
        if grew and self._writer is not None:
            self._writer.discard()
            self._writer = None
            self.drawn = 0
            self.restarts += 1

    def draw(self, frames, bar=None):
        """Draw and encode the next frames, ``seen`` ones from number ``drawn`` on."""
        for frame in frames:
            if self.drawn >= self.seen:
                raise RuntimeError("FollowedMovie.draw() of a frame not yet seen")
            if self._writer is None:
                self._renderer.bounds = self._view.bounds
                self._part.parent.mkdir(parents=True, exist_ok=True)
                self._writer = Mp4Writer(self._part, self._renderer.size, self._fps)
            self._writer.write(self._renderer.render_yuv(frame))
            self.drawn += 1
            if bar is not None:
                bar.set_postfix_str(f"t*={float(frame.get('t', 0.0)):.2f}", refresh=False)
                bar.update()

    def finish(self):
        """Finish the movie of the frames seen (all of them drawn) and put it in place.

        Returns
        -------
        pathlib.Path
        """
        if self.seen == 0:
            raise InputError("no frames to render")
        if self.drawn != self.seen:
            raise RuntimeError(f"FollowedMovie.finish() with {self.seen - self.drawn} "
                               "frames not drawn")
        self._writer.close()
        self._writer = None
        os.replace(self._part, self.out)
        return self.out

    def discard(self):
        """Stop, leaving nothing on disk."""
        if self._writer is not None:
            self._writer.discard()
            self._writer = None

    def reset(self):
        """Drop everything seen and drawn."""
        self.discard()
        self._view = MovieView()
        self.seen = self.drawn = 0


def file_id(path):
    """(device, inode) of a file, or None if there is none (the file an older run left at a
    trajectory's path, told from the one a new run puts there)."""
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _open_if_written_by(path, pid, skip):
    """The trajectory at ``path`` if process ``pid`` on this host writes it, else None.

    ``skip`` (a set of (device, inode)) holds the files found not to be, which are not
    opened again."""
    from t1taichi.io import open_trajectory

    found = file_id(path)
    if found is None or found in skip:
        return None
    try:
        traj = open_trajectory(path)
    except InputError:
        return None                 # not yet complete, or replaced meanwhile: look again
    attrs = traj.attrs
    if attrs.get("writer_host") == socket.gethostname() and attrs.get("writer_pid") == pid:
        return traj
    traj.close()
    skip.add(found)
    return None


def follow_run(path, writer_pid, movie, messages, progress, old=None):
    """Make ``movie`` while process ``writer_pid`` writes the trajectory ``path``.

    Should the live file fail to read (an :class:`~t1taichi.errors.InputError`), what was
    drawn is dropped and the whole movie is drawn after the run.

    Parameters
    ----------
    path : str or path
        The trajectory the run writes (it may not exist yet).
    writer_pid : int
        The process whose recorder writes it.
    movie : FollowedMovie
    messages : queue.Queue
        Receives the parent's line: the trajectory again when the run has ended and the
        file is closed, an empty string to stop.
    progress : callable
        ``progress(initial, total)``: the progress bar of the frames drawn after the run.
    old : (int, int), optional
        :func:`file_id` of the file at ``path`` before the run, which is not looked at.

    Returns
    -------
    bool
        Whether the movie was made (False: stopped, nothing written).
    """
    from t1taichi.io import open_trajectory

    path = Path(path)
    skip = set() if old is None else {tuple(old)}
    traj, line, lost = None, None, False
    try:
        while line is None:
            pending = traj is not None and movie.drawn < movie.seen
            try:
                line = messages.get(timeout=0 if pending else POLL_S)
            except queue.Empty:
                pass
            if line is not None or lost:
                continue
            if traj is None:
                traj = _open_if_written_by(path, writer_pid, skip)
                continue
            try:
                n = traj.refresh()
                if n > movie.seen:
                    movie.see(traj.frames(movie.seen, n))
                if movie.drawn < movie.seen:
                    movie.draw(traj.frames(movie.drawn, min(movie.seen, movie.drawn + BATCH)))
            except InputError:      # the live file could not be read: all of it after the run
                traj.close()
                traj, lost = None, True
                movie.reset()
    except BaseException:
        movie.discard()
        raise
    finally:
        if traj is not None:
            traj.close()
    if not line.strip():
        movie.discard()
        return False
    try:
        with open_trajectory(path) as final:
            n = len(final)
            if n < movie.seen:      # not the file followed: start afresh
                movie.reset()
            movie.see(final.frames(movie.seen, n))
            with progress(movie.drawn, n) as bar:
                movie.draw(final.frames(movie.drawn, n), bar)
        movie.finish()
    except BaseException:
        movie.discard()
        raise
    return True
