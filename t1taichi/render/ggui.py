"""Offscreen Taichi GGUI backend (Vulkan; on a CPU-only machine Mesa's lavapipe).

A ``ti.ui.Window(..., show_window=False)`` is drawn into and read back with
``get_image_buffer_as_numpy()``.  Facts this module is built around (Taichi 1.7.4):

* Each capture consumes the frame, so every capture is preceded by a full redraw.
* The read-back is (res[0], res[1], 4) float32 with y up.  The window is made transposed,
  ``res = (height, width)``, and drawn with x and y swapped, so that the read-back is
  already in row-major picture order: this saves a 10 ms transpose per 1024² frame.
* GGUI draws every element of the buffers it is given; padding a buffer with degenerate
  triangles made drawing up to 6× slower, so buffers are sized to the live counts and
  reallocated when a count changes.  They are host arrays handed to GGUI's core canvas, as
  GGUI itself does, without Taichi fields (see :class:`_VertexBuffer`).
* Colours are written unchanged (linear, no sRGB conversion), so they match matplotlib's.
* ImGui text is not drawn offscreen: the panel (time, colour bars) is composited afterwards
  by :class:`t1taichi.render.overlay.Panel`.
* ``Canvas.lines`` widths are fractions of the window's res[1] (here the picture width);
  lines have no caps or joins.
* Each capture logs "Dumping image buffer..." at Taichi's INFO level; the log level is raised
  to WARN around the capture and put back.
* Destroying a window, even an offscreen one, makes ImGui write ``imgui.ini`` into the
  current directory; windows are destroyed in a scratch directory (:func:`_scratch_cwd`).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import weakref

import numpy as np

from t1taichi.render import colors
from t1taichi.render.backend import Backend

__all__ = ["GGUIBackend", "ensure_taichi"]


def _field_info(array):
    """GGUI's description of a host array (or of no array, for ``None``)."""
    from taichi.ui.utils import get_field_info

    return get_field_info(array)


def _taichi_initialised():
    from taichi.lang import impl

    return impl.get_runtime().prog is not None


def ensure_taichi():
    """Initialise Taichi for rendering unless it already is.

    If the process has initialised Taichi (for a simulation, on any arch, or by a direct
    ``ti.init``) it is left alone: there is one ``ti.init`` per process.  Otherwise the
    engine's runtime is initialised on the CPU (``runtime.init(arch="cpu")``, f64): the
    offscreen window needs a Taichi program but no kernel of this module runs on it.  So a
    process that renders *before* it simulates gets the CPU runtime; one that simulates on
    the GPU should initialise the runtime for the simulation first.
    """
    if _taichi_initialised():
        return
    from t1taichi.engine import runtime

    runtime.init(arch="cpu")


class _VertexBuffer:
    """A GGUI vertex buffer of exactly ``n`` vertices, kept in host memory.

    GGUI's ``Canvas.triangles``/``lines`` copy Taichi fields into a fresh host array of
    12 float32 per vertex (position 3, normal 3, texture 2, RGBA 4) with a template kernel,
    then hand that array's pointer to the core canvas, which uploads it.  The kernel is
    recompiled for every new field object, so with counts that change between frames it
    would recompile (and warn about f64 → f32) whenever a buffer is reallocated.  This class
    fills the same array layout with numpy and hands it to the core canvas directly: no
    kernel, no compile, and reallocation is just a new array.
    """

    STRIDE = 12

    def __init__(self):
        self.array = np.zeros((0, self.STRIDE), dtype=np.float32)

    def fill(self, xy, rgb=None):
        """Set positions (n, 2) in canvas coordinates and, optionally, colours (n, 3)."""
        n = len(xy)
        if self.array.shape[0] != n:
            self.array = np.zeros((n, self.STRIDE), dtype=np.float32)
        self.array[:, 0:2] = xy
        if rgb is not None:
            self.array[:, 8:11] = rgb
            self.array[:, 11] = 1.0
        return _field_info(self.array)


