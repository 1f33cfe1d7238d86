"""The sweeps of the paper-reproduction demos (``demos/fig*.py``, paper Figs. 4–7).

Each demo resizes a sweep file from its options (:func:`edited_sweep`), runs it and
aggregates its table over seeds into ``<out>/<name>_table.csv`` (:func:`run_demo`, with
:func:`t1taichi.sweep.aggregate.aggregate`), draws its figure
(:mod:`t1taichi.plots.reproduction`) and reports (:func:`report_demo`).  The options every
demo shares come from :func:`add_sweep_arguments`.

The sweeps use :func:`reproduction_analysis` as their analysis step (``[output] analysis =
"t1taichi.sweep.reproduction:reproduction_analysis"``): the standard summary of
:func:`t1taichi.analysis.summary.analyze` plus the extreme of ε_xx − ε_yy after activation
(the "peak" of convergence–extension of paper Fig. 5C).  docs/REPRODUCTION.md shows the
results.
"""

from __future__ import annotations

import copy
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from t1taichi.sweep.aggregate import aggregate, aggregate_columns
from t1taichi.sweep.runner import SweepResult, run_sweep
from t1taichi.sweep.table import write_csv

__all__ = [
    "DemoSweep",
    "add_sweep_arguments",
    "edited_sweep",
    "float_list",
    "report_demo",
    "reproduction_analysis",
    "run_demo",
    "set_given",
]


# --- the command line shared by the demos ----------------------------------------------------
def float_list(text: str) -> list[float]:
    """``"0.1,0.2"`` → ``[0.1, 0.2]`` (an argparse ``type``)."""
    return [float(v) for v in text.split(",") if v.strip()]


def add_sweep_arguments(ap, out_default: Path) -> None:
    """The options every reproduction demo takes to run its sweep: ``--workers``,
    ``--threads``, ``-o/--out``, ``--no-resume``, ``--quiet``."""
    ap.add_argument("--workers", type=int, default=2, help="worker processes (0: in this "
                    "process)")
    ap.add_argument("--threads", type=int, default=1, help="Taichi threads per worker")
    ap.add_argument("-o", "--out", type=Path, default=out_default,
                    help=f"output directory (default {out_default})")
    ap.add_argument("--no-resume", action="store_true", help="run every point again")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")


def set_given(table: dict, args, options: dict[str, str]) -> None:
    """``table[key] = args.<name>`` for each ``name: key`` of ``options`` whose value was given.

    A value is given when it is not None and not an empty list (``float_list("")``); the
    demos build the ``grid`` and ``fixed`` edits of :func:`edited_sweep` this way.
    """
    for name, key in options.items():
        value = getattr(args, name)
        if value is not None and value != []:
            table[key] = value


# --- running a demo's sweep and reporting it ---------------------------------------------------
@dataclass(frozen=True)
class DemoSweep:
    """What :func:`run_demo` did.

    Attributes
    ----------
    result : SweepResult
        The sweep (its ``results.csv`` in the demo's output directory).
    wall_time_s : float
        Wall time of the sweep, s.
    agg : list of dict
        :func:`t1taichi.sweep.aggregate.aggregate` rows, one per grid point.
    table : Path
        Where ``agg`` was written.
    """

    result: SweepResult
    wall_time_s: float
    agg: list
    table: Path


def run_demo(spec, args, keys, table: str, **options) -> DemoSweep:
    """Run a demo's sweep as its options say and aggregate it over seeds.

    Parameters
    ----------
    spec : SweepSpec
        From :func:`edited_sweep`.
    args : argparse.Namespace
        With the options of :func:`add_sweep_arguments`.
    keys : sequence of str
        The grid columns to aggregate over.
    table : str
        File name of the aggregate table in ``args.out``.
    **options
        Of :func:`t1taichi.sweep.aggregate.aggregate` (``eps_key``, ``extra``, ...).

    Returns
    -------
    DemoSweep
    """
    t0 = time.perf_counter()
    result = run_sweep(spec, workers=args.workers, threads=args.threads, out_dir=args.out,
                       resume=not args.no_resume, progress=not args.quiet)
    wall = time.perf_counter() - t0
    agg = aggregate(result.rows, keys, **options)
    path = write_csv(agg, args.out / table, columns=aggregate_columns(keys,
                                                                       options.get("extra")))
    return DemoSweep(result, wall, agg, path)


