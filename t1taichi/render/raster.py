"""Taichi rasteriser: the fast CPU backend, antialiased, writing RGB or the movie's YUV directly.

A frame is drawn in three passes over two per-pixel buffers, then composed:

1. **Cells** (:func:`_fill_cells`): the fan triangles of :meth:`Drawing.fan_corners`, one
   parallel task per triangle over its bounding box, write their cell index into ``cell_id``
   where the pixel centre is inside (no antialiasing: every cell edge lies under a junction).
2. **Junctions and arrow shafts** (:func:`_stroke`) are capsules (round caps, so that the
   three junctions at a vertex join without notches) and **arrow heads**
   (:func:`_fill_heads`) are triangles, both with analytic antialiasing: the coverage of a
   pixel is its centre's distance to the shape's edge, clamped to one pixel.  Each writes
   ``layer | coverage | index`` packed in an int32 with an atomic max, so where shapes overlap
   the top layer (arrows over junctions), then the best-covering shape wins, whatever the
   order of the parallel tasks.
3. **Compose** (:func:`_compose_rgb`, :func:`_compose_yuv`), only over the pixels that the
   drawing reaches: each is its cell's fill (or the background) blended with the winning
   stroke by its coverage, and both buffers are cleared there for the next frame.  The YUV
   variant writes the movie's planar yuv420p (BT.709, limited range; chroma from the mean
   colour of each 2 × 2 block, :mod:`t1taichi.render.encode`) over a backdrop that already
   holds the background and the panel, so ffmpeg encodes without converting.

Arrays are passed to the kernels as ndarrays (numpy, zero-copy on the CPU), so a count that
changes between frames never recompiles anything.  The kernels run on the process's Taichi
runtime (:func:`t1taichi.render.ggui.ensure_taichi`), on the CPU or a GPU.  (No
``from __future__ import annotations`` here: Taichi reads the kernels' annotations as types.)
"""

import numpy as np
import taichi as ti

from t1taichi.render import colors
from t1taichi.render.backend import Backend
from t1taichi.render.encode import YUV_COEFFICIENTS

__all__ = ["RasterBackend"]

_F32_2D = ti.types.ndarray(dtype=ti.f32, ndim=2)
#: Pixel buffers are flat (row-major, ``row * width + column``): Taichi indexes a 1-D
#: ndarray about five times faster than a 2-D one on the CPU.
_I32_1D = ti.types.ndarray(dtype=ti.i32, ndim=1)
_F32_1D = ti.types.ndarray(dtype=ti.f32, ndim=1)
_U8_1D = ti.types.ndarray(dtype=ti.u8, ndim=1)

#: Packing of the stroke buffer: bit 30 the layer (1 = arrows), bits 23-29 the coverage in
#: 1/127 steps, bits 0-22 the junction index.
_LAYER_BIT = 1 << 30
_COVERAGE_SHIFT = 23
_COVERAGE_LEVELS = 127
_INDEX_MASK = (1 << _COVERAGE_SHIFT) - 1
#: Most junctions one frame can hold.
MAX_SEGMENTS = _INDEX_MASK + 1

_KR, _KB = YUV_COEFFICIENTS


@ti.func
def _box(lo_x, hi_x, lo_y, hi_y, w, h):
    """Pixel index ranges [x0, x1) x [y0, y1) whose centres can lie in a box, clipped."""
    x0 = ti.max(ti.cast(ti.floor(lo_x - 0.5), ti.i32), 0)
    x1 = ti.min(ti.cast(ti.ceil(hi_x + 0.5), ti.i32), w)
    y0 = ti.max(ti.cast(ti.floor(lo_y - 0.5), ti.i32), 0)
    y1 = ti.min(ti.cast(ti.ceil(hi_y + 0.5), ti.i32), h)
    return x0, x1, y0, y1


@ti.func
def _edge(ax, ay, bx, by, qx, qy):
    """Twice the signed area of (a, b, q): positive with q left of a->b (y down: clockwise)."""
    return (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)


