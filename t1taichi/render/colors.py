"""Colours and colour scales shared by both rendering backends.

Every scale is fixed and stated here, never fitted to the data, so that colours mean the same
thing in every frame of a movie and across movies.

==========  =====================================  ===========  ==========================
quantity    what is coloured                       range        colormap
==========  =====================================  ===========  ==========================
myosin      junction lines, mean of the sides      0 … 2        ``plasma`` (sequential)
            that face a cell (see below)
tension     junction lines, T in units of f*       −0.2 … 0.8   ``RdBu_r`` (diverging, white
                                                                at T = 0: blue compressed,
                                                                red stretched)
m_act       cell fill, m_act^C = sum of the cell's 0 … 6        ``viridis`` (sequential)
            side of the myosin over its junctions
==========  =====================================  ===========  ==========================

Values outside a range take the colour of its nearest end.  ``plasma`` is used for junctions
because its darkest colour (deep blue) stands out against all three cell greys, and
``viridis`` for cells so that a myosin-filled picture with myosin junctions never uses the
same colour for both.  All three maps are perceptually uniform (or, for ``RdBu_r``, symmetric
about white) and readable by viewers with red–green colour blindness.

Cells filled by type are greys: passive light, buffer medium, active dark.  The background
is white.  Colours are linear RGB in [0, 1]; GGUI writes them to the image unchanged (no sRGB
conversion), so both backends give the same 8-bit values.

The colour of a boundary junction (one side outside the tissue) is the myosin on its inside
side alone: the mean is taken over the sides that face a cell, so a boundary junction is not
drawn at half its myosin.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["TYPE_COLORS", "BACKGROUND", "ARROW_COLOR", "TEXT_COLOR",
           "Scale", "MYOSIN", "TENSION", "M_ACT", "SCALES", "ARROW_LENGTH_PER_FORCE",
           "ARROW_MIN_LENGTH", "type_rgb"]

#: Fill of cells by type, linear RGB, rows indexed by ``cell_type``
#: (:class:`~t1taichi.config.CellType`: passive, buffer, active).
TYPE_COLORS = np.array([[0.85, 0.85, 0.85],
                        [0.64, 0.64, 0.64],
                        [0.42, 0.42, 0.42]])
#: Colour of any type code outside 0…2 (a bug upstream should be visible, not grey).
UNKNOWN_TYPE_COLOR = np.array([1.0, 0.0, 1.0])
BACKGROUND = (1.0, 1.0, 1.0)
#: Pulling arrows are black: they sit on the white background or on grey cells.
ARROW_COLOR = (0.0, 0.0, 0.0)
TEXT_COLOR = (0, 0, 0)

#: Length of a pulling arrow per unit of external force, in units of a per f*: a force of
#: 0.25 f* draws an arrow one cell spacing long.
ARROW_LENGTH_PER_FORCE = 4.0
#: Shortest arrow drawn, in units of a, so that a weak pull is still visible.
ARROW_MIN_LENGTH = 0.3

_LUT_SIZE = 256


@dataclass(frozen=True)
class Scale:
    """A fixed colour scale: values in ``[vmin, vmax]`` mapped through a matplotlib colormap.

    Parameters
    ----------
    name : str
        Short key (``"myosin"``, ``"tension"``, ``"m_act"``).
    quantity : str
        What is coloured, as the colour bar names it.
    unit : str
        Its unit.
    vmin, vmax : float
        Ends of the range; values outside are clipped to them.
    cmap : str
        Name of a matplotlib colormap.
    vcenter : float or None
        If given, a two-slope scale: ``vmin … vcenter`` maps to the lower half of the colormap
        and ``vcenter … vmax`` to the upper half (so a diverging map is white at ``vcenter``).
    ticks : tuple of float
        Values labelled on the colour bar.
    """

    name: str
    quantity: str
    unit: str
    vmin: float
    vmax: float
    cmap: str
    vcenter: float | None = None
    ticks: tuple = field(default=())

    def __post_init__(self):
        if not self.vmax > self.vmin:
            raise ValueError(f"scale {self.name}: vmax must exceed vmin")
        if self.vcenter is not None and not self.vmin < self.vcenter < self.vmax:
            raise ValueError(f"scale {self.name}: vcenter must lie inside (vmin, vmax)")

    @property
    def label(self):
        """``"quantity (unit)"``: the colour-bar title."""
        return f"{self.quantity} ({self.unit})"

    def normalize(self, values):
        """Map values to [0, 1] (clipped), honouring ``vcenter``.

        Parameters
        ----------
        values : array_like of float

        Returns
        -------
        ndarray of float64, same shape
        """
        v = np.asarray(values, dtype=np.float64)
        if self.vcenter is None:
            u = (v - self.vmin) / (self.vmax - self.vmin)
        else:
            lo = 0.5 * (v - self.vmin) / (self.vcenter - self.vmin)
            hi = 0.5 + 0.5 * (v - self.vcenter) / (self.vmax - self.vcenter)
            u = np.where(v < self.vcenter, lo, hi)
        return np.clip(np.nan_to_num(u, nan=0.0), 0.0, 1.0)

    @cached_property
    def lut(self):
        """(256, 3) float64 linear RGB table of the colormap."""
        import matplotlib

        cmap = matplotlib.colormaps[self.cmap]
        return np.asarray(cmap(np.linspace(0.0, 1.0, _LUT_SIZE)))[:, :3].copy()

    def rgb(self, values):
        """Colours of values.

        Both backends colour through this one table lookup, so they agree to the 8-bit level.

        Parameters
        ----------
        values : (n,) array_like of float

        Returns
        -------
        (n, 3) float64, linear RGB in [0, 1]
        """
        idx = np.rint(self.normalize(values) * (_LUT_SIZE - 1)).astype(np.intp)
        return self.lut[idx]


MYOSIN = Scale("myosin", "junction myosin m", "dimensionless", 0.0, 2.0, "plasma",
               ticks=(0.0, 0.5, 1.0, 1.5, 2.0))
TENSION = Scale("tension", "junction tension T", "f*", -0.2, 0.8, "RdBu_r", vcenter=0.0,
                ticks=(-0.2, 0.0, 0.2, 0.4, 0.6, 0.8))
M_ACT = Scale("m_act", "cell myosin m_act", "dimensionless", 0.0, 6.0, "viridis",
              ticks=(0.0, 2.0, 4.0, 6.0))
#: Scales by name.
SCALES = {s.name: s for s in (MYOSIN, TENSION, M_ACT)}


def type_rgb(cell_type):
    """Fill colours of cells by type.

    Parameters
    ----------
    cell_type : (n_cells,) int array
        :class:`~t1taichi.config.CellType` codes.

    Returns
    -------
    (n_cells, 3) float64, linear RGB; magenta for an unknown type code.
    """
    t = np.asarray(cell_type, dtype=np.int64)
    out = np.empty((t.size, 3))
    known = (t >= 0) & (t < len(TYPE_COLORS))
    out[known] = TYPE_COLORS[t[known]]
    out[~known] = UNKNOWN_TYPE_COLOR
    return out
