"""Taichi rasteriser: the fast CPU backend, antialiased, writing RGB or the movie's YUV directly.

A frame is drawn by one kernel launch, in bands of :data:`BAND_ROWS` rows, one parallel task
per band: each band has the lists of the shapes that reach it (made on the host,
:func:`_band_lists`), draws them into its rows of two per-pixel buffers, then composes its
rows.  No two tasks touch the same pixel, so no atomics are needed, the result does not
depend on the order of the tasks, and a band's buffers stay in the cache while it is drawn.

1. **Cells**: the fan triangles of :meth:`Drawing.fan_corners` write their cell index into
   ``cell_id`` where the pixel centre is inside, one span per row between the triangle's
   edge crossings (no antialiasing: every cell edge lies under a junction).  An edge shared
   by two triangles is crossed at the same point by both, so they neither overlap nor leave
   a gap.
2. **Junctions and arrow shafts** are capsules (round caps, so that the three junctions at
   a vertex join without notches) and **arrow heads** are triangles, both with analytic
   antialiasing: the coverage of a pixel is its centre's distance to the shape's edge,
   clamped to one pixel.  A capsule's row visits only the span of its end discs and the
   rectangle between them.  Each keeps the largest ``layer | coverage | index`` packed in an
   int32, so where shapes overlap the top layer (arrows over junctions), then the
   best-covering shape wins.
3. **Compose**, only over the pixels that the drawing reaches: each is its cell's fill (or
   the background) blended with the winning stroke by its coverage, and both buffers are
   cleared there for the next frame.  The YUV variant writes the movie's planar yuv420p
   (BT.709, limited range; chroma from the mean colour of each 2 × 2 block,
   :mod:`t1taichi.render.encode`) over a backdrop that already holds the background and the
   panel, so ffmpeg encodes without converting; its colour tables hold code values, since
   the conversion is linear (blending, and the 2 × 2 mean, commute with it).

Arrays are passed to the kernel as ndarrays (numpy, zero-copy on the CPU), so a count that
changes between frames never recompiles anything.  The kernel runs on the process's Taichi
runtime (:func:`t1taichi.render.ggui.ensure_taichi`), on the CPU or a GPU.  (No
``from __future__ import annotations`` here: Taichi reads the kernels' annotations as types.)
"""

import numpy as np
import taichi as ti

from t1taichi.render import colors
from t1taichi.render.backend import Backend
from t1taichi.render.encode import yuv_codes

__all__ = ["BAND_ROWS", "CPU_CHUNK", "MAX_SEGMENTS", "RasterBackend"]

#: Pixel buffers are flat (row-major, ``row * width + column``): Taichi indexes a 1-D
#: ndarray about five times faster than a 2-D one on the CPU.
_F32_1D = ti.types.ndarray(dtype=ti.f32, ndim=1)
_F32_2D = ti.types.ndarray(dtype=ti.f32, ndim=2)
_I32_1D = ti.types.ndarray(dtype=ti.i32, ndim=1)
_I32_2D = ti.types.ndarray(dtype=ti.i32, ndim=2)
_U8_1D = ti.types.ndarray(dtype=ti.u8, ndim=1)
_BOX = ti.types.vector(4, ti.i32)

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
def _cells(k0, k1, items: ti.template(), tri: ti.template(), owner: ti.template(), r0, r1,
           x_lo, x_hi, w, cell_id: ti.template()):
    """Rows [r0, r1) of the fan triangles ``items[k0:k1]``: (ax, ay, bx, by, cx, cy) pixels."""
    for k in range(k0, k1):
        t = items[k]
        ax, ay, bx, by, cx, cy = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
        y0, y1 = _rows(ti.min(ay, by, cy), ti.max(ay, by, cy), r0, r1)
        for py in range(y0, y1):
            qy = py + 0.5
            lo, hi = _INF, -_INF
            lo, hi = _crossing(ax, ay, bx, by, qy, lo, hi)
            lo, hi = _crossing(bx, by, cx, cy, qy, lo, hi)
            lo, hi = _crossing(cx, cy, ax, ay, qy, lo, hi)
            x0 = ti.max(ti.cast(ti.ceil(lo - 0.5), ti.i32), x_lo)
            x1 = ti.min(ti.cast(ti.ceil(hi - 0.5), ti.i32), x_hi)
            for px in range(x0, x1):
                cell_id[py * w + px] = owner[t]


