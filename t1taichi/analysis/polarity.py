"""Tension, myosin and shape polarisation (paper §S1.4, eqs. S24–S25, Fig. 6D) and bootstrap
confidence intervals of ensemble means.

Per cell C with area A_C and junctions e (vector l_e, unit vector l̂_e):

    σ_C = (1/A_C) Σ_{e∈C} T_e  l̂_e ⊗ l_e        (tension tensor, eq. S24; f*/a)
    μ_C = (1/A_C) Σ_{e∈C} m_e^C l̂_e ⊗ l_e        (myosin tensor, eq. S25; 1/a)

with T_e the junction's tension and m_e^C the myosin on C's side of it (the ``×`` of the printed
equations is the outer product).  The tissue tensors are the averages of σ_C, μ_C over the
region's cells.  Shape uses either the region's link texture M (:mod:`.texture`) or the mean
of the cells' area-moment tensors S_C = (1/A_C) ∫_C (r − r_C) ⊗ (r − r_C) dA (a²).

A tensor's polarisation is p = (λ_L − λ_S)/(λ_L + λ_S) from its larger and smaller eigenvalue,
with the orientation of λ_L's eigenvector; its normalised components ``xx = S_xx/tr S`` and
``yy = S_yy/tr S`` (which add up to 1) say how much of it lies along and across the pull.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from t1taichi.analysis.texture import principal_axes
from t1taichi.frame import cell_areas, polygon_moments

__all__ = [
    "Polarisation",
    "cell_myosin_tensors",
    "cell_shape_tensors",
    "cell_tension_tensors",
    "polarisation",
    "polarity_series",
    "tissue_tensors",
]


def _edge_outer(frame):
    """l̂_e ⊗ l_e = l_e ⊗ l_e / |l_e| of every junction, (E, 2, 2) (0 for a zero length)."""
    x = np.asarray(frame["x"], dtype=np.float64)
    ev = np.asarray(frame["edge_vertices"], dtype=np.int64)
    l = x[ev[:, 1]] - x[ev[:, 0]]
    n = np.linalg.norm(l, axis=1)
    inv = np.divide(1.0, n, out=np.zeros_like(n), where=n > 0)
    return l[:, :, None] * l[:, None, :] * inv[:, None, None]


def _per_cell(frame, side_weights, w=None, area=None):
    """Σ over each cell's junctions of weight · l̂⊗l, divided by the cell's area, (C, 2, 2).

    side_weights : (E, 2) weights of each junction on the side of edge_cells[:, 0], [:, 1].
    """
    ec = np.asarray(frame["edge_cells"], dtype=np.int64)
    n_cells = len(frame["cell_offsets"]) - 1
    w = _edge_outer(frame) if w is None else w
    if area is None:
        area = cell_areas(frame["x"], frame["cell_offsets"], frame["cell_vertices"])
    comps = np.zeros((3, n_cells))
    for s in (0, 1):
        ok = ec[:, s] >= 0
        weight = side_weights[ok, s]
        for k, (i, j) in enumerate(((0, 0), (0, 1), (1, 1))):
            comps[k] += np.bincount(ec[ok, s], weights=weight * w[ok, i, j], minlength=n_cells)
    out = np.empty((n_cells, 2, 2))
    out[:, 0, 0], out[:, 1, 1] = comps[0], comps[2]
    out[:, 0, 1] = out[:, 1, 0] = comps[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return out / area[:, None, None]


def cell_tension_tensors(frame) -> np.ndarray:
    """σ_C = (1/A_C) Σ_{e∈C} T_e l̂_e⊗l_e of every cell (eq. S24).

    Parameters
    ----------
    frame : dict
        With ``x``, ``cell_offsets``, ``cell_vertices``, ``edge_vertices``, ``edge_cells``,
        ``tension``.

    Returns
    -------
    (n_cells, 2, 2) float64
        Units f*/a.
    """
    t = np.asarray(frame["tension"], dtype=np.float64)
    return _per_cell(frame, np.stack([t, t], axis=1))


def cell_myosin_tensors(frame) -> np.ndarray:
    """μ_C = (1/A_C) Σ_{e∈C} m_e^C l̂_e⊗l_e of every cell (eq. S25), m_e^C on C's side.

    Returns
    -------
    (n_cells, 2, 2) float64
        Units 1/a.
    """
    return _per_cell(frame, np.asarray(frame["myosin"], dtype=np.float64).reshape(-1, 2))


def cell_shape_tensors(frame) -> np.ndarray:
    """Area-moment tensors S_C = (1/A_C) ∫_C (r − r_C)⊗(r − r_C) dA of every cell.

    Returns
    -------
    (n_cells, 2, 2) float64
        Units a²; (5/24) a² I for a regular hexagon of side a.
    """
    return polygon_moments(frame["x"], frame["cell_offsets"], frame["cell_vertices"],
                           order=2)[2]


def tissue_tensors(frame, mask=None) -> dict:
    """Region averages of the tension, myosin and shape tensors of one frame.

    Parameters
    ----------
    frame : dict
    mask : (n_cells,) bool, optional
        The region's cells; all cells when omitted.

    Returns
    -------
    dict
        ``tension`` (f*/a), ``myosin`` (1/a), ``shape`` (a²): (2, 2) float64 each.
    """
    n_cells = len(frame["cell_offsets"]) - 1
    mask = np.ones(n_cells, bool) if mask is None else np.asarray(mask, dtype=bool)
    w = _edge_outer(frame)
    area, _, shape = polygon_moments(frame["x"], frame["cell_offsets"], frame["cell_vertices"],
                                     order=2)
    t = np.asarray(frame["tension"], dtype=np.float64)
    m = np.asarray(frame["myosin"], dtype=np.float64).reshape(-1, 2)
    return {
        "tension": _per_cell(frame, np.stack([t, t], axis=1), w, area)[mask].mean(axis=0),
        "myosin": _per_cell(frame, m, w, area)[mask].mean(axis=0),
        "shape": shape[mask].mean(axis=0),
    }


@dataclass(frozen=True)
class Polarisation:
    """Polarisation of symmetric 2×2 tensors (broadcast over leading axes).

    Attributes
    ----------
    p : float or ndarray
        (λ_L − λ_S)/(λ_L + λ_S); NaN where λ_L + λ_S = 0.
    angle : float or ndarray
        Orientation of λ_L's eigenvector, radians in [0, π).
    xx, yy : float or ndarray
        S_xx / tr S and S_yy / tr S.
    """

    p: np.ndarray
    angle: np.ndarray
    xx: np.ndarray
    yy: np.ndarray


def polarisation(S) -> Polarisation:
    """Polarisation p = (λ_L − λ_S)/(λ_L + λ_S), its angle, and normalised xx, yy components.

    Parameters
    ----------
    S : (..., 2, 2) float64
        Symmetric tensors (e.g. a texture M, a shape, myosin or tension tensor).

    Returns
    -------
    Polarisation

    Examples
    --------
    >>> pol = polarisation(np.diag([3.0, 1.0]))
    >>> float(pol.p), float(pol.angle), float(pol.xx)
    (0.5, 0.0, 0.75)
    """
    S = np.asarray(S, dtype=np.float64)
    values, angles = principal_axes(S)
    tr = values[..., 0] + values[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(tr != 0, (values[..., 0] - values[..., 1]) / tr, np.nan)
        xx = np.where(tr != 0, S[..., 0, 0] / tr, np.nan)
        yy = np.where(tr != 0, S[..., 1, 1] / tr, np.nan)
    return Polarisation(p[()], angles[..., 0][()], xx[()], yy[()])


class PolarityAccumulator:
    """Collects the tissue tensors of a region frame by frame."""

    def __init__(self, mask):
        self.mask = np.asarray(mask, dtype=bool)
        self.t: list[float] = []
        self.rows: list[dict] = []

    def add(self, frame) -> None:
        self.t.append(float(frame["t"]))
        self.rows.append(tissue_tensors(frame, self.mask))

    def result(self) -> dict:
        out = {"t": np.asarray(self.t)}
        for key in ("tension", "myosin", "shape"):
            out[key] = np.stack([r[key] for r in self.rows]) if self.rows else np.zeros((0, 2, 2))
        return out


def polarity_series(frames: Iterable, region="auto") -> dict:
    """Tension, myosin and shape tensors of a region over a sequence of frames.

    Parameters
    ----------
    frames : iterable of dict
    region : str, array-like or Region
        Resolved on the first frame (:func:`t1taichi.analysis.regions.resolve_region`).

    Returns
    -------
    dict
        ``t`` (n,); ``tension``, ``myosin``, ``shape`` (n, 2, 2).  Apply :func:`polarisation`
        to any of them.
    """
    from t1taichi.analysis.regions import Region, resolve_region

    acc = None
    for frame in frames:
        if acc is None:
            reg = region if isinstance(region, Region) else resolve_region(region,
                                                                           frame["cell_type"])
            acc = PolarityAccumulator(reg.mask)
        acc.add(frame)
    return acc.result() if acc is not None else PolarityAccumulator([]).result()