def report_demo(demo: DemoSweep, point: dict, describe: Callable[[dict], str],
                figure: Path) -> None:
    """Print how many points ran, were reused or failed (the first failures on stderr), the
    aggregate row at the paper's ``point`` as ``describe(row)`` says, and the files written.
    """
    result = demo.result
    print(f"{result.n_points} runs ({result.n_run} now, {result.n_reused} reused, "
          f"{result.n_failed} failed) in {demo.wall_time_s:.0f} s")
    for failed in result.failed[:5]:
        print(f"failed: {failed.get('point_id')} {failed.get('error')}", file=sys.stderr)
    for row in demo.agg:
        if all(abs(row[k] - v) < 1e-9 for k, v in point.items()):
            print(describe(row))
    print(f"wrote {result.table}, {demo.table}, {figure}")


# --- the analysis step of the reproduction sweeps ------------------------------------------
def reproduction_analysis(source, events, scene) -> dict:
    """The sweep analysis of the reproduction demos (``[output] analysis``).

    :func:`t1taichi.analysis.summary.analyze` (region ``auto``, flicker window 5 t*, t_pull
    from the protocol) plus:

    ``eps_peak``
        The minimum of ε_xx − ε_yy of ε_tot over the frames from activation on (the largest
        convergence–extension; paper Fig. 5C's "peak"); positive when the tissue only
        extends along the pull.
    ``eps_peak_time``
        When it is reached, from t_pull (t*).

    Parameters
    ----------
    source : Trajectory or list of dict
        The point's frames (the sweep runner's analysis source).
    events : (n,) EVENT_DTYPE
        The event log.
    scene : Scene
        The point's scene.

    Returns
    -------
    dict
        JSON-ready (NaN as None).
    """
    from t1taichi.analysis.summary import run_analysis

    result = run_analysis(source, events=events, t_pull=scene.protocol.t_pull)
    summary = dict(result.summary)
    series = result.texture
    ce = series.eps_xx_minus_yy
    after = np.flatnonzero((series.t >= result.t_pull) & np.isfinite(ce))
    if len(after):
        k = after[np.argmin(ce[after])]
        summary["eps_peak"] = float(ce[k])
        summary["eps_peak_time"] = float(series.t[k] - result.t_pull)
    else:
        summary["eps_peak"] = summary["eps_peak_time"] = None
    return summary


# --- the sweep files of the demos -------------------------------------------------------------
def edited_sweep(path: str | Path, *, n_seeds: int | None = None, grid: dict | None = None,
                 fixed: dict | None = None, name: str | None = None):
    """Read a sweep file and change its size before validating it.

    The demos scale their sweeps this way (``--seeds``, ``--paper``, ...): the edits act on
    the file's TOML tables, so the result is validated exactly as the file would be, and the
    points that the edited sweep shares with the file keep their ids (a larger run reuses
    the points of a smaller one in the same output directory).

    Parameters
    ----------
    path : path
        The sweep file (relative scene paths stay relative to it).
    n_seeds : int, optional
        Replace ``seeds``/``n_seeds`` by ``n_seeds`` seeds from the file's first seed.
    grid : dict, optional
        Grid axes to set (key -> list of values); a key moves out of ``[fixed]``.
    fixed : dict, optional
        Fixed values to set (key -> value); ``None`` removes the key (the scene's own value
        then applies), and a key moves out of ``[grid]``.
    name : str, optional
        The sweep's name.

    Returns
    -------
    SweepSpec

    Raises
    ------
    ConfigError
        As :func:`t1taichi.sweep.load_sweep`.
    """
    import dataclasses

    from t1taichi.config import load_toml
    from t1taichi.sweep.spec import SweepSpec

    path = Path(path)
    tables = copy.deepcopy(load_toml(path))
    sw = tables.setdefault("sweep", {})
    if n_seeds is not None:
        first = min(sw["seeds"]) if "seeds" in sw else sw.get("seed_start", 0)
        sw.pop("seeds", None)
        sw.update(n_seeds=int(n_seeds), seed_start=int(first))
    g = tables.setdefault("grid", {})
    fx = tables.setdefault("fixed", {})
    for key, values in (grid or {}).items():
        fx.pop(key, None)
        g[key] = list(values)
    for key, value in (fixed or {}).items():
        g.pop(key, None)
        if value is None:
            fx.pop(key, None)
        else:
            fx[key] = value
    if name is not None:
        sw["name"] = name
    spec = SweepSpec.from_dict(tables, base=path.resolve().parent, where=str(path),
                               name=path.stem)
    return dataclasses.replace(spec, source=str(path))