class _QuietCapture:
    """Raise Taichi's log level to WARN for the duration of a capture, then restore it."""

    _LEVELS = ("trace", "debug", "info")

    def __enter__(self):
        from taichi import _logging

        self._restore = None
        if _logging.is_logging_effective("info"):
            self._restore = next(lv for lv in self._LEVELS if _logging.is_logging_effective(lv))
            _logging.set_logging_level("warn")
        return self

    def __exit__(self, *exc):
        if self._restore is not None:
            from taichi import _logging

            _logging.set_logging_level(self._restore)
        return False


@contextlib.contextmanager
def _scratch_cwd():
    """Run a block in a throw-away working directory.

    Destroying a GGUI window (explicitly or by garbage collection) makes ImGui save its
    settings to ``imgui.ini`` in the current working directory, even offscreen; it would
    litter the user's directory (or a repository) with that file.
    """
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="t1taichi-ggui-") as tmp:
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(old)


def _destroy_window(window):
    with _scratch_cwd():
        window.destroy()


class GGUIBackend(Backend):
    """Draws drawings into an offscreen GGUI window (see :class:`~.backend.Backend`).

    Raises
    ------
    RuntimeError
        If the offscreen window cannot be made (no Vulkan).
    """

    name = "ggui"

    def __init__(self, size):
        import taichi as ti

        ensure_taichi()
        super().__init__(size)
        # transposed window: its (res[0], res[1], 4) read-back is then (height, width, 4),
        # already in row-major picture order (see _ndc)
        w, h = self.size
        self._window = ti.ui.Window("t1taichi", (h, w), show_window=False, vsync=False)
        # destroyed by close(), else when collected or at exit, never writing imgui.ini
        self._finalizer = weakref.finalize(self, _destroy_window, self._window)
        self._canvas = self._window.get_canvas().canvas  # the core canvas (see _VertexBuffer)
        self._cells = _VertexBuffer()
        self._lines = _VertexBuffer()
        self._shafts = _VertexBuffer()
        self._heads = _VertexBuffer()

    def _ndc(self, xy):
        """Picture pixels (x right, y down) to canvas coordinates of the transposed window.

        The window is ``(height, width)``: canvas x runs down the picture rows and canvas y
        (up) along the columns, so read-back index ``[i, j]`` is picture pixel (row i,
        column j) and no flip or transpose is needed afterwards.
        """
        w, h = self.size
        out = np.empty(xy.shape, dtype=np.float32)
        out[..., 0] = xy[..., 1] / h
        out[..., 1] = xy[..., 0] / w
        return out.reshape(-1, 2)

    def draw(self, drawing):
        """Draw the tissue (:meth:`Backend.draw`) into the window and read it back."""
        w = self.size[0]  # line widths are relative to the window's res[1], the width
        canvas = self._canvas
        no_indices = _field_info(None)
        canvas.set_background_color(colors.BACKGROUND)
        tri, tri_rgb = drawing.fan_triangles()
        if len(tri):
            canvas.triangles(self._cells.fill(self._ndc(tri), tri_rgb), no_indices, True,
                             (0.0, 0.0, 0.0))
        if len(drawing.segments):
            rgb = np.repeat(drawing.segment_rgb, 2, axis=0)
            canvas.lines(self._lines.fill(self._ndc(drawing.segments), rgb), no_indices, True,
                         (0.0, 0.0, 0.0), drawing.line_width / w)
        if len(drawing.arrow_shafts):
            canvas.lines(self._shafts.fill(self._ndc(drawing.arrow_shafts)), no_indices, False,
                         colors.ARROW_COLOR, drawing.arrow_width / w)
            canvas.triangles(self._heads.fill(self._ndc(drawing.arrow_heads)), no_indices, False,
                             colors.ARROW_COLOR)
        with _QuietCapture():
            buf = self._window.get_image_buffer_as_numpy()
        # (height, width, 4) float32 in [0, 1]  ->  (height, width, 3) uint8; in place, as
        # this conversion is a noticeable part of the frame time at 1024²
        np.multiply(buf, 255.0, out=buf)
        np.add(buf, 0.5, out=buf)
        return buf[:, :, :3].astype(np.uint8)

    def close(self):
        """Destroy the window."""
        self._finalizer()
        self._window = None
