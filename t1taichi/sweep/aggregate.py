"""A sweep table over its seeds: one row per grid point, with confidence intervals.

The paper-reproduction demos (``demos/fig*.py``, docs/REPRODUCTION.md) reduce the rows of a
sweep's ``results.csv`` (docs/SWEEPS.md) to one row per grid point with :func:`aggregate`:
probabilities with Wilson intervals and means with percentile-bootstrap intervals
(:mod:`t1taichi.analysis.stats`).  :func:`t1taichi.sweep.table.write_csv` writes the rows;
:mod:`t1taichi.plots.reproduction` draws them.

Examples
--------
>>> from t1taichi.sweep.table import read_table, write_csv                # doctest: +SKIP
>>> rows = read_table("out/demos/fig4/results.csv")                       # doctest: +SKIP
>>> agg = aggregate(rows, ["model.f_pull", "model.beta"])                 # doctest: +SKIP
>>> write_csv(agg, "fig4_table.csv")                                      # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Sequence

from t1taichi.analysis.stats import finite_mean, mean_ci, proportion, wilson_interval
from t1taichi.sweep.table import cell_float, cell_truth

__all__ = ["AGGREGATE_COLUMNS", "POLARISATION_COLUMNS", "aggregate", "aggregate_columns"]

#: Columns of :func:`aggregate`'s rows after the grid keys, in order.
AGGREGATE_COLUMNS = (
    "n_runs", "n_ok", "n_failed",
    "n_central", "p_central", "p_central_lo", "p_central_hi",
    "n_any_t1", "p_any_t1", "p_any_t1_lo", "p_any_t1_hi",
    "tau_c_mean", "tau_c_lo", "tau_c_hi", "tau_c_n",
    "eps_mean", "eps_lo", "eps_hi", "eps_n",
    "eps_peak_mean", "eps_peak_lo", "eps_peak_hi",
    "n_t1_net_mean", "n_t1_raw_mean", "n_collapse_mean",
    "run_wall_time_s_mean",
)

#: Polarisation columns of the random patch (paper Fig. 7D), for ``aggregate(extra=...)``:
#: the normalised xx and yy components of the tension, myosin and shape tensors at the end.
POLARISATION_COLUMNS = {f"pol_{t}_{c}": f"analysis.polarisation.{t}.{c}"
                        for t in ("tension", "myosin", "shape") for c in ("xx", "yy")}


def aggregate_columns(keys: Sequence[str], extra: dict | None = None) -> list[str]:
    """The columns of :func:`aggregate`'s rows: the keys, :data:`AGGREGATE_COLUMNS`, then
    ``name_mean``, ``name_lo``, ``name_hi`` for each name of ``extra``."""
    return [*keys, *AGGREGATE_COLUMNS,
            *(f"{n}_{s}" for n in (extra or {}) for s in ("mean", "lo", "hi"))]


def aggregate(rows: Sequence[dict], keys: Sequence[str], *,
              eps_key: str = "analysis.eps_xx_minus_yy_400", extra: dict | None = None,
              n_resamples: int = 1000, confidence: float = 0.95, seed: int = 0
              ) -> list[dict]:
    """One row per grid point of a sweep table, over its seeds.

    Parameters
    ----------
    rows : sequence of dict
        Rows of a sweep's ``results.csv`` (:func:`t1taichi.sweep.table.read_table`:
        strings) or :attr:`SweepResult.rows` (native values).
    keys : sequence of str
        The grid columns to group by (e.g. ``["model.f_pull", "model.beta"]``).
    eps_key : str
        The column averaged as ε (``analysis.eps_xx_minus_yy_400`` for the hexagonal
        inclusion, ``analysis.eps_xx_minus_yy`` — the last frame — for the random patch).
    extra : dict, optional
        More columns to average, ``{name: column}`` (e.g. :data:`POLARISATION_COLUMNS`):
        each adds ``name_mean``, ``name_lo``, ``name_hi`` after the standard columns.
    n_resamples, confidence, seed
        Of the bootstrap intervals (:func:`t1taichi.analysis.stats.mean_ci`; paper §S1.4:
        10³ resamples, 95 %), and the confidence of the Wilson intervals.

    Returns
    -------
    list of dict
        Sorted by the keys; each has the keys' values then :data:`AGGREGATE_COLUMNS`:

        - ``p_central``: fraction of ok runs whose first T1 after activation is the central one
          (paper Fig. 4A; NaN without a hexagonal inclusion), ``p_any_t1``: fraction with any
          flicker-filtered T1 after activation; ``_lo``/``_hi``: Wilson intervals;
        - ``tau_c_*``: τ_c (time of the central T1 from activation) over the runs that had one:
          mean, bootstrap interval, count;
        - ``eps_*``: ``eps_key``, ``eps_peak_*``: ``analysis.eps_peak``, mean and interval;
        - ``n_t1_net_mean``, ``n_t1_raw_mean``: filtered and raw forward T1s after activation;
          ``n_collapse_mean``; ``run_wall_time_s_mean``.

        NaN where there is nothing to average.
    """
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault(tuple(cell_float(row.get(k)) for k in keys), []).append(row)
    out = []
    for n_group, (values, members) in enumerate(sorted(groups.items())):
        ok = [r for r in members if r.get("status") == "ok"]
        n = len(ok)
        central = [cell_truth(r.get("analysis.central_t1")) for r in ok]
        n_central = sum(c is True for c in central)
        n_incl = sum(c is not None for c in central)   # runs with a hexagonal inclusion
        any_t1 = [cell_float(r.get("analysis.n_t1_active_filtered")) > 0 for r in ok]
        n_any = sum(any_t1)
        agg = dict(zip(keys, values, strict=True))
        agg.update(n_runs=len(members), n_ok=n, n_failed=len(members) - n)
        lo, hi = wilson_interval(n_central, n_incl, confidence)
        agg.update(n_central=n_central, p_central=proportion(n_central, n_incl),
                   p_central_lo=lo, p_central_hi=hi)
        lo, hi = wilson_interval(n_any, n, confidence)
        agg.update(n_any_t1=n_any, p_any_t1=proportion(n_any, n),
                   p_any_t1_lo=lo, p_any_t1_hi=hi)
        bseed = seed + n_group
        for name, col in (("tau_c", "analysis.tau_c"), ("eps", eps_key),
                          ("eps_peak", "analysis.eps_peak")):
            m, lo, hi, cnt = mean_ci([cell_float(r.get(col)) for r in ok], n_resamples, bseed,
                                     confidence)
            agg.update({f"{name}_mean": m, f"{name}_lo": lo, f"{name}_hi": hi})
            if name != "eps_peak":
                agg[f"{name}_n"] = cnt
        for name, col in (("n_t1_net_mean", "analysis.n_t1_active_filtered"),
                          ("n_t1_raw_mean", "analysis.n_t1_active"),
                          ("n_collapse_mean", "n_collapse"),
                          ("run_wall_time_s_mean", "run_wall_time_s")):
            agg[name] = finite_mean(cell_float(r.get(col)) for r in ok)
        for name, col in (extra or {}).items():
            m, lo, hi, _ = mean_ci([cell_float(r.get(col)) for r in ok], n_resamples, bseed,
                                   confidence)
            agg.update({f"{name}_mean": m, f"{name}_lo": lo, f"{name}_hi": hi})
        out.append({k: agg[k] for k in aggregate_columns(keys, extra)})
    return out

