"""Configuration: validation messages, TOML loading, dict round trip."""

import math

import pytest

from t1taichi.config import (
    ConfigError,
    JunctionParams,
    ModelParams,
    Protocol,
    RunOptions,
    load_toml,
)


@pytest.mark.parametrize("cls, field, value, words", [
    (ModelParams, "tau_m", -1.0, ["tau_m", "-1.0", "> 0"]),
    (ModelParams, "tau_v", float("nan"), ["tau_v", "nan", "finite"]),
    (ModelParams, "beta", "big", ["beta", "'big'", "wrong type"]),
    (ModelParams, "convention", "papr", ["convention", "did you mean 'paper'"]),
    (JunctionParams, "B", -0.1, ["B", "-0.1", ">= 0"]),
    (Protocol, "dt", 0.0, ["dt", "> 0"]),
    (RunOptions, "seed", 1.5, ["seed", "not an integer"]),
    (RunOptions, "arch", "tpu", ["arch", "'cpu'"]),
    (RunOptions, "validate_topology", "yes", ["validate_topology", "true or false"]),
])
def test_bad_value_names_field_value_and_range(cls, field, value, words):
    with pytest.raises(ConfigError) as err:
        cls(**{field: value})
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_defaults_match_spec_table():
    p = ModelParams()
    assert (p.kappa, p.gamma, p.k, p.P0, p.M, p.alpha, p.m0, p.T_star) == (
        1.0, 0.5, 0.5, 6.0, 6.0, 0.1, 0.5, 0.3)
    assert p.A0 == pytest.approx(3 * math.sqrt(3) / 2, rel=1e-15)
    assert p.k0 == pytest.approx(2 / 0.3, rel=1e-15)  # unset k0 means 2/T*
    assert ModelParams(k0=5.0).k0 == 5.0
    assert JunctionParams().k0 == pytest.approx(2 / 0.3)


def test_per_type_resolution_and_overrides():
    p = ModelParams(beta=0.8)
    assert p.per_type("active")["beta"] == 0.8
    assert p.per_type("buffer")["beta"] == pytest.approx(0.4)
    assert p.per_type("passive")["beta"] == 0.0
    q = ModelParams(beta=0.8, type_overrides={"passive": {"kappa": 2}})
    assert q.per_type("passive")["kappa"] == 2.0
    with pytest.raises(ConfigError, match="did you mean 'buffer'"):
        ModelParams(type_overrides={"bufer": {"beta": 1}})
    with pytest.raises(ConfigError, match="type_overrides.active.beta"):
        ModelParams(type_overrides={"active": {"beta": -1}})


def test_protocol_durations():
    p = ModelParams(tau_m=300.0)
    assert Protocol().t_active_for(p) == 3000.0
    assert Protocol().t_active_for(ModelParams()) == 1600.0
    pr = Protocol(dt_pull=0.1)
    assert pr.n_pull_steps() == 10_000 and pr.n_active_steps(ModelParams()) == 160_000


def test_dict_round_trip():
    for obj in (ModelParams(beta=0.3, type_overrides={"buffer": {"beta": 0.1}}),
                Protocol(t_active=12.0), RunOptions(seed=7, engine="parallel"),
                JunctionParams(B=0.1)):
        assert type(obj).from_dict(obj.to_dict()) == obj


def test_unknown_key_has_hint():
    with pytest.raises(ConfigError, match="unknown key 'tau_mm' in \\[model\\]; did you mean "
                                          "'tau_m'"):
        ModelParams.from_dict({"tau_mm": 3}, where="[model]")
    with pytest.raises(ConfigError, match="did you mean 'beta'"):
        ModelParams().replace(betta=1.0)


def test_toml_loading(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[model]\nbeta = 0.5\nf_pull = 0.2\n")
    table = load_toml(f)
    assert ModelParams.from_dict(table["model"]).f_pull == 0.2
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\n")
    with pytest.raises(ConfigError, match="bad.toml: invalid TOML"):
        load_toml(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_toml(tmp_path / "missing.toml")
