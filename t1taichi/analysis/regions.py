"""Which cells an analysis averages over (SPEC §5, paper §S1.3).

A region is a fixed set of cells, chosen once from the cell types (cells are never created or
destroyed and their indices are stable over a run).  A *link* (a pair of neighbouring cells)
belongs to a region when **both** of its cells do: a tensor of the region then sees only the
region's own internal contacts, and a T1 between region cells changes its texture while one
with an outside cell changes only the number of its links (see ``docs/ANALYSIS.md``).

Named regions
-------------
``"central"``
    Buffer and active cells (``cell_type > CellType.PASSIVE``): the 14 cells of the hexagonal
    inclusion (paper Fig. 2A), over which the paper computes M, U, V, P and ε_xx − ε_yy.
``"active"``
    Cells with ``cell_type == CellType.ACTIVE``: the 4 active cells of the inclusion, or the
    520 active cells of the random patch (paper §S1.4).
``"all"``
    Every cell.
``"auto"``
    ``"central"`` when the scene has buffer cells (a hexagonal inclusion), else ``"active"``
    when it has active cells (the random patch), else ``"all"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t1taichi.config import CellType
from t1taichi.errors import InputError

__all__ = ["REGIONS", "Region", "resolve_region"]

#: Names :func:`resolve_region` accepts.
REGIONS = ("auto", "central", "active", "all")


@dataclass(frozen=True)
class Region:
    """A fixed set of cells.

    Attributes
    ----------
    name : str
        ``"central"``, ``"active"``, ``"all"`` or ``"custom"`` (``"auto"`` is resolved).
    mask : (n_cells,) bool
        True for the cells of the region.
    """

    name: str
    mask: np.ndarray

    @property
    def cells(self) -> np.ndarray:
        """Indices of the region's cells, (n,) int64, ascending."""
        return np.flatnonzero(self.mask)

    @property
    def n_cells(self) -> int:
        """Number of cells in the region."""
        return int(np.count_nonzero(self.mask))


def resolve_region(spec, cell_type) -> Region:
    """The region named or given by ``spec`` for a tissue with these cell types.

    Parameters
    ----------
    spec : str, or array-like of int or bool
        A name from :data:`REGIONS`, a list of cell indices, or a boolean mask over cells.
    cell_type : (n_cells,) int
        Cell types (0 passive, 1 buffer, 2 active), e.g. ``frame["cell_type"]``.

    Returns
    -------
    Region

    Raises
    ------
    InputError
        For an unknown name, indices out of range, a mask of the wrong length, or a region
        with fewer than two cells (it has no links).

    Examples
    --------
    >>> resolve_region("central", [0, 1, 2, 2, 1, 0]).cells.tolist()
    [1, 2, 3, 4]
    >>> resolve_region("auto", [0, 2, 2, 0]).name
    'active'
    """
    cell_type = np.asarray(cell_type)
    n = len(cell_type)
    if isinstance(spec, str):
        name = spec
        if name == "auto":
            if np.any(cell_type == CellType.BUFFER):
                name = "central"
            elif np.any(cell_type == CellType.ACTIVE):
                name = "active"
            else:
                name = "all"
        if name == "central":
            mask = cell_type > CellType.PASSIVE
        elif name == "active":
            mask = cell_type == CellType.ACTIVE
        elif name == "all":
            mask = np.ones(n, bool)
        else:
            raise InputError(f"unknown region {spec!r}: expected one of "
                             f"{', '.join(REGIONS)} (or a list of cell indices)")
    else:
        name = "custom"
        arr = np.asarray(spec)
        if arr.dtype == bool:
            if arr.shape != (n,):
                raise InputError(f"region mask has shape {arr.shape}, expected ({n},)")
            mask = arr.copy()
        else:
            idx = arr.astype(np.int64).ravel()
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise InputError(f"region cell indices must lie in [0, {n}); got "
                                 f"{int(idx.min())}..{int(idx.max())}")
            mask = np.zeros(n, bool)
            mask[idx] = True
    if np.count_nonzero(mask) < 2:
        raise InputError(f"region {spec!r} has {int(np.count_nonzero(mask))} cell(s) in this "
                         "tissue; an average over links needs at least two")
    return Region(name, mask)