@ti.func
def _strokes(k0, k1, items: ti.template(), seg: ti.template(), key: ti.template(), r0, r1,
             x_lo, x_hi, w, cover: ti.template()):
    """Rows [r0, r1) of the capsules ``items[k0:k1]``: (ax, ay, bx, by, half width) pixels.

    A pixel's coverage is ``half width + 1/2`` minus its centre's distance to the segment,
    clamped to [0, 1]; each row visits the span of the capsule of that radius, one pixel
    wider on each side.
    """
    for k in range(k0, k1):
        s = items[k]
        ax, ay, bx, by = seg[s, 0], seg[s, 1], seg[s, 2], seg[s, 3]
        r = seg[s, 4] + 0.5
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
                _keep_max(cover, py * w + px, coverage, key[s])


@ti.func
def _heads(k0, k1, items: ti.template(), tri: ti.template(), r0, r1, x_lo, x_hi, w,
           cover: ti.template()):
    """Rows [r0, r1) of the arrow heads ``items[k0:k1]``: coverage from the distance to the
    nearest edge."""
    for k in range(k0, k1):
        t = items[k]
        ax, ay, bx, by, cx, cy = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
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
                    _keep_max(cover, py * w + px, ti.math.clamp(d + 0.5, 0.0, 1.0), _LAYER_BIT)


@ti.func
def _pixel(i, cell_id: ti.template(), cover: ti.template(), cell_col: ti.template(),
           line_col: ti.template(), background, arrow):
    """Colour of flat pixel ``i`` in the tables' space (RGB or YUV); clears both buffers."""
    col = background
    c = cell_id[i]
    if c >= 0:
        col = ti.Vector([cell_col[3 * c], cell_col[3 * c + 1], cell_col[3 * c + 2]])
        cell_id[i] = -1
    key = cover[i]
    if key > 0:
        a = ((key >> _COVERAGE_SHIFT) & _COVERAGE_LEVELS) / _COVERAGE_LEVELS
        top = arrow
        if key < _LAYER_BIT:
            e = key & _INDEX_MASK
            top = ti.Vector([line_col[3 * e], line_col[3 * e + 1], line_col[3 * e + 2]])
        col = (1.0 - a) * col + a * top
        cover[i] = 0
    return col


@ti.func
def _outside(px, py, box):
    """Whether a pixel lies outside ``box = (x0, y0, x1, y1)``."""
    return px < box[0] or px >= box[2] or py < box[1] or py >= box[3]


_BACKGROUND_YUV = tuple(float(v) for v in yuv_codes(colors.BACKGROUND))
_ARROW_YUV = tuple(float(v) for v in yuv_codes(colors.ARROW_COLOR))