@ti.kernel
def _fill_cells(tri: _F32_2D, owner: _I32_1D, w: ti.i32, h: ti.i32, cell_id: _I32_1D):
    """Write each triangle's owner into the pixels whose centre it contains.

    ``tri`` is (n, 6) pixel coordinates (ax, ay, bx, by, cx, cy); ``owner`` (n,) the cell;
    ``cell_id`` the (h * w,) buffer.
    """
    for t in range(tri.shape[0]):
        ax, ay, bx, by, cx, cy = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
        area = _edge(ax, ay, bx, by, cx, cy)
        if area != 0.0:
            s = ti.math.sign(area)
            x0, x1, y0, y1 = _box(ti.min(ax, bx, cx), ti.max(ax, bx, cx),
                                  ti.min(ay, by, cy), ti.max(ay, by, cy), w, h)
            for py in range(y0, y1):
                qy = py + 0.5
                for px in range(x0, x1):
                    qx = px + 0.5
                    if (s * _edge(ax, ay, bx, by, qx, qy) >= 0.0
                            and s * _edge(bx, by, cx, cy, qx, qy) >= 0.0
                            and s * _edge(cx, cy, ax, ay, qx, qy) >= 0.0):
                        cell_id[py * w + px] = owner[t]


@ti.func
def _cover(cover: ti.template(), i, coverage, key):
    q = ti.cast(coverage * _COVERAGE_LEVELS + 0.5, ti.i32)
    if q > 0:
        ti.atomic_max(cover[i], key | (q << _COVERAGE_SHIFT))


@ti.kernel
def _stroke(seg: _F32_2D, half_width: ti.f32, layer: ti.i32, w: ti.i32, h: ti.i32,
            cover: _I32_1D):
    """Antialiased capsules of half-width ``half_width`` pixels around (n, 4) segments."""
    for s in range(seg.shape[0]):
        ax, ay, bx, by = seg[s, 0], seg[s, 1], seg[s, 2], seg[s, 3]
        r = half_width + 0.5
        x0, x1, y0, y1 = _box(ti.min(ax, bx) - r, ti.max(ax, bx) + r,
                              ti.min(ay, by) - r, ti.max(ay, by) + r, w, h)
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        key = layer | s
        for py in range(y0, y1):
            qy = py + 0.5
            for px in range(x0, x1):
                qx = px + 0.5
                u = 0.0
                if length2 > 0.0:
                    u = ti.math.clamp(((qx - ax) * dx + (qy - ay) * dy) / length2, 0.0, 1.0)
                ex, ey = qx - ax - u * dx, qy - ay - u * dy
                coverage = ti.math.clamp(r - ti.sqrt(ex * ex + ey * ey), 0.0, 1.0)
                _cover(cover, py * w + px, coverage, key)


@ti.kernel
def _fill_heads(tri: _F32_2D, layer: ti.i32, w: ti.i32, h: ti.i32, cover: _I32_1D):
    """Antialiased (n, 6) triangles: coverage from the distance to the nearest edge."""
    for t in range(tri.shape[0]):
        ax, ay, bx, by, cx, cy = tri[t, 0], tri[t, 1], tri[t, 2], tri[t, 3], tri[t, 4], tri[t, 5]
        area = _edge(ax, ay, bx, by, cx, cy)
        if area != 0.0:
            s = ti.math.sign(area)
            la = ti.max(ti.sqrt((bx - ax) ** 2 + (by - ay) ** 2), 1e-6)
            lb = ti.max(ti.sqrt((cx - bx) ** 2 + (cy - by) ** 2), 1e-6)
            lc = ti.max(ti.sqrt((ax - cx) ** 2 + (ay - cy) ** 2), 1e-6)
            x0, x1, y0, y1 = _box(ti.min(ax, bx, cx) - 1.0, ti.max(ax, bx, cx) + 1.0,
                                  ti.min(ay, by, cy) - 1.0, ti.max(ay, by, cy) + 1.0, w, h)
            for py in range(y0, y1):
                qy = py + 0.5
                for px in range(x0, x1):
                    qx = px + 0.5
                    d = ti.min(s * _edge(ax, ay, bx, by, qx, qy) / la,
                               s * _edge(bx, by, cx, cy, qx, qy) / lb,
                               s * _edge(cx, cy, ax, ay, qx, qy) / lc)
                    _cover(cover, py * w + px, ti.math.clamp(d + 0.5, 0.0, 1.0), layer)


