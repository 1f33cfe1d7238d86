"""``python -m benchmarks``: every benchmark module is registered, documented and parses
``--help``; the runner lists them, refuses unknown names, and builds each command line (no
benchmark is run here)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import benchmarks
from benchmarks.__main__ import BENCHMARKS, BY_NAME, commands, main

PACKAGE = Path(benchmarks.__file__).parent
NOT_RUNNABLE = {"__init__", "__main__", "machine"}


def test_every_module_is_registered_and_documented():
    modules = {p.stem for p in PACKAGE.glob("*.py")} - NOT_RUNNABLE
    registered = {b.module for b in BENCHMARKS}
    assert {f"benchmarks.{m}" for m in modules} <= registered
    for b in BENCHMARKS:
        assert importlib.util.find_spec(b.module) is not None, b.module
        assert f"`.{b.name}`" in benchmarks.__doc__ or f"``{b.name}``" in benchmarks.__doc__


@pytest.mark.parametrize("name", list(BY_NAME))
def test_each_benchmark_parses_help(name, capsys):
    module = importlib.import_module(BY_NAME[name].module)
    with pytest.raises(SystemExit) as exit_:
        module.main(["--help"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: python -m {BY_NAME[name].module}")


def test_no_names_lists_every_benchmark(capsys):
    assert main([]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [*BY_NAME, "all"]


def test_unknown_name_is_refused_with_the_accepted_names(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["step", "stpe"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "unknown benchmark 'stpe'" in err
    assert all(name in err for name in [*BY_NAME, "all"])


def test_all_runs_the_performance_benchmarks_then_the_report():
    run = commands(["all"], quick=True)
    assert [b.name for b, _ in run] == ["step", "frames", "topology", "render", "main_job",
                                        "sweep", "ensemble", "large", "report"]
    for b, cmd in run:
        assert cmd[:3] == [sys.executable, "-m", b.module]
        assert cmd[3:] == (["--quick"] if b.name in ("step", "frames") else [])


def test_names_run_in_order_once_with_the_args_after_the_separator(monkeypatch):
    calls = []
    monkeypatch.setattr(subprocess, "run",
                        lambda cmd: calls.append(cmd) or subprocess.CompletedProcess(cmd, 0))
    assert main(["mesh", "--quick", "step", "mesh", "--", "--repeats", "1"]) == 0
    assert calls == [[sys.executable, "-m", "benchmarks.mesh", "--quick", "--repeats", "1"],
                     [sys.executable, "-m", "benchmarks.step", "--quick", "--repeats", "1"]]


def test_a_failing_benchmark_stops_the_run(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(subprocess, "run",
                        lambda cmd: calls.append(cmd) or subprocess.CompletedProcess(cmd, 3))
    assert main(["topology", "render"]) == 3
    assert len(calls) == 1
    assert "topology failed (exit status 3)" in capsys.readouterr().err


def test_random_runs_merge_replaces_only_the_runs_rerun(tmp_path, monkeypatch):
    """Seeds 5..8 of a sweep added later keep seeds 1..4 and other sweeps, each row with its
    commit (the result file of ``benchmarks.random_runs --first-seed``)."""
    import json

    from benchmarks import random_runs

    path = tmp_path / "r.json"
    old = [{"sweep": "fig7_authors", "seed": s, "status": "ok"} for s in (1, 2, 3, 4)]
    other = [{"sweep": "random", "mesh.seed": 1, "seed": 1, "status": "ok"}]
    path.write_text(json.dumps({"rows": old + other,
                                "sweeps": {"fig7_authors": {"commit": "aaa"},
                                           "random": {"commit": "bbb"}}}))
    monkeypatch.setattr(random_runs, "machine", lambda: {})
    new = [{"sweep": "fig7_authors", "seed": s, "status": "ok"} for s in (4, 5)]
    random_runs._merge(path, "fig7_authors", new, 1.0, 2)
    data = json.loads(path.read_text())
    got = sorted((r["sweep"], r["seed"], r["commit"]) for r in data["rows"])
    now = [c for (sw, s, c) in got if sw == "fig7_authors" and s in (4, 5)]
    assert len(got) == 6 and len(set(now)) == 1 and now[0] != "aaa"
    assert [c for (sw, s, c) in got if sw == "fig7_authors" and s < 4] == ["aaa"] * 3
    assert [c for (sw, s, c) in got if sw == "random"] == ["bbb"]
    assert data["sweeps"]["fig7_authors"]["runs"] == 5


def test_instruction_counts_merge_by_commit_and_variant(tmp_path):
    """A count of one tree replaces that tree's earlier row of the same variant and keeps
    the others; rows counted over another number of steps are dropped."""
    import json

    from benchmarks import instructions

    path = tmp_path / "i.json"
    rows = [{"commit": "aaa", "variant": "base", "per_step": 1.0},
            {"commit": "bbb", "variant": "base", "per_step": 2.0},
            {"commit": "bbb", "variant": "nonoise", "per_step": 3.0}]
    path.write_text(json.dumps({"steps": 1000, "rows": rows}))
    new = [{"commit": "bbb", "variant": "base", "per_step": 4.0}]
    got = instructions.merge(path, new, 1000)
    assert sorted((r["commit"], r["variant"], r["per_step"]) for r in got["rows"]) == \
        [("aaa", "base", 1.0), ("bbb", "base", 4.0), ("bbb", "nonoise", 3.0)]
    assert instructions.merge(path, new, 500)["rows"] == new
