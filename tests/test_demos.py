"""The paper-reproduction demos run end to end on a tiny case (STYLE §11), and the helpers of
:mod:`t1taichi.sweep.aggregate` and :mod:`t1taichi.sweep.reproduction` aggregate a table and
resize a sweep as documented.

Each demo runs in this process (``--workers 0``) on one or two points with a few t* of
pulling and activity, so that the three take seconds once Taichi's kernels are compiled.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from pathlib import Path

from t1taichi.sweep.aggregate import AGGREGATE_COLUMNS, aggregate
from t1taichi.sweep.reproduction import edited_sweep

DEMOS = Path(__file__).resolve().parents[1] / "demos"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: A few t* of each phase: enough frames for the analysis, far too short for a T1.
SHORT = ["--t-pull", "20", "--t-active", "30", "--workers", "0", "--quiet"]


def load_demo(name: str):
    spec = importlib.util.spec_from_file_location(f"demo_{name}", DEMOS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def read_csv(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames), list(reader)


def check_aggregate(path: Path, keys: list[str], n_points: int, n_runs: int) -> list[dict]:
    cols, rows = read_csv(path)
    assert cols[:len(keys) + len(AGGREGATE_COLUMNS)] == [*keys, *AGGREGATE_COLUMNS]
    assert len(rows) == n_points
    for row in rows:
        assert int(row["n_runs"]) == n_runs and int(row["n_failed"]) == 0
        for p in ("p_any_t1", "p_central"):
            if row[p]:
                assert 0.0 <= float(row[f"{p}_lo"]) <= float(row[p]) <= float(row[f"{p}_hi"]) \
                    <= 1.0
        assert math.isfinite(float(row["eps_mean"]))
        assert float(row["eps_lo"]) <= float(row["eps_mean"]) <= float(row["eps_hi"])
    return rows


def check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000


def test_fig4_probability(tmp_path, capsys):
    demo = load_demo("fig4_probability")
    out = tmp_path / "fig4"
    assert demo.main(["--seeds", "1", "--beta", "0.8", "--f-pull", "0.1,0.15", *SHORT,
                      "-o", str(out)]) == 0
    cols, runs = read_csv(out / "results.csv")
    for col in ("point_id", "status", "model.beta", "model.f_pull", "seed",
                "analysis.central_t1", "analysis.tau_c", "analysis.eps_peak"):
        assert col in cols
    assert [r["status"] for r in runs] == ["ok", "ok"]
    rows = check_aggregate(out / "fig4_table.csv", demo.KEYS, n_points=2, n_runs=1)
    assert [float(r["model.f_pull"]) for r in rows] == [0.1, 0.15]
    for row in rows:   # 30 t* of activity: no T1 yet, the tissue still extends along the pull
        assert row["p_central"] == "0.0" and row["p_any_t1"] == "0.0"
        assert row["tau_c_mean"] == "" and float(row["eps_mean"]) > 0
    check_png(out / "fig4_probability.png")
    assert "P(central T1) = 0.00" in capsys.readouterr().out


def test_fig5_robustness(tmp_path):
    demo = load_demo("fig5_robustness")
    out = tmp_path / "fig5"
    assert demo.main(["--seeds", "1", "--tau-v", "5,20", "--tau-m", "100", *SHORT,
                      "-o", str(out)]) == 0
    rows = check_aggregate(out / "fig5_table.csv", demo.KEYS, n_points=2, n_runs=1)
    assert [float(r["model.tau_v"]) for r in rows] == [5.0, 20.0]
    _, runs = read_csv(out / "results.csv")
    assert {r["model.tau_m"] for r in runs} == {"100.0"}
    check_png(out / "fig5_robustness.png")


def test_fig67_random(tmp_path):
    demo = load_demo("fig67_random")
    out = tmp_path / "fig67"
    assert demo.main(["--n-cells", "30", "--seeds", "2", "--beta", "0.5", "--f-pull", "0.2",
                      *SHORT, "-o", str(out)]) == 0
    _, runs = read_csv(out / "results.csv")
    assert sorted(r["mesh.seed"] for r in runs) == ["1", "2"]
    assert all((out / r["trajectory"]).is_file() for r in runs)
    (row,) = check_aggregate(out / "fig67_table.csv", demo.KEYS, n_points=1, n_runs=2)
    assert row["p_central"] == ""          # no hexagonal inclusion in a random patch
    assert int(row["eps_n"]) == 2
    for name in ("myosin", "tension", "shape"):   # normalised components: xx + yy = 1
        assert math.isclose(float(row[f"pol_{name}_xx_mean"]) + float(row[f"pol_{name}_yy_mean"]),
                            1.0, rel_tol=1e-9)
    check_png(out / "fig67_random.png")


def test_aggregate_groups_and_counts():
    rows = []
    for seed, (central, net, eps) in enumerate([("True", "2", "-0.5"), ("False", "1", "-0.1"),
                                                ("False", "0", "0.2"), ("", "", "")]):
        rows.append({"status": "ok" if seed < 3 else "failed", "model.beta": "0.8",
                     "model.f_pull": "0.15", "analysis.central_t1": central,
                     "analysis.n_t1_active_filtered": net, "analysis.eps_xx_minus_yy_400": eps,
                     "analysis.tau_c": "120.0" if central == "True" else ""})
    rows.append({**rows[0], "model.beta": 1.0})           # native values group the same way
    agg = aggregate(rows, ["model.f_pull", "model.beta"], n_resamples=200)
    assert [(a["model.beta"], a["n_runs"]) for a in agg] == [(0.8, 4), (1.0, 1)]
    a = agg[0]
    assert (a["n_ok"], a["n_failed"], a["n_central"], a["n_any_t1"]) == (3, 1, 1, 2)
    assert math.isclose(a["p_central"], 1 / 3) and math.isclose(a["p_any_t1"], 2 / 3)
    assert a["tau_c_mean"] == 120.0 and a["tau_c_n"] == 1
    assert math.isclose(a["eps_mean"], -0.4 / 3) and a["eps_lo"] <= a["eps_mean"] <= a["eps_hi"]
    assert math.isnan(a["eps_peak_mean"])


def test_edited_sweep_keeps_point_ids():
    """A resized sweep shares the ids of the points it has in common with the file."""
    path = DEMOS / "sweeps" / "fig4_probability.toml"
    base = edited_sweep(path)
    bigger = edited_sweep(path, n_seeds=6, grid={"model.beta": [0.8, 1.4]})
    ids = {(p.params["model.beta"], p.params["model.f_pull"], p.seed): p.id
           for p in base.points()}
    shared = [p for p in bigger.points() if (p.params["model.beta"], p.params["model.f_pull"],
                                             p.seed) in ids]
    assert len(shared) == 4 * len(base.grid["model.f_pull"])      # beta 0.8, seeds 1-4
    assert all(ids[(p.params["model.beta"], p.params["model.f_pull"], p.seed)] == p.id
               for p in shared)
    assert "protocol.t_active" not in edited_sweep(path, fixed={"protocol.t_active": None}).fixed


def test_hex_t1_runs_headless(tmp_path, capsys):
    """The Figs. 2–3 demo end to end on a short protocol: trajectory, analysis figures and
    summary, with no display."""
    load_demo("hex_t1").main(["--t-pull", "5", "--t-active", "5", "-o", str(tmp_path)])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps"] > 0 and summary["analysis"]
    assert summary["figures"]
    for fig in summary["figures"]:
        check_png(Path(fig))
    assert (tmp_path / "trajectory.h5").stat().st_size > 0
    assert '"n_t1"' in capsys.readouterr().out
