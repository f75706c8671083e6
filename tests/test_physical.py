"""Physical units: the [physical] table, rpm/degree axes, zone labels, plot options, `init`.

Hand computations are written out in the tests (docs/theory.md §2: I = π(D⁴ − d⁴)/32, J = ρIl,
k = GI/l, Ω = Ω0 √(J1/k1)); each tolerance is stated where it is used.
"""

import csv
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.text import Annotation

from ujstab.cli import main
from ujstab.config import ConfigError, load_config, parse_config, with_grid
from ujstab.physical import RPM, PhysicalSpec, RayleighDamping, SeedDamping, Shaft
from ujstab.report import GRID_COLUMNS, chart, row_lines, zones
from ujstab.resonance import natural_frequencies
from ujstab.sweep import run_sweep

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
STEEL = {"shear_modulus": 80e9, "density": 7850.0}
TUBE = {"outer_diameter": 0.090, "inner_diameter": 0.084, **STEEL}


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def physical_table(**damping):
    """The truck driveline of configs/truck_driveshaft.toml, as a TOML-layout dict."""
    return {"shaft1": {"length": 1.2, **TUBE}, "shaft2": {"length": 1.0, **TUBE},
            "yoke_inertia": 0.012, **damping}


# --- unit conversion against hand computations -------------------------------------------

def test_solid_shaft_by_hand():
    # D = 50 mm solid steel bar, 1 m: I = π·0.05⁴/32 = π·6.25e-6/32 = 6.1359232e-7 m⁴
    shaft = Shaft(length=1.0, outer_diameter=0.05, **STEEL)
    assert shaft.polar_moment == pytest.approx(6.1359232e-7, rel=1e-7)
    assert shaft.inertia == pytest.approx(7850 * 6.1359232e-7 * 1.0, rel=1e-7)  # 4.81670e-3
    assert shaft.inertia == pytest.approx(4.816700e-3, rel=1e-6)
    assert shaft.stiffness == pytest.approx(80e9 * 6.1359232e-7 / 1.0, rel=1e-7)  # 49087.39
    assert shaft.stiffness == pytest.approx(49087.39, rel=1e-6)


def test_tube_and_derived_model_by_hand():
    # 90 × 84 mm tube: D⁴ − d⁴ = 6.561e-5 − 4.9787136e-5 = 1.5822864e-5 m⁴,
    # I = π·1.5822864e-5/32 = 1.5534060e-6 m⁴
    spec = PhysicalSpec(Shaft(length=1.2, **TUBE), Shaft(length=1.0, **TUBE), 0.012,
                        RayleighDamping(a1=0.5, a2=0.5, b1=4e-6, b2=4e-6))
    d = spec.derived()
    assert d.polar_moment1 == pytest.approx(1.5534060e-6, rel=1e-7)
    j1, k1 = 7850 * 1.5534060e-6 * 1.2, 80e9 * 1.5534060e-6 / 1.2  # 0.01463308, 103560.40
    j2, k2 = 7850 * 1.5534060e-6 * 1.0, 80e9 * 1.5534060e-6 / 1.0
    assert (d.inertia1, d.stiffness1) == pytest.approx((j1, k1), rel=1e-7)
    assert (d.inertia2, d.stiffness2) == pytest.approx((j2, k2), rel=1e-7)
    assert d.inertia1 == pytest.approx(0.01463308, rel=1e-6)
    assert d.stiffness1 == pytest.approx(103560.40, rel=1e-6)
    m = d.model
    assert m.gamma2 == pytest.approx(1.0 / 1.2, rel=1e-12)   # equal tubes: γ2 = l2/l1
    assert m.mu2 == pytest.approx(1.2, rel=1e-12)            # μ2 = l1/l2
    assert m.lam == pytest.approx(0.012 / j1, rel=1e-7)      # 0.820059
    assert m.zeta == pytest.approx(4e-6 * k1 / (2 * math.sqrt(k1 * j1)), rel=1e-7)  # 0.0053206
    assert m.zeta == pytest.approx(0.0053206, rel=1e-4)
    assert m.nu1 == pytest.approx(0.5 * j1 / (4e-6 * k1), rel=1e-7)  # 0.0176625
    assert m.nu2 == pytest.approx(0.5 * j2 / (4e-6 * k2), rel=1e-7)
    assert m.theta2 == 1.0 and m.elements == (1, 1)
    # Ω = 1 is √(k1/J1) = 2660.29 rad/s = 25403.9 rpm; ω = 1 is 423.398 Hz
    assert d.speed_unit == pytest.approx(math.sqrt(k1 / j1), rel=1e-7)
    assert spec.rpm_from_omega(1.0) == pytest.approx(25403.9, rel=1e-5)
    assert spec.hz_from_omega(1.0) == pytest.approx(423.398, rel=1e-5)
    assert spec.omega_from_rpm(25403.9) == pytest.approx(1.0, rel=1e-5)