@ti.kernel
def _draw(tri: _F32_2D, owner: _I32_1D, seg: _F32_2D, key: _I32_1D, head: _F32_2D,
          start: _I32_2D, items: _I32_1D, cell_col: _F32_1D, line_col: _F32_1D, w: ti.i32,
          region: _BOX, keep: _BOX, cell_id: _I32_1D, cover: _I32_1D, out: _U8_1D,
          yuv: ti.template(), spread: ti.template()):
    """Draw the bands of ``region = (x0, y0, x1, y1)`` (even pixel coordinates) into ``out``.

    ``start[kind, j] ... start[kind, j + 1]`` are the entries of ``items`` that list the
    shapes of a kind reaching band ``j`` (band 0 starts at row ``y0``).  ``out`` is a flat
    (h * w * 3,) RGB picture, or with ``yuv`` a yuv420p frame whose blocks inside ``keep``
    (pixels, even; the panel) are left as they are.  Band ``j`` is iteration ``j * spread``
    of the parallel loop (the others do nothing), so that each band is a task of its own
    (see :data:`CPU_CHUNK`).
    """
    h = cell_id.shape[0] // w
    x_lo, x_hi = region[0], region[2]
    for k in range((start.shape[1] - 1) * spread):
        if k % spread != 0:
            continue
        j = k // spread
        r0 = region[1] + j * BAND_ROWS
        r1 = ti.min(r0 + BAND_ROWS, region[3])
        _cells(start[_CELLS, j], start[_CELLS, j + 1], items, tri, owner, r0, r1, x_lo, x_hi,
               w, cell_id)
        _strokes(start[_STROKES, j], start[_STROKES, j + 1], items, seg, key, r0, r1, x_lo,
                 x_hi, w, cover)
        _heads(start[_HEADS, j], start[_HEADS, j + 1], items, head, r0, r1, x_lo, x_hi, w,
               cover)
        if ti.static(yuv):
            qw = w // 2
            for by in range(r0 // 2, r1 // 2):
                for bx in range(x_lo // 2, x_hi // 2):
                    write = _outside(2 * bx, 2 * by, keep)
                    mean = ti.Vector([0.0, 0.0, 0.0])
                    for q in ti.static(range(4)):
                        i = (2 * by + q // 2) * w + 2 * bx + q % 2
                        c = _pixel(i, cell_id, cover, cell_col, line_col,
                                   ti.Vector(_BACKGROUND_YUV), ti.Vector(_ARROW_YUV))
                        if write:
                            out[i] = ti.cast(c[0] + 0.5, ti.u8)
                        mean += 0.25 * c
                    if write:
                        out[h * w + by * qw + bx] = ti.cast(mean[1] + 0.5, ti.u8)
                        out[h * w + (h // 2) * qw + by * qw + bx] = ti.cast(mean[2] + 0.5,
                                                                            ti.u8)
        else:
            for py in range(r0, r1):
                for px in range(x_lo, x_hi):
                    i = py * w + px
                    c = _pixel(i, cell_id, cover, cell_col, line_col,
                               ti.Vector(colors.BACKGROUND), ti.Vector(colors.ARROW_COLOR))
                    for ch in ti.static(range(3)):
                        out[3 * i + ch] = ti.cast(255.0 * c[ch] + 0.5, ti.u8)


def _f32(a, shape):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(shape))


def _band_lists(spans, y0, n_bands):
    """Which shapes reach which band.

    Parameters
    ----------
    spans : list of ((n_k,) float, (n_k,) float)
        For each kind of shape, the lowest and highest pixel row each shape can touch.
    y0 : int
        The first row of band 0.
    n_bands : int

    Returns
    -------
    start : (n_kinds, n_bands + 1) int32
        ``items[start[k, j]:start[k, j + 1]]`` are the shapes of kind k reaching band j.
    items : (m,) int32
        Shape indices, in increasing order within each band.
    """
    start = np.zeros((len(spans), n_bands + 1), dtype=np.int32)
    lists, offset = [], 0
    for k, (lo, hi) in enumerate(spans):
        b0 = np.clip(np.floor((np.asarray(lo) - y0) / BAND_ROWS), 0, n_bands - 1).astype(np.int64)
        b1 = np.clip(np.floor((np.asarray(hi) - y0) / BAND_ROWS), -1, n_bands - 1).astype(np.int64)
        count = np.maximum(b1 - b0 + 1, 0)
        shape = np.repeat(np.arange(len(count), dtype=np.int32), count)
        first = np.repeat(np.cumsum(count) - count, count)
        band = np.repeat(b0, count) + (np.arange(len(shape)) - first)
        order = np.argsort(band, kind="stable")
        lists.append(shape[order])
        start[k, 1:] = offset + np.cumsum(np.bincount(band, minlength=n_bands))
        start[k, 0] = offset
        offset += len(shape)
    return start, np.concatenate(lists).astype(np.int32)


class RasterBackend(Backend):
    """Draws drawings with this module's Taichi kernel (see :class:`~.backend.Backend`)."""

    name = "raster"

    def __init__(self, size):
        from t1taichi.render.ggui import ensure_taichi

        ensure_taichi()
        super().__init__(size)
        w, h = self.size
        self._cell_id = np.full(h * w, -1, dtype=np.int32)
        self._cover = np.zeros(h * w, dtype=np.int32)
        on_cpu = ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)
        self._spread = CPU_CHUNK if on_cpu else 1

    def _draw(self, drawing, out, keep, yuv):
        """Draw the tissue into ``out`` (see :func:`_draw`) with colours for ``yuv`` or RGB."""
        if len(drawing.segments) > MAX_SEGMENTS:
            raise ValueError(f"{len(drawing.segments)} junctions: the raster backend draws at "
                             f"most {MAX_SEGMENTS}")
        w, h = self.size
        pts = np.concatenate([drawing.vertices.reshape(-1, 2), drawing.arrow_heads.reshape(-1, 2)])
        if not len(pts):
            return
        reach = 0.5 * max(drawing.line_width, drawing.arrow_width) + 2.0
        lo = 2 * (np.clip(np.floor(pts.min(axis=0) - reach), 0, self.size).astype(int) // 2)
        hi = 2 * -(-np.clip(np.ceil(pts.max(axis=0) + reach), 0, self.size).astype(int) // 2)
        hi = np.minimum(np.maximum(hi, lo), (w - w % 2, h - h % 2) if yuv else (w, h))
        region = (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
        n_bands = -(-(region[3] - region[1]) // BAND_ROWS)
        if n_bands <= 0 or region[2] <= region[0]:
            return

        corners, owner = drawing.fan_corners()
        tri = _f32(corners, (-1, 6))
        n_arrows = len(drawing.arrow_shafts)
        seg = np.empty((len(drawing.segments) + n_arrows, 5), dtype=np.float32)
        seg[:len(drawing.segments), :4] = drawing.segments.reshape(-1, 4)
        seg[:len(drawing.segments), 4] = 0.5 * drawing.line_width
        seg[len(drawing.segments):, :4] = drawing.arrow_shafts.reshape(-1, 4)
        seg[len(drawing.segments):, 4] = 0.5 * drawing.arrow_width
        key = np.arange(len(seg), dtype=np.int32)
        key[len(drawing.segments):] = _LAYER_BIT
        head = _f32(drawing.arrow_heads, (-1, 6))
        tri_y, seg_y, head_y = tri[:, 1::2], seg[:, 1:4:2], head[:, 1::2]
        reach_y = seg[:, 4] + 2.0
        start, items = _band_lists(
            [(tri_y.min(axis=1) - 1.0, tri_y.max(axis=1) + 1.0),
             (seg_y.min(axis=1) - reach_y, seg_y.max(axis=1) + reach_y),
             (head_y.min(axis=1) - 2.0, head_y.max(axis=1) + 2.0)], region[1], n_bands)
        convert = yuv_codes if yuv else None
        _draw(_nonempty(tri, (1, 6)), _nonempty(np.asarray(owner, np.int32), (1,)),
              _nonempty(seg, (1, 5)), _nonempty(key, (1,)), _nonempty(head, (1, 6)),
              start, _nonempty(items, (1,)), self._table(drawing.cell_rgb, convert),
              self._table(drawing.segment_rgb, convert), w, region, keep, self._cell_id,
              self._cover, out, yuv, self._spread)

    @staticmethod
    def _table(rgb, convert=None):
        """A flat float32 colour table (one row even when empty)."""
        rgb = np.asarray(rgb, dtype=np.float64).reshape(-1, 3) if len(rgb) else np.zeros((1, 3))
        return _f32(rgb if convert is None else convert(rgb), -1)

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


def _nonempty(a, shape):
    """``a``, or zeros of ``shape`` when it is empty: a kernel argument needs an element."""
    return a if len(a) else np.zeros(shape, dtype=a.dtype)
