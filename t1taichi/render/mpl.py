"""Matplotlib (Agg) backend: the CPU fallback, drawing the same :class:`~.scene.Scene` as GGUI.

Cells are one :class:`~matplotlib.collections.PolyCollection` (one polygon per cell, not
antialiased so that neighbouring cells leave no seam), junctions and arrow shafts
:class:`~matplotlib.collections.LineCollection` s, arrow heads a second PolyCollection.  The
figure and its collections are made once and updated in place for each frame.
"""

from __future__ import annotations

import numpy as np

from t1taichi.render import style

__all__ = ["MplBackend"]

_DPI = 100.0


class MplBackend:
    """Draws scenes into an offscreen Agg canvas.

    Parameters
    ----------
    size : (int, int)
        Width and height in pixels.
    """

    name = "mpl"

    def __init__(self, size):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.figure import Figure

        self.size = (int(size[0]), int(size[1]))
        w, h = self.size
        self._fig = Figure(figsize=(w / _DPI, h / _DPI), dpi=_DPI, facecolor=style.BACKGROUND)
        self._canvas = FigureCanvasAgg(self._fig)
        ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)  # pixel coordinates: y down
        ax.set_facecolor(style.BACKGROUND)
        self._cells = PolyCollection([], edgecolors="none", antialiaseds=False, zorder=1)
        self._lines = LineCollection([], capstyle="round", zorder=2)
        self._shafts = LineCollection([], colors=[style.ARROW_COLOR], capstyle="butt",
                                      zorder=3)
        self._heads = PolyCollection([], facecolors=[style.ARROW_COLOR], edgecolors="none",
                                     zorder=4)
        for c in (self._cells, self._lines, self._shafts, self._heads):
            ax.add_collection(c)

    def draw(self, scene):
        """Draw the tissue of a scene (no panel).

        Parameters
        ----------
        scene : t1taichi.render.scene.Scene

        Returns
        -------
        (height, width, 3) uint8
        """
        pt = 72.0 / _DPI  # points per pixel
        xy = scene.vertices[scene.cell_vertices]
        polys = np.split(xy, scene.cell_offsets[1:-1]) if len(scene.cell_offsets) > 1 else []
        self._cells.set_verts(polys)
        self._cells.set_facecolor(scene.cell_rgb)
        self._lines.set_segments(scene.segments)
        self._lines.set_color(scene.segment_rgb)
        self._lines.set_linewidth(scene.line_width * pt)
        self._shafts.set_segments(scene.arrow_shafts)
        self._shafts.set_linewidth(scene.arrow_width * pt)
        self._heads.set_verts(scene.arrow_heads)
        self._canvas.draw()
        buf = np.asarray(self._canvas.buffer_rgba())
        return buf[:, :, :3].copy()

    def close(self):
        """Release the figure."""
        self._fig.clear()
