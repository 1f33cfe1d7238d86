"""From a frame dict to what is drawn: geometry in pixels and colours, shared by the backends.

A *frame* is the dict that ``snapshot()`` and the HDF5 reader return (:mod:`t1taichi.frame`).
:func:`build_drawing` turns one into a :class:`Drawing`, which every backend
(:class:`~t1taichi.render.backend.Backend`) draws the same, so their pictures agree pixel for
pixel up to rasterisation.

Picture layout (:class:`Layout`): the tissue is drawn in the *plot area* and a panel that
holds the simulated time, the phase, the colour bar(s) and the cell-type legend goes to its
right or below it, whichever leaves the tissue larger.  The view bounds are fitted into the
plot area with their aspect ratio kept and a margin of :data:`MARGIN` on each side.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from t1taichi.errors import InputError
from t1taichi.frame import csr_sides, polygon_moments
from t1taichi.render import colors

__all__ = ["MARGIN", "VIEW_STEP", "Layout", "Drawing", "build_drawing", "frame_bounds",
           "union_bounds", "MovieView", "movie_bounds",
           "cell_areas_centroids", "cell_m_act", "junction_myosin_mean", "arrows_world",
           "time_label"]

#: Margin around the view bounds, as a fraction of the plot area on each side.
MARGIN = 0.03
#: Panel width beside the tissue, as a fraction of min(width, height).
PANEL_FRACTION = 0.2
#: Panel height below the tissue, as a fraction of min(width, height).
PANEL_FRACTION_BOTTOM = 0.15
#: Junction width in units of a (see :attr:`Layout.line_width`).
LINE_WIDTH = 0.12
#: A movie's view grows in steps: a side that a frame passes moves this fraction of the
#: view's larger extent beyond it (:class:`MovieView`).
VIEW_STEP = 0.05


def _even(v):
    """The even integer at or below v."""
    return 2 * (int(v) // 2)


def cell_areas_centroids(frame):
    """Signed areas and area centroids of the cells.

    Parameters
    ----------
    frame : dict
        Needs ``x``, ``cell_offsets``, ``cell_vertices``.

    Returns
    -------
    area : (n_cells,) float64
        Shoelace area, positive for a counter-clockwise cell, units of a².
    centroid : (n_cells, 2) float64
        Area centroid, units of a; the vertex mean for a degenerate (zero-area) cell.
    """
    x = np.asarray(frame["x"], dtype=np.float64)
    cv = np.asarray(frame["cell_vertices"], dtype=np.int64)
    area, centroid = polygon_moments(x, frame["cell_offsets"], cv)
    bad = ~np.isfinite(centroid).all(axis=1) | (np.abs(area) < 5e-13)
    if bad.any():
        cell, _ = csr_sides(frame["cell_offsets"])
        n_cells = len(area)
        p = x[cv]
        mean = np.stack([np.bincount(cell, p[:, 0], minlength=n_cells),
                         np.bincount(cell, p[:, 1], minlength=n_cells)], axis=1)
        mean /= np.diff(frame["cell_offsets"])[:, None]
        centroid[bad] = mean[bad]
    return area, centroid


def cell_m_act(frame):
    """Each cell's m_act^C: the sum of its side of the myosin over its junctions.

    Parameters
    ----------
    frame : dict
        Needs ``edge_cells`` (n_edges, 2), ``myosin`` (n_edges, 2) aligned with it, and
        ``cell_type`` (for the cell count).

    Returns
    -------
    (n_cells,) float64
    """
    ec = np.asarray(frame["edge_cells"], dtype=np.int64).ravel()
    m = np.asarray(frame["myosin"], dtype=np.float64).ravel()
    inside = ec >= 0
    return np.bincount(ec[inside], m[inside], minlength=len(frame["cell_type"]))


def junction_myosin_mean(frame):
    """Mean myosin of each junction over the sides that face a cell.

    A boundary junction (one side ``-1``) gets the myosin of its inside side alone.

    Returns
    -------
    (n_edges,) float64
    """
    ec = np.asarray(frame["edge_cells"], dtype=np.int64)
    m = np.asarray(frame["myosin"], dtype=np.float64)
    inside = ec >= 0
    n_sides = inside.sum(axis=1)
    total = np.where(inside, m, 0.0).sum(axis=1)
    return np.where(n_sides > 0, total / np.maximum(n_sides, 1), 0.0)


def arrows_world(frame):
    """Pulling arrows: base and tip of each, in units of a.

    An arrow is drawn at every vertex with ``vertex_pull != 0`` (all vertices if the frame
    has no ``vertex_pull``) and a nonzero ``f_ext``; its length is
    :data:`colors.ARROW_LENGTH_PER_FORCE` × |f_ext|, at least :data:`colors.ARROW_MIN_LENGTH`.

    Returns
    -------
    base, tip : (n_arrows, 2) float64
    """
    x = np.asarray(frame["x"], dtype=np.float64)
    f = frame.get("f_ext")
    if f is None:
        return np.zeros((0, 2)), np.zeros((0, 2))
    f = np.asarray(f, dtype=np.float64).reshape(-1, 2)
    norm = np.hypot(f[:, 0], f[:, 1])
    mask = norm > 0
    pull = frame.get("vertex_pull")
    if pull is not None:
        mask &= np.asarray(pull).ravel() != 0
    base = x[mask]
    fn = norm[mask]
    length = np.maximum(colors.ARROW_LENGTH_PER_FORCE * fn, colors.ARROW_MIN_LENGTH)
    tip = base + f[mask] * (length / fn)[:, None]
    return base, tip


def frame_bounds(frame):
    """Bounds of the vertices and arrow tips of one frame.

    Returns
    -------
    (xmin, xmax, ymin, ymax) : tuple of float, units of a
    """
    x = np.asarray(frame["x"], dtype=np.float64).reshape(-1, 2)
    _, tip = arrows_world(frame)
    pts = np.concatenate([x, tip]) if len(tip) else x
    if not len(pts):
        return (-1.0, 1.0, -1.0, 1.0)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def union_bounds(frames):
    """Bounds covering every frame (see :func:`frame_bounds`)."""
    b = np.array([frame_bounds(f) for f in frames])
    if not len(b):
        raise InputError("no frames to render")
    return (float(b[:, 0].min()), float(b[:, 1].max()), float(b[:, 2].min()),
            float(b[:, 3].max()))


class MovieView:
    """The fixed view of a movie, taken frame by frame in order.

    The view starts as the first frame's bounds (:func:`frame_bounds`).  When a frame passes
    one of its sides, that side moves :data:`VIEW_STEP` of the view's larger extent beyond
    the frame.  So the view covers every frame, is tight on the sides that no frame passed
    and at most a step too wide on the others, and changes only when the tissue has grown by
    a step: a movie can be drawn while its run goes on and is drawn again only then
    (:mod:`t1taichi.render.follow`).

    Attributes
    ----------
    bounds : (xmin, xmax, ymin, ymax) or None
        The view after the frames so far, units of a (None before the first).

    Examples
    --------
    >>> view = MovieView()
    >>> view.add((0.0, 10.0, 0.0, 5.0)), view.add((1.0, 9.0, 0.0, 5.0))
    (True, False)
    >>> view.add((0.0, 11.0, 0.0, 5.0)), view.bounds
    (True, (0.0, 11.5, 0.0, 5.0))
    """

    def __init__(self, step=VIEW_STEP):
        self.step = float(step)
        self.bounds = None

    def add(self, bounds):
        """Take the next frame's bounds; return whether the view changed."""
        lo_x, hi_x, lo_y, hi_y = (float(v) for v in bounds)
        if self.bounds is None:
            self.bounds = (lo_x, hi_x, lo_y, hi_y)
            return True
        x0, x1, y0, y1 = self.bounds
        pad = self.step * max(x1 - x0, y1 - y0)
        new = (lo_x - pad if lo_x < x0 else x0, hi_x + pad if hi_x > x1 else x1,
               lo_y - pad if lo_y < y0 else y0, hi_y + pad if hi_y > y1 else y1)
        changed = new != self.bounds
        self.bounds = new
        return changed


