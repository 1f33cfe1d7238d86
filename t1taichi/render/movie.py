"""Frames to pictures, PNG directories and MP4 movies; backend choice and the Vulkan probe.

Backends: ``"raster"`` (Taichi kernels, :mod:`t1taichi.render.raster`; the fastest on a CPU by
measurement, :mod:`benchmarks.render`), ``"ggui"`` (offscreen Vulkan,
:mod:`t1taichi.render.ggui`; meant for a GPU) and ``"mpl"`` (matplotlib Agg,
:mod:`t1taichi.render.mpl`).  ``"auto"`` takes GGUI when the process's Taichi runtime is on a
GPU and offscreen Vulkan works, else the raster backend.

Examples
--------
>>> from t1taichi.render import FrameRenderer, render_frames
>>> with FrameRenderer(size=(512, 512), color="tension") as r:   # doctest: +SKIP
...     rgb = r.render(frame)                                     # (512, 512, 3) uint8
>>> render_frames(frames, "run.mp4", fps=10)                      # doctest: +SKIP
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np

from t1taichi.errors import InputError
from t1taichi.render import colors
from t1taichi.render.drawing import Layout, build_drawing, frame_bounds, movie_bounds
from t1taichi.render.encode import Mp4Writer, rgb_to_yuv420
from t1taichi.render.overlay import Panel

__all__ = ["VulkanProbe", "probe_vulkan", "vulkan_available", "FrameRenderer",
           "check_output", "render_frames"]

COLORS = ("myosin", "tension")
FILLS = ("type", "myosin")
BACKENDS = ("auto", "raster", "ggui", "mpl")
_PROBE_TIMEOUT_S = 120

_probe_result = None


class VulkanProbe(NamedTuple):
    """Outcome of the offscreen-rendering probe.

    Attributes
    ----------
    available : bool
        Whether an offscreen GGUI window drew a test triangle correctly.
    detail : str
        ``"ok"``, or why not (the first line of the error).
    """

    available: bool
    detail: str


def probe_vulkan():
    """Check once per process whether offscreen GGUI (Vulkan) rendering works.

    The check runs ``t1taichi/render/_probe.py`` in a child Python process (a broken driver
    can abort a process rather than raise), which draws one triangle offscreen on the CPU
    arch and checks the colour read back.  It takes one to two seconds, once; the result is
    cached for the life of the process.

    Returns
    -------
    VulkanProbe
    """
    global _probe_result
    if _probe_result is None:
        script = Path(__file__).with_name("_probe.py")
        try:
            # in a scratch directory: destroying the window writes imgui.ini into the cwd
            with tempfile.TemporaryDirectory(prefix="t1taichi-probe-") as tmp:
                proc = subprocess.run([sys.executable, str(script)], capture_output=True,
                                      text=True, timeout=_PROBE_TIMEOUT_S, cwd=tmp)
        except subprocess.TimeoutExpired:
            _probe_result = VulkanProbe(False, f"probe timed out after {_PROBE_TIMEOUT_S} s")
        else:
            lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
            last = lines[-1] if lines else ""
            if proc.returncode == 0 and last == "ok":
                _probe_result = VulkanProbe(True, "ok")
            else:
                detail = last or (proc.stderr.strip().splitlines() or ["no output"])[-1]
                _probe_result = VulkanProbe(False, f"{detail} (exit status {proc.returncode})"
                                            if not last else detail)
    return _probe_result


def vulkan_available():
    """Whether offscreen GGUI rendering works in this process (see :func:`probe_vulkan`).

    Returns
    -------
    bool
    """
    return probe_vulkan().available


def _fallback_message(detail):
    return (f"t1taichi: offscreen Vulkan is unavailable ({detail}); rendering with the "
            f"Taichi raster backend instead")


def _gpu_runtime():
    """Whether the process's Taichi runtime (if any) is on a GPU."""
    from t1taichi.engine import runtime

    info = runtime.current()
    return info is not None and info.arch == "gpu"


def _make_backend(backend, size):
    """The drawing backend for a name in :data:`BACKENDS`."""
    if backend == "mpl":
        from t1taichi.render.mpl import MplBackend

        return MplBackend(size)
    if backend == "raster":
        from t1taichi.render.raster import RasterBackend

        return RasterBackend(size)
    if backend == "ggui" or _gpu_runtime():
        from t1taichi.render.ggui import GGUIBackend

        probe = probe_vulkan()
        if probe.available:
            try:
                return GGUIBackend(size)
            except RuntimeError as err:
                if backend == "ggui":
                    raise
                detail = str(err).splitlines()[0] if str(err) else type(err).__name__
        elif backend == "ggui":
            raise RuntimeError(f"offscreen GGUI rendering is unavailable: {probe.detail}; "
                               "use backend='raster' (or 'auto')")
        else:
            detail = probe.detail
        print(_fallback_message(detail), file=sys.stderr)
    from t1taichi.render.raster import RasterBackend

    return RasterBackend(size)