def test_seed_damping_passes_through():
    spec = PhysicalSpec(Shaft(length=1.0, outer_diameter=0.05, **STEEL),
                        Shaft(length=1.0, outer_diameter=0.05, **STEEL),
                        damping=SeedDamping(zeta=0.01, nu1=0.2, nu2=0.3, theta2=0.5))
    m = spec.model()
    assert (m.gamma2, m.mu2, m.lam) == (1.0, 1.0, 0.0)
    assert (m.zeta, m.nu1, m.nu2, m.theta2) == (0.01, 0.2, 0.3, 0.5)


def test_length_ratio_varies_the_driven_shaft():
    """r = l2/l1 lengthens shaft 2 only: γ2 ∝ r, μ2 ∝ 1/r, Rayleigh ν2 = a2 J2/(b2 k2) ∝ r²"""
    conf = parse_config({"physical": physical_table(a1=0.5, a2=0.5, b1=4e-6, b2=4e-6),
                         "sweep": {"speed_rpm": [5000, 40000, 3], "alpha_deg": 10,
                                   "length_ratio": [0.5, 2.0, 4]}})
    base, longer = conf.model.model(1.0), conf.model.model(2.0)
    assert longer.gamma2 == pytest.approx(2 * base.gamma2, rel=1e-12)
    assert longer.mu2 == pytest.approx(base.mu2 / 2, rel=1e-12)
    assert longer.nu2 == pytest.approx(4 * base.nu2, rel=1e-12)
    assert (longer.lam, longer.zeta, longer.nu1) == (base.lam, base.zeta, base.nu1)
    assert conf.model.effective_length_ratio == pytest.approx(1.0 / 1.2)
    assert conf.sweep.alpha == pytest.approx(math.radians(10))


@settings(max_examples=50, deadline=None)
@given(st.floats(0.1, 5.0), st.floats(0.01, 0.3), st.floats(0.0, 0.95), st.floats(0.1, 5.0))
def test_any_valid_shafts_give_a_valid_model(length, diameter, hollowness, rpm_scale):
    shaft = Shaft(length=length, outer_diameter=diameter, inner_diameter=hollowness * diameter,
                  **STEEL)
    spec = PhysicalSpec(shaft, Shaft(length=2 * length, outer_diameter=diameter, **STEEL))
    model = spec.model()
    assert model.gamma2 > 0 and model.mu2 > 0
    rpm = 1000.0 * rpm_scale
    assert spec.rpm_from_omega(spec.omega_from_rpm(rpm)) == pytest.approx(rpm, rel=1e-12)


# --- a physical config and its dimensionless twin -----------------------------------------