def movie_bounds(frames):
    """The view of a movie of these frames (:class:`MovieView`).

    Parameters
    ----------
    frames : iterable of dict

    Returns
    -------
    (xmin, xmax, ymin, ymax) : tuple of float, units of a

    Raises
    ------
    InputError
        If there are no frames.
    """
    view = MovieView()
    for frame in frames:
        view.add(frame_bounds(frame))
    if view.bounds is None:
        raise InputError("no frames to render")
    return view.bounds


@dataclass(frozen=True)
class Layout:
    """Where things go in a picture of ``size = (width, height)`` pixels.

    The panel goes to the right of the tissue or below it, whichever leaves the tissue
    larger (below for a wide tissue in a square frame), and the tissue with its panel is
    centred in the picture, so that the panel sits next to the tissue.

    Parameters
    ----------
    size : (int, int)
        Width and height in pixels.
    bounds : (xmin, xmax, ymin, ymax)
        View bounds in units of a, fitted into the plot area with the aspect ratio kept and
        a margin of :data:`MARGIN` on each side.
    """

    size: tuple
    bounds: tuple

    @property
    def width(self):
        return int(self.size[0])

    @property
    def height(self):
        return int(self.size[1])

    @property
    def unit(self):
        """The smaller side over 1024: fonts, bars and arrow heads are sized in these units."""
        return min(self.width, self.height) / 1024.0

    def _extent(self):
        xmin, xmax, ymin, ymax = self.bounds
        return max(xmax - xmin, 1e-9), max(ymax - ymin, 1e-9)

    def _scale_beside(self, side):
        bw, bh = self._extent()
        free_w = self.width - (self.panel_thickness(side) if side == "right" else 0)
        free_h = self.height - (self.panel_thickness(side) if side == "bottom" else 0)
        return min(free_w * (1 - 2 * MARGIN) / bw, free_h * (1 - 2 * MARGIN) / bh)

    def panel_thickness(self, side):
        """Panel width (``side="right"``) or height (``"bottom"``) in pixels."""
        fraction = PANEL_FRACTION if side == "right" else PANEL_FRACTION_BOTTOM
        return int(round(fraction * min(self.width, self.height)))

    @cached_property
    def panel_side(self):
        """``"right"`` or ``"bottom"``: where the panel leaves the tissue larger."""
        return ("right" if self._scale_beside("right") > self._scale_beside("bottom")
                else "bottom")

    @cached_property
    def scale(self):
        """Pixels per unit a."""
        return self._scale_beside(self.panel_side)

    @cached_property
    def plot_box(self):
        """(x0, y0, width, height) in pixels of the tissue with its margins."""
        bw, bh = self._extent()
        s = self.scale / (1 - 2 * MARGIN)
        p = self.panel_thickness(self.panel_side)
        if self.panel_side == "right":
            w = min(bw * s, self.width - p)
            return (0.5 * (self.width - w - p), 0.0, w, float(self.height))
        h = min(bh * s, self.height - p)
        return (0.0, 0.5 * (self.height - h - p), float(self.width), h)

    @cached_property
    def panel_box(self):
        """(x0, y0, width, height) in pixels of the panel, next to :attr:`plot_box`.

        All four are even (a movie's 2 × 2 chroma blocks then lie wholly in or out of it),
        the panel clipped to the picture.
        """
        x0, y0, w, h = self.plot_box
        p = self.panel_thickness(self.panel_side)
        if self.panel_side == "right":
            x = _even(x0 + w)
            return (x, 0, min(_even(p), self.width - x), _even(self.height))
        y = _even(y0 + h)
        return (0, y, _even(self.width), min(_even(p), self.height - y))

    def to_pixels(self, xy):
        """World coordinates (units of a, y up) to pixels (x right, y down, origin top left).

        Parameters
        ----------
        xy : (..., 2) array_like

        Returns
        -------
        (..., 2) float64
        """
        xmin, xmax, ymin, ymax = self.bounds
        x0, y0, w, h = self.plot_box
        s = self.scale
        xy = np.asarray(xy, dtype=np.float64)
        out = np.empty_like(xy)
        out[..., 0] = x0 + 0.5 * w + s * (xy[..., 0] - 0.5 * (xmin + xmax))
        out[..., 1] = y0 + 0.5 * h - s * (xy[..., 1] - 0.5 * (ymin + ymax))
        return out

    @cached_property
    def line_width(self):
        """Junction line width in pixels: :data:`LINE_WIDTH` of a, at least 1.5 pixels per
        1024 of the picture, at most 8."""
        return float(np.clip(LINE_WIDTH * self.scale, 1.5 * self.unit, 8.0 * self.unit))