def _check_size(size):
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"size must be (width, height), not {size!r}") from None
    if w < 32 or h < 32:
        raise InputError(f"size must be at least 32 x 32 pixels, not {w} x {h}")
    return w, h


class FrameRenderer:
    """Renders frames to RGB pictures.

    Parameters
    ----------
    size : (int, int)
        Width and height in pixels.
    color : {"myosin", "tension"}
        Junction colour: mean myosin over the sides facing a cell (scale 0 … 2), or the
        tension (−0.2 … 0.8 f*); see :mod:`t1taichi.render.colors`.
    fill : {"type", "myosin"}
        Cell fill: greys by type, or m_act^C (0 … 6).
    bounds : (xmin, xmax, ymin, ymax) or None
        View bounds in units of a, fixed for every frame; ``None`` fits each frame on its own
        (vertices and arrow tips).
    backend : {"auto", "raster", "ggui", "mpl"}
        ``"raster"``: Taichi kernels on the process's runtime (initialised on the CPU if
        there is none).  ``"ggui"`` needs offscreen Vulkan and raises ``RuntimeError``
        without it.  ``"mpl"``: matplotlib.  ``"auto"``: GGUI when the Taichi runtime is on a
        GPU and :func:`vulkan_available` (else one line on stderr says why not), otherwise
        the raster backend.

    Attributes
    ----------
    backend : str
        The backend in use, ``"raster"``, ``"ggui"`` or ``"mpl"``.

    Examples
    --------
    >>> with FrameRenderer((800, 600), color="tension", backend="mpl") as r:  # doctest: +SKIP
    ...     rgb = r.render(frame)
    >>> rgb.shape                                                           # doctest: +SKIP
    (600, 800, 3)
    """

    def __init__(self, size=(1024, 1024), color="myosin", fill="type", bounds=None,
                 backend="auto"):
        if color not in COLORS:
            raise InputError(f"color must be one of {COLORS}, not {color!r}")
        if fill not in FILLS:
            raise InputError(f"fill must be one of {FILLS}, not {fill!r}")
        if backend not in BACKENDS:
            raise InputError(f"backend must be one of {BACKENDS}, not {backend!r}")
        self.size = _check_size(size)
        self.color = color
        self.fill = fill
        self.bounds = None if bounds is None else tuple(float(b) for b in bounds)
        if self.bounds is not None and (len(self.bounds) != 4 or
                                        not (self.bounds[1] > self.bounds[0] and
                                             self.bounds[3] > self.bounds[2])):
            raise InputError(f"bounds must be (xmin, xmax, ymin, ymax), not {bounds!r}")
        self._scales = [colors.SCALES[color]] + ([colors.M_ACT] if fill == "myosin" else [])
        self._layout = None
        self._panels = {}
        self._backdrops = {}
        self._backend = _make_backend(backend, self.size)
        self.backend = self._backend.name

    def layout(self, frame):
        """The layout used for a frame (fixed bounds, or the frame's own)."""
        if self.bounds is None:
            return Layout(self.size, frame_bounds(frame))
        if self._layout is None or self._layout.bounds != self.bounds:
            self._layout = Layout(self.size, self.bounds)   # its geometry is computed once
        return self._layout

    def render(self, frame):
        """Render one frame.

        Parameters
        ----------
        frame : dict
            A frame as returned by ``snapshot()`` or the HDF5 reader.

        Returns
        -------
        (height, width, 3) uint8
        """
        layout = self.layout(frame)
        drawing = build_drawing(frame, layout, color=self.color, fill=self.fill)
        image = self._backend.draw(drawing)
        return self._panel(layout).compose(image, drawing.time_text)

    def render_yuv(self, frame):
        """Render one frame as a yuv420p movie frame (see :mod:`t1taichi.render.encode`).

        The raster backend writes it directly; the others convert their RGB picture.

        Parameters
        ----------
        frame : dict

        Returns
        -------
        (width * height * 3 // 2,) uint8
        """
        if self.size[0] % 2 or self.size[1] % 2:
            raise InputError(f"a yuv420p frame needs even width and height, not "
                             f"{self.size[0]} x {self.size[1]}")
        draw_yuv = getattr(self._backend, "draw_yuv", None)
        if draw_yuv is None:
            return rgb_to_yuv420(self.render(frame))
        layout = self.layout(frame)
        drawing = build_drawing(frame, layout, color=self.color, fill=self.fill)
        panel = self._panel(layout)
        out = draw_yuv(drawing, self._backdrop(panel), panel.box)
        luma, (x0, y0) = panel.time_luma(drawing.time_text)
        w, h = self.size
        out[:w * h].reshape(h, w)[y0:y0 + luma.shape[0], x0:x0 + luma.shape[1]] = luma
        return out

    def _backdrop(self, panel):
        """The yuv420p frame of a panel without the tissue and the time, made once."""
        if id(panel) not in self._backdrops:
            w, h = self.size
            rgb = np.empty((h, w, 3), dtype=np.uint8)
            rgb[:] = [int(255 * c + 0.5) for c in colors.BACKGROUND]
            self._backdrops[id(panel)] = rgb_to_yuv420(panel.compose(rgb, []))
        return self._backdrops[id(panel)]

    def _panel(self, layout):
        """The panel for a layout, made once per panel box."""
        key = (layout.panel_side, layout.panel_box)
        if key not in self._panels:
            self._panels[key] = Panel(layout, self._scales, legend_types=self.fill == "type")
        return self._panels[key]

    def close(self):
        """Release the backend (the GGUI window and buffers)."""
        if self._backend is not None:
            self._backend.close()
            self._backend = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _write_png(path, image):
    from PIL import Image

    Image.fromarray(image).save(path, compress_level=3)