def hand_twin():
    """The dimensionless config equivalent to physical_table(Rayleigh) by docs/theory.md §2."""
    area = math.pi * (0.090 ** 4 - 0.084 ** 4) / 32
    j1, k1 = 7850 * area * 1.2, 80e9 * area / 1.2
    j2, k2 = 7850 * area * 1.0, 80e9 * area / 1.0
    a, b = 0.5, 4e-6
    unit = math.sqrt(k1 / j1) / RPM  # rpm at Ω = 1
    # equal tubes: γ2 = J2/J1 = l2/l1 and μ2 = k2/k1 = l1/l2, i.e. the length ratio 1.0/1.2
    assert math.isclose(j2 / j1, 1.0 / 1.2) and math.isclose(k2 / k1, 1.2)
    model = {"elements": [1, 1], "length_ratio": 1.0 / 1.2, "lambda": 0.012 / j1,
             "zeta": b * k1 / (2 * math.sqrt(k1 * j1)), "nu1": a * j1 / (b * k1),
             "nu2": a * j2 / (b * k2), "theta2": 1.0}
    sweep = {"omega": [12000 / unit, 40000 / unit, 36], "alpha": [0.0, math.radians(30), 6]}
    return {"name": "twin", "model": model, "sweep": sweep}


PHYSICAL_SWEEP = {"name": "phys", "physical": physical_table(a1=0.5, a2=0.5, b1=4e-6, b2=4e-6),
                  "sweep": {"speed_rpm": [12000, 40000, 36], "alpha_deg": [0, 30, 6]}}