@dataclass
class Drawing:
    """One frame ready to draw, in pixel coordinates (x right, y down).

    Attributes
    ----------
    vertices : (n_vertices, 2) float64
        Vertex positions.
    cell_offsets : (n_cells + 1,) int64
    cell_vertices : (n,) int64
        The cells, CSR, each counter-clockwise in world coordinates.
    centroids : (n_cells, 2) float64
        Fan centres for triangulating the cells.
    cell_rgb : (n_cells, 3) float64
        Fill colours.
    segments : (n_edges, 2, 2) float64
        Junction end points.
    segment_rgb : (n_edges, 3) float64
        Junction colours.
    line_width : float
        Junction width in pixels.
    arrow_shafts : (n_arrows, 2, 2) float64
        Shaft end points (base, start of the head).
    arrow_heads : (n_arrows, 3, 2) float64
        Head triangles.
    arrow_width : float
        Shaft width in pixels.
    time_text : list of str
        Lines of the time label.
    """

    vertices: np.ndarray
    cell_offsets: np.ndarray
    cell_vertices: np.ndarray
    centroids: np.ndarray
    cell_rgb: np.ndarray
    segments: np.ndarray
    segment_rgb: np.ndarray
    line_width: float
    arrow_shafts: np.ndarray
    arrow_heads: np.ndarray
    arrow_width: float
    time_text: list

    def fan_corners(self, out=None):
        """The cells as fans of triangles around their centroids, one per CSR entry.

        Parameters
        ----------
        out : (n, 3, 2) array, optional
            Where to write the corners (any float dtype), ``n = len(cell_vertices)``.

        Returns
        -------
        corners : (n, 3, 2) float64, or ``out``
            Centroid, vertex, next vertex.
        cell : (n,) int64
            The cell of each triangle.
        """
        cell, nxt = csr_sides(self.cell_offsets)
        cv = self.cell_vertices
        if out is None:
            out = np.empty((len(cv), 3, 2))
        out[:, 0] = self.centroids[cell]
        out[:, 1] = self.vertices[cv]
        out[:, 2] = self.vertices[cv[nxt]]
        return out, cell

    def fan_triangles(self):
        """The fan triangles of :meth:`fan_corners` as a flat list with colours.

        Returns
        -------
        xy : (3 n, 2) float64
            Triangle corners.
        rgb : (3 n, 3) float64
            Their colours (each triangle takes its cell's fill).
        """
        tri, cell = self.fan_corners()
        return tri.reshape(-1, 2), np.repeat(self.cell_rgb[cell], 3, axis=0)


