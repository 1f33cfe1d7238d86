"""Progress outside a terminal: about ten lines per phase (or count of things), a rate without
the compilation."""

import io
import subprocess
import sys
import time

from t1taichi.progress import CountProgress, PhaseProgress


def test_a_log_gets_one_line_per_tenth_of_the_phase():
    log = io.StringIO()
    bar = PhaseProgress("active", total_t=800.0, stream=log)
    for i in range(1, 8001):                 # 8000 updates, as a run with many frames makes
        bar.update(t=0.1 * i, step=10 * i)
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0].startswith("active:  10% t=80.0/800.0 t*")
    assert lines[-1].startswith("active: 100% t=800.0/800.0 t*")


def test_the_rate_excludes_the_first_batch():
    bar = PhaseProgress("pull", total_t=10.0, stream=io.StringIO())
    time.sleep(0.3)                          # the first batch: compilation
    bar.update(t=1.0, step=100)
    assert bar.rate(100) is None             # nothing to measure yet
    t0 = time.perf_counter()
    time.sleep(0.05)
    bar.update(t=2.0, step=1100)
    elapsed = time.perf_counter() - t0
    rate = bar.rate(1100)
    # 1000 steps in ~0.05 s, not 1100 steps in ~0.35 s
    assert 1000 / (elapsed + 0.05) < rate <= 1000 / 0.05


def test_a_count_in_a_log_gets_one_line_per_tenth_and_starts_where_it_was():
    log = io.StringIO()
    with CountProgress("sweep", total=200, unit="pt", initial=45, stream=log) as bar:
        bar.set_postfix_str("ok=45 failed=0")
        for _ in range(155):
            bar.update()
    lines = log.getvalue().splitlines()
    assert len(lines) == 8                   # 30 %, 40 %, ..., 100 %: the first 45 were done
    assert lines[0].startswith("sweep:  30% 60/200 pt")
    assert lines[-1].startswith("sweep: 100% 200/200 pt") and lines[-1].endswith("failed=0")


def test_the_cli_writes_a_few_lines_to_a_log(tmp_path):
    res = subprocess.run([sys.executable, "-m", "t1taichi", "run", "hex", "--set",
                          "mesh.n_columns=7", "--set", "mesh.n_rows=7", "--t-pull", "2",
                          "--t-active", "2", "--every", "10", "-o", str(tmp_path / "log.h5")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith(("pull:", "active:"))]
    assert [ln.split(":")[0] for ln in lines] == ["pull"] * 10 + ["active"] * 10
    assert "\r" not in res.stderr