@ti.func
def _pixel(i, cell_id: ti.template(), cover: ti.template(), cell_rgb: ti.template(),
           line_rgb: ti.template()):
    """Colour in [0, 1] of flat pixel ``i``; clears both buffers there for the next frame."""
    rgb = ti.Vector(colors.BACKGROUND)
    c = cell_id[i]
    if c >= 0:
        rgb = ti.Vector([cell_rgb[3 * c], cell_rgb[3 * c + 1], cell_rgb[3 * c + 2]])
    key = cover[i]
    if key > 0:
        a = ((key >> _COVERAGE_SHIFT) & _COVERAGE_LEVELS) / _COVERAGE_LEVELS
        top = ti.Vector(colors.ARROW_COLOR)
        if key < _LAYER_BIT:
            e = key & _INDEX_MASK
            top = ti.Vector([line_rgb[3 * e], line_rgb[3 * e + 1], line_rgb[3 * e + 2]])
        rgb = (1.0 - a) * rgb + a * top
    cell_id[i] = -1
    cover[i] = 0
    return rgb


@ti.func
def _outside(px, py, box):
    """Whether a pixel lies outside ``box = (x0, y0, x1, y1)``."""
    return px < box[0] or px >= box[2] or py < box[1] or py >= box[3]


_BOX = ti.types.vector(4, ti.i32)


