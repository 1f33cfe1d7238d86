"""``t1taichi analyze`` (t1taichi/cli/analyze_cmd.py) and the analysis figures, headless."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from t1taichi.analysis import run_analysis
from t1taichi.cli import main
from t1taichi.plots.analysis_figs import write_analysis_figures

from .synthetic import FORWARD, central_cells, events, honeycomb, write_trajectory

REPO = Path(__file__).resolve().parents[2]
CONFIG = {"protocol": {"t_pull": 20.0, "dt": 0.01}, "scene": "synthetic", "seed": 1}


def _run_frames():
    """A small hexagonal inclusion: pulled along y, its central T1 at t = 41."""
    patch = honeycomb(3, 2)
    a, b, c, d = central_cells(patch)
    step = expm(np.diag([-0.002, 0.002]) * 5.0)
    frames = []
    for k in range(16):
        t = 5.0 * k
        if k == 9:
            patch.t1(a, b, new_length=0.1)
        frames.append(patch.frame(t, step=int(round(100 * t)), phase=1 if t < 20 else 2,
                                  myosin=lambda c_, o: 0.5 + 0.01 * (c_ % 7),
                                  tension=lambda pair, length: 0.2 + 0.1 * length))
        patch.x = patch.x @ step.T
    ev = events([(41.0, FORWARD, (a, b, c, d))])
    ev["angle_junction_lost"], ev["angle_junction_new"] = 0.0, np.pi / 2
    ev["angle_link_lost"], ev["angle_link_new"] = np.pi / 2, 0.0
    return frames, ev


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    path = tmp_path_factory.mktemp("traj") / "run.h5"
    frames, ev = _run_frames()
    write_trajectory(path, frames, ev, CONFIG)
    return path


def test_json_summary_and_plots(trajectory, tmp_path, capsys):
    out = tmp_path / "plots"
    assert main(["analyze", str(trajectory), "--json", "-o", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    s = json.loads(captured.out)
    assert captured.err == ""
    assert s["t_pull"] == 20.0 and s["t_pull_source"] == "config"
    assert s["n_t1"] == 1 and s["central_t1"] is True and s["tau_c"] == pytest.approx(21.0)
    assert s["eps_xx_minus_yy"] < 0
    assert s["t1_histogram"]["junction_lost"][0] == 1
    for name in ("strain_traces", "t1_polar", "junction_traces", "polarisation"):
        png = out / f"{name}.png"
        assert png.stat().st_size > 5000 and png.read_bytes()[:4] == b"\x89PNG"
    assert json.loads((out / "summary.json").read_text())["n_t1"] == 1


def test_text_output_region_and_every(trajectory, capsys):
    assert main(["analyze", str(trajectory), "--region", "all", "--every", "4",
                 "--flicker-window", "0", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "region all" in text and "central T1: first T1 is central: yes" in text
    assert "5 frames" in text                          # frames 0, 4, 8, 12 and the last


def test_missing_file_is_one_line_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "t1taichi", "analyze",
                           str(tmp_path / "missing.h5"), "--json"],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no such file" in lines[0]


def test_bad_options_exit_2(trajectory, tmp_path, capsys):
    assert main(["analyze", str(trajectory), "--every", "0"]) == 2
    assert main(["analyze", str(tmp_path)]) == 2                 # a directory
    not_h5 = tmp_path / "x.h5"
    not_h5.write_text("hello")
    assert main(["analyze", str(not_h5)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("t1taichi analyze: error:") for line in err)


def test_figures_without_inclusion(tmp_path):
    frames, ev = _run_frames()
    for f in frames:
        f["cell_type"][:] = 2
    analysis = run_analysis(frames, ev, t_pull=20.0)
    paths = write_analysis_figures(analysis, tmp_path)
    assert sorted(p.name for p in paths) == ["polarisation.png", "strain_traces.png",
                                             "t1_polar.png"]
