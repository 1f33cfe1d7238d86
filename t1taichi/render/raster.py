"""Taichi rasteriser: the fast CPU backend, antialiased, writing RGB or the movie's YUV directly.

A frame is drawn by one kernel launch, in bands of :data:`BAND_ROWS` rows, one parallel task
per band: each band has the lists of the shapes that reach it (made on the host,
:func:`_band_lists`) and draws them into its rows of the picture, which holds the background
(and, for a movie, the panel) when the kernel starts.  No two tasks touch the same pixel, so
no atomics are needed, the result does not depend on the order of the tasks, and a band's
rows stay in the cache while it is drawn.

1. **Cells**: the fan triangles of :meth:`Drawing.fan_corners` fill the pixels whose centre
   they contain with their cell's colour, one span per row between the triangle's edge
   crossings, straight into the picture (no antialiasing: every cell edge lies under a
   junction).  An edge shared by two triangles is crossed at the same point by both, so
   they neither overlap nor leave a gap.
2. **Junctions and arrow shafts** are capsules (round caps, so that the three junctions at
   a vertex join without notches) and **arrow heads** are triangles, both with analytic
   antialiasing: the coverage of a pixel is its centre's distance to the shape's edge,
   clamped to one pixel.  A capsule's row visits only the span of its end discs and the
   rectangle between them.  Each keeps the largest ``layer | coverage | index`` packed in an
   int32 of a stroke buffer, so where shapes overlap the top layer (arrows over junctions),
   then the best-covering shape wins.
3. **Strokes**: every pixel the stroke buffer covers is blended from what the picture holds
   towards the winning stroke's colour by its coverage, and cleared in the buffer for the
   next frame.  The YUV variant writes the movie's planar yuv420p (BT.709, limited range,
   :mod:`t1taichi.render.encode`), so ffmpeg encodes without converting: a 2 × 2 block takes
   its chroma from the cell (or background) at its top left pixel, blended by the mean of
   its pixels' strokes.  Its colour tables hold code values, since the conversion is linear
   (blending, and the 2 × 2 mean, commute with it); where a block spans two cells without a
   full stroke over their edge its chroma is the top left cell's, not the mean of both.

Arrays are passed to the kernel as ndarrays (numpy, zero-copy on the CPU), so a count that
changes between frames never recompiles anything.  The kernel runs on the process's Taichi
runtime (:func:`t1taichi.render.ggui.ensure_taichi`), on the CPU or a GPU.  (No
``from __future__ import annotations`` here: Taichi reads the kernels' annotations as types.)
"""

import functools

import numpy as np
import taichi as ti

from t1taichi.render import colors
from t1taichi.render.backend import Backend
from t1taichi.render.encode import yuv_codes

__all__ = ["BAND_ROWS", "CPU_CHUNK", "MAX_SEGMENTS", "RasterBackend"]

#: Pixel buffers are flat (row-major, ``row * width + column``): Taichi indexes a 1-D
#: ndarray about five times faster than a 2-D one on the CPU.
_F32_1D = ti.types.ndarray(dtype=ti.f32, ndim=1)
_I32_1D = ti.types.ndarray(dtype=ti.i32, ndim=1)
_U8_1D = ti.types.ndarray(dtype=ti.u8, ndim=1)

#: Packing of the stroke buffer: bit 30 the layer (1 = arrows), bits 23-29 the coverage in
#: 1/127 steps, bits 0-22 the junction index.
_LAYER_BIT = 1 << 30
_COVERAGE_SHIFT = 23
_COVERAGE_LEVELS = 127
_INDEX_MASK = (1 << _COVERAGE_SHIFT) - 1
#: Most junctions one frame can hold.
MAX_SEGMENTS = _INDEX_MASK + 1
#: Rows of a band, the kernel's unit of parallel work (even: a band holds whole 2 × 2 chroma
#: blocks).  Smaller bands share the work out more evenly; larger ones list a shape that
#: crosses several bands fewer times.
BAND_ROWS = 16
#: Iterations of a parallel range-for that Taichi's CPU backend hands to one thread at a time
#: (measured with Taichi 1.7: a loop of up to 512 iterations runs on one thread whatever its
#: ``block_dim``).  The band loop spreads its bands this far apart on the CPU.
CPU_CHUNK = 512
_INF = 3.0e38
#: Kinds of shapes in the band lists.
_CELLS, _STROKES, _HEADS = 0, 1, 2


