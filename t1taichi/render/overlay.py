"""The panel: simulated time, phase, colour bars and cell legend, drawn with Pillow.

GGUI does not draw ImGui widgets offscreen, so no backend draws text or colour bars itself:
each renders only the tissue, and :class:`Panel` paints the panel box of the picture (beside
or below the tissue, see :class:`t1taichi.render.drawing.Layout`) over the result, or hands it
to the raster backend to paste while it composes.  The static part (colour bars, ticks,
titles, legend) is drawn once per panel; only the time label is drawn per frame, from glyph
masks that FreeType rasterises once per character (:class:`_Glyphs`), grey on the background,
so that a movie frame changes only its luma there.

Every text is fitted to its box: a font shrinks until the text fits, so nothing is clipped at
the picture's edge.  Text is DejaVu Sans (matplotlib's), sized in units of
:attr:`Layout.unit` (a 1024-pixel picture has 1).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from t1taichi.config import CELL_TYPES
from t1taichi.render import colors
from t1taichi.render.encode import grey_luma

__all__ = ["Panel"]

#: Font sizes in pixels per :attr:`Layout.unit`.
TIME_PX, TEXT_PX, TICK_PX = 30, 22, 19
#: Smallest font drawn, pixels.
MIN_PX = 6
_MUTED = (90, 90, 90)


@lru_cache(maxsize=64)
def _font(px, bold=False):
    import matplotlib
    from PIL import ImageFont

    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name),
                              size=int(px))


def _fitted_size(px, max_width, length):
    """The largest size of at most ``px`` pixels (at least :data:`MIN_PX`) at which
    ``length(size)`` is at most ``max_width``, or ``None``."""
    px = max(int(round(px)), MIN_PX)
    while length(px) > max_width:
        if px == MIN_PX:
            return None
        px -= 1
    return px


def _fitted(text, px, max_width, bold=False):
    """The font of at most ``px`` pixels in which ``text`` is at most ``max_width`` wide, or
    ``None`` if even :data:`MIN_PX` is too wide (the text is then left out, not clipped)."""
    size = _fitted_size(px, max_width, lambda s: _font(s, bold).getlength(text))
    return None if size is None else _font(size, bold)


class _Glyphs:
    """Grey text of one font laid out from cached glyph masks.

    FreeType rasterises each character once; a string is then its characters' masks placed
    at their advances (no kerning), which costs a few array blends instead of a rasterisation
    per frame.

    Parameters
    ----------
    font : PIL.ImageFont.FreeTypeFont
    """

    def __init__(self, font):
        self.size = font.size
        self._font = font
        self._cache = {}

    def _glyph(self, ch):
        """(mask, left, top, advance) of a character: a uint8 coverage mask and its offset
        from the pen position on the ascender line."""
        glyph = self._cache.get(ch)
        if glyph is None:
            from PIL import Image, ImageDraw

            left, top, right, bottom = self._font.getbbox(ch)
            mask = Image.new("L", (max(right - left, 1), max(bottom - top, 1)), 0)
            ImageDraw.Draw(mask).text((-left, -top), ch, fill=255, font=self._font)
            glyph = (np.asarray(mask).astype(np.int32), left, top, self._font.getlength(ch))
            self._cache[ch] = glyph
        return glyph

    def length(self, text):
        """Width of ``text`` in pixels."""
        return sum(self._glyph(ch)[3] for ch in text)

    def draw(self, grey, xy, text, level):
        """Draw ``text`` in grey ``level`` onto (h, w) integer grey levels 0 ... 255, in place.

        ``xy`` is the start of the line on its ascender (Pillow's default anchor); what falls
        outside the picture is left out.
        """
        h, w = grey.shape
        x, y = xy
        for ch in text:
            mask, left, top, advance = self._glyph(ch)
            x0, y0 = int(round(x + left)), int(round(y + top))
            x += advance
            mx0, my0 = max(0, -x0), max(0, -y0)
            mx1, my1 = min(mask.shape[1], w - x0), min(mask.shape[0], h - y0)
            if mx1 <= mx0 or my1 <= my0:
                continue
            a = mask[my0:my1, mx0:mx1]
            under = grey[y0 + my0:y0 + my1, x0 + mx0:x0 + mx1]
            under[:] = (under * (255 - a) + level * a + 127) // 255


@lru_cache(maxsize=64)
def _glyphs(px, bold=False):
    return _Glyphs(_font(px, bold))


def _fmt_tick(v):
    return f"{v:g}".replace("-", "\u2212")


def _rgb8(rgb):
    return tuple(int(255 * c + 0.5) for c in rgb)


def _bar_colours(scale, n):
    """(n, 3) uint8 colours of a bar from vmin to vmax, uniform in normalised value."""
    nu = (np.arange(n) + 0.5) / n
    if scale.vcenter is None:
        vals = scale.vmin + nu * (scale.vmax - scale.vmin)
    else:  # two-slope: each half of the bar spans one side of the centre
        vals = np.where(nu < 0.5, scale.vmin + 2 * nu * (scale.vcenter - scale.vmin),
                        scale.vcenter + (2 * nu - 1) * (scale.vmax - scale.vcenter))
    return (scale.rgb(vals) * 255 + 0.5).astype(np.uint8)


class Panel:
    """The panel of a picture.

    Parameters
    ----------
    layout : t1taichi.render.drawing.Layout
        Gives the panel box and side.
    scales : list of t1taichi.render.colors.Scale
        Colour bars (the junction scale, then the cell scale if cells are coloured by m_act).
    legend_types : bool
        Whether to show the three cell-type fills as a legend (for ``fill="type"``).

    Attributes
    ----------
    origin : (int, int)
        Column and row of the panel's top left corner in the picture.
    box : (int, int, int, int)
        The panel's (x0, y0, x1, y1) in the picture, all even.
    """

    def __init__(self, layout, scales, legend_types=True):
        from PIL import Image, ImageDraw

        x0, y0, w, h = layout.panel_box
        self.origin = (x0, y0)
        self.box = (x0, y0, x0 + w, y0 + h)
        self.unit = u = layout.unit
        self.pad = max(4, 2 * int(round(7 * u)))  # even: the time box stays on 2 x 2 blocks
        img = Image.new("RGB", (w, h), _rgb8(colors.BACKGROUND))
        draw = ImageDraw.Draw(img)
        pad = self.pad
        n_time_lines = 3
        time_h = 2 * int((TIME_PX + (n_time_lines - 1) * TEXT_PX) * u * 0.65)
        vertical = layout.panel_side == "right"
        if vertical:  # a column: time, bars, legend
            legend_h = int(4.6 * TEXT_PX * u) if legend_types else 0
            bar_top = pad + time_h + pad
            bar_h = (h - bar_top - legend_h - pad) / max(len(scales), 1)
            boxes = [(pad, int(bar_top + k * bar_h), w - 2 * pad, int(bar_h) - pad)
                     for k in range(len(scales))]
            legend_box = (pad, h - legend_h - pad, w - 2 * pad, legend_h)
            self.time_box = (pad, pad, w - 2 * pad, time_h)  # (x, y, width, height), even
        else:  # a row: time, bars, legend
            time_w = 2 * int(0.125 * w)
            legend_w = int(0.17 * w) if legend_types else 0
            bar_w = (w - time_w - legend_w - 2 * pad) / max(len(scales), 1)
            boxes = [(int(time_w + pad + k * bar_w), pad, int(bar_w) - 2 * pad, h - 2 * pad)
                     for k in range(len(scales))]
            legend_box = (w - legend_w, pad, legend_w - pad, h - 2 * pad)
            self.time_box = (pad, pad, time_w - pad, h - 2 * pad)
        for scale, box in zip(scales, boxes, strict=True):
            self._bar(img, draw, scale, box, vertical)
        if legend_types:
            self._legend(draw, legend_box)
        self._static = np.asarray(img).copy()
        tx, ty, tw, th = self.time_box
        time_rgb = self._static[ty:ty + th, tx:tx + tw]
        if np.ptp(time_rgb, axis=2).any() or any(len(set(c)) > 1
                                                  for c in (colors.TEXT_COLOR, _MUTED)):
            raise ValueError("the time label must be grey on a grey background (a movie "
                             "frame changes only its luma)")
        self._time_background = time_rgb[..., 0].astype(np.int32)

    def _title(self, draw, scale, box, vertical):
        """Quantity and unit at the top of a box (two lines in a column); returns the height
        used."""
        bx, by, bw, _ = box
        y = by
        lines = ([(scale.quantity, colors.TEXT_COLOR), (f"({scale.unit})", _MUTED)] if vertical
                 else [(scale.label, colors.TEXT_COLOR)])
        for text, colour in lines:
            font = _fitted(text, TEXT_PX * self.unit, bw)
            if font is not None:
                draw.text((bx, y), text, fill=colour, font=font)
                y += int(1.25 * font.size)
        return y - by

    def _bar(self, img, draw, scale, box, vertical):
        from PIL import Image

        bx, by, bw, bh = box
        tick = _font(max(MIN_PX, int(round(TICK_PX * self.unit))))
        thick = max(4, int(round(26 * self.unit)))
        mark = max(2, self.pad // 2)
        labels = [_fmt_tick(t) for t in scale.ticks]
        top = by + self._title(draw, scale, box, vertical) + tick.size // 2
        if vertical:  # top = vmax, ticks and labels to the right
            length = max(8, by + bh - top - tick.size // 2)
            rows = _bar_colours(scale, length)[::-1]
            img.paste(Image.fromarray(np.repeat(rows[:, None, :], thick, axis=1)), (bx, top))
            draw.rectangle([bx - 1, top - 1, bx + thick, top + length], outline=(0, 0, 0))
            for t, label in zip(scale.ticks, labels, strict=True):
                ty = top + (1.0 - scale.normalize(t)) * (length - 1)
                draw.line([(bx + thick, ty), (bx + thick + mark, ty)], fill=(0, 0, 0))
                draw.text((bx + thick + mark + 2, ty), label, fill=colors.TEXT_COLOR, font=tick,
                          anchor="lm")
        else:  # left = vmin, ticks and labels below
            half = int(max(tick.getlength(labels[0]), tick.getlength(labels[-1])) / 2) + 1
            left, length = bx + half, max(8, bw - 2 * half)
            thick = min(thick, max(4, by + bh - top - tick.size - mark - 2))
            cols = _bar_colours(scale, length)
            img.paste(Image.fromarray(np.repeat(cols[None, :, :], thick, axis=0)), (left, top))
            draw.rectangle([left - 1, top - 1, left + length, top + thick], outline=(0, 0, 0))
            for t, label in zip(scale.ticks, labels, strict=True):
                tx = left + scale.normalize(t) * (length - 1)
                draw.line([(tx, top + thick), (tx, top + thick + mark)], fill=(0, 0, 0))
                draw.text((tx, top + thick + mark + 1), label, fill=colors.TEXT_COLOR, font=tick,
                          anchor="mt")

    def _legend(self, draw, box):
        bx, by, bw, bh = box
        rows = len(CELL_TYPES)
        sw = max(4, min(int(round(24 * self.unit)), int(bh / (rows * 1.35))))
        step = bh / rows
        font = _fitted(max(CELL_TYPES, key=len) + " cells", TEXT_PX * self.unit,
                       bw - sw - self.pad)
        for k, (name, rgb) in enumerate(zip(CELL_TYPES, colors.TYPE_COLORS, strict=True)):
            y = int(by + k * step + 0.5 * (step - sw))
            draw.rectangle([bx, y, bx + sw, y + sw], fill=_rgb8(rgb), outline=(0, 0, 0))
            if font is not None:
                draw.text((bx + sw + self.pad // 2, y + sw / 2), f"{name} cells",
                          fill=colors.TEXT_COLOR, font=font, anchor="lm")

    def image(self, text_lines):
        """The panel with a time label.

        Parameters
        ----------
        text_lines : list of str
            The time label (:func:`t1taichi.render.drawing.time_label`): time, phase, step.
            The first is drawn large and bold, the last muted.

        Returns
        -------
        (panel_height, panel_width, 3) uint8
        """
        panel = self._static.copy()
        x, y, w, h = self.time_box
        panel[y:y + h, x:x + w] = self._time_grey(text_lines)[..., None]
        return panel

    def time_luma(self, text_lines):
        """The part of the panel that changes between frames, the time label, as the luma
        plane of a yuv420p movie frame.

        The label is grey on the background (checked when the panel is made), so its chroma
        is the backdrop's and only the luma changes.

        Parameters
        ----------
        text_lines : list of str

        Returns
        -------
        luma : (h, w) uint8
            Y code values (BT.709, limited range), even height and width.
        origin : (int, int)
            Its top left corner in the picture (even column and row).
        """
        x, y, _, _ = self.time_box
        return grey_luma(self._time_grey(text_lines)), (self.origin[0] + x, self.origin[1] + y)

    def _time_grey(self, text_lines):
        """The time box with the label, grey levels (h, w) uint8."""
        grey = self._time_background.copy()
        width = self.time_box[2]
        y = 0
        for k, line in enumerate(text_lines):
            bold = k == 0
            size = _fitted_size((TIME_PX if bold else TEXT_PX) * self.unit, width,
                                lambda s, line=line, bold=bold: _glyphs(s, bold).length(line))
            if size is None:
                continue
            colour = _MUTED if k == len(text_lines) - 1 and k > 0 else colors.TEXT_COLOR
            _glyphs(size, bold).draw(grey, (0, y), line, colour[0])
            y += int(1.3 * size)
        return grey.astype(np.uint8)

    def compose(self, image, text_lines):
        """Paint the panel, with a time label, onto a picture in place.

        Parameters
        ----------
        image : (height, width, 3) uint8
            The tissue picture; the panel box is overwritten.
        text_lines : list of str
            As for :meth:`image`.

        Returns
        -------
        image : the same array
        """
        panel = self.image(text_lines)
        x0, y0 = self.origin
        image[y0:y0 + panel.shape[0], x0:x0 + panel.shape[1]] = panel
        return image
