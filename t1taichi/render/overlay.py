"""The side panel: simulated time and colour bars, composited onto a frame with numpy.

GGUI does not draw ImGui widgets offscreen, so neither backend draws text or colour bars
itself: both render only the tissue, and :class:`Panel` paints the right-hand panel of the
picture (see :class:`t1taichi.render.scene.Layout`) over the result.  The static part (colour
bars, ticks, titles) is drawn once per renderer; only the time label is drawn per frame.
Text is rasterised with Pillow (a matplotlib dependency) in matplotlib's DejaVu Sans.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from t1taichi.render import style

__all__ = ["Panel"]


@lru_cache(maxsize=8)
def _font(px):
    import matplotlib
    from PIL import ImageFont

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    return ImageFont.truetype(str(path), size=int(px))


def _fmt_tick(v):
    return f"{v:g}".replace("-", "\u2212")


class Panel:
    """The right-hand panel of a picture.

    Parameters
    ----------
    layout : t1taichi.render.scene.Layout
    scales : list of t1taichi.render.style.Scale
        Colour bars, top to bottom (the junction scale, then the cell scale if cells are
        coloured by m_act).
    legend_types : bool
        Whether to show the three cell-type greys as a legend (for ``fill="type"``).
    """

    def __init__(self, layout, scales, legend_types=True):
        from PIL import Image, ImageDraw

        self.layout = layout
        self.x0 = layout.plot_width
        w, h = layout.panel_width, layout.height
        u = layout.unit
        self.font_px = max(9, int(round(20 * u)))
        self.pad = max(3, int(round(12 * u)))
        font = _font(self.font_px)
        small = _font(max(8, int(round(17 * u))))
        img = Image.new("RGB", (w, h), tuple(int(255 * c) for c in style.BACKGROUND))
        draw = ImageDraw.Draw(img)
        # separator between plot area and panel
        draw.line([(0, 0), (0, h)], fill=(200, 200, 200), width=1)
        self.text_top = self.pad
        y = self.pad + 3 * int(1.25 * self.font_px) + self.pad
        bar_w = max(4, int(round(24 * u)))
        n = len(scales) + (1 if legend_types else 0)
        avail = h - y - self.pad
        block = avail / max(n, 1)
        for scale in scales:
            title_h = int(1.3 * self.font_px)
            draw.text((self.pad, y), scale.label, fill=style.TEXT_COLOR, font=font)
            top = y + title_h + small.size // 2
            bar_h = int(min(block - title_h - small.size - self.pad, 0.45 * h))
            bar_h = max(bar_h, 8)
            # the bar: top = vmax, bottom = vmin; each row shows the colour of its value
            vals = scale.vmax - (np.arange(bar_h) + 0.5) / bar_h * (scale.vmax - scale.vmin)
            if scale.vcenter is not None:  # two-slope: rows are uniform in normalised value
                nu = 1.0 - (np.arange(bar_h) + 0.5) / bar_h
                vals = np.where(nu < 0.5,
                                scale.vmin + 2 * nu * (scale.vcenter - scale.vmin),
                                scale.vcenter + (2 * nu - 1) * (scale.vmax - scale.vcenter))
            rows = (scale.rgb(vals) * 255 + 0.5).astype(np.uint8)
            bar = np.repeat(rows[:, None, :], bar_w, axis=1)
            img.paste(Image.fromarray(bar), (self.pad, top))
            draw.rectangle([self.pad - 1, top - 1, self.pad + bar_w, top + bar_h],
                           outline=(0, 0, 0))
            for tick in scale.ticks:
                frac = 1.0 - scale.normalize(tick)
                ty = top + frac * (bar_h - 1)
                draw.line([(self.pad + bar_w, ty), (self.pad + bar_w + self.pad // 2, ty)],
                          fill=(0, 0, 0), width=1)
                draw.text((self.pad + bar_w + self.pad, ty), _fmt_tick(tick),
                          fill=style.TEXT_COLOR, font=small, anchor="lm")
            y = top + bar_h + small.size + self.pad
        if legend_types:
            draw.text((self.pad, y), "cells", fill=style.TEXT_COLOR, font=font)
            y += int(1.3 * self.font_px)
            sw = max(4, int(round(22 * u)))
            for name, rgb in zip(style.TYPE_NAMES, style.TYPE_COLORS, strict=True):
                if y + sw > h - self.pad:
                    break
                draw.rectangle([self.pad, y, self.pad + sw, y + sw],
                               fill=tuple(int(255 * c + 0.5) for c in rgb), outline=(0, 0, 0))
                draw.text((self.pad + sw + self.pad // 2, y + sw / 2), name,
                          fill=style.TEXT_COLOR, font=small, anchor="lm")
                y += sw + self.pad // 2
        self._static = np.asarray(img).copy()
        self._font = font

    def compose(self, image, text_lines):
        """Paint the panel, with the given time label, onto a picture in place.

        Parameters
        ----------
        image : (height, width, 3) uint8
            The tissue picture; its panel region is overwritten.
        text_lines : list of str
            The time label, one string per line.

        Returns
        -------
        image : the same array
        """
        from PIL import Image, ImageDraw

        panel = Image.fromarray(self._static.copy())
        draw = ImageDraw.Draw(panel)
        y = self.text_top
        for line in text_lines:
            draw.text((self.pad, y), line, fill=style.TEXT_COLOR, font=self._font)
            y += int(1.25 * self.font_px)
        image[:, self.x0:] = np.asarray(panel)
        return image