@ti.func
def _edge(ax, ay, bx, by, qx, qy):
    """Twice the signed area of (a, b, q): positive with q left of a->b (y down: clockwise)."""
    return (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)


@ti.func
def _crossing(ax, ay, bx, by, y, lo, hi):
    """Widen ``[lo, hi]`` by where the edge a-b crosses the row line at height ``y``.

    The edge counts for ``min(ay, by) <= y < max(ay, by)`` and is taken from its lower end,
    so that the two triangles sharing an edge compute the same crossing bit for bit.
    """
    x0, y0, x1, y1 = ax, ay, bx, by
    if by < ay:
        x0, y0, x1, y1 = bx, by, ax, ay
    if y0 <= y and y < y1:
        x = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        lo = ti.min(lo, x)
        hi = ti.max(hi, x)
    return lo, hi


@ti.func
def _disc(cx, cy, r, y, lo, hi):
    """Widen ``[lo, hi]`` by the chord of the disc (c, r) on the row line at height ``y``."""
    dy = y - cy
    if dy * dy < r * r:
        half = ti.sqrt(r * r - dy * dy)
        lo = ti.min(lo, cx - half)
        hi = ti.max(hi, cx + half)
    return lo, hi


@ti.func
def _rows(lo_y, hi_y, r0, r1):
    """Rows [y0, y1) of [r0, r1) whose centres lie in [lo_y, hi_y)."""
    return (ti.max(ti.cast(ti.ceil(lo_y - 0.5), ti.i32), r0),
            ti.min(ti.cast(ti.ceil(hi_y - 0.5), ti.i32), r1))


@ti.func
def _keep_max(cover: ti.template(), i, coverage, key):
    """Keep the larger of the pixel's stroke and ``key`` with this coverage."""
    q = ti.cast(coverage * _COVERAGE_LEVELS + 0.5, ti.i32)
    if q > 0:
        cover[i] = ti.max(cover[i], key | (q << _COVERAGE_SHIFT))


@ti.func
def _put(out: ti.template(), i, col, yuv: ti.template()):
    """Write one pixel's colour: its luma code (yuv420p) or its RGB bytes."""
    if ti.static(yuv):
        out[i] = ti.cast(col[0] + 0.5, ti.u8)
    else:
        for ch in ti.static(range(3)):
            out[3 * i + ch] = ti.cast(255.0 * col[ch] + 0.5, ti.u8)


