"""One-pass analysis of a trajectory: the numbers ``t1taichi analyze`` prints (SPEC §5).

:func:`run_analysis` reads every frame once and returns an :class:`Analysis` with the texture
series, T1 statistics, inclusion junction traces and polarity tensors; :func:`analyze`
returns only its JSON-ready summary dict (keys listed in :func:`analyze`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from t1taichi.analysis.junctions import InclusionAccumulator, InclusionTraces
from t1taichi.analysis.links import cell_centroids, links_of_frame
from t1taichi.analysis.polarity import PolarityAccumulator, polarisation
from t1taichi.analysis.regions import Region, resolve_region
from t1taichi.analysis.t1stats import (
    DEFAULT_FLICKER_WINDOW,
    FlickerResult,
    central_t1,
    filter_flicker,
    first_t1,
    inclusion_cells,
    orientation_histogram,
    t1_orientations,
)
from t1taichi.analysis.texture import TextureAccumulator, TextureSeries
from t1taichi.errors import InputError

__all__ = ["Analysis", "CE_TIME", "CE_WINDOW", "analyze", "run_analysis", "t1_summary"]

#: Time after activation at which the paper reports ε_xx − ε_yy (Fig. 3B), t*.
CE_TIME = 400.0
#: Width of the averaging window around :data:`CE_TIME` (centred), t*.
CE_WINDOW = 10.0
_N_BINS = 18


@dataclass(frozen=True)
class Analysis:
    """Everything :func:`run_analysis` computes.

    Attributes
    ----------
    summary : dict
        JSON-ready numbers (:func:`analyze`).
    region : Region
    t_pull : float
        Activation time used, t*.
    t_pull_source : str
        ``"argument"``, ``"config"``, ``"phase"`` (first phase-2 frame) or ``"first frame"``.
    texture : TextureSeries
    flicker : FlickerResult
    inclusion : InclusionTraces or None
        None when the tissue has no hexagonal inclusion.
    polarity : dict
        ``t`` (n,), ``tension``, ``myosin``, ``shape`` (n, 2, 2) region tensors.
    """

    summary: dict
    region: Region
    t_pull: float
    t_pull_source: str
    texture: TextureSeries
    flicker: FlickerResult
    inclusion: InclusionTraces | None
    polarity: dict


def _config_t_pull(obj):
    config = getattr(obj, "config", None)
    if isinstance(config, dict):
        value = (config.get("protocol") or {}).get("t_pull")
        if isinstance(value, (int, float)) and math.isfinite(value):
            return float(value)
    return None


def _num(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _mat(a):
    return [[_num(v) for v in row] for row in np.asarray(a, dtype=np.float64)]


def _pol(S):
    pol = polarisation(S)
    return {"p": _num(pol.p), "angle_deg": _num(np.degrees(pol.angle)), "xx": _num(pol.xx),
            "yy": _num(pol.yy)}


def t1_summary(flicker: FlickerResult, t_pull: float, central_pair=None) -> dict:
    """The T1 numbers of an event log: counts, the first T1 and the central T1.

    The one definition of these numbers, for :func:`analyze` and for
    :func:`t1taichi.runs.run_summary`: "first" is the first forward T1 at or after
    activation that the flicker filter keeps; ``_raw`` names are before the filter.

    Parameters
    ----------
    flicker : FlickerResult
        The filtered log (:func:`t1taichi.analysis.t1stats.filter_flicker`).
    t_pull : float
        Activation time, t*.
    central_pair : (int, int), optional
        The two cells of a hexagonal inclusion's central junction; None without one.

    Returns
    -------
    dict
        ``n_t1``, ``n_t1_filtered``, ``n_t1_active``, ``n_t1_active_filtered``,
        ``n_collapse``, ``n_backward``, ``flicker_window``, ``first_t1_time``,
        ``first_t1_time_raw``, ``first_t1``, ``central_pair``, ``central_t1``,
        ``central_t1_any``, ``tau_c``, ``tau_c_raw``, as documented in :func:`analyze`.
    """
    raw = flicker.forward
    kept = flicker.events
    first = first_t1(kept, t_pull)
    first_raw = first_t1(raw, t_pull)
    if central_pair is not None:
        pair = tuple(sorted(int(c) for c in central_pair))
        cen = central_t1(kept, pair, t_pull)
        cen_raw = central_t1(raw, pair, t_pull)
        is_central = bool(first is not None and first.lost == pair)
        any_central = cen is not None
    else:
        pair = cen = cen_raw = None
        is_central = any_central = None
    return {
        "n_t1": flicker.n_raw,
        "n_t1_filtered": flicker.n_filtered,
        "n_t1_active": int(np.count_nonzero(raw["t"] >= t_pull)),
        "n_t1_active_filtered": int(np.count_nonzero(kept["t"] >= t_pull)),
        "n_collapse": flicker.n_collapse,
        "n_backward": flicker.n_backward,
        "flicker_window": flicker.window,
        "first_t1_time": None if first is None else first.time_from_activation,
        "first_t1_time_raw": None if first_raw is None else first_raw.time_from_activation,
        "first_t1": None if first is None else first.to_dict(),
        "central_pair": None if pair is None else list(pair),
        "central_t1": is_central,
        "central_t1_any": any_central,
        "tau_c": None if cen is None else cen.time_from_activation,
        "tau_c_raw": None if cen_raw is None else cen_raw.time_from_activation,
    }


def run_analysis(traj_or_frames, events=None, region="auto", t_pull: float | None = None,
                 flicker_window: float = DEFAULT_FLICKER_WINDOW,
                 progress: Callable[[int, int], None] | None = None) -> Analysis:
    """Analyse a trajectory in one pass over its frames.

    Parameters
    ----------
    traj_or_frames : Trajectory or sequence of dict
        A :class:`t1taichi.io.Trajectory` (frames, ``events`` and ``config`` are taken from
        it), or a list of frame dicts in time order.
    events : (n,) EVENT_DTYPE, optional
        The event log; by default the trajectory's, or none for a list of frames.
    region : str, array-like or Region
        ``"auto"`` (default), ``"central"``, ``"active"``, ``"all"`` or cell indices
        (:func:`t1taichi.analysis.regions.resolve_region`).
    t_pull : float, optional
        Activation time (t*); by default ``config["protocol"]["t_pull"]``, else the time of the
        first frame with ``phase == 2``, else the first frame's time.
    flicker_window : float
        Window of the flicker filter, t* (:func:`t1taichi.analysis.t1stats.filter_flicker`).
    progress : callable, optional
        ``progress(i, n)`` after each frame.

    Returns
    -------
    Analysis

    Raises
    ------
    InputError
        With fewer than two frames, or a region without enough links.
    """
    n = len(traj_or_frames)
    if n < 2:
        raise InputError(f"the trajectory has {n} frame(s); the analysis needs at least two")
    if events is None:
        events = getattr(traj_or_frames, "events", None)
    tex = TextureAccumulator()
    reg = incl_acc = pol_acc = None
    cells = None
    first_phase2 = None
    last_t = -math.inf
    for i in range(n):
        frame = traj_or_frames[i]
        t = float(frame["t"])
        if not t > last_t:
            raise InputError(f"frame {i} is at t = {t:g}, not after the previous frame "
                             f"(t = {last_t:g})")
        last_t = t
        if reg is None:
            reg = region if isinstance(region, Region) else resolve_region(region,
                                                                           frame["cell_type"])
            cells = inclusion_cells(frame)
            incl_acc = InclusionAccumulator(cells) if cells is not None else None
            pol_acc = PolarityAccumulator(reg.mask)
        if first_phase2 is None and int(frame.get("phase", 0)) == 2:
            first_phase2 = t
        centroids = cell_centroids(frame["x"], frame["cell_offsets"], frame["cell_vertices"])
        tex.add(links_of_frame(frame, reg.mask, centroids))
        if incl_acc is not None:
            incl_acc.add(frame)
        pol_acc.add(frame)
        if progress is not None:
            progress(i + 1, n)

    if t_pull is not None:
        source = "argument"
    elif (t_pull := _config_t_pull(traj_or_frames)) is not None:
        source = "config"
    elif first_phase2 is not None:
        t_pull, source = first_phase2, "phase"
    else:
        t_pull, source = float(traj_or_frames[0]["t"]), "first frame"
    t_pull = float(t_pull)
    try:
        series = tex.result(t_from=t_pull)
    except ValueError as err:
        raise InputError(f"region {reg.name!r}: {err}") from None

    flick = filter_flicker(events, flicker_window)
    active_kept = flick.events[flick.events["t"] >= t_pull]

    ce = series.eps_xx_minus_yy
    t_end = float(series.t[-1])
    ce_400 = None
    if t_end - t_pull >= CE_TIME + 0.5 * CE_WINDOW - 1e-9:
        ce_400 = series.window_mean(ce, t_pull + CE_TIME, 0.5 * CE_WINDOW)
    lost_j, new_j = t1_orientations(active_kept, "junction")
    centres, h_lost = orientation_histogram(lost_j, _N_BINS)
    _, h_new = orientation_histogram(new_j, _N_BINS)
    pol = pol_acc.result()
    resid = series.balance_residual()[-1]

    summary = {
        "region": reg.name,
        "n_region_cells": reg.n_cells,
        "n_frames": n,
        "t_start": float(series.t[0]),
        "t_end": t_end,
        "t_pull": t_pull,
        "t_pull_source": source,
        "eps_xx_minus_yy": _num(ce[-1]),
        "eps_xx_minus_yy_400": _num(ce_400),
        "eps_tot": _mat(series.eps_tot[-1]),
        "U": _mat(series.U[-1]),
        "int_P": _mat(series.int_P[-1]),
        "balance_residual": _num(np.max(np.abs(resid))),
        **t1_summary(flick, t_pull, None if cells is None else cells.central),
        "t1_histogram": {
            "bin_centres_deg": [_num(v) for v in np.degrees(centres)],
            "junction_lost": h_lost.tolist(),
            "junction_new": h_new.tolist(),
        },
        "polarisation": {
            "tension": _pol(pol["tension"][-1]),
            "myosin": _pol(pol["myosin"][-1]),
            "shape": _pol(pol["shape"][-1]),
            "texture": _pol(series.M[-1]),
        },
    }
    return Analysis(summary, reg, t_pull, source, series, flick,
                    incl_acc.result() if incl_acc is not None else None, pol)


def analyze(traj_or_frames, events=None, region="auto", t_pull: float | None = None,
            flicker_window: float = DEFAULT_FLICKER_WINDOW) -> dict:
    """Summary numbers of a trajectory (SPEC §5); JSON-ready (NaN as None).

    Parameters
    ----------
    traj_or_frames, events, region, t_pull, flicker_window
        As for :func:`run_analysis`.

    Returns
    -------
    dict
        ``eps_xx_minus_yy``
            ε_tot,xx − ε_tot,yy of the region at the last frame (< 0: convergence–extension
            against the pull along x).
        ``eps_xx_minus_yy_400``
            Its mean over t_pull + 400 ± 5 t* (paper Fig. 3B); None if the run is shorter.
        ``n_t1``, ``n_t1_filtered``
            Forward T1 records in the whole log, raw and after the flicker filter.
        ``n_t1_active``, ``n_t1_active_filtered``
            The same, from activation on.
        ``first_t1_time``
            Time of the first (filtered) T1 after activation, from t_pull (t*); None if none.
        ``central_t1``
            Whether that first T1 is the central one (the paper's Fig. 3A probability);
            False without any T1, None when the tissue has no hexagonal inclusion.
        ``central_t1_any``, ``tau_c``
            Whether a central T1 happened at all, and its time from t_pull (τ_c).
        Also ``region``, ``n_region_cells``, ``n_frames``, ``t_start``, ``t_end``, ``t_pull``,
        ``t_pull_source``, ``eps_tot``, ``U``, ``int_P`` (2×2 at the end),
        ``balance_residual`` (max |∫V − ∫DU/Dt − ∫P − ∫dilution| at the end),
        ``n_collapse``, ``n_backward``, ``flicker_window``, ``first_t1_time_raw``,
        ``tau_c_raw``, ``first_t1``, ``central_pair``, ``t1_histogram``, ``polarisation``.

    Examples
    --------
    >>> from t1taichi.io import open_trajectory                        # doctest: +SKIP
    >>> with open_trajectory("hex.h5") as traj:                        # doctest: +SKIP
    ...     s = analyze(traj)
    >>> s["central_t1"], s["tau_c"], s["eps_xx_minus_yy_400"]          # doctest: +SKIP
    """
    return run_analysis(traj_or_frames, events, region, t_pull, flicker_window).summary
