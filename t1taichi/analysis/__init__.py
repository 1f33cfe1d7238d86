"""Analysis of saved trajectories (SPEC §5; paper §S1.3–S1.4; definitions in docs/ANALYSIS.md).

Modules, by concept:

- :mod:`.links` — cell centroids and neighbour links of a frame;
- :mod:`.regions` — which cells an average runs over ("central", "active", "all");
- :mod:`.texture` — Graner tensors M, C, B, T, U, V, P, total strain ε_tot;
- :mod:`.t1stats` — T1 counts, flicker filter, central T1 and τ_c, orientation histograms;
- :mod:`.junctions` — time traces of the central and shoulder junctions;
- :mod:`.polarity` — tension, myosin and shape polarisation, bootstrap intervals;
- :mod:`.summary` — :func:`analyze`, the one-pass summary behind ``t1taichi analyze``.

Examples
--------
>>> from t1taichi.io import open_trajectory                            # doctest: +SKIP
>>> from t1taichi.analysis import analyze
>>> with open_trajectory("hex.h5") as traj:                            # doctest: +SKIP
...     print(analyze(traj)["eps_xx_minus_yy_400"])
"""

from t1taichi.analysis.junctions import inclusion_traces, junction_traces
from t1taichi.analysis.links import cell_centroids, links_of_frame, neighbour_pairs
from t1taichi.analysis.polarity import polarisation, polarity_series
from t1taichi.analysis.regions import REGIONS, resolve_region
from t1taichi.analysis.stats import bootstrap_ci
from t1taichi.analysis.summary import Analysis, analyze, run_analysis
from t1taichi.analysis.t1stats import (
    DEFAULT_FLICKER_WINDOW,
    central_t1,
    filter_flicker,
    first_t1,
    inclusion_cells,
    orientation_histogram,
    t1_orientations,
)
from t1taichi.analysis.texture import (
    expm_sym,
    interval_tensors,
    logm_spd,
    principal_axes,
    texture,
    texture_series,
)

__all__ = [
    "Analysis",
    "DEFAULT_FLICKER_WINDOW",
    "REGIONS",
    "analyze",
    "bootstrap_ci",
    "cell_centroids",
    "central_t1",
    "expm_sym",
    "filter_flicker",
    "first_t1",
    "inclusion_cells",
    "inclusion_traces",
    "interval_tensors",
    "junction_traces",
    "links_of_frame",
    "logm_spd",
    "neighbour_pairs",
    "orientation_histogram",
    "polarisation",
    "polarity_series",
    "principal_axes",
    "resolve_region",
    "run_analysis",
    "t1_orientations",
    "texture",
    "texture_series",
]