PHASE_NAMES = {1: "pulling phase", 2: "active phase"}


def time_label(frame):
    """Lines of the time label: ``t = … t*`` and, where known, the phase and the step."""
    lines = [f"t = {float(frame.get('t', 0.0)):.1f} t*"]
    if "phase" in frame:
        phase = int(frame["phase"])
        lines.append(PHASE_NAMES.get(phase, f"phase {phase}"))
    if "step" in frame:
        lines.append(f"step {int(frame['step'])}")
    return lines


def build_drawing(frame, layout, color="myosin", fill="type"):
    """Colours and pixel geometry of one frame.

    Parameters
    ----------
    frame : dict
        A frame (see the module docstring).
    layout : Layout
    color : {"myosin", "tension"}
        What colours the junctions: the mean myosin over the sides facing a cell
        (:func:`junction_myosin_mean`), or the tension, on the scales of :mod:`style`.
    fill : {"type", "myosin"}
        Cells by type (greys), or by m_act^C (:func:`cell_m_act`).

    Returns
    -------
    Drawing

    Raises
    ------
    InputError
        If the frame lacks an entry that the picture needs.
    """
    needed = ["x", "cell_offsets", "cell_vertices", "edge_vertices"]
    needed += {"type": ["cell_type"], "myosin": ["cell_type", "edge_cells", "myosin"]}.get(fill, [])
    needed += {"myosin": ["edge_cells", "myosin"], "tension": ["tension"]}.get(color, [])
    missing = sorted({k for k in needed if k not in frame})
    if missing:
        raise InputError(f"frame lacks {', '.join(missing)} needed to render "
                         f"color={color!r}, fill={fill!r}")
    x = layout.to_pixels(np.asarray(frame["x"], dtype=np.float64).reshape(-1, 2))
    offsets = np.asarray(frame["cell_offsets"], dtype=np.int64)
    cv = np.asarray(frame["cell_vertices"], dtype=np.int64)
    _, centroid = cell_areas_centroids(frame)
    if fill == "type":
        cell_rgb = colors.type_rgb(frame["cell_type"])
    elif fill == "myosin":
        cell_rgb = colors.M_ACT.rgb(cell_m_act(frame))
    else:
        raise ValueError(f"fill must be 'type' or 'myosin', not {fill!r}")
    if color == "myosin":
        seg_rgb = colors.MYOSIN.rgb(junction_myosin_mean(frame))
    elif color == "tension":
        seg_rgb = colors.TENSION.rgb(np.asarray(frame["tension"], dtype=np.float64))
    else:
        raise ValueError(f"color must be 'myosin' or 'tension', not {color!r}")
    ev = np.asarray(frame["edge_vertices"], dtype=np.int64).reshape(-1, 2)

    base, tip = arrows_world(frame)
    b, t = layout.to_pixels(base), layout.to_pixels(tip)
    d = t - b
    length = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(length, 1e-12)[:, None]
    normal = np.stack([-u[:, 1], u[:, 0]], axis=1)
    # head: 30 % of the arrow, at most a quarter of a, at least 4/1024 of the picture
    head_len = np.minimum(0.3 * length, 0.25 * layout.scale)
    head_len = np.maximum(head_len, np.minimum(4.0 * layout.unit, length))
    neck = t - u * head_len[:, None]
    half = 0.4 * head_len[:, None] * normal
    heads = np.stack([t, neck + half, neck - half], axis=1)
    shafts = np.stack([b, neck], axis=1)

    return Drawing(vertices=x, cell_offsets=offsets, cell_vertices=cv,
                 centroids=layout.to_pixels(centroid), cell_rgb=cell_rgb,
                 segments=x[ev], segment_rgb=seg_rgb, line_width=layout.line_width,
                 arrow_shafts=shafts, arrow_heads=heads,
                 arrow_width=max(1.0, 0.8 * layout.line_width), time_text=time_label(frame))