@ti.kernel
def _compose_rgb(cell_id: _I32_1D, cover: _I32_1D, cell_rgb: _F32_1D, line_rgb: _F32_1D,
                 w: ti.i32, region: _BOX, out: _U8_1D):
    """Write the pixels of ``region = (x0, y0, x1, y1)`` into a flat (h * w * 3,) RGB picture."""
    rw = region[2] - region[0]
    for k in range(rw * (region[3] - region[1])):
        i = (region[1] + k // rw) * w + region[0] + k % rw
        rgb = _pixel(i, cell_id, cover, cell_rgb, line_rgb)
        for c in ti.static(range(3)):
            out[3 * i + c] = ti.cast(255.0 * rgb[c] + 0.5, ti.u8)


@ti.func
def _luma(rgb):
    return _KR * rgb[0] + (1.0 - _KR - _KB) * rgb[1] + _KB * rgb[2]


@ti.kernel
def _compose_yuv(cell_id: _I32_1D, cover: _I32_1D, cell_rgb: _F32_1D, line_rgb: _F32_1D,
                 w: ti.i32, region: _BOX, keep: _BOX, out: _U8_1D):
    """Write the 2 × 2 blocks of ``region`` (block units) into a flat yuv420p frame.

    Blocks inside ``keep`` (block units; the panel) are left as they are.  The frame is
    BT.709, limited range: Y (h, w), then U and V (h/2, w/2).
    """
    h = cell_id.shape[0] // w
    hw, qw = h // 2, w // 2
    rw = region[2] - region[0]
    for k in range(rw * (region[3] - region[1])):
        by, bx = region[1] + k // rw, region[0] + k % rw
        mean = ti.Vector([0.0, 0.0, 0.0])
        for j in ti.static(range(4)):
            i = (2 * by + j // 2) * w + 2 * bx + j % 2
            rgb = _pixel(i, cell_id, cover, cell_rgb, line_rgb)
            if _outside(bx, by, keep):
                out[i] = ti.cast(16.0 + 219.0 * _luma(rgb) + 0.5, ti.u8)
            mean += 0.25 * rgb
        if _outside(bx, by, keep):
            y = _luma(mean)
            u = 128.0 + 224.0 * (mean[2] - y) / (2.0 * (1.0 - _KB))
            v = 128.0 + 224.0 * (mean[0] - y) / (2.0 * (1.0 - _KR))
            out[h * w + by * qw + bx] = ti.cast(u + 0.5, ti.u8)
            out[h * w + hw * qw + by * qw + bx] = ti.cast(v + 0.5, ti.u8)


def _f32(a, shape):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(shape))


class RasterBackend(Backend):
    """Draws drawings with this module's Taichi kernels (see :class:`~.backend.Backend`)."""

    name = "raster"

    def __init__(self, size):
        from t1taichi.render.ggui import ensure_taichi

        ensure_taichi()
        super().__init__(size)
        w, h = self.size
        self._cell_id = np.full(h * w, -1, dtype=np.int32)
        self._cover = np.zeros(h * w, dtype=np.int32)

    def _rasterise(self, drawing):
        """Passes 1 and 2.

        Returns
        -------
        cell_rgb, line_rgb : flat float32 colour tables for the compose pass
        region : (x0, y0, x1, y1)
            Pixels that hold everything drawn (the drawing's extent plus the line width).
        """
        if len(drawing.segments) > MAX_SEGMENTS:
            raise ValueError(f"{len(drawing.segments)} junctions: the raster backend draws at "
                             f"most {MAX_SEGMENTS}")
        w, h = self.size
        corners, owner = drawing.fan_corners()
        if len(corners):
            _fill_cells(_f32(corners, (-1, 6)), np.ascontiguousarray(owner, dtype=np.int32),
                        w, h, self._cell_id)
        if len(drawing.segments):
            _stroke(_f32(drawing.segments, (-1, 4)), 0.5 * drawing.line_width, 0, w, h,
                    self._cover)
        if len(drawing.arrow_shafts):
            _stroke(_f32(drawing.arrow_shafts, (-1, 4)), 0.5 * drawing.arrow_width, _LAYER_BIT,
                    w, h, self._cover)
            _fill_heads(_f32(drawing.arrow_heads, (-1, 6)), _LAYER_BIT, w, h, self._cover)
        # a table needs one row even when empty: kernels index it only where it is used
        cell_rgb = _f32(drawing.cell_rgb if len(drawing.cell_rgb) else np.zeros(3), -1)
        line_rgb = _f32(drawing.segment_rgb if len(drawing.segment_rgb) else np.zeros(3), -1)
        pts = np.concatenate([drawing.vertices.reshape(-1, 2), drawing.arrow_heads.reshape(-1, 2)])
        if not len(pts):
            return cell_rgb, line_rgb, (0, 0, 0, 0)
        reach = 0.5 * max(drawing.line_width, drawing.arrow_width) + 2.0
        lo = np.clip(np.floor(pts.min(axis=0) - reach), 0, self.size).astype(int)
        hi = np.clip(np.ceil(pts.max(axis=0) + reach), 0, self.size).astype(int)
        return cell_rgb, line_rgb, (lo[0], lo[1], max(hi[0], lo[0]), max(hi[1], lo[1]))

    def draw(self, drawing):
        """Draw the tissue (:meth:`Backend.draw`): rasterise, then compose into RGB."""
        w, h = self.size
        out = np.empty((h, w, 3), dtype=np.uint8)
        out[:] = [int(255 * c + 0.5) for c in colors.BACKGROUND]
        cell_rgb, line_rgb, region = self._rasterise(drawing)
        _compose_rgb(self._cell_id, self._cover, cell_rgb, line_rgb, w, region, out.ravel())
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
        w, _ = self.size
        out = backdrop.copy()
        cell_rgb, line_rgb, (x0, y0, x1, y1) = self._rasterise(drawing)
        blocks = (x0 // 2, y0 // 2, (x1 + 1) // 2, (y1 + 1) // 2)
        _compose_yuv(self._cell_id, self._cover, cell_rgb, line_rgb, w, blocks,
                     tuple(int(v) // 2 for v in keep), out)
        return out

    def close(self):
        """Nothing to release: the buffers are numpy arrays."""
