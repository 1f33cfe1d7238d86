"""Matplotlib (Agg) backend: the CPU fallback, drawing the same :class:`~.drawing.Drawing`.

Matplotlib's cost is per path, not per vertex, so cells and junctions are grouped by colour
(colours come from 256-entry tables, so there are at most a few hundred groups) and each
group is drawn as one compound path: the cells as filled polygons (not antialiased, so that
neighbouring cells leave no seam), the junctions as stroked two-point segments.  This is
about 4× faster than one path per cell at 10⁴ cells.  The figure and its collections are
made once and updated in place for each frame.
"""

from __future__ import annotations

import numpy as np

from t1taichi.render import colors
from t1taichi.render.backend import Backend

__all__ = ["MplBackend"]

_DPI = 100.0


def _group_by_color(rgb):
    """Order of the items sorted by colour, the group boundaries, and each group's colour."""
    _, key = np.unique(np.asarray(rgb), axis=0, return_inverse=True)
    key = key.ravel()
    order = np.argsort(key, kind="stable")
    counts = np.bincount(key)
    counts = counts[counts > 0]
    starts = np.concatenate([[0], np.cumsum(counts)])
    return order, starts, np.asarray(rgb)[order[starts[:-1]]]


def _polygon_paths(vertices, offsets, cell_vertices, rgb):
    """One compound path of closed polygons per fill colour."""
    from matplotlib.path import Path

    n_cells = len(offsets) - 1
    if n_cells <= 0:
        return [], np.zeros((0, 3))
    counts = np.diff(offsets)
    order, starts, colors = _group_by_color(rgb)
    # each cell becomes count + 1 path vertices: its corners, then a CLOSEPOLY
    sizes = counts[order] + 1
    ends = np.cumsum(sizes)
    total = int(ends[-1])
    begin = ends - sizes
    codes = np.full(total, Path.LINETO, dtype=Path.code_type)
    codes[begin] = Path.MOVETO
    codes[ends - 1] = Path.CLOSEPOLY
    # CSR position of each path vertex (the CLOSEPOLY repeats the first corner)
    local = np.arange(total) - np.repeat(begin, sizes)
    first = np.repeat(offsets[:-1][order], sizes)
    pos = first + np.where(local < np.repeat(counts[order], sizes), local, 0)
    xy = vertices[cell_vertices[pos]]
    bounds = np.concatenate([[0], ends])[starts]
    paths = [Path(xy[a:b], codes[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    return paths, colors


def _segment_paths(segments, rgb):
    """One compound path of two-point segments per line colour."""
    from matplotlib.path import Path

    if not len(segments):
        return [], np.zeros((0, 3))
    order, starts, colors = _group_by_color(rgb)
    xy = segments[order].reshape(-1, 2)
    codes = np.tile(np.array([Path.MOVETO, Path.LINETO], dtype=Path.code_type), len(order))
    paths = [Path(xy[2 * a:2 * b], codes[2 * a:2 * b])
             for a, b in zip(starts[:-1], starts[1:], strict=True)]
    return paths, colors


class MplBackend(Backend):
    """Draws drawings into an offscreen Agg canvas (see :class:`~.backend.Backend`)."""

    name = "mpl"

    def __init__(self, size):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection, PathCollection, PolyCollection
        from matplotlib.figure import Figure

        super().__init__(size)
        w, h = self.size
        self._fig = Figure(figsize=(w / _DPI, h / _DPI), dpi=_DPI, facecolor=colors.BACKGROUND)
        self._canvas = FigureCanvasAgg(self._fig)
        ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)  # pixel coordinates: y down
        ax.set_facecolor(colors.BACKGROUND)
        self._cells = PathCollection([], edgecolors="none", antialiaseds=False, zorder=1)
        self._lines = PathCollection([], facecolors="none", capstyle="round", zorder=2)
        self._shafts = LineCollection([], colors=[colors.ARROW_COLOR], capstyle="butt",
                                      zorder=3)
        self._heads = PolyCollection([], facecolors=[colors.ARROW_COLOR], edgecolors="none",
                                     zorder=4)
        for c in (self._cells, self._lines, self._shafts, self._heads):
            # paths are already in data (pixel) coordinates: no per-path offset transform
            ax.add_collection(c, autolim=False)
        for c in (self._cells, self._lines):
            c.set_transform(ax.transData)

    def draw(self, drawing):
        """Draw the tissue (:meth:`Backend.draw`): set the collections' paths, render."""
        pt = 72.0 / _DPI  # points per pixel
        paths, colors = _polygon_paths(drawing.vertices, drawing.cell_offsets,
                                       drawing.cell_vertices, drawing.cell_rgb)
        self._cells.set_paths(paths)
        self._cells.set_facecolor(colors)
        paths, colors = _segment_paths(drawing.segments, drawing.segment_rgb)
        self._lines.set_paths(paths)
        self._lines.set_edgecolor(colors)
        self._lines.set_linewidth(drawing.line_width * pt)
        self._shafts.set_segments(drawing.arrow_shafts)
        self._shafts.set_linewidth(drawing.arrow_width * pt)
        self._heads.set_verts(drawing.arrow_heads)
        self._canvas.draw()
        buf = np.asarray(self._canvas.buffer_rgba())
        return buf[:, :, :3].copy()

    def close(self):
        """Release the figure."""
        self._fig.clear()
