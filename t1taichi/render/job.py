"""A run's movie made by a child process that starts with the run and renders after it.

A movie's view is fixed over the whole movie, to bounds that cover every frame, so it can be
drawn only once the run has ended.  :class:`MovieProcess` starts ``python -m
t1taichi.render.job`` before the run: while the run steps (on one core for a small tissue)
the child starts Python and Taichi, loads the raster kernel and draws a warm-up frame, then
waits.  When the run has ended, :meth:`MovieProcess.render` lets it go, and it renders the
trajectory with :func:`~t1taichi.render.movie.render_frames` while the parent goes on (with
the summary figure, say); :meth:`MovieProcess.wait` waits for the movie.

The child takes its options as JSON on its command line and reads one line on its standard
input: ``{"trajectory": PATH}`` renders that file; an empty line or the end of the input (the
parent stopped, or was killed) makes it exit without writing anything.  It reports on its
standard error (its progress, and its error as one line) and exits with 0, 2 for a bad input
(:class:`~t1taichi.errors.UserError`) or 130 when interrupted.

Examples
--------
>>> with MovieProcess("out/run.mp4", fps=10) as movie:               # doctest: +SKIP
...     sim = run_to_file(scene, "out/run.h5")
...     movie.render("out/run.h5")
...     make_summary()                       # meanwhile, the movie renders
...     movie.wait()
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from t1taichi.errors import InputError, UserError
from t1taichi.render.movie import BACKENDS, COLORS, FILLS, check_output

__all__ = ["MovieProcess", "MovieError"]

#: Seconds a cancelled child is given to exit before it is killed.
_CANCEL_WAIT_S = 10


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
        The child's progress on stderr.

    Raises
    ------
    InputError
        If the output, size, fps, colour, fill or backend is not accepted.
    """

    def __init__(self, out, color="myosin", fill="type", size=1024, fps=10, backend="auto",
                 arch="auto", progress=True):
        size = (size, size) if isinstance(size, int) else tuple(size)
        out, size = check_output(out, size, fps)
        for name, value, accepted in (("color", color, COLORS), ("fill", fill, FILLS),
                                      ("backend", backend, BACKENDS)):
            if value not in accepted:
                raise InputError(f"{name} must be one of {accepted}, not {value!r}")
        self.out = out
        spec = dict(out=str(out), color=color, fill=fill, size=list(size), fps=fps,
                    backend=backend, arch=arch, progress=bool(progress))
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
            The HDF5 trajectory, closed by its writer.
        """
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
        """Stop the child.  Before :meth:`render` it writes nothing; while it renders, ffmpeg
        finishes the movie with the frames it has been given."""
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
    from t1taichi.render.movie import FrameRenderer, render_frames

    runtime.init(arch=spec["arch"])
    size = tuple(spec["size"])
    with FrameRenderer(size, color=spec["color"], fill=spec["fill"],
                       backend=spec["backend"]) as warm:
        if spec["out"].lower().endswith(".mp4"):
            warm.render_yuv(_warm_frame())
        else:
            warm.render(_warm_frame())
    line = sys.stdin.readline()
    if not line.strip():
        return 0
    from t1taichi.io import open_trajectory

    with open_trajectory(json.loads(line)["trajectory"]) as traj:
        render_frames(traj, spec["out"], color=spec["color"], fill=spec["fill"], size=size,
                      fps=spec["fps"], backend=spec["backend"], progress=spec["progress"])
    return 0


def main(argv=None):
    """Entry point of ``python -m t1taichi.render.job SPEC`` (SPEC: the options as JSON)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        return _child(json.loads(argv[0]))
    except UserError as err:
        print(f"t1taichi movie: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
