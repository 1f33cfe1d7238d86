"""Shared pieces of the sweep tests: small sweep files, a local run reused by several tests."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from tests.arch import ARCH

REPO = Path(__file__).resolve().parents[2]

#: A 7 x 7 hexagonal inclusion (46 cells), 2 t* of pulling then 2 t* of activity: 400 steps,
#: frames every 100 steps (enough for the analysis).  Per point ≈ 0.05 s once a worker has
#: compiled its kernels.  One Taichi thread everywhere: Taichi's offline kernel cache is per
#: thread count, so every worker process of every test reuses the same compiled kernels.
FIXED = {"mesh.n_columns": 7, "mesh.n_rows": 7, "protocol.t_pull": 2.0,
         "protocol.t_active": 2.0, "run.arch": ARCH, "run.threads": 1, "record.every": 100}


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(v)


def write_sweep(path: Path, grid: dict, seeds=(1, 2), fixed=None, name=None,
                analysis=True, trajectories=False) -> Path:
    """Write a sweep file over the small hexagonal scene."""
    fx = {k: v for k, v in FIXED.items() if k not in grid}
    fx.update(fixed or {})
    lines = ["[sweep]", 'scene = "hex"', f"seeds = {toml_value(list(seeds))}"]
    if name:
        lines.append(f'name = "{name}"')
    lines.append("[grid]")
    lines += [f'"{k}" = {toml_value(list(v))}' for k, v in grid.items()]
    lines.append("[fixed]")
    lines += [f'"{k}" = {toml_value(v)}' for k, v in fx.items()]
    lines += ["[output]", f"analysis = {toml_value(analysis)}",
              f"trajectories = {toml_value(trajectories)}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def env_with_repo() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    return env


def cli(*args) -> list[str]:
    return [sys.executable, "-m", "t1taichi", "sweep", *map(str, args)]


def strip_volatile(rows):
    """Rows sorted by point id, without timing and placement columns."""
    from t1taichi.sweep.table import VOLATILE_COLUMNS

    return [{k: v for k, v in r.items() if k not in VOLATILE_COLUMNS}
            for r in sorted(rows, key=lambda r: r["point_id"])]


GRID = {"model.beta": [0.4, 1.2], "model.f_pull": [0.1, 0.2]}


@pytest.fixture(scope="session")
def local_sweep(tmp_path_factory):
    """The 2 x 2 x 2-seed sweep run once on 2 local worker processes."""
    from t1taichi.sweep import load_sweep, run_sweep

    d = tmp_path_factory.mktemp("local_sweep")
    spec = load_sweep(write_sweep(d / "tiny.toml", GRID))
    result = run_sweep(spec, workers=2, out_dir=d / "out", progress=False)
    return spec, result