@ti.func
def _fill(out: ti.template(), py, x0, x1, w, hw, col, yuv: ti.template()):
    """Pixels [x0, x1) of row ``py`` in one colour; in a yuv420p frame an even row also sets
    the chroma of the 2 × 2 blocks whose top left pixel it fills."""
    for px in range(x0, x1):
        _put(out, py * w + px, col, yuv)
    if ti.static(yuv):
        if py % 2 == 0:
            qw = w // 2
            for bx in range((x0 + 1) // 2, (x1 + 1) // 2):
                b = (py // 2) * qw + bx
                out[hw + b] = ti.cast(col[1] + 0.5, ti.u8)
                out[hw + hw // 4 + b] = ti.cast(col[2] + 0.5, ti.u8)


@ti.func
def _cells(k0, k1, ints: ti.template(), floats: ti.template(), o_items, o_owner, o_cell, r0,
           r1, x_lo, x_hi, keep, w, hw, out: ti.template(), yuv: ti.template()):
    """Rows [r0, r1) of the fan triangles listed at ``ints[o_items + k0:o_items + k1]``
    (shape rows (ax, ay, bx, by, cx, cy)) filled with their cells' colours, straight into
    the picture, the ``keep`` box (x0, y0, x1, y1) left out."""
    for k in range(k0, k1):
        t = ints[o_items + k]
        f = 6 * t
        ax, ay, bx, by = floats[f], floats[f + 1], floats[f + 2], floats[f + 3]
        cx, cy = floats[f + 4], floats[f + 5]
        c = o_cell + 3 * ints[o_owner + t]
        col = ti.Vector([floats[c], floats[c + 1], floats[c + 2]])
        y0, y1 = _rows(ti.min(ay, by, cy), ti.max(ay, by, cy), r0, r1)
        for py in range(y0, y1):
            qy = py + 0.5
            lo, hi = _INF, -_INF
            lo, hi = _crossing(ax, ay, bx, by, qy, lo, hi)
            lo, hi = _crossing(bx, by, cx, cy, qy, lo, hi)
            lo, hi = _crossing(cx, cy, ax, ay, qy, lo, hi)
            x0 = ti.max(ti.cast(ti.ceil(lo - 0.5), ti.i32), x_lo)
            x1 = ti.min(ti.cast(ti.ceil(hi - 0.5), ti.i32), x_hi)
            if keep[1] <= py and py < keep[3]:
                _fill(out, py, x0, ti.min(x1, keep[0]), w, hw, col, yuv)
                _fill(out, py, ti.max(x0, keep[2]), x1, w, hw, col, yuv)
            else:
                _fill(out, py, x0, x1, w, hw, col, yuv)


@ti.func
def _strokes(k0, k1, ints: ti.template(), floats: ti.template(), o_items, o_shape, o_key,
             r0, r1, x_lo, x_hi, w, o_cover, buf: ti.template()):
    """Rows [r0, r1) of the capsules listed at ``ints[o_items + k0:o_items + k1]``: shape
    rows ``o_shape + s`` (ax, ay, bx, by, half width), keys ``ints[o_key + s]``.

    A pixel's coverage is ``half width + 1/2`` minus its centre's distance to the segment,
    clamped to [0, 1]; each row visits the span of the capsule of that radius, one pixel
    wider on each side.
    """
    for k in range(k0, k1):
        s = ints[o_items + k]
        f = 6 * (o_shape + s)
        ax, ay, bx, by = floats[f], floats[f + 1], floats[f + 2], floats[f + 3]
        r = floats[f + 4] + 0.5
        key = ints[o_key + s]
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        inv, nx, ny = 0.0, 0.0, 0.0
        if length2 > 0.0:
            inv = 1.0 / length2
            n = r / ti.sqrt(length2)
            nx, ny = -dy * n, dx * n
        y0, y1 = _rows(ti.min(ay, by) - r - 1.0, ti.max(ay, by) + r + 1.0, r0, r1)
        for py in range(y0, y1):
            qy = py + 0.5
            lo, hi = _INF, -_INF
            lo, hi = _disc(ax, ay, r, qy, lo, hi)
            lo, hi = _disc(bx, by, r, qy, lo, hi)
            if length2 > 0.0:
                lo, hi = _crossing(ax + nx, ay + ny, bx + nx, by + ny, qy, lo, hi)
                lo, hi = _crossing(bx + nx, by + ny, bx - nx, by - ny, qy, lo, hi)
                lo, hi = _crossing(bx - nx, by - ny, ax - nx, ay - ny, qy, lo, hi)
                lo, hi = _crossing(ax - nx, ay - ny, ax + nx, ay + ny, qy, lo, hi)
            x0 = ti.max(ti.cast(ti.floor(lo - 0.5), ti.i32), x_lo)
            x1 = ti.min(ti.cast(ti.ceil(hi + 0.5), ti.i32), x_hi)
            for px in range(x0, x1):
                qx = px + 0.5
                u = ti.math.clamp(((qx - ax) * dx + (qy - ay) * dy) * inv, 0.0, 1.0)
                ex, ey = qx - ax - u * dx, qy - ay - u * dy
                coverage = ti.math.clamp(r - ti.sqrt(ex * ex + ey * ey), 0.0, 1.0)
                _keep_max(buf, o_cover + py * w + px, coverage, key)


@ti.func
def _heads(k0, k1, ints: ti.template(), floats: ti.template(), o_items, o_shape, r0, r1,
           x_lo, x_hi, w, o_cover, buf: ti.template()):
    """Rows [r0, r1) of the arrow heads listed at ``ints[o_items + k0:o_items + k1]`` (shape
    rows ``o_shape + t``): coverage from the distance to the nearest edge."""
    for k in range(k0, k1):
        f = 6 * (o_shape + ints[o_items + k])
        ax, ay, bx, by = floats[f], floats[f + 1], floats[f + 2], floats[f + 3]
        cx, cy = floats[f + 4], floats[f + 5]
        area = _edge(ax, ay, bx, by, cx, cy)
        if area != 0.0:
            s = ti.math.sign(area)
            la = ti.max(ti.sqrt((bx - ax) ** 2 + (by - ay) ** 2), 1e-6)
            lb = ti.max(ti.sqrt((cx - bx) ** 2 + (cy - by) ** 2), 1e-6)
            lc = ti.max(ti.sqrt((ax - cx) ** 2 + (ay - cy) ** 2), 1e-6)
            y0, y1 = _rows(ti.min(ay, by, cy) - 1.0, ti.max(ay, by, cy) + 1.0, r0, r1)
            x0 = ti.max(ti.cast(ti.floor(ti.min(ax, bx, cx) - 1.5), ti.i32), x_lo)
            x1 = ti.min(ti.cast(ti.ceil(ti.max(ax, bx, cx) + 1.5), ti.i32), x_hi)
            for py in range(y0, y1):
                qy = py + 0.5
                for px in range(x0, x1):
                    qx = px + 0.5
                    d = ti.min(s * _edge(ax, ay, bx, by, qx, qy) / la,
                               s * _edge(bx, by, cx, cy, qx, qy) / lb,
                               s * _edge(cx, cy, ax, ay, qx, qy) / lc)
                    _keep_max(buf, o_cover + py * w + px, ti.math.clamp(d + 0.5, 0.0, 1.0),
                              _LAYER_BIT)


@ti.func
def _outside(px, py, x0, y0, x1, y1):
    """Whether a pixel lies outside the box [x0, x1) x [y0, y1)."""
    return px < x0 or px >= x1 or py < y0 or py >= y1


_ARROW_YUV = tuple(float(v) for v in yuv_codes(colors.ARROW_COLOR))
#: The first entries of the kernel's ``ints`` (see :meth:`RasterBackend._draw`).
_META = ("w", "n_tri", "n_seg", "o_owner", "o_key", "o_start", "o_items", "n_bands", "o_cell",
         "o_line", "x0", "y0", "x1", "y1", "keep_x0", "keep_y0", "keep_x1", "keep_y1")
_M = {name: k for k, name in enumerate(_META)}


@ti.func
def _stroke_colour(key, floats: ti.template(), o_line, arrow):
    """Coverage and colour of a stroke buffer entry (``key > 0``)."""
    a = ((key >> _COVERAGE_SHIFT) & _COVERAGE_LEVELS) / _COVERAGE_LEVELS
    top = arrow
    if key < _LAYER_BIT:
        e = o_line + 3 * (key & _INDEX_MASK)
        top = ti.Vector([floats[e], floats[e + 1], floats[e + 2]])
    return a, top


@ti.kernel
def _draw(floats: _F32_1D, ints: _I32_1D, cover: _I32_1D, out: _U8_1D, yuv: ti.template(),
          spread: ti.template()):
    """Draw the bands of the region ``x0, y0, x1, y1`` (even pixel coordinates) into ``out``.

    ``ints`` starts with the entries of :data:`_META`, then holds the triangles' cells (from
    ``o_owner``), the capsules' keys (from ``o_key``), the band lists' starts (from
    ``o_start``, a row of ``n_bands + 1`` per kind of shape) and the lists (from
    ``o_items``); ``floats`` the shapes, six numbers each (the fan triangles, then the
    capsules, then the arrow heads), then the cells' colours (from ``o_cell``) and the
    junctions' (from ``o_line``).  ``cover`` is the (h * w,) stroke buffer, zero outside
    the strokes being drawn.  ``out`` is a flat (h * w * 3,) RGB picture, or with ``yuv`` a
    yuv420p frame, holding the background; the ``keep`` box (the panel) is left as it is.
    Band ``j`` is iteration ``j * spread`` of the parallel loop (the others do nothing), so
    that each band is a task of its own (see :data:`CPU_CHUNK`).
    """
    w = ints[_M["w"]]
    hw = cover.shape[0]
    n_tri, n_seg = ints[_M["n_tri"]], ints[_M["n_seg"]]
    o_owner, o_key = ints[_M["o_owner"]], ints[_M["o_key"]]
    o_start, o_items = ints[_M["o_start"]], ints[_M["o_items"]]
    n_bands, o_cell, o_line = ints[_M["n_bands"]], ints[_M["o_cell"]], ints[_M["o_line"]]
    x_lo, y_lo, x_hi, y_hi = ints[_M["x0"]], ints[_M["y0"]], ints[_M["x1"]], ints[_M["y1"]]
    keep = ti.Vector([ints[_M["keep_x0"]], ints[_M["keep_y0"]], ints[_M["keep_x1"]],
                      ints[_M["keep_y1"]]])
    for k in range(n_bands * spread):
        if k % spread != 0:
            continue
        j = k // spread
        r0 = y_lo + j * BAND_ROWS
        r1 = ti.min(r0 + BAND_ROWS, y_hi)
        cells = o_start + _CELLS * (n_bands + 1) + j
        strokes = o_start + _STROKES * (n_bands + 1) + j
        heads = o_start + _HEADS * (n_bands + 1) + j
        _cells(ints[cells], ints[cells + 1], ints, floats, o_items, o_owner, o_cell, r0, r1,
               x_lo, x_hi, keep, w, hw, out, yuv)
        _strokes(ints[strokes], ints[strokes + 1], ints, floats, o_items, n_tri, o_key, r0, r1,
                 x_lo, x_hi, w, 0, cover)
        _heads(ints[heads], ints[heads + 1], ints, floats, o_items, n_tri + n_seg, r0, r1,
               x_lo, x_hi, w, 0, cover)
        if ti.static(yuv):
            qw = w // 2
            for by in range(r0 // 2, r1 // 2):
                for bx in range(x_lo // 2, x_hi // 2):
                    i0 = 2 * by * w + 2 * bx
                    if (cover[i0] | cover[i0 + 1] | cover[i0 + w] | cover[i0 + w + 1]) != 0:
                        write = _outside(2 * bx, 2 * by, keep[0], keep[1], keep[2], keep[3])
                        b = by * qw + bx
                        base_u = ti.cast(out[hw + b], ti.f32)
                        base_v = ti.cast(out[hw + hw // 4 + b], ti.f32)
                        du, dv = 0.0, 0.0
                        for q in ti.static(range(4)):
                            i = i0 + (q // 2) * w + q % 2
                            key = cover[i]
                            if key > 0:
                                a, top = _stroke_colour(key, floats, o_line,
                                                        ti.Vector(_ARROW_YUV))
                                base = ti.cast(out[i], ti.f32)
                                if write:
                                    out[i] = ti.cast(base + a * (top[0] - base) + 0.5, ti.u8)
                                du += 0.25 * a * (top[1] - base_u)
                                dv += 0.25 * a * (top[2] - base_v)
                                cover[i] = 0
                        if write:
                            out[hw + b] = ti.cast(base_u + du + 0.5, ti.u8)
                            out[hw + hw // 4 + b] = ti.cast(base_v + dv + 0.5, ti.u8)
        else:
            for py in range(r0, r1):
                for px in range(x_lo, x_hi):
                    i = py * w + px
                    key = cover[i]
                    if key > 0:
                        a, top = _stroke_colour(key, floats, o_line,
                                                ti.Vector(colors.ARROW_COLOR))
                        for ch in ti.static(range(3)):
                            base = ti.cast(out[3 * i + ch], ti.f32) / 255.0
                            out[3 * i + ch] = ti.cast(255.0 * (base + a * (top[ch] - base))
                                                      + 0.5, ti.u8)
                        cover[i] = 0


def _lowest(rows, *columns):
    """The least of some columns of each row (faster than a min over a strided view)."""
    return functools.reduce(np.minimum, (rows[:, c] for c in columns))


def _highest(rows, *columns):
    """The greatest of some columns of each row."""
    return functools.reduce(np.maximum, (rows[:, c] for c in columns))


def _band_lists(spans, y0, n_bands):
    """Which shapes reach which band.

    Parameters
    ----------
    spans : list of ((n_k,) float, (n_k,) float)
        For each kind of shape, the lowest and highest pixel row each shape can touch.
    y0 : int
        The first row of band 0.
    n_bands : int
        At most 32767.

    Returns
    -------
    start : (n_kinds, n_bands + 1) int32
        ``items[start[k, j]:start[k, j + 1]]`` are the shapes of kind k reaching band j.
    items : (m,) int32
        Shape indices, in a fixed order within each band (the shapes that reach it from its
        top, in increasing order, then those that reach it from the band above, and so on).
    """
    start = np.zeros((len(spans), n_bands + 1), dtype=np.int32)
    lists, offset = [], 0
    for k, (lo, hi) in enumerate(spans):
        # clipped to [0, n_bands - 1] first, so that truncating is taking the floor
        b0 = np.clip((lo - y0) * (1.0 / BAND_ROWS), 0, n_bands - 1).astype(np.int16)
        b1 = np.maximum(np.clip((hi - y0) * (1.0 / BAND_ROWS), 0, n_bands - 1).astype(np.int16),
                        b0)
        index = np.arange(len(b0), dtype=np.int32)
        bands, shapes = [b0], [index]
        for extra in range(1, int((b1 - b0).max(initial=0)) + 1):  # shapes over more bands
            more = b1 - b0 >= extra
            bands.append(b0[more] + extra)
            shapes.append(index[more])
        band = np.concatenate(bands)
        # a stable sort of 16-bit keys is a radix sort in numpy: linear in the shapes
        lists.append(np.concatenate(shapes)[np.argsort(band, kind="stable")])
        start[k, 1:] = offset + np.cumsum(np.bincount(band, minlength=n_bands))
        start[k, 0] = offset
        offset += len(band)
    return start, np.concatenate(lists)


class RasterBackend(Backend):
    """Draws drawings with this module's Taichi kernel (see :class:`~.backend.Backend`)."""

    name = "raster"

    def __init__(self, size):
        from t1taichi.render.ggui import ensure_taichi

        ensure_taichi()
        super().__init__(size)
        w, h = self.size
        self._cover = np.zeros(h * w, dtype=np.int32)
        on_cpu = ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)
        self._spread = CPU_CHUNK if on_cpu else 1

    def _draw(self, drawing, out, keep, yuv):
        """Draw the tissue into ``out`` (see :func:`_draw`) with colours for ``yuv`` or RGB."""
        n_cells, n_seg = len(drawing.cell_rgb), len(drawing.segments)
        if n_seg > MAX_SEGMENTS:
            raise ValueError(f"{n_seg} junctions: the raster backend draws at most "
                             f"{MAX_SEGMENTS}")
        w, h = self.size
        pts = np.concatenate([drawing.vertices.reshape(-1, 2), drawing.arrow_heads.reshape(-1, 2)])
        if not len(pts):
            return
        reach = 0.5 * max(drawing.line_width, drawing.arrow_width) + 2.0
        lo = 2 * (np.clip(np.floor(pts.min(axis=0) - reach), 0, self.size).astype(int) // 2)
        hi = 2 * -(-np.clip(np.ceil(pts.max(axis=0) + reach), 0, self.size).astype(int) // 2)
        hi = np.minimum(np.maximum(hi, lo), (w - w % 2, h - h % 2) if yuv else (w, h))
        n_bands = -(-(hi[1] - lo[1]) // BAND_ROWS)
        if n_bands <= 0 or hi[0] <= lo[0]:
            return

        n_tri, n_arrows = len(drawing.cell_vertices), len(drawing.arrow_shafts)
        n_strokes = n_seg + n_arrows
        # one row per shape (and a spare, so that no array is empty)
        shapes = np.zeros((n_tri + n_strokes + n_arrows + 1, 6), dtype=np.float32)
        _, owner = drawing.fan_corners(out=shapes[:n_tri].reshape(n_tri, 3, 2))
        seg = shapes[n_tri:n_tri + n_strokes]
        seg[:n_seg, :4] = drawing.segments.reshape(-1, 4)
        seg[:n_seg, 4] = 0.5 * drawing.line_width
        seg[n_seg:, :4] = drawing.arrow_shafts.reshape(-1, 4)
        seg[n_seg:, 4] = 0.5 * drawing.arrow_width
        head = shapes[n_tri + n_strokes:-1]
        head[:] = drawing.arrow_heads.reshape(-1, 6)
        reach_y = seg[:, 4] + 2.0
        start, items = _band_lists(
            [(_lowest(shapes[:n_tri], 1, 3, 5) - 1.0, _highest(shapes[:n_tri], 1, 3, 5) + 1.0),
             (_lowest(seg, 1, 3) - reach_y, _highest(seg, 1, 3) + reach_y),
             (_lowest(head, 1, 3, 5) - 2.0, _highest(head, 1, 3, 5) + 2.0)], lo[1], n_bands)
        key = np.arange(n_strokes, dtype=np.int32)
        key[n_seg:] = _LAYER_BIT
        tables = [np.asarray(drawing.cell_rgb, dtype=np.float64).reshape(-1, 3),
                  np.asarray(drawing.segment_rgb, dtype=np.float64).reshape(-1, 3)]
        if yuv:
            tables = [yuv_codes(t) for t in tables]
        floats = np.concatenate([shapes.ravel()] + [t.ravel() for t in tables]).astype(np.float32)
        o_owner = len(_META)
        o_key = o_owner + n_tri
        o_start = o_key + n_strokes
        values = dict(w=w, n_tri=n_tri, n_seg=n_strokes, o_owner=o_owner, o_key=o_key,
                      o_start=o_start, o_items=o_start + start.size, n_bands=n_bands,
                      o_cell=shapes.size, o_line=shapes.size + 3 * n_cells,
                      x0=lo[0], y0=lo[1], x1=hi[0], y1=hi[1],
                      keep_x0=keep[0], keep_y0=keep[1], keep_x1=keep[2], keep_y1=keep[3])
        meta = np.array([values[name] for name in _META], dtype=np.int32)
        ints = np.concatenate([meta, np.asarray(owner, dtype=np.int32), key, start.ravel(),
                               items])
        _draw(floats, ints, self._cover, out, yuv, self._spread)

    def draw(self, drawing):
        """Draw the tissue (:meth:`Backend.draw`) into an RGB picture."""
        w, h = self.size
        out = np.empty((h, w, 3), dtype=np.uint8)
        out[:] = [int(255 * c + 0.5) for c in colors.BACKGROUND]
        self._draw(drawing, out.ravel(), (0, 0, 0, 0), False)
        return out

    def draw_yuv(self, drawing, backdrop, keep):
        """Draw a drawing over a yuv420p backdrop (background and panel), for a movie.

        Parameters
        ----------
        drawing : t1taichi.render.drawing.Drawing
        backdrop : (width * height * 3 // 2,) uint8
            The frame without the tissue (:func:`t1taichi.render.encode.rgb_to_yuv420`).
        keep : (x0, y0, x1, y1)
            Pixels (even coordinates) left as the backdrop has them: the panel.

        Returns
        -------
        (width * height * 3 // 2,) uint8
            The Y plane, then U and V at half resolution (width and height must be even).
        """
        out = backdrop.copy()
        self._draw(drawing, out, tuple(int(v) for v in keep), True)
        return out

    def close(self):
        """Nothing to release: the buffers are numpy arrays."""
