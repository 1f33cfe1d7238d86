"""What every drawing backend offers: raster (Taichi kernels), GGUI (Vulkan) and matplotlib.

A backend is made for one picture size and draws :class:`~t1taichi.render.drawing.Drawing`
objects into RGB pictures of that size: the tissue only, as the panel (time, colour bars,
legend) is composed over it afterwards by :class:`~t1taichi.render.overlay.Panel`.
:class:`~t1taichi.render.movie.FrameRenderer` picks one by name.
"""

from __future__ import annotations

import abc

import numpy as np

__all__ = ["Backend"]


class Backend(abc.ABC):
    """A drawing backend for pictures of one size.

    Parameters
    ----------
    size : (int, int)
        Width and height in pixels.

    Attributes
    ----------
    name : str
        ``"raster"``, ``"ggui"`` or ``"mpl"``.
    size : (int, int)
        Width and height in pixels.
    """

    name: str

    def __init__(self, size):
        self.size = (int(size[0]), int(size[1]))

    @abc.abstractmethod
    def draw(self, drawing) -> np.ndarray:
        """Draw the tissue of a drawing (no panel).

        Parameters
        ----------
        drawing : t1taichi.render.drawing.Drawing

        Returns
        -------
        (height, width, 3) uint8
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Release what the backend holds (window, figure, buffers)."""
