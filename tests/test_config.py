"""The config loader: strict keys, one-line errors naming file and key, derived models."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ujstab.config import ConfigError, load_config, parse_config, with_grid
from ujstab.ranges import RANGES


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


SWEEP = '[sweep]\nomega = [0.1, 6.0, 10]\nalpha = [0.0, 1.2, 5]\n'


def test_defaults_are_the_seed_model():
    conf = parse_config({})
    m = conf.model.model()
    assert (m.elements, m.gamma2, m.mu2, m.lam, m.zeta) == ((1, 1), 1.0, 1.0, 0.0, 0.0)
    assert conf.solver.tolerance == 1e-6 and conf.sweep is None


def test_length_ratio_sets_gamma2_and_mu2():
    m = parse_config({"model": {"length_ratio": 1.5, "inertia_ratio": 2.0,
                                "rigidity_ratio": 0.5}}).model.model()
    assert m.gamma2 == pytest.approx(3.0) and m.mu2 == pytest.approx(0.5 / 1.5)


def test_length_ratio_sweep_builds_a_model_per_row():
    conf = parse_config({"sweep": {"omega": [0.1, 1.0, 3], "alpha": 0.4,
                                   "length_ratio": [0.5, 2.0, 4]}})
    assert conf.sweep.y_name == "length_ratio"
    assert conf.model.model(2.0).gamma2 == 2.0 and conf.model.model(2.0).mu2 == 0.5


@pytest.mark.parametrize("text, key", [
    ("[model]\ngama2 = 1.0\n", "model.gama2"),
    ("[modle]\n", "modle"),
    ("[model]\nelements = [0, 1]\n", "model.elements"),
    ("[model]\nelements = [1]\n", "model.elements"),
    ("[model]\ngamma2 = -1.0\n", "model.gamma2"),
    ("[model]\nlambda = -0.1\n", "model.lambda"),
    ("[model]\nzeta = -0.01\n", "model.zeta"),
    ("[model]\nmu2 = 0\n", "model.mu2"),
    ("[model]\nlength_ratio = 1.0\ngamma2 = 1.0\n", "model.gamma2"),
    ("[solver]\ntolerance = 0\n", "solver.tolerance"),
    ("[solver]\nmethod = 'rk4'\n", "solver.method"),
    ("[plot]\nresonances = ['harmonics']\n", "plot.resonances"),
    ("[plot]\norders = [0]\n", "plot.orders"),
    ("[sweep]\nomega = [0.1, 6.0, 10]\nalpha = [0.0, 1.6, 5]\n", "sweep.alpha.stop"),
    ("[sweep]\nomega = [0.1, 6.0, 1]\nalpha = [0.0, 1.2, 5]\n", "sweep.omega"),
    ("[sweep]\nomega = [6.0, 0.1, 10]\nalpha = [0.0, 1.2, 5]\n", "sweep.omega"),
    ("[sweep]\nomega = [0.0, 6.0, 10]\nalpha = [0.0, 1.2, 5]\n", "sweep.omega.start"),
    ("[sweep]\nomega = [0.1, 6.0, 10]\nalpha = [0.0, 1.2, 5]\nlength_ratio = [0.2, 2, 5]\n",
     "sweep.alpha"),
    ("[sweep]\nomega = [0.1, 6.0, 10]\nalpha = 0.4\n", "sweep.alpha"),
    ("[sweep]\nalpha = [0.0, 1.2, 5]\n", "sweep.omega"),
    ("[sweep]\nomega = [0.1, 6.0, 10]\nlength_ratio = [0.2, 2, 5]\n", "sweep.alpha"),
    ("name = 'a/b'\n", "name"),
])
def test_bad_values_name_file_and_key(tmp_path, text, key):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert "\n" not in message
    assert str(path) in message and f"'{key}'" in message


def test_unknown_key_suggests_the_close_one(tmp_path):
    with pytest.raises(ConfigError, match="did you mean 'gamma2'"):
        load_config(write(tmp_path, "[model]\ngama2 = 1.0\n"))


def test_malformed_toml_is_one_line(tmp_path):
    path = write(tmp_path, "[model\nzeta = \n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(path) in str(err.value) and "not valid TOML" in str(err.value)
    assert "\n" not in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "absent.toml")


def test_resolved_config_round_trips(tmp_path):
    import tomli_w

    conf = load_config(write(tmp_path, 'name = "x"\n[model]\nzeta = 0.01\n' + SWEEP))
    again = parse_config(__import__("tomllib").loads(tomli_w.dumps(conf.to_toml())))
    assert again.model == conf.model and again.sweep == conf.sweep
    assert again.solver == conf.solver and again.plot == conf.plot


def test_with_grid_changes_only_counts():
    conf = with_grid(parse_config({"sweep": {"omega": [0.1, 6.0, 400],
                                             "alpha": [0.0, 1.2, 200]}}), 20, 10)
    assert (conf.sweep.omega.num, conf.sweep.alpha.num) == (20, 10)
    assert conf.sweep.omega.stop == 6.0


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.sampled_from(["zeta", "nu1", "nu2", "lambda", "theta2", "gamma2",
                                        "mu2"]),
                       st.floats(allow_nan=True, allow_infinity=True), max_size=4))
def test_model_values_are_accepted_exactly_when_in_range(values):
    def valid(key, v):  # the one table of accepted ranges (ujstab/ranges.py)
        return math.isfinite(v) and RANGES[key].contains(v)

    if all(valid(k, v) for k, v in values.items()):
        model = parse_config({"model": values}).model.model()
        assert model.zeta == values.get("zeta", 0.0)
    else:
        with pytest.raises(ConfigError):
            parse_config({"model": values})


@settings(max_examples=40, deadline=None)
@given(st.text(min_size=1, max_size=12).filter(lambda k: k not in {
    "name", "title", "model", "physical", "sweep", "solver", "plot"}))
def test_any_unknown_top_level_key_is_rejected(key):
    with pytest.raises(ConfigError, match="unknown key"):
        parse_config({key: 1})
