"""Core machinery: parameters, the model builder, term composition, integrators."""

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from trms_id.errors import ModelError
from trms_id.integrators import IntegratorOptions
from trms_id.models.base import ModelBuilder, Site, Slot, System
from trms_id.models.registry import build_model, get_system, load_system_file
from trms_id.params import Parameter, ParameterSet
from trms_id.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
EMPS_FILE = ROOT / "configs" / "models" / "emps.py"


def test_parameter_rejects_bad_bounds_and_names_it():
    with pytest.raises(ModelError, match=r"k_v: lower \(1\) must be < upper \(0.1\)"):
        Parameter("k_v", 0.5, 1.0, 0.1)
    with pytest.raises(ModelError, match=r"k_v: value 5 outside its bounds"):
        Parameter("k_v", 5.0, 0.0, 1.0)
    with pytest.raises(ModelError, match="value must be a number"):
        Parameter("k_v", float("nan"))


def test_parameter_set_by_name():
    ps = ParameterSet.of([Parameter("a", 1.0, 0, 2), Parameter("b", -3.0)])
    assert ps.names == ("a", "b")
    ps2 = ps.with_values({"b": 4.0})
    assert ps2["b"].value == 4.0 and ps["b"].value == -3.0  # immutable
    with pytest.raises(ModelError, match="unknown parameter"):
        ps.with_values({"c": 1.0})
    with pytest.raises(ModelError, match="outside its bounds"):
        ps.with_values({"a": 3.0})
    assert ps["a"].typical == 1.0 and ps.updated("a", scale=5.0)["a"].typical == 5.0


class _Oscillator(System):
    """x'' = -k x + channel contributions, to exercise sites, slots and extra terms."""

    name = "test.oscillator"
    sites = {"mass": Site("mass", channel="force", signals={"rate": "v", "angle": "x"}, suffix="m")}
    slots = {"friction": Slot("friction", "mass", "viscous", options={"b": 0.5})}
    options = {"stiffness": 4.0}

    def equations(self, b: ModelBuilder, options) -> None:
        x = b.state("x", "m", initial=1.0)
        v = b.state("v", "m/s")
        k = b.parameter("k", options["stiffness"], 0.0, 100.0, unit="N/m")
        b.add("force", -k * x, "spring")
        b.apply("friction")
        b.derivative("x", v)
        b.derivative("v", b.channel("force"))
        b.output("x", x, "m")


def test_terms_switch_and_add_by_configuration():
    sysm = _Oscillator()
    base = build_model(sysm)
    assert base.parameters.names == ("k", "b_m")
    off = build_model(sysm, terms={"friction": "off"})
    assert off.parameters.names == ("k",)
    extra = build_model(sysm, add=[{"kind": "friction.coulomb", "at": "mass", "viscous": False, "fc": 0.2}])
    assert "fc_m" in extra.parameters.names and extra.terms["friction"].startswith("viscous")
    t = np.linspace(0, 5, 501)
    e_off = simulate(off, t)["x"]
    e_base = simulate(base, t)["x"]
    e_extra = simulate(extra, t)["x"]
    # Undamped amplitude stays 1; friction reduces it; extra Coulomb friction reduces it further.
    assert np.max(np.abs(e_off[-100:])) == pytest.approx(1.0, abs=1e-3)
    assert np.max(np.abs(e_extra[-100:])) < np.max(np.abs(e_base[-100:])) < 0.9


def test_bad_term_configuration_names_the_field():
    sysm = _Oscillator()
    with pytest.raises(ModelError, match="model.terms.bogus: .*no term slot 'bogus'"):
        build_model(sysm, terms={"bogus": "viscous"})
    with pytest.raises(ModelError, match="unknown friction term 'sticky'"):
        build_model(sysm, terms={"friction": "sticky"})
    with pytest.raises(ModelError, match="unknown option.*wdth"):
        build_model(sysm, terms={"friction": {"kind": "coulomb", "wdth": 1}})
    with pytest.raises(ModelError, match=r"model.add\[0\].at: .*no site 'cart'"):
        build_model(sysm, add=[{"kind": "friction.coulomb", "at": "cart"}])
    with pytest.raises(ModelError, match="no option 'stiff'"):
        build_model(sysm, options={"stiff": 1})
    with pytest.raises(ModelError, match="unknown model 'trms.nope'"):
        get_system("trms.nope")


def test_builder_rejects_duplicates_and_missing_equations():
    b = ModelBuilder("t")
    b.state("x")
    with pytest.raises(ModelError, match="declared twice"):
        b.parameter("x", 1.0)
    with pytest.raises(ModelError, match="no derivative given for state"):
        b.build()


def test_user_model_file_loads_and_has_benchmark_names():
    m = build_model(load_system_file(EMPS_FILE))
    assert set(m.parameters.names) == {"M", "Fv", "Fc", "offset", "gtau"}
    assert not m.parameters["gtau"].vary
    with pytest.raises(ModelError, match="does not exist"):
        load_system_file(ROOT / "nope.py")


