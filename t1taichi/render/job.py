"""A run's movie made by a child process that starts with the run.

:class:`MovieProcess` starts ``python -m t1taichi.render.job`` before the run.  While the run
steps (on one core for a small tissue) the child starts Python and Taichi, loads the raster
kernel and draws a warm-up frame.  For an MP4 of a run's trajectory (``follow``) it then
follows the trajectory as the run commits its frames and draws the movie meanwhile, on the
free core and at a lower priority than the run (:mod:`t1taichi.render.follow`: drawn again
from the start whenever the view grows, equal to the movie drawn after the run).  When the
run has ended, :meth:`MovieProcess.render` tells the child, which draws what is left (all of
it, without ``follow`` or for PNG frames) while the parent goes on (with the summary figure,
say); :meth:`MovieProcess.wait` waits for the movie.

The child takes its options as JSON on its command line and reads one line on its standard
input: ``{"trajectory": PATH}`` renders that file, now complete; an empty line or the end of
the input (the parent stopped, or was killed) makes it exit without writing anything.  It
reports on its standard error (its progress, and its error as one line) and exits with 0, 2
for a bad input (:class:`~t1taichi.errors.UserError`) or 130 when interrupted or terminated.

Examples
--------
>>> with MovieProcess("out/run.mp4", fps=10, follow="out/run.h5") as movie:  # doctest: +SKIP
...     sim = run_to_file(scene, "out/run.h5")   # meanwhile, the movie is drawn
...     movie.render("out/run.h5")
...     make_summary()                           # meanwhile, the rest of it
...     movie.wait()
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

from t1taichi.errors import InputError, UserError
from t1taichi.render.follow import file_id
from t1taichi.render.movie import BACKENDS, COLORS, FILLS, check_output

__all__ = ["MovieProcess", "MovieError"]

#: Seconds a cancelled child is given to exit before it is killed.
_CANCEL_WAIT_S = 10
#: Niceness the child adds to its own while it follows a run, so that it takes only the
#: CPU time that the run leaves.
FOLLOW_NICE = 10


class MovieError(UserError, RuntimeError):
    """The movie process failed; its own message is on the standard error above."""


class MovieProcess:
    """A movie rendered by a child process (see the module docstring).

    Parameters
    ----------
    out : str or path
        ``.mp4`` file or a directory for PNG frames (checked now, before the run).
    color, fill, size, fps, backend
        As for :func:`~t1taichi.render.movie.render_frames`; ``size`` is one int (square) or
        (width, height).
    arch : {"auto", "cpu", "gpu"}
        Taichi arch of the child (the run's, so that ``backend="auto"`` takes GGUI where the
        run is on a GPU).
    progress : bool
        The child's progress on stderr (of the frames drawn after the run).
    follow : str or path, optional
        The trajectory that this process is about to write: an MP4 is drawn while it is
        written (see the module docstring).  :meth:`render` must then name it.

    Raises
    ------
    InputError
        If the output, size, fps, colour, fill or backend is not accepted.
    """

    def __init__(self, out, color="myosin", fill="type", size=1024, fps=10, backend="auto",
                 arch="auto", progress=True, follow=None):
        size = (size, size) if isinstance(size, int) else tuple(size)
        out, size = check_output(out, size, fps)
        for name, value, accepted in (("color", color, COLORS), ("fill", fill, FILLS),
                                      ("backend", backend, BACKENDS)):
            if value not in accepted:
                raise InputError(f"{name} must be one of {accepted}, not {value!r}")
        self.out = out
        self.follow = None if follow is None else Path(follow).resolve()
        spec = dict(out=str(out), color=color, fill=fill, size=list(size), fps=fps,
                    backend=backend, arch=arch, progress=bool(progress),
                    follow=None if follow is None else str(self.follow),
                    writer_pid=os.getpid(),
                    # the file there now is an older one (the run replaces it)
                    old=None if follow is None else file_id(self.follow))
        # the child imports this very package, wherever the parent found it
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        self._proc = subprocess.Popen([sys.executable, "-m", "t1taichi.render.job",
                                       json.dumps(spec)], stdin=subprocess.PIPE, text=True,
                                      env=env)
        self._started = False

    def render(self, trajectory):
        """Render the movie of a trajectory that is complete on file (returns at once).

        Parameters
        ----------
        trajectory : str or path
            The HDF5 trajectory, closed by its writer (the one followed, if any).

        Raises
        ------
        ValueError
            If it is not the trajectory followed.
        """
        if self.follow is not None and Path(trajectory).resolve() != self.follow:
            raise ValueError(f"render({str(trajectory)!r}) of a movie that follows "
                             f"{str(self.follow)!r}")
        self._send(json.dumps({"trajectory": str(trajectory)}))
        self._started = True

    def wait(self):
        """Wait for the movie.

        Returns
        -------
        pathlib.Path
            The movie (or PNG directory).

        Raises
        ------
        MovieError
            If the child failed.
        """
        if not self._started:
            raise RuntimeError("MovieProcess.wait() before render()")
        code = self._proc.wait()
        if code != 0:
            raise MovieError(f"the movie {str(self.out)!r} was not made (its process exited "
                             f"with status {code}; its message is above)")
        return self.out

    def cancel(self):
        """Stop the child.  Before :meth:`render` it writes nothing; while it renders, an MP4
        that follows a run is not written, and otherwise ffmpeg finishes the movie with the
        frames it has been given."""
        if self._proc.poll() is None:
            if not self._started:
                self._send("")
            else:
                self._proc.terminate()
            try:
                self._proc.wait(timeout=_CANCEL_WAIT_S)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()

    def _send(self, line):
        try:
            self._proc.stdin.write(line + "\n")
            self._proc.stdin.close()
        except (BrokenPipeError, OSError):  # the child has already exited; wait() says how
            pass

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is not None or not self._started:
            self.cancel()
        return False


def _warm_frame():
    """A one-cell frame: drawing it loads every kernel and font that a movie frame uses."""
    import numpy as np

    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]])
    return dict(x=x, f_ext=np.array([[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                vertex_pull=np.array([1, 0, 0], np.int8),
                cell_offsets=np.array([0, 3]), cell_vertices=np.array([0, 1, 2], np.int32),
                cell_type=np.array([0], np.int8),
                edge_vertices=np.array([[0, 1], [1, 2], [2, 0]], np.int32),
                edge_cells=np.array([[0, -1], [0, -1], [0, -1]], np.int32),
                myosin=np.full((3, 2), 0.5), tension=np.zeros(3), t=0.0, step=0, phase=1)


def _child(spec):
    """The child's work (see the module docstring); returns its exit status."""
    from t1taichi.engine import runtime
    from t1taichi.render.movie import FrameRenderer, movie_progress, render_frames

    mp4 = spec["out"].lower().endswith(".mp4")
    follow = spec.get("follow") if mp4 else None
    if follow and hasattr(os, "nice"):
        os.nice(FOLLOW_NICE)
    messages = queue.Queue()
    threading.Thread(target=lambda: messages.put(sys.stdin.readline()), daemon=True).start()
    runtime.init(arch=spec["arch"])
    size = tuple(spec["size"])
    options = dict(color=spec["color"], fill=spec["fill"], backend=spec["backend"])
    with FrameRenderer(size, **options) as renderer:
        (renderer.render_yuv if mp4 else renderer.render)(_warm_frame())
        if follow:
            from t1taichi.render.follow import FollowedMovie, follow_run

            label = f"render ({renderer.backend})"
            follow_run(follow, spec["writer_pid"],
                       FollowedMovie(spec["out"], renderer, spec["fps"]), messages,
                       lambda initial, total: movie_progress(spec["progress"], total, label,
                                                             initial),
                       old=spec["old"])
            return 0
    line = messages.get()
    if not line.strip():
        return 0
    from t1taichi.io import open_trajectory

    with open_trajectory(json.loads(line)["trajectory"]) as traj:
        render_frames(traj, spec["out"], size=size, fps=spec["fps"],
                      progress=spec["progress"], **options)
    return 0


def _terminated(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Entry point of ``python -m t1taichi.render.job SPEC`` (SPEC: the options as JSON)."""
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGTERM, _terminated)
    try:
        return _child(json.loads(argv[0]))
    except UserError as err:
        print(f"t1taichi movie: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    status = main()
    # the movie is closed and nothing else is left to clean up: skip the interpreter's
    # teardown (Taichi's takes ~0.13 s), which the parent would wait for
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
