"""The sweep file: validation with hints, points, stable ids."""

from __future__ import annotations

import pytest

from t1taichi.config import ConfigError
from t1taichi.sweep import SweepSpec, load_sweep

from .conftest import REPO, write_sweep


def spec(**tables):
    tables.setdefault("sweep", {"scene": "hex"})
    return SweepSpec.from_dict(tables)


def test_grid_product_in_file_order_with_seeds_innermost():
    s = spec(sweep={"scene": "hex", "seeds": [5, 6]},
             grid={"model.f_pull": [0.1, 0.2], "model.beta": [0.0, 0.4, 0.8]})
    pts = s.points()
    assert s.n_points == len(pts) == 12
    assert [(p.params["model.f_pull"], p.params["model.beta"], p.seed) for p in pts[:4]] == [
        (0.1, 0.0, 5), (0.1, 0.0, 6), (0.1, 0.4, 5), (0.1, 0.4, 6)]
    assert [p.index for p in pts] == list(range(12))
    assert pts[0].overrides == {"model.f_pull": 0.1, "model.beta": 0.0, "run.seed": 5}
    assert len({p.id for p in pts}) == 12


def test_seeds_from_n_seeds_or_the_scene():
    assert spec(sweep={"scene": "hex", "n_seeds": 3}).seeds == (0, 1, 2)
    assert spec(sweep={"scene": "hex", "n_seeds": 2, "seed_start": 10}).seeds == (10, 11)
    only = spec(grid={"model.beta": [0.1]})
    assert only.seeds is None
    assert only.points()[0].seed is None and "run.seed" not in only.points()[0].overrides


def test_point_ids_are_stable_and_depend_on_what_is_simulated():
    a = spec(sweep={"scene": "hex", "seeds": [1]}, grid={"model.beta": [0.4]},
             fixed={"protocol.t_active": 10.0})
    b = spec(sweep={"scene": "hex", "seeds": [1], "name": "other"},
             grid={"model.beta": [0.4]}, fixed={"protocol.t_active": 10.0})
    c = spec(sweep={"scene": "hex", "seeds": [1]}, grid={"model.beta": [0.4]},
             fixed={"protocol.t_active": 20.0})
    d = spec(sweep={"scene": "hex", "seeds": [2]}, grid={"model.beta": [0.4]},
             fixed={"protocol.t_active": 10.0})
    e = spec(sweep={"scene": "hex", "seeds": [1]}, grid={"protocol.t_active": [10.0]},
             fixed={"model.beta": 0.4})
    ida = a.points()[0].id
    assert ida == b.points()[0].id == e.points()[0].id  # grid or fixed, same simulation
    assert ida != c.points()[0].id and ida != d.points()[0].id
    assert len(ida) == 12 and int(ida, 16) >= 0


def test_scene_file_relative_to_the_sweep_file_and_its_content_in_the_id(tmp_path):
    scene = tmp_path / "scenes" / "mine.toml"
    scene.parent.mkdir()
    scene.write_text('[mesh]\nsource = "hex"\nn_columns = 7\nn_rows = 7\n')
    sub = tmp_path / "sweeps"
    sub.mkdir()
    f = sub / "s.toml"
    f.write_text('[sweep]\nscene = "../scenes/mine.toml"\nseeds = [1]\n')
    s1 = load_sweep(f)
    assert s1.scene == str(scene.resolve()) and s1.name == "s"
    scene.write_text('[mesh]\nsource = "hex"\nn_columns = 9\nn_rows = 7\n')
    assert load_sweep(f).points()[0].id != s1.points()[0].id


@pytest.mark.parametrize("tables, words", [
    ({"sweep": {"scene": "hex"}, "gird": {}}, ["'gird'", "did you mean 'grid'"]),
    ({"sweep": {"scene": "hex", "seed": [1]}}, ["'seed'", "did you mean 'seeds'"]),
    ({"sweep": {"scene": "hex"}, "grid": {"model.betta": [1.0]}}, ["'betta'", "'beta'"]),
    ({"sweep": {"scene": "hex"}, "grid": {"modle.beta": [1.0]}}, ["'modle'", "'model'"]),
    ({"sweep": {"scene": "hex"}, "grid": {"protocol.t_activ": [1.0]}},
     ["'t_activ'", "'t_active'"]),
    ({"sweep": {"scene": "hex"}, "fixed": {"mesh.n_colums": 7}}, ["'n_colums'", "'n_columns'"]),
    ({"sweep": {"scene": "hex"}, "grid": {"model.type_overrides.bufer.beta": [1.0]}},
     ["'bufer'", "'buffer'"]),
    ({"sweep": {"scene": "hex"}, "grid": {"run.seed": [1, 2]}}, ["run.seed", "seeds"]),
    ({"sweep": {"scene": "hex"}, "grid": {"model.beta": 0.4}}, ["model.beta", "list"]),
    ({"sweep": {"scene": "hex"}, "grid": {"model.beta": [0.4, 0.4]}}, ["twice"]),
    ({"sweep": {"scene": "hex"}, "grid": {"model.beta": [0.4]}, "fixed": {"model.beta": 1}},
     ["both"]),
    ({"sweep": {"scene": "hexx"}}, ["'hexx'", "built-in"]),
    ({"sweep": {}}, ["scene is missing"]),
    ({"sweep": {"scene": "hex", "seeds": [1], "n_seeds": 2}}, ["not both"]),
    ({"sweep": {"scene": "hex", "seeds": [-1]}}, ["seeds"]),
    ({"sweep": {"scene": "hex"}, "output": {"analysis": "not a function"}}, ["analysis"]),
    ({"sweep": {"scene": "hex"}, "output": {"trajectory": True}}, ["'trajectories'"]),
])
def test_invalid_sweeps_name_the_key_with_a_hint(tables, words):
    with pytest.raises(ConfigError) as err:
        SweepSpec.from_dict(tables, where="s.toml")
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_values_are_checked_when_the_point_runs_not_when_read(tmp_path):
    s = load_sweep(write_sweep(tmp_path / "bad.toml", {"model.beta": [0.5, -1.0]}))
    assert s.n_points == 4


def test_the_demo_sweep_reads():
    s = load_sweep(REPO / "demos" / "sweeps" / "tiny.toml")
    assert s.name == "tiny" and s.n_points == 8 and s.scene == "hex"
    assert s.output.analysis is True and s.output.trajectories is False
