"""Tests of ``t1taichi junction`` (t1taichi/cli/junction_cmd.py), run headless."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from t1taichi.cli import main

REPO = Path(__file__).resolve().parents[2]
JSON_KEYS = {"collapsed", "t_collapse", "l_final", "m_final", "F_C", "m_eq", "l_eq", "params"}


def _json(capsys, *argv):
    assert main(["junction", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_collapsing_junction(capsys):
    out = _json(capsys, "--B", "0.15", "--json")
    assert JSON_KEYS <= out.keys()
    assert out["collapsed"] is True
    # Same solve as tests/test_junction.py's regression value (tolerance justified there).
    assert out["t_collapse"] == pytest.approx(108.567039177, abs=1e-6)
    assert out["l_final"] == 0.0
    assert out["F_C"] == pytest.approx(0.2285, abs=1e-4)
    assert out["l_eq"] == pytest.approx(1.0 - out["F_C"] / 0.15, rel=1e-12)
    assert out["params"]["B"] == 0.15 and out["params"]["beta"] == 2.5


def test_json_barrier_holds_and_b0_has_no_l_eq(capsys):
    out = _json(capsys, "--B", "0.25", "--t-end", "1500", "--json")
    assert out["collapsed"] is False and out["t_collapse"] is None
    # 1500 t* is ~35 slowest relaxation times: l is at l_eq to the solver tolerance.
    assert out["l_final"] == pytest.approx(out["l_eq"], abs=1e-8)
    out = _json(capsys, "--beta", "2.5", "--json")
    assert out["l_eq"] is None and out["collapsed"] is True


def test_text_summary_and_trajectory_csv(capsys, tmp_path):
    assert main(["junction", "--B", "0.1", "--tau-m", "20", "-o", str(tmp_path), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "collapsed (T1" in captured.out and "tau_m = 20" in captured.out
    assert captured.err == ""                                 # --quiet
    rows = (tmp_path / "junction_trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("#") and len(rows) > 50
    assert float(rows[-1].split(",")[1]) == 0.0               # ends at the collapse, l = 0


def test_figures_written(capsys, tmp_path):
    outdir = tmp_path / "figs"
    assert main(["junction", "-o", str(outdir), "--quiet"]) == 0
    printed = capsys.readouterr().out.split()
    stems = ["fig1b_contraction_force", "fig1c_barrier_traces", "figS1b_myosin_response",
             "figS1c_phase_plane"]
    expected = [outdir / f"{s}{suffix}" for s in stems for suffix in (".png", ".pdf")]
    assert [Path(p) for p in printed] == expected
    for path in expected:
        # A blank 300-dpi PNG or an empty PDF is a few kB; real figures are tens of kB.
        assert path.stat().st_size > 15_000, path
    assert expected[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert expected[1].read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize("argv, field", [
    (["--tau-v", "-1"], "tau_v"),
    (["--tau-m", "0"], "tau_m"),
    (["--B", "-0.1"], "B"),
    (["--B", "nan"], "B"),
    (["--beta", "inf"], "beta"),
    (["--T-ext", "nan"], "T_ext"),
    (["--m-init", "-1"], "m_init"),
    (["--t-end", "0"], "t_end"),
    (["--t-end", "nan"], "t_end"),
])
def test_bad_values_exit_2_naming_the_field(capsys, argv, field):
    assert main(["junction", *argv, "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("t1taichi junction: error: ")
    assert f"{field} = " in lines[0]


def test_unparsable_number_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["junction", "--B", "abc"])
    assert exc.value.code == 2
    assert "--B" in capsys.readouterr().err


def test_subprocess_bad_input_has_no_traceback():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    proc = subprocess.run([sys.executable, "-m", "t1taichi", "junction", "--tau-v", "nan"],
                          capture_output=True, text=True, cwd=REPO, env=env, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "tau_v = nan" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
