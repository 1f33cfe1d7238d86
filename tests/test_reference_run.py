"""The authors' Fig. 7A scene against a run of the authors' own code (issue: the random patch).

``../shared/data/ajm_ref_random/`` holds states and the T1 log of the reference code
(sknepneklab/ActiveJunctionModel) on its 615-cell mesh, noise-free, with the parameters of
``demos/scenes/fig7_authors.toml``.  Run as shipped with ``--noise 0`` and the pinched-corner
rule off (``model.min_corner = 0``: the reference code has none, and a corner of this run
pinches before t_a = 200, docs/MODEL.md), the scene must follow it:

* vertex positions equal to round-off (1e-12 a; measured ≤ 1.1e-14) at every stored state
  until the first active T1 (t_a = 55.18) — the pull-phase T1 at step 0 included, since the
  reference rule splits a collapse in its own step;
* the same T1 sequence: the same collapsing cell pairs and new cell pairs, at the same steps;
* after the active T1s, positions within 1e-5 a (measured 3.5e-6: a split places the two new
  vertices at the midpoint ± l_new/2 along F̂ in a different floating-point order).

Vertex ids are not compared (a collapse here removes the vertex slot by swapping in the last
one; the reference code erases the id and reuses it at the next split): each reference vertex is
matched to our nearest vertex.
"""

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from t1taichi.events import COLLAPSE, FORWARD
from t1taichi.scenes import load_scene
from tests.arch import ARCH

ROOT = Path(__file__).resolve().parents[1]
REF = ROOT.parent / "shared" / "data" / "ajm_ref_random"
SCENE = ROOT / "demos" / "scenes" / "fig7_authors.toml"

pytestmark = pytest.mark.skipif(
    not (REF / "state_t0.npz").exists(),
    reason=f"needs {REF}, which is not here: the states and T1 log of the authors' code on "
           "their 615-cell mesh (their ActiveJunctionModel, GPL-2.0), provided with ../shared")

#: (state label, phase, steps into the phase, tolerance on positions in a)
STATES = [("t0", 1, 0, 1e-12), ("t100", 1, 1000, 1e-12), ("t1000", 1, 10000, 1e-12),
          ("ta1", 2, 100, 1e-12), ("ta10", 2, 1000, 1e-12), ("ta25", 2, 2500, 1e-12),
          ("ta50", 2, 5000, 1e-12), ("ta100", 2, 10000, 1e-5), ("ta200", 2, 20000, 1e-5)]


def _position_error(sim, label):
    ref = np.load(REF / f"state_{label}.npz")
    x_ref = ref["x"][~np.isnan(ref["x"][:, 0])]
    assert len(x_ref) == sim.tissue.n_vertices, f"{label}: live vertex counts differ"
    dist, _ = cKDTree(sim.snapshot()["x"]).query(x_ref)
    return float(dist.max())


def _reference_t1s():
    with (REF / "T1.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    collapses = [(int(r["step_collapse"]), frozenset((int(r["coll_c1"]), int(r["coll_c2"]))))
                 for r in rows]
    forwards = [(int(r["step_split"]), frozenset((int(r["coll_c1"]), int(r["coll_c2"]))),
                 frozenset((int(r["new_c1"]), int(r["new_c2"]))))
                for r in rows if r["kind"] == "forward"]
    return collapses, forwards


@pytest.mark.slow
def test_fig7_authors_follows_the_reference_code():
    scene = load_scene(SCENE, overrides={"model.noise": 0.0, "model.min_corner": 0.0,
                                            "run.arch": ARCH})
    sim = scene.simulation()
    errors = {}
    for label, phase, steps, tol in STATES:
        if phase == 2 and sim.phase == 1:
            sim.set_phase(2)
        start = 0 if phase == 1 else scene.protocol.n_pull_steps()
        sim.run(steps=start + steps - sim.step)
        errors[label] = _position_error(sim, label)
        assert errors[label] <= tol, f"{label}: positions differ by {errors[label]:.3g} a"
    ev = sim.events.array
    collapses, forwards = _reference_t1s()
    ours_c = [(int(r["step"]), frozenset(int(c) for c in r["cells"][:2]))
              for r in ev[ev["kind"] == COLLAPSE]]
    ours_f = [(int(r["step"]), frozenset(int(c) for c in r["cells"][:2]),
               frozenset(int(c) for c in r["cells"][2:])) for r in ev[ev["kind"] == FORWARD]]
    assert ours_c == collapses
    assert ours_f == forwards
    assert len(ev) == len(collapses) + len(forwards)  # no backward split, as in the reference
    assert len(sim.t1pass.records) == 1  # the collapse of t_a = 178.75 is still four-fold