def test_physical_and_dimensionless_twin_give_the_same_chart():
    phys, twin = parse_config(PHYSICAL_SWEEP), parse_config(hand_twin())
    a, b = run_sweep(phys, jobs=1), run_sweep(twin, jobs=1)
    # same points up to round-off in the unit conversion
    np.testing.assert_allclose(a.omega, b.omega, rtol=1e-13)
    np.testing.assert_allclose(a.alpha, b.alpha, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(a.rho_max, b.rho_max, rtol=0, atol=1e-12)
    assert not a.stable.all(), "the grid should cross the S11 and C12+1 tongues"
    np.testing.assert_array_equal(a.zone, b.zone)
    np.testing.assert_allclose(a.speed_rpm, np.linspace(12000, 40000, 36), rtol=1e-13)
    np.testing.assert_allclose(a.alpha_deg, np.linspace(0, 30, 6), rtol=1e-13, atol=1e-13)
    assert b.speed_rpm is None and b.alpha_deg is None


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_physical_grid_csv_matches_the_twin_and_adds_physical_columns(tmp_path):
    for name, table in (("phys", PHYSICAL_SWEEP), ("twin", hand_twin())):
        path = tmp_path / f"{name}.toml"
        path.write_text(tomli_w.dumps(table))
        result = run("sweep", path, "--out", tmp_path / "out", "--jobs", 1)
        assert result.exit_code == 0, result.output
    phys, twin = read_csv(tmp_path / "out/phys_grid.csv"), read_csv(tmp_path / "out/twin_grid.csv")
    assert list(phys[0]) == list(GRID_COLUMNS) + ["speed_rpm", "alpha_deg", "twist1", "twist2",
                                                  "torque1", "torque1_Nm", "response"]
    assert list(twin[0]) == list(GRID_COLUMNS) + ["twist1", "twist2", "torque1", "response"]
    assert len(phys) == len(twin) == 36 * 6
    for p, t in zip(phys, twin):
        for key in ("omega", "alpha", "length_ratio", "rho_max"):  # printed with 7–10 digits
            assert float(p[key]) == pytest.approx(float(t[key]), rel=1e-9, abs=1e-12), key
        assert (p["stable"], p["zone"]) == (t["stable"], t["zone"])
        assert float(p["speed_rpm"]) == pytest.approx(float(p["omega"]) * 25403.9, rel=1e-5)
        assert float(p["alpha_deg"]) == pytest.approx(math.degrees(float(p["alpha"])), abs=1e-5)
    zones_csv = read_csv(tmp_path / "out/phys_zones.csv")
    assert zones_csv and {"label", "speed_rpm_peak", "line_speed_rpm", "alpha_deg"} <= set(
        zones_csv[0])
    resolved = tomllib.loads((tmp_path / "out/phys.toml").read_text())
    assert "physical" in resolved and "model" not in resolved
    assert resolved["sweep"]["speed_rpm"] == [12000, 40000, 36]
    with open(tmp_path / "out/phys_resonances.csv") as fh:
        assert next(csv.reader(fh))[-1] == "speed_rpm"


def test_physical_config_round_trips():
    conf = parse_config(PHYSICAL_SWEEP)
    again = parse_config(tomllib.loads(tomli_w.dumps(conf.to_toml())))
    assert again.model == conf.model and again.sweep == conf.sweep and again.plot == conf.plot


def test_with_grid_changes_the_physical_axes_too():
    conf = with_grid(parse_config(PHYSICAL_SWEEP), 10, 4)
    s = conf.sweep
    assert (s.omega.num, s.speed_rpm.num, s.alpha.num, s.alpha_deg.num) == (10, 10, 4, 4)


# --- bad physical input -------------------------------------------------------------------

def toml_with(physical=None, sweep=None, extra=""):
    table = physical_table() if physical is None else physical
    data = {"name": "bad", "physical": table}
    if sweep is not None:
        data["sweep"] = sweep
    return tomli_w.dumps(data) + extra


def changed(shaft, **values):
    table = physical_table()
    table[shaft] = {**table[shaft], **values}
    return table


def without(shaft, key):
    table = physical_table()
    table[shaft] = {k: v for k, v in table[shaft].items() if k != key}
    return table


BAD_PHYSICAL = {
    "zero length": (toml_with(changed("shaft1", length=0.0)), "physical.shaft1.length"),
    "negative length": (toml_with(changed("shaft2", length=-1.0)), "physical.shaft2.length"),
    "inner = outer": (toml_with(changed("shaft1", inner_diameter=0.09)),
                      "physical.shaft1.inner_diameter"),
    "inner > outer": (toml_with(changed("shaft2", inner_diameter=0.1)),
                      "physical.shaft2.inner_diameter"),
    "missing density": (toml_with(without("shaft1", "density")), "physical.shaft1.density"),
    "missing length": (toml_with(without("shaft2", "length")), "physical.shaft2.length"),
    "negative modulus": (toml_with(changed("shaft1", shear_modulus=-8e10)),
                         "physical.shaft1.shear_modulus"),
    "text diameter": (toml_with(changed("shaft1", outer_diameter="90 mm")),
                      "physical.shaft1.outer_diameter"),
    "zero elements": (toml_with(changed("shaft1", elements=0)), "physical.shaft1.elements"),
    "misspelled key": (toml_with(changed("shaft1", outer_diam=0.09)),
                       "physical.shaft1.outer_diam"),
    "missing shaft": (toml_with({k: v for k, v in physical_table().items() if k != "shaft2"}),
                      "physical.shaft2"),
    "both dampings": (toml_with({**physical_table(), "zeta": 0.01, "b1": 1e-6}),
                      "physical.b1"),
    "a1 without b1": (toml_with({**physical_table(), "a1": 0.5}), "physical.b1"),
    "a2 without b2": (toml_with({**physical_table(), "a2": 0.5, "b1": 1e-6}), "physical.b2"),
    "negative yoke": (toml_with({**physical_table(), "yoke_inertia": -0.1}),
                      "physical.yoke_inertia"),
    "model and physical": (toml_with(extra="[model]\nzeta = 0.0\n"), "physical"),
    "rpm and omega": (toml_with(sweep={"speed_rpm": [1000, 2000, 3], "omega": [0.1, 1, 3],
                                       "alpha": [0, 1, 3]}), "sweep.speed_rpm"),
    "rpm stop < start": (toml_with(sweep={"speed_rpm": [2000, 1000, 3], "alpha": [0, 1, 3]}),
                         "sweep.speed_rpm"),
    "angle ≥ 90°": (toml_with(sweep={"speed_rpm": [1000, 2000, 3], "alpha_deg": [0, 90, 3]}),
                    "sweep.alpha_deg.stop"),
    "alpha and alpha_deg": (toml_with(sweep={"speed_rpm": [1000, 2000, 3], "alpha": 0.1,
                                             "alpha_deg": [0, 30, 3]}), "sweep.alpha_deg"),
}


@pytest.mark.parametrize("case", sorted(BAD_PHYSICAL))
def test_bad_physical_input_is_one_line_naming_file_and_key(tmp_path, case):
    text, key = BAD_PHYSICAL[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message and f"'{key}'" in message, message


def test_speed_rpm_needs_a_physical_model(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[sweep]\nspeed_rpm = [1000, 2000, 3]\nalpha = [0, 1, 3]\n")
    with pytest.raises(ConfigError, match=r"'sweep.speed_rpm'.*\[physical\]"):
        load_config(path)


def test_misspelled_physical_key_suggests_the_right_one():
    with pytest.raises(ConfigError, match="did you mean 'outer_diameter'"):
        parse_config({"physical": changed("shaft1", outer_diam=0.09)})


@pytest.mark.parametrize("case", ["missing density", "inner = outer", "zero length"])
def test_bad_physical_input_exits_2_from_the_cli(tmp_path, case):
    text, key = BAD_PHYSICAL[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    for args in (("frequencies", path), ("sweep", path, "--out", tmp_path / "out")):
        result = run(*args)
        assert result.exit_code == 2
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and key in lines[0] and "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


# --- zone labels --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fig2_modest():
    """configs/fig2.toml on a 600 × 25 grid (Ω spacing 0.01, α spacing 0.05 rad)."""
    conf = with_grid(load_config(CONFIGS / "fig2.toml"), 600, 25)
    result = run_sweep(conf, jobs=1)
    return conf, result, row_lines(conf, result)


def test_fig2_tongues_are_labeled_by_their_resonance(fig2_modest):
    """The tongues that start at ω1 and ω2 are subharmonic of modes 1 and 2 (S11, S21), the
    one at (ω1 + ω2)/2 is the sum-type combination of modes 1 and 2 (C12+1)."""
    conf, result, lines = fig2_modest
    w1, w2 = natural_frequencies(conf.model.model())[:2]
    spacing = result.omega[1] - result.omega[0]
    found = zones(result, lines)
    for start, label, kind in ((w1, "S11", "subharmonic"), (w2, "S21", "subharmonic"),
                               ((w1 + w2) / 2, "C12+1", "combination")):
        # the tongue's zones in the lower half of the chart, where the tongues are apart: in
        # each row the zone nearest to the line (zones of another type may adjoin it)
        tongue = []
        for alpha in np.unique([z.alpha for z in found if 0 < z.alpha <= 0.6]):
            near = [z for z in found if z.alpha == alpha
                    and z.omega_start - spacing <= start <= z.omega_end + spacing]
            if near:
                tongue.append(min(near, key=lambda z: max(z.omega_start - start,
                                                          start - z.omega_end, 0.0)))
        assert len(tongue) >= 8, f"{label}: tongue at Ω = {start:.4f} not found"
        assert {(z.label, z.zone) for z in tongue} == {(label, kind)}, tongue


def test_fig2_chart_writes_the_zone_labels(fig2_modest):
    conf, result, lines = fig2_modest
    fig = chart(conf, result, lines)
    written = {t.get_text() for t in fig.axes[0].texts if isinstance(t, Annotation)}
    assert {"S11", "S21", "C12+1"} <= written


def test_zones_csv_has_the_label_column(tmp_path):
    result = run("sweep", CONFIGS / "fig2.toml", "--grid", "120x6", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    rows = read_csv(tmp_path / "fig2_zones.csv")
    assert rows and all(r["label"] for r in rows)
    # the label is the compatible nearest line, whose letter matches the multiplier's phase
    letters = {"harmonic": "H", "subharmonic": "S", "combination": "C"}
    assert all(r["label"][0] == letters[r["zone"]] for r in rows)


def test_zone_without_a_compatible_line_gets_a_question_mark(make_config):
    conf = make_config(name="q", plot={"resonances": ["harmonic"]},
                       sweep={"omega": [0.7, 0.9, 21], "alpha": [0.3, 0.4, 2]})
    result = run_sweep(conf, jobs=1)
    labels = {z.label for z in zones(result, row_lines(conf, result)) if z.zone == "subharmonic"}
    assert labels == {"S?"}


# --- plot options -------------------------------------------------------------------------

def test_averaged_lines_follow_the_time_averaged_frequencies(make_config):
    base = {"name": "a", "sweep": {"omega": [0.5, 3.0, 4], "alpha": [0.0, 0.9, 4]}}
    straight = make_config(**base)
    curved = make_config(**base, plot={"lines": "averaged"})
    result = run_sweep(curved, jobs=1)
    flat, bent = row_lines(straight, result), row_lines(curved, result)
    model = curved.model.model()
    for row, alpha in enumerate(result.alpha):
        s11 = next(l for l in bent[row] if l.label == "S11")
        assert s11.omega == pytest.approx(natural_frequencies(model, alpha)[0], rel=1e-12)
    assert [l.omega for l in bent[0]] == pytest.approx([l.omega for l in flat[0]], rel=1e-12)
    assert bent[-1][0].omega != pytest.approx(flat[-1][0].omega, rel=1e-4)


def test_averaged_lines_interpolate_on_tall_grids(make_config):
    conf = make_config(name="t", plot={"lines": "averaged"},
                       sweep={"omega": [0.5, 3.0, 3], "alpha": [0.0, 1.0, 101]})
    result = run_sweep(conf, jobs=1)
    lines = row_lines(conf, result)
    exact = natural_frequencies(conf.model.model(), float(result.alpha[37]))
    s21 = next(l for l in lines[37] if l.label == "S21")
    assert s21.omega == pytest.approx(exact[1], rel=1e-5)  # interpolated from 41 rows


@pytest.mark.parametrize("plot", [{"lines": "averaged", "shade": "growth"},
                                  {"shade": "growth"}])
def test_plot_options_make_a_chart(tmp_path, plot):
    data = {"name": "opts", "sweep": {"omega": [0.5, 3.0, 24], "alpha": [0.0, 0.9, 6]},
            "plot": plot}
    path = tmp_path / "opts.toml"
    path.write_text(tomli_w.dumps(data))
    result = run("sweep", path, "--out", tmp_path / "out", "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out/opts.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_growth_shading_has_a_colour_bar(make_config):
    conf = make_config(name="g", plot={"shade": "growth"},
                       sweep={"omega": [0.7, 0.9, 11], "alpha": [0.3, 0.5, 3]})
    result = run_sweep(conf, jobs=1)
    fig = chart(conf, result, row_lines(conf, result))
    assert any("Floquet exponent" in a.get_xlabel() for a in fig.axes)


def test_physical_chart_has_secondary_axes():
    conf = with_grid(parse_config(PHYSICAL_SWEEP), 6, 3)
    result = run_sweep(conf, jobs=1)
    ax = chart(conf, result, row_lines(conf, result)).axes[0]
    assert "rpm" in ax.get_xlabel() and "°" in ax.get_ylabel()
    labels = {a.get_xlabel() for a in ax.child_axes} | {a.get_ylabel() for a in ax.child_axes}
    assert {"Ω [-]", "α [rad]"} <= labels


@pytest.mark.parametrize("key, value", [("lines", "curved"), ("shade", "colour")])
def test_bad_plot_choices_name_the_key(key, value):
    with pytest.raises(ConfigError, match=f"'plot.{key}'.*must be one of"):
        parse_config({"plot": {key: value}})


# --- frequencies and point on a physical config ------------------------------------------

def test_frequencies_in_hz_and_rpm():
    path = CONFIGS / "truck_driveshaft.toml"
    out = json.loads(run("frequencies", path, "--json", "--verbose").output)
    spec = load_config(path).model
    unit = spec.derived().speed_unit  # rad/s at ω = 1
    assert out["frequencies_hz"] == pytest.approx(
        [w * unit / (2 * math.pi) for w in out["frequencies"]], rel=1e-12)
    for r in out["resonances"]:
        assert r["speed_rpm"] == pytest.approx(r["omega"] * unit * 60 / (2 * math.pi), rel=1e-12)
    assert out["derived"]["gamma2"] == pytest.approx(1.0 / 1.2)
    assert out["derived"]["shaft1"]["inertia_kg_m2"] == pytest.approx(0.01463308, rel=1e-6)
    text = run("frequencies", path, "--verbose").output
    assert "f [Hz]" in text and "[rpm]" in text and "γ2 = J2/J1" in text and "J1 =" in text
    assert "Ω_121" in text


def test_frequencies_verbose_on_a_dimensionless_config():
    text = run("frequencies", "--verbose").output
    assert "γ2 = J2/J1" in text and "0.785599" in text and "[rpm]" not in text


def test_point_in_rpm_and_degrees_equals_point_in_omega():
    path = CONFIGS / "truck_driveshaft.toml"
    omega = load_config(path).model.omega_from_rpm(15000)
    a = json.loads(run("point", path, "--rpm", 15000, "--alpha-deg", 20, "--json").stdout)
    b = json.loads(run("point", path, "--omega", repr(omega), "--alpha", repr(math.radians(20)),
                       "--json").stdout)
    assert a["rho_max"] == pytest.approx(b["rho_max"], abs=1e-12)
    assert a["speed_rpm"] == pytest.approx(15000) and a["alpha_deg"] == pytest.approx(20)
    assert a["zone"] == "subharmonic"  # 15 000 rpm, 20°: inside the S11 tongue


@pytest.mark.parametrize("args, needle", [
    (("--rpm", 1000, "--alpha", 0.1), "--rpm"),                     # no physical config
    (("--alpha", 0.1), "--omega"),                                  # no speed
    (("--omega", 1.0), "--alpha"),                                  # no angle
    (("--omega", 1.0, "--alpha-deg", 95), "--alpha-deg"),
])
def test_point_speed_and_angle_options(args, needle):
    result = run("point", *args)
    assert result.exit_code == 2 and needle in result.output
    assert len(result.output.strip().splitlines()) == 1


# --- init and the bundled example ----------------------------------------------------------

@pytest.mark.parametrize("flags", [(), ("--physical",)])
def test_init_template_runs_as_it_is(tmp_path, flags):
    path = tmp_path / "my_driveline.toml"
    result = run("init", path, *flags)
    assert result.exit_code == 0, result.output
    conf = load_config(path)
    assert conf.name == "my_driveline"
    assert isinstance(conf.model, PhysicalSpec) == bool(flags)
    # The template's own axes, on a coarser grid: the same code at a tenth of the cost.
    swept = run("sweep", path, "--out", tmp_path / "out", "--grid", "40x20")
    assert swept.exit_code == 0, swept.output
    assert (tmp_path / "out/my_driveline.png").exists()
    assert run("frequencies", path, "--verbose").exit_code == 0


def test_init_refuses_to_overwrite_without_force(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("# mine\n")
    result = run("init", path)
    assert result.exit_code == 2 and "--force" in result.output
    assert path.read_text() == "# mine\n"
    assert run("init", path, "--force", "--physical").exit_code == 0
    assert "[physical]" in path.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]  # no temporary left


def test_init_default_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run("init").exit_code == 0
    assert load_config(tmp_path / "ujstab.toml").name == "ujstab"


def test_truck_example_is_plausible_and_moderate():
    conf = load_config(CONFIGS / "truck_driveshaft.toml")
    spec, sweep = conf.model, conf.sweep
    assert isinstance(spec, PhysicalSpec) and isinstance(spec.damping, RayleighDamping)
    assert sweep.alpha_deg.stop <= 30 and sweep.speed_rpm.stop <= 50000
    assert sweep.omega.num * sweep.alpha.num <= 30000  # runs in about 10 s with 2 jobs
    # the first torsional mode of 2.2 m of steel tube with its yokes: a few hundred Hz
    assert 150 < spec.hz_from_omega(natural_frequencies(spec.model())[0]) < 400