def check_output(out, size, fps):
    """Check where and how a movie is to be written, before anything is rendered.

    Parameters
    ----------
    out, size, fps
        As for :func:`render_frames`.

    Returns
    -------
    out : pathlib.Path
    size : (int, int)

    Raises
    ------
    InputError
        If ``out`` is neither a ``.mp4`` file nor a directory, the size is too small or odd
        for an MP4, or ``fps`` is not positive.
    """
    out = Path(out)
    if out.suffix.lower() not in (".mp4", ""):
        raise InputError(f"out must be a .mp4 file or a directory, not {str(out)!r}")
    w, h = _check_size(size)
    if out.suffix.lower() == ".mp4" and (w % 2 or h % 2):
        raise InputError(f"an MP4 (yuv420p) needs even width and height, not {w} x {h}")
    if not fps > 0:
        raise InputError(f"fps must be positive, not {fps!r}")
    return out, (w, h)


def render_frames(frames, out, color="myosin", fill="type", size=(1024, 1024), fps=10,
                  backend="auto", bounds=None, progress=True):
    """Render frames to an MP4 movie or to a directory of PNG pictures.

    Parameters
    ----------
    frames : iterable of dict
        Frames as returned by ``snapshot()`` or the HDF5 reader.  With ``bounds=None`` they
        are read twice (once for the bounds); a one-shot iterator is first collected into a
        list.
    out : str or path
        A ``.mp4`` file (H.264, yuv420p, see :mod:`t1taichi.render.encode`; width and height
        must be even), or a directory (made if missing) that receives ``frame_00000.png``, ….
    color, fill, size, backend
        As for :class:`FrameRenderer`.
    fps : float
        Frames per second of the movie.
    bounds : (xmin, xmax, ymin, ymax) or None
        Fixed view for the whole movie, units of a; ``None`` covers every frame's vertices
        and arrow tips (:func:`~t1taichi.render.drawing.movie_bounds`).
    progress : bool
        Show the progress on stderr with the simulated time: a tqdm bar on a terminal,
        a line per tenth of the frames elsewhere.

    Returns
    -------
    pathlib.Path
        ``out``.

    Examples
    --------
    >>> render_frames(frames, "run.mp4", color="tension", fps=15)          # doctest: +SKIP
    >>> render_frames(frames, "pngs/", fill="myosin", backend="mpl")       # doctest: +SKIP
    """
    out, (w, h) = check_output(out, size, fps)
    movie = out.suffix.lower() == ".mp4"
    if isinstance(frames, Iterator):
        frames = list(frames)
    if bounds is None:
        bounds = movie_bounds(frames)
    total = len(frames) if hasattr(frames, "__len__") else None

    renderer = FrameRenderer((w, h), color=color, fill=fill, bounds=bounds, backend=backend)
    writer = None
    try:
        if movie:
            out.parent.mkdir(parents=True, exist_ok=True)
            writer = Mp4Writer(out, (w, h), fps)
        else:
            out.mkdir(parents=True, exist_ok=True)
        with movie_progress(progress, total, f"render ({renderer.backend})") as bar:
            for i, frame in enumerate(frames):
                if movie:
                    writer.write(renderer.render_yuv(frame))
                else:
                    _write_png(out / f"frame_{i:05d}.png", renderer.render(frame))
                bar.set_postfix_str(f"t*={float(frame.get('t', 0.0)):.2f}", refresh=False)
                bar.update()
    finally:
        if writer is not None:
            writer.close()
        renderer.close()
    return out


def movie_progress(show, total, label, initial=0):
    """The movie's progress: :class:`~t1taichi.progress.CountProgress` (a line per tenth
    outside a terminal, counting from ``initial`` frames done), a bare tqdm bar when the
    number of frames is not known."""
    from tqdm.auto import tqdm

    from t1taichi.progress import CountProgress

    if show and total is not None:
        return CountProgress(label, total=total, unit="frame", initial=initial)
    return tqdm(total=total, initial=initial, unit="frame", desc=label, disable=not show)