@pytest.mark.parametrize("method", ["cvodes", "idas", "collocation"])
def test_integrators_agree_with_rk4(method):
    m = build_model(load_system_file(EMPS_FILE))
    t = np.arange(0, 2.0, 1e-3)
    u = 0.5 * np.sin(2 * np.pi * 0.7 * t)
    ref = simulate(m, t, u, integrator=IntegratorOptions("rk4", substeps=2))
    other = simulate(m, t, u, integrator=IntegratorOptions(method, substeps=2))
    scale = np.max(np.abs(ref["q"]))
    assert np.max(np.abs(other["q"] - ref["q"])) < 1e-5 * scale


def test_linear_dae_is_reduced_exactly():
    # x' = z, 0 = z - (u - x): the algebraic variable is eliminated symbolically.
    b = ModelBuilder("lin_dae")
    x = b.state("x")
    z = b.algebraic("z")
    u = b.input("u")
    b.derivative("x", z)
    b.residual("z", z - (u - x))
    b.output("x", x)
    m = b.build()
    assert m.is_dae and m.explicit_algebraics() is not None
    t = np.linspace(0, 3, 301)
    for method in ("rk4", "idas", "collocation", "cvodes"):
        s = simulate(m, t, np.ones_like(t), integrator=IntegratorOptions(method, substeps=2))
        np.testing.assert_allclose(s["x"], 1 - np.exp(-t), atol=2e-6, err_msg=method)
        np.testing.assert_allclose(s["z"], np.exp(-t), atol=2e-6, err_msg=method)


def test_nonlinear_dae_uses_newton():
    # 0 = z^3 + z - x has a unique real root; x' = -z.
    b = ModelBuilder("nl_dae")
    x = b.state("x", initial=2.0)
    z = b.algebraic("z", guess=1.0)
    b.derivative("x", -z)
    b.residual("z", z ** 3 + z - x)
    b.output("x", x)
    m = b.build()
    assert m.explicit_algebraics() is None
    t = np.linspace(0, 1, 101)
    a = simulate(m, t, integrator=IntegratorOptions("rk4"))
    c = simulate(m, t, integrator=IntegratorOptions("idas"))
    # IDAS re-initialises z at every sample (calc_ic); its local error control gives ~1e-6 here.
    np.testing.assert_allclose(a["x"], c["x"], atol=1e-5)
    assert np.max(np.abs(a["z"] ** 3 + a["z"] - a["x"])) < 1e-9
    with pytest.raises(ModelError, match="nonlinear in z"):
        simulate(m, t, integrator=IntegratorOptions("cvodes"))


def test_simulate_accepts_a_parameter_set_with_widened_bounds():
    # A fit config may widen a bound; the fitted ParameterSet must simulate without re-checking the defaults.
    m = build_model(load_system_file(EMPS_FILE))
    wide = m.parameters.updated("M", upper=5000.0).with_values({"M": 2000.0})
    s = simulate(m, np.linspace(0, 1, 11), np.ones(11), p=wide)
    assert np.isfinite(s["q"]).all()
    with pytest.raises(ModelError, match="outside its bounds"):
        simulate(m, np.linspace(0, 1, 11), np.ones(11), p={"M": 2000.0})


def test_state_declares_its_physical_bounds_and_refuses_impossible_ones():
    import math

    from trms_id.errors import ModelError
    from trms_id.models.base import ModelBuilder

    b = ModelBuilder("tank")
    h = b.state("h", "m", "level", initial=0.1, lower=0.0)
    b.derivative("h", -h)
    b.output("h", h, "m")
    m = b.build()
    lower, upper = m.state_bounds
    assert lower.tolist() == [0.0] and math.isinf(upper[0])
    assert m.describe()["states"][0]["lower"] == 0.0
    with pytest.raises(ModelError, match="needs lower < upper"):
        ModelBuilder("x").state("h", lower=1.0, upper=0.0)
    with pytest.raises(ModelError, match="outside"):
        ModelBuilder("x").state("h", initial=-1.0, lower=0.0)


def test_constants_keep_their_sign_when_freed_except_a_celsius_temperature():
    """b.constant bounds a constant by its sign (a mass stays positive when a config frees it); a temperature
    in °C has a conventional zero, so an ambient of −5 °C is a valid value (bounded at absolute zero); explicit
    bounds win."""
    b = ModelBuilder("consts")
    x = b.state("x")
    m = b.constant("m", 2.0, unit="kg")
    ta = b.constant("T_amb", 20.0, unit="degC")
    g = b.constant("g", 9.81, unit="m/s^2", lower=9.0, upper=10.0)
    b.derivative("x", (ta - x) / m + 0 * g)
    b.output("x", x)
    P = b.build().parameters
    assert (P["m"].lower, P["m"].upper) == (0.0, math.inf) and not P["m"].vary
    assert (P["T_amb"].lower, P["T_amb"].upper) == (-273.15, math.inf)
    assert P.with_values({"T_amb": -5.0})["T_amb"].value == -5.0
    assert (P["g"].lower, P["g"].upper) == (9.0, 10.0)
