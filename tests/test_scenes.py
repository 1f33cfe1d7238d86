"""Every scene file we ship runs, as shipped: the start of both phases of its protocol.

A scene file is a promise to the user.  Each one in ``demos/scenes/`` is loaded without any
override but ``run.arch`` (:mod:`tests.arch`), runs the first steps of its pulling phase and,
switched to the active phase, the first steps of that; the mesh must stay valid and unfolded
and the state finite.  Those that read the authors' meshes from ``../shared`` are skipped with
that reason when it is absent.
"""

from pathlib import Path

import numpy as np
import pytest

from t1taichi.config import load_toml
from t1taichi.scenes import load_scene
from tests.arch import ARCH
from tests.shared_data import need

SCENES = sorted((Path(__file__).resolve().parents[1] / "demos" / "scenes").glob("*.toml"))
#: Steps of each phase: enough for the first pull-phase steps of the authors' random patch,
#: whose myosin overshoots during its first four steps and then decays.
STEPS = 30


def _needs(path: Path):
    mesh = load_toml(path).get("mesh", {})
    if mesh.get("source") != "json":
        return None
    return (path.parent / mesh["path"]).resolve()


def test_every_scene_file_is_tested():
    assert len(SCENES) >= 5, SCENES


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_scene_runs_both_phases_as_shipped(path):
    needed = _needs(path)
    if needed is not None and not needed.exists():
        need(needed.name)
    scene = load_scene(path, overrides={"run.arch": ARCH})
    sim = scene.simulation()
    sim.run(steps=STEPS)
    sim.set_phase(2)
    sim.run(steps=STEPS)
    frame = sim.snapshot()
    assert frame["phase"] == 2 and frame["step"] == 2 * STEPS
    for key in ("x", "l0", "myosin", "tension"):
        assert np.all(np.isfinite(frame[key])), key
    sim.tissue.validate(unfolded=True)
    sim.close()
