"""The results table of a sweep: its columns, its files, and reading and writing its cells.

A sweep's output directory (docs/SWEEPS.md) holds ``points.jsonl``, one JSON row per finished
point, appended and flushed per point, and ``results.csv``, the tidy table rewritten from it
(:class:`ResultStore`).  The cells of a CSV written here (:func:`write_csv`, also used for the
reproduction tables of :mod:`t1taichi.sweep.aggregate`) are numbers as Python writes them
(an exact round trip), booleans ``True``/``False``, None and NaN empty, lists and tables as
JSON; :func:`read_table` gives them back as strings and :func:`cell_float` and
:func:`cell_truth` read one as a number or a truth value.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

__all__ = ["FIRST_COLUMNS", "LAST_COLUMNS", "VOLATILE_COLUMNS", "ResultStore", "cell_float",
           "cell_truth", "format_cell", "json_ready", "read_table", "table_columns",
           "write_csv"]

#: Columns that differ between two runs of the same sweep (timing and placement).
VOLATILE_COLUMNS = ("wall_time_s", "run_wall_time_s", "worker", "started_at", "finished_at")
#: Leading columns of the table (then the grid keys, seed, scene, run summary, analysis).
FIRST_COLUMNS = ("point_id", "index", "status")
#: Trailing columns of the table.
LAST_COLUMNS = ("trajectory", "note", "error") + VOLATILE_COLUMNS


def json_ready(value):
    """numpy scalars and arrays to Python, non-finite floats to None (nested)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return json_ready(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class ResultStore:
    """The rows of a sweep's output directory: ``points.jsonl`` and ``results.csv``.

    Parameters
    ----------
    out_dir : path
    resume : bool
        Load the rows already in ``points.jsonl`` (dropping a half-written last line);
        with False an existing ``points.jsonl`` is discarded.

    Attributes
    ----------
    rows : dict of str to dict
        The latest row of each point id.
    """

    def __init__(self, out_dir: str | Path, resume: bool = True):
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.jsonl = self.dir / "points.jsonl"
        self.table = self.dir / "results.csv"
        self.rows: dict[str, dict] = {}
        self.dropped_lines = 0
        if resume and self.jsonl.exists():
            self._load()
        elif self.jsonl.exists():
            self.jsonl.unlink()
        self._fh = open(self.jsonl, "a", encoding="utf-8")  # closed in close()

    def _load(self) -> None:
        good = []
        with open(self.jsonl, "rb") as fh:
            for raw in fh:
                try:
                    row = json.loads(raw)
                    if not isinstance(row, dict) or "point_id" not in row:
                        raise ValueError("not a row")
                except ValueError:  # a line cut short by a kill
                    self.dropped_lines += 1
                    continue
                if not raw.endswith(b"\n"):
                    raw += b"\n"
                good.append(raw)
                self.rows[row["point_id"]] = row
        if self.dropped_lines:
            tmp = self.jsonl.with_suffix(".jsonl.tmp")
            tmp.write_bytes(b"".join(good))
            os.replace(tmp, self.jsonl)

    def finished(self, retry_failed: bool = False) -> set[str]:
        """Ids of points that need not run again (ok, and failed unless ``retry_failed``)."""
        return {pid for pid, row in self.rows.items()
                if row.get("status") == "ok" or (row.get("status") == "failed"
                                                 and not retry_failed)}

    def append(self, row: dict) -> None:
        """Record a finished point: one line, flushed and synced before returning."""
        row = json_ready(row)
        self._fh.write(json.dumps(row, allow_nan=False) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.rows[row["point_id"]] = row

    def write_table(self, ids: Iterable[str]) -> Path:
        """Write ``results.csv`` with the rows of ``ids`` (in that order; :func:`write_csv`)."""
        rows = [self.rows[i] for i in ids if i in self.rows]
        return write_csv(rows, self.table, table_columns(rows))

    def close(self) -> None:
        """Close ``points.jsonl``."""
        self._fh.close()


def table_columns(rows: list[dict]) -> list[str]:
    """Column order: FIRST_COLUMNS, grid keys, seed, scene, run summary, ``analysis.*``,
    anything else, LAST_COLUMNS (each group in order of first appearance)."""
    seen: dict[str, None] = dict.fromkeys(FIRST_COLUMNS)
    for row in rows:
        seen.update(dict.fromkeys(row))
    seen.update(dict.fromkeys(LAST_COLUMNS))
    keys = list(seen)

    def group(k):
        if k in FIRST_COLUMNS:
            return 0, FIRST_COLUMNS.index(k)
        if k in LAST_COLUMNS:
            return 4, LAST_COLUMNS.index(k)
        if k.startswith("analysis."):
            return 3, 0
        return (1, 0) if keys.index(k) <= keys.index("seed") else (2, 0)

    if "seed" not in keys:
        keys.insert(len(FIRST_COLUMNS), "seed")
    return sorted(keys, key=lambda k: (group(k), keys.index(k)))


def format_cell(value):
    """A value as a CSV cell: None and non-finite floats empty, lists and dicts as JSON."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return value


def write_csv(rows: Sequence[dict], path: str | Path, columns: Sequence[str] | None = None
              ) -> Path:
    """Write rows as CSV (cells by :func:`format_cell`), atomically.

    Parameters
    ----------
    rows : sequence of dict
    path : path
        Its folder is made if missing; the file is replaced in one step.
    columns : sequence of str, optional
        Default: the first row's keys.

    Returns
    -------
    Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = list(columns if columns is not None else (rows[0] if rows else []))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in rows:
        w.writerow([format_cell(row.get(c)) for c in cols])
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(buf.getvalue(), encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_table(path: str | Path) -> list[dict]:
    """``results.csv`` back as a list of dicts of strings (for comparisons and tests)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def cell_float(value) -> float:
    """A cell as a float: numbers and numeric strings; None, "" and junk give NaN."""
    if isinstance(value, bool):
        return float(value)
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def cell_truth(value) -> bool | None:
    """``True``/``"True"`` -> True, ``False``/``"False"`` -> False, empty -> None."""
    if value is None or value == "":
        return None
    if isinstance(value, str):
        return {"true": True, "false": False}.get(value.strip().lower())
    return bool(value)
