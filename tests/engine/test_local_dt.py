"""A fixed dt above a tense junction's local stability limit is reported, not silent.

At dt = 0.08 the shrinking central junction of the hexagonal scene crosses its limit ζ l/T
near l = 0.1 a, is thrown back and never collapses, and no guard fires (docs/ACCURACY.md,
docs/STABILITY.md); the run must say so, once.  At dt = 0.01 the same run makes its T1 with no
warning.
"""

import warnings
from pathlib import Path

import pytest

from t1taichi.errors import StabilityWarning
from t1taichi.scenes import load_scene
from tests.arch import ARCH

FIG2 = Path(__file__).resolve().parents[2] / "demos" / "scenes" / "fig2_authors.toml"


def _run(dt):
    scene = load_scene(FIG2, overrides={"protocol.dt": dt, "protocol.t_active": 150.0,
                                        "model.noise": 0.0, "run.arch": ARCH})
    sim = scene.simulation()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.run_protocol()
    sim.close()
    return sim, [w for w in caught if issubclass(w.category, StabilityWarning)]


@pytest.mark.slow
def test_dt_above_the_local_limit_warns_once_and_a_small_dt_does_not():
    sim, caught = _run(0.08)
    assert len(caught) == 1  # once per simulation, though the limit is crossed for long
    text = str(caught[0].message)
    assert "dt = 0.08" in text and "ζ l/T" in text and "docs/STABILITY.md" in text
    limit = float(text.split("down to ")[1].split(" t*")[0])
    assert 0.03 < limit < 0.08  # ≈ 0.05 at l = 0.06 a, T ≈ 1.17 (docs/ACCURACY.md)
    assert len(sim.events.array) == 0  # the outcome it warns about: no T1 at this dt
    sim, caught = _run(0.01)
    assert caught == []
    assert len(sim.events.array) > 0  # the T1 is made
