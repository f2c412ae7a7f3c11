"""Roles of any model and role-based embedding of effects (issue 13 item 4, discovery.md §5).

* ``roles(model)`` finds velocities (dq/dt = c·v), positions, first-order storages, input channels and
  measured outputs from the equations, on ODEs and DAEs, and declared roles take precedence;
* ``model.effects`` adds a term at a role of a model that declares no sites: each term leaves the model
  unchanged at its default, enters the equation (or the input, the output) it is placed at, and the
  spec round-trips through the config;
* the CLI shows a user model file and the parameters a term choice brings.
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from trms_id.cli import main
from trms_id.config import load_config
from trms_id.data import write_dataset
from trms_id.data.synthetic import make_synthetic
from trms_id.errors import ConfigError, ModelError
from trms_id.estimation import EstimationOptions, Experiment, estimate
from trms_id.integrators import IntegratorOptions
from trms_id.models.base import ModelBuilder, System
from trms_id.models.registry import ModelSpec, build_model, load_system_file
from trms_id.models.roles import roles
from trms_id.pipeline import model_from_config
from trms_id.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
EMPS_FILE = ROOT / "configs" / "models" / "emps.py"
RK4_2 = IntegratorOptions("rk4", substeps=2)

PLAIN_EMPS = '''
"""EMPS without friction terms or sites: M·q̈ = gtau·u − Fv·q̇ − offset (issue 13)."""
from trms_id.models.base import System


class Plain(System):
    name = "user.emps_plain"
    description = "M·q'' = gtau·u - Fv·q' - offset"

    def equations(self, b, options):
        q = b.state("q", "m", "position")
        v = b.state("v", "m/s", "velocity")
        u = b.input("u", "V", "voltage")
        M = b.parameter("M", 95.0, 1.0, 1000.0, unit="kg")
        gtau = b.constant("gtau", 35.15, unit="N/V")
        Fv = b.parameter("Fv", 200.0, 0.0, 1e4, unit="N·s/m")
        off = b.parameter("offset", 0.0, -100.0, 100.0, unit="N")
        b.derivative("q", v)
        b.derivative("v", (gtau * u - Fv * v - off) / M)
        b.output("q", q, "m", "position")


SYSTEM = Plain()
'''


@pytest.fixture(scope="module")
def plain_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("models") / "emps_plain.py"
    path.write_text(PLAIN_EMPS)
    return path


@pytest.fixture(scope="module")
def plain(plain_file):
    return load_system_file(plain_file)


def _f(model):
    xdot, y = (model.reduced_ode() if model.is_dae else (model.ode, model.y))
    return ca.Function("f", [model.x, model.u, model.p], [xdot, y])


# --- roles -----------------------------------------------------------------------------------------

def test_roles_of_a_plain_user_model_come_from_its_equations(plain):
    r = roles(build_model(plain))
    assert [(s.state, s.kind, s.partner, s.source) for s in r.states] == [
        ("q", "position", "v", "derived"), ("v", "velocity", "q", "derived")]
    assert [(f.state, f.kind, f.output, f.measured_state, f.unit) for f in r.force_equations] == [
        ("v", "velocity", "q", "q", "m/s²")]
    assert r.input("u").equations == ("v",) and r.output("q").state == "q" and r.output("q").direct


def test_roles_on_daes_time_scaled_and_mass_matrix_models():
    newton = build_model("trms.newton")  # quasi-static motor currents: a DAE linear in z
    assert newton.is_dae
    r = roles(newton)
    assert {v.state: v.partner for v in r.velocities} == {"omega_v": "alpha_v", "omega_h": "alpha_h"}
    assert {s.state for s in r.storages} == {"omega_m", "omega_t"}
    assert [f.state for f in r.force_equations] == ["omega_v", "omega_h"]  # never the motor speeds
    lag = roles(build_model("trms.lagrange"))  # accelerations behind a mass matrix
    assert [f.state for f in lag.force_equations] == ["omega_v", "omega_h"]
    gyro = roles(build_model("gyro.linear", options={"time_scale": 1e-5}))  # dθ/dt = T·θ̇
    assert {v.state: v.partner for v in gyro.velocities} == {f"dtheta_{a}": f"theta_{a}" for a in "xyz"}


def test_kinematic_chains_put_forces_at_the_end_and_oscillators_are_not_cycles():
    tf = build_model("trms.tf")  # phase-variable form: x1' = x2, x2' = x3, a3·x3' = u − ...
    r = roles(tf)
    assert [(s.state, s.kind, s.acts_in) for s in r.states if s.state.startswith("xv")] == [
        ("xv_1", "position", "xv_3"), ("xv_2", "position", "xv_3"), ("xv_3", "velocity", "xv_3")]
    assert [(f.state, f.measured_state) for f in r.force_equations] == [("xv_3", "xv_1"), ("xh_2", "xh_1")]
    aug = build_model("trms.tf", effects=[{"kind": "stiffness.cubic", "role": "position", "state": "xv_1"}])
    k3 = aug.p[aug.parameters.index("k3_xv_1")]
    assert [aug.state_names[i] for i in range(aug.nx) if ca.depends_on(aug.ode[i], k3)] == ["xv_3"]
    free = roles(build_model("rig.msd", terms={"friction": "off"}, options={}))  # v' = (u − k·x)/m
    assert free.state("v").kind == "velocity" and free.state("x").kind == "position"


class _Implicit(System):
    """dx/dt = v, dv/dt = z − x with z³ + z = u: a DAE nonlinear in z (no explicit elimination)."""

    name = "test.implicit"

    def equations(self, b: ModelBuilder, options) -> None:
        x, v = b.state("x", "m"), b.state("v", "m/s")
        z = b.algebraic("z", "m/s²")
        u = b.input("u", "m/s²")
        k = b.parameter("k", 2.0, 0.0, 10.0)
        b.residual("z", z ** 3 + z - u)
        b.derivative("x", v)
        b.derivative("v", z - k * x)
        b.output("x", x, "m")
        b.output("mix", x + v, "-")
        b.output("gain", 3.0 * v, "m/s")


def test_roles_of_a_dae_nonlinear_in_z_and_of_mixed_or_scaled_outputs():
    m = build_model(_Implicit())
    assert m.explicit_algebraics() is None
    r = roles(m)
    assert r.state("v").kind == "velocity" and r.state("v").partner == "x"
    assert r.input("u").equations == ()  # u enters through z only: not visible without eliminating z
    assert r.output("mix").state is None  # depends on two states
    assert r.output("gain").state == "v" and not r.output("gain").direct  # a gain of v still measures v
    assert [f.state for f in r.force_equations] == ["v"]


def test_declared_roles_take_precedence_and_are_checked(tmp_path):
    src = textwrap.dedent('''
        from trms_id.models.base import System

        class Motor(System):
            name = "user.motor"
            def equations(self, b, options):
                w = b.state("w", "rad/s")
                u = b.input("u", "V")
                b.derivative("w", b.parameter("a", 1.0, 0, 10) * u - b.parameter("c", 1.0, 0, 10) * w)
                b.output("w", w, "rad/s")

        SYSTEM = Motor()
        ROLES = {"velocities": {"w": None}}
        ''')
    path = tmp_path / "motor.py"
    path.write_text(src)
    r = roles(build_model(load_system_file(path)))
    assert r.state("w").kind == "velocity" and r.state("w").source == "declared"  # derived: a storage
    path.write_text(src.replace('ROLES = {"velocities": {"w": None}}', 'ROLES = {"velocity": {"w": None}}'))
    with pytest.raises(ModelError, match="roles.velocity: unknown key"):
        build_model(load_system_file(path))
    path.write_text(src.replace('ROLES = {"velocities": {"w": None}}', 'ROLES = {"storages": ["speed"]}'))
    with pytest.raises(ModelError, match=r"roles.storages: 'speed' is not a state"):
        roles(build_model(load_system_file(path)))


# --- role-based embedding --------------------------------------------------------------------------

EFFECTS = [
    ({"kind": "friction.coulomb", "role": "velocity", "state": "v", "viscous": False, "fc": 0.0}, "fc_v", 0.2, "v"),
    ({"kind": "friction.breakaway", "role": "velocity", "state": "v", "speed": 0.05}, "fs_v", 0.1, "v"),
    ({"kind": "stiffness.cubic", "role": "position", "state": "q"}, "k3_q", 5.0, "v"),
    ({"kind": "forcing.bias", "role": "velocity", "state": "v"}, "bias_v", 0.1, "v"),
    ({"kind": "forcing.drag", "role": "velocity", "state": "v"}, "c_drag_v", 0.3, "v"),
    ({"kind": "forcing.input", "role": "equation", "state": "q", "input": "u"}, "k_u_q", 0.3, "q"),
    ({"kind": "input.delay", "role": "input", "input": "u", "delay": 0.05}, "tau_d_u", 0.05, "v"),
    ({"kind": "input.lag", "role": "input", "input": "u", "time_constant": 0.05}, "T_lag_u", 0.05, "v"),
    ({"kind": "input.deadzone", "role": "input", "input": "u"}, "dz_u", 0.3, "v"),
    ({"kind": "input.saturation", "role": "input", "input": "u", "level": 0.3}, "kappa_sat_u", 1.0, "v"),
    ({"kind": "input.offset", "role": "input", "input": "u"}, "offset_u", 0.1, "v"),
    ({"kind": "output.offset", "role": "output", "output": "q"}, "offset_q", 0.1, "y"),
    ({"kind": "output.scale", "role": "output", "output": "q"}, "gain_error_q", 0.1, "y"),
]


@pytest.mark.parametrize("entry, param, value, where", EFFECTS, ids=[e[0]["kind"] for e in EFFECTS])
def test_each_role_effect_is_neutral_at_its_default_and_acts_where_it_is_placed(plain, entry, param, value, where):
    base = build_model(plain)
    aug = build_model(plain, effects=[entry])
    assert aug.state_names[: base.nx] == base.state_names and aug.parameters.names[: base.np] == base.parameters.names
    assert param in aug.parameters
    rng = np.random.default_rng(3)
    fb, fa = _f(base), _f(aug)
    p0 = aug.parameters.values
    p1 = aug.parameters.with_values({param: value}).values
    moved = set()
    for _ in range(5):
        x = rng.normal(size=aug.nx) * 0.5
        u = rng.normal(size=1)
        if aug.nx > base.nx:  # filter states at their steady state for this input
            for name in aug.state_names[base.nx:]:
                x[aug.state_names.index(name)] = u[0] if name.endswith(("pade1_u", "lag_u")) else 0.0
        xd0, y0 = (np.asarray(a).ravel() for a in fa(x, u, p0))
        xdb, yb = (np.asarray(a).ravel() for a in fb(x[: base.nx], u, base.parameters.values))
        assert np.allclose(xd0[: base.nx], xdb, atol=1e-12) and np.allclose(y0, yb, atol=1e-12)  # neutral
        # move the filter states off steady state so that input transforms show in dv/dt
        x2 = x.copy()
        x2[base.nx:] += 0.3
        xd1, y1 = (np.asarray(a).ravel() for a in fa(x2, u, p1))
        xd0b, y0b = (np.asarray(a).ravel() for a in fa(x2, u, p0))
        moved |= {aug.state_names[i] for i in range(base.nx) if abs(xd1[i] - xd0b[i]) > 1e-9}
        if np.any(np.abs(y1 - y0b) > 1e-9):
            moved.add("y")
    assert moved == {where}, moved


def test_role_parameters_have_derived_units_names_and_say_per_unit_inertia(plain):
    m = build_model(plain, effects=[e for e, *_ in EFFECTS])
    P = m.parameters
    assert P["fc_v"].unit == "m/s²" and "per unit inertia" in P["fc_v"].description
    assert P["k3_q"].unit == "(m/s²)/m³" and P["c_drag_v"].unit == "(m/s²)/(m/s)²"
    assert P["tau_d_u"].unit == "s" and P["dz_u"].unit == "V" and P["offset_q"].unit == "m"
    assert P["k_u_q"].unit == "(m/s)/V"
    assert all("added effect model.effects[" in P[n].source for n in ("fc_v", "tau_d_u", "offset_q"))
    assert not any(p.source.startswith("Rahideh") for p in P if p.name not in build_model(plain).parameters)
    # two effects of the same family at one role get distinct names
    twice = build_model(plain, effects=[EFFECTS[6][0], EFFECTS[6][0]])
    assert {"tau_d_u", "tau_d_u_eff1", "pade1_u", "pade1_u_eff1"} <= set(twice.parameters.names) | set(twice.state_names)


def test_role_coulomb_is_the_site_coulomb_per_unit_mass():
    """The same friction, once at the EMPS site (N) and once at the role (m/s² = F_c/M), simulates identically."""
    system = load_system_file(EMPS_FILE)
    nominal = {"friction": {"kind": "viscous", "b": 200.0, "upper": 1e4}}
    t = np.arange(0, 3, 0.005)
    u = {"u": 0.8 * np.sin(2 * np.pi * 0.7 * t)}
    site = build_model(system, terms=nominal, add=[{"kind": "friction.coulomb", "at": "carriage", "viscous": False,
                                                     "fc": 20.0, "upper": 1e3}])
    role = build_model(system, terms=nominal, effects=[{"kind": "friction.coulomb", "role": "velocity", "state": "v",
                                                        "viscous": False}])
    a = simulate(site, t, u, integrator=RK4_2)
    b = simulate(role, t, u, p={"fc_v": 20.0 / 95.0}, integrator=RK4_2)
    assert np.max(np.abs(a.y - b.y)) < 1e-10 * np.max(np.abs(a.y))
    assert np.max(np.abs(a.y - simulate(role, t, u, integrator=RK4_2).y)) > 1e-3  # the friction matters


def test_input_delay_approximates_a_shifted_input(plain):
    base = build_model(plain)
    t = np.arange(0, 4, 0.001)
    u = np.where((t > 0.5) & (t < 2.0), 1.0, 0.0) + 0.5 * np.sin(2 * np.pi * 0.8 * t)
    for d in (0.05, 0.025):  # the full Padé delay and the interpolated half
        aug = build_model(plain, effects=[{"kind": "input.delay", "role": "input", "input": "u", "delay": 0.05}])
        y = simulate(aug, t, {"u": u}, p={"tau_d_u": d}, integrator=RK4_2).y[:, 0]
        shifted = np.interp(t - d, t, u, left=0.0)
        ref = simulate(base, t, {"u": shifted}, integrator=RK4_2).y[:, 0]
        undelayed = simulate(base, t, {"u": u}, integrator=RK4_2).y[:, 0]
        assert np.max(np.abs(y - ref)) < 0.05 * np.max(np.abs(undelayed - ref)), d


def test_exact_lag_equals_the_interpolated_lag_at_its_grid_time_constant(plain):
    t = np.arange(0, 2, 0.002)
    u = {"u": np.where(t > 0.2, 1.0, -0.5)}
    mix = build_model(plain, effects=[{"kind": "input.lag", "role": "input", "input": "u", "time_constant": 0.1}])
    exact = build_model(plain, effects=[{"kind": "input.lag", "role": "input", "input": "u", "time_constant": 0.1,
                                         "exact": True}])
    a = simulate(mix, t, u, p={"T_lag_u": 0.1}, x0={"lag_u": -0.5}).y
    b = simulate(exact, t, u, x0={"lag_u": -0.5}).y
    assert exact.parameters["T_lag_u"].value == 0.1
    assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(a))


def test_extended_delay_and_lag_interpolate_up_to_the_grid_point_and_are_exact_beyond(plain):
    """``extend`` (the refit's delay and lag): below the grid point the scored interpolation, above it the Padé
    delay (the lag) itself, continuous at the grid point; exact and extend together are refused."""
    t = np.arange(0, 2, 0.002)
    u = {"u": np.where(t > 0.2, 1.0, -0.5) + 0.3 * np.sin(2 * np.pi * 1.3 * t)}
    for kind, opt, par in (("input.delay", "delay", "tau_d_u"), ("input.lag", "time_constant", "T_lag_u")):
        entry = {"kind": kind, "role": "input", "input": "u", opt: 0.05}
        ext = build_model(plain, effects=[{**entry, "extend": True}])
        assert (ext.parameters[par].lower, ext.parameters[par].upper) == (0.0, 5.0)
        mix = build_model(plain, effects=[entry])
        for v in (0.02, 0.05):  # at and below the grid point: the interpolated form
            a = simulate(ext, t, u, p={par: v}, integrator=RK4_2).y
            b = simulate(mix, t, u, p={par: v}, integrator=RK4_2).y
            assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b)), (kind, v)
        exact = build_model(plain, effects=[{**entry, "exact": True}])
        a = simulate(ext, t, u, p={par: 0.15}, integrator=RK4_2).y  # beyond it: the exact form at 0.15
        b = simulate(exact, t, u, p={par: 0.15}, integrator=RK4_2).y
        assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b)), kind
        assert np.max(np.abs(a - simulate(ext, t, u, p={par: 0.05}, integrator=RK4_2).y)) > 1e-3  # it moved
        with pytest.raises(ModelError, match="give exact or extend, not both"):
            build_model(plain, effects=[{**entry, "exact": True, "extend": True}])


def _dv(model, u, p, v=0.0):
    f = _f(model)
    x = np.zeros(model.nx)
    x[model.state_names.index("v")] = v
    return float(np.asarray(f(x, [u], model.parameters.with_values(p).values)[0]).ravel()[1])


def test_deadzone_saturation_overflow_and_output_shapes(plain):
    gain = 35.15 / 95.0
    dz = build_model(plain, effects=[{"kind": "input.deadzone", "role": "input", "input": "u", "width": 0.001}])
    assert abs(_dv(dz, 0.3, {"dz_u": 0.5})) < 1e-6 and _dv(dz, 1.0, {"dz_u": 0.5}) == pytest.approx(0.5 * gain)
    sat = build_model(plain, effects=[{"kind": "input.saturation", "role": "input", "input": "u", "level": 0.5,
                                       "width": 0.001}])
    assert _dv(sat, 2.0, {"kappa_sat_u": 1.0}) == pytest.approx(0.5 * gain, rel=1e-4)
    assert _dv(sat, 0.3, {"kappa_sat_u": 1.0}) == pytest.approx(0.3 * gain, rel=1e-6)
    tanks = build_model("rig.tanks", effects=[{"kind": "storage.overflow", "role": "storage", "state": "h1",
                                               "level": 0.3, "width": 0.001}])
    assert tanks.parameters["k_over_h1"].unit == "1/s"
    f = _f(tanks)

    def dh1(h, k):
        return float(np.asarray(f([h, 0.1], [0.0], tanks.parameters.with_values({"k_over_h1": k}).values)[0]).ravel()[0])

    assert dh1(0.2, 2.0) == pytest.approx(dh1(0.2, 0.0), abs=1e-12)  # below the level: no overflow
    assert dh1(0.4, 2.0) - dh1(0.4, 0.0) == pytest.approx(-2.0 * 0.1, rel=1e-6)  # k·(h − H) above it
    drift = build_model(plain, effects=[{"kind": "output.drift", "role": "output", "output": "q"}])
    t = np.arange(0, 2, 0.01)
    y = simulate(drift, t, {"u": np.zeros(t.size)}, p={"drift_rate_q": 0.01}).y[:, 0]
    assert y[-1] == pytest.approx(0.01 * t[-1], rel=1e-9)


def test_fitted_levels_of_overflow_and_saturation(plain):
    """``fit_level`` turns the gridded level into a parameter started at ``level`` (discover's refit): the same
    right-hand side at the start, the level moves with the parameter, and impossible bounds are named."""
    entry = {"kind": "storage.overflow", "role": "storage", "state": "h1", "level": 0.3, "width": 0.001}
    fixed = build_model("rig.tanks", effects=[entry])
    fitted = build_model("rig.tanks", effects=[{**entry, "fit_level": True, "level_lower": 0.0, "level_upper": 0.6}])
    H = fitted.parameters["H_over_h1"]
    assert (H.value, H.lower, H.upper, H.vary) == (0.3, 0.0, 0.6, True) and H.unit == "m"

    def dh1(model, h, p):
        f = _f(model)
        return float(np.asarray(f([h, 0.1], [0.0], model.parameters.with_values(p).values)[0]).ravel()[0])

    assert dh1(fitted, 0.4, {"k_over_h1": 2.0}) == pytest.approx(dh1(fixed, 0.4, {"k_over_h1": 2.0}), rel=1e-12)
    # H moved to 0.35: 0.4 is 0.05 above it
    assert dh1(fitted, 0.4, {"k_over_h1": 2.0, "H_over_h1": 0.35}) - dh1(fitted, 0.4, {"k_over_h1": 0.0}) == \
        pytest.approx(-2.0 * 0.05, rel=1e-6)
    with pytest.raises(ModelError, match="level 0.3 is outside level_lower"):
        build_model("rig.tanks", effects=[{**entry, "fit_level": True, "level_lower": 0.5}])
    with pytest.raises(ModelError, match="fit_level must be true or false"):
        build_model("rig.tanks", effects=[{**entry, "fit_level": "yes"}])
    # the refit's saturation (``exact``, what Effect.refine asks for): a hard clip at a fitted level started there
    sat = build_model(plain, effects=[{"kind": "input.saturation", "role": "input", "input": "u", "level": 0.5,
                                       "width": 0.001, "exact": True}])
    gain = 35.15 / 95.0
    assert sat.parameters["u_sat_u"].value == 0.5
    assert _dv(sat, 2.0, {"u_sat_u": 0.8}) == pytest.approx(0.8 * gain, rel=1e-4)
    # at the library's scoring width (1 % of the peak input: here 10 % of the level) the refitted clip is still the
    # clip: an input at the level passes whole (it came out ε·ln 2 = 7 % short, and a fit moved L off the truth)
    wide = build_model(plain, effects=[{"kind": "input.saturation", "role": "input", "input": "u", "level": 0.5,
                                        "width": 0.05, "exact": True}])
    for u, seen in ((0.45, 0.45), (0.5, 0.5), (2.0, 0.5), (-2.0, -0.5)):
        assert _dv(wide, u, {}) == pytest.approx(seen * gain, rel=1e-3), u


def test_the_refit_frees_the_level_the_score_gridded():
    """Library overflow, saturation, delay and lag declare the refinement; the refit entry carries it, the scored
    one not."""
    from trms_id.effects import generic as g

    for eff, key in ((g.overflow("h1"), "fit_level"), (g.input_saturation("u"), "exact")):
        assert eff.refine.get(key) is True
        assert key not in eff.spec({"level": 0.3}) and eff.spec({"level": 0.3}, refine=True)[key]
        assert eff.spec({"level": 0.3}, refine=True)["level"] == 0.3
    # a delay and a lag are refitted as themselves (the Padé delay τ_d, the lag T) above one sample, not as a
    # blend of u and u at the scored grid point
    from trms_id.effects import signal_scales
    sc = signal_scales(build_model("rig.tanks"), np.arange(0.0, 10.0, 0.05))
    for eff, opt in ((g.input_delay("u", sc), "delay"), (g.input_lag("u", sc), "time_constant")):
        assert "extend" not in eff.spec({opt: 1.5}) and eff.spec({opt: 1.5})[opt] == 1.5
        refit = eff.spec({opt: 1.5}, refine=True)
        assert refit["extend"] is True and refit[opt] == pytest.approx(0.05)  # interpolated below one sample only


def test_input_transforms_compose_in_list_order(plain):
    first_dz = build_model(plain, effects=[
        {"kind": "input.deadzone", "role": "input", "input": "u", "width": 0.001},
        {"kind": "input.offset", "role": "input", "input": "u"}])
    first_off = build_model(plain, effects=[
        {"kind": "input.offset", "role": "input", "input": "u"},
        {"kind": "input.deadzone", "role": "input", "input": "u", "width": 0.001}])
    p = {"dz_u": 0.5, "offset_u": 0.4}
    gain = 35.15 / 95.0
    assert _dv(first_dz, 0.3, p) == pytest.approx(0.4 * gain, abs=1e-6)  # dz(0.3) = 0, then + 0.4
    assert _dv(first_off, 0.3, p) == pytest.approx(0.2 * gain, abs=1e-6)  # dz(0.3 + 0.4) = 0.2


def test_role_coulomb_is_recovered_from_synthetic_data(plain):
    """Declared truth F_c/M in data simulated with the role-based effect, fitted from zero (noise-free)."""
    spec = ModelSpec(plain, effects=({"kind": "friction.coulomb", "role": "velocity", "state": "v",
                                      "viscous": False, "width": 0.001},))
    model = spec.build()
    truth = {"M": 95.0, "Fv": 203.5, "fc_v": 20.4 / 95.0, "offset": -3.0}
    exps = []
    for k, (amp, freq) in enumerate([(1.0, 0.5), (0.7, 1.1)]):
        ds = make_synthetic(model, inputs={"u": {"type": "sine", "amplitude": amp, "frequency": freq}},
                            true_params=truth, duration=4.0, dt=0.01, integrator=RK4_2, name=f"e{k}")
        exps.append(Experiment(ds.name, ds.t, ds.columns(["u"]), ds.columns(["q"]), ("q",), ds.meta["x0"], "none"))
    P = model.parameters.with_values({"M": 80.0, "Fv": 150.0, "fc_v": 0.0, "offset": 0.0})
    res = estimate(model, exps, P, EstimationOptions(integrator=RK4_2, shooting_interval=10,
                                                     noise_sigma={"q": 1e-4}))
    assert res.success, res.message
    est = {e.name: e.value for e in res.estimates}
    for name, value in truth.items():
        assert est[name] == pytest.approx(value, rel=1e-5), name


# --- configuration round trip and errors ----------------------------------------------------------------

def _fit_config(tmp_path: Path, plain_file: Path, effects, **extra) -> Path:
    model = build_model(load_system_file(plain_file), effects=effects)
    ds = make_synthetic(model, inputs={"u": {"type": "sine", "amplitude": 1.0, "frequency": 0.5}}, duration=2.0,
                        dt=0.01, true_params={"fc_v": 0.2}, noise={"q": {"sigma": 1e-4}}, seed=1, name="d0")
    path = write_dataset(ds, tmp_path)
    cfg = {"name": "plain", "model": {"file": str(plain_file), "effects": effects, **extra},
           "data": {"train": [str(path)]}, "estimation": {"shooting_interval": 10, "noise_sigma": {"q": 1e-4}},
           "report": {"folder": str(tmp_path / "run"), "plots": False}}
    out = tmp_path / "fit.yaml"
    out.write_text(yaml.safe_dump(cfg))
    return out


def test_model_effects_round_trip_through_the_config_and_the_run_folder(tmp_path, plain_file, capsys):
    effects = [{"kind": "friction.coulomb", "role": "velocity", "state": "v", "viscous": False, "width": 0.001},
               {"kind": "output.offset", "role": "output", "output": "q"}]
    cfg_path = _fit_config(tmp_path, plain_file, effects)
    # the data start at rest at q = 0: with a free q(0) an output offset would be exactly confounded with it
    # (the fit is then rightly 'unreliable'); fixed initial states make the offset identifiable
    raw = yaml.safe_load(cfg_path.read_text())
    raw["estimation"]["initial_states"] = {"default": "fixed"}
    cfg_path.write_text(yaml.safe_dump(raw))
    cfg = load_config(cfg_path)
    assert [dict(e) for e in cfg.model.effects] == effects and cfg.model.to_dict()["effects"] == effects
    model = model_from_config(cfg.model)
    assert {"fc_v", "offset_q"} <= set(model.parameters.names) and model.structure["effects"] == effects
    spec = cfg.model.to_spec()
    again = build_model(spec.system, **{k: v for k, v in spec.to_dict().items() if k != "name"})
    assert again.parameters.names == model.parameters.names and str(again.ode) == str(model.ode)
    assert main(["fit", str(cfg_path), "--quiet"]) == 0
    resolved = yaml.safe_load((tmp_path / "run" / "config.resolved.yaml").read_text())
    assert resolved["model"]["effects"] == effects
    assert main(["fit", str(tmp_path / "run" / "config.resolved.yaml"), "--quiet", "--out", str(tmp_path / "b")]) == 0
    fitted = {p["name"]: p["value"] for p in json.loads((tmp_path / "b" / "result.json").read_text())["parameters"]}
    assert fitted["fc_v"] == pytest.approx(0.2, rel=0.05)


@pytest.mark.parametrize("entry, message", [
    ({"kind": "friction.coulomb", "role": "speed", "state": "v"}, r"model.effects\[0\].role: unknown role 'speed'"),
    ({"kind": "friction.coulum", "role": "velocity", "state": "v"}, r"model.effects\[0\]: unknown friction term"),
    ({"kind": "friction.coulomb", "role": "velocity"}, r"model.effects\[0\]: role velocity needs 'state'"),
    ({"kind": "friction.coulomb", "role": "velocity", "state": "v", "widht": 1}, r"unknown option\(s\) widht"),
    ({"kind": "coulomb", "role": "velocity", "state": "v"}, r"model.effects\[0\]: extra terms are named 'family.kind'"),
    ({"kind": "input.delay", "role": "input", "output": "q"}, r"model.effects\[0\]: role input needs 'input'"),
])
def test_bad_effect_entries_are_config_errors_naming_the_path(tmp_path, plain_file, entry, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"model": {"file": str(plain_file), "effects": [entry]},
                                   "data": {"train": ["x.csv"]}}))
    with pytest.raises(ConfigError, match=message):
        load_config(cfg)


@pytest.mark.parametrize("entry, message", [
    ({"kind": "friction.coulomb", "role": "velocity", "state": "w"}, r"model.effects\[0\].state: model user.emps_plain "
                                                                      r"has no state 'w' \(states: q, v\)"),
    ({"kind": "friction.coulomb", "role": "velocity", "state": "q"}, r"model.effects\[0\].state: 'q' is a position "
                                                                      r"state.*velocity states: v"),
    ({"kind": "input.delay", "role": "input", "input": "V"}, r"model.effects\[0\].input: .*no input 'V' \(inputs: u\)"),
    ({"kind": "friction.coulomb", "role": "input", "input": "u"}, r"model.effects\[0\].kind: term friction.coulomb "
                                                                   r"acts on an equation, not at role input"),
    ({"kind": "input.delay", "role": "velocity", "state": "v"}, r"acts on an input, not at role velocity"),
])
def test_bad_effect_placements_name_the_path_at_build_and_exit_2(tmp_path, plain_file, entry, message, capsys):
    with pytest.raises(ModelError, match=message):
        build_model(load_system_file(plain_file), effects=[entry])
    cfg = _fit_config(tmp_path, plain_file, [{"kind": "friction.coulomb", "role": "velocity", "state": "v"}])
    raw = yaml.safe_load(cfg.read_text())
    raw["model"]["effects"] = [entry]
    cfg.write_text(yaml.safe_dump(raw))
    assert main(["fit", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "model.effects[0]" in err and "Traceback" not in err


def test_site_terms_still_need_a_site_and_say_where_role_terms_go(plain):
    with pytest.raises(ModelError, match=r"model.add\[0\].at: model user.emps_plain has no site 'carriage'.*"
                                         r"model.effects with role"):
        build_model(plain, add=[{"kind": "friction.coulomb", "at": "carriage"}])
    with pytest.raises(ModelError, match="transforms an input: give it under model.effects"):
        build_model("trms.horizontal", add=[{"kind": "input.delay", "at": "yaw"}])
    # a role entry given under add is taken as a role effect (the loop's ModelSpec keeps one list)
    m = build_model(plain, add=[{"kind": "output.offset", "role": "output", "output": "q"}])
    assert "offset_q" in m.parameters and m.structure["effects"][0]["kind"] == "output.offset"


def test_model_spec_routes_additions_and_removes_them(plain):
    spec = ModelSpec(plain)
    site = ModelSpec("trms.horizontal").with_added({"kind": "cable.cubic", "at": "cable"})
    assert len(site.add) == 1 and not site.effects
    role = spec.with_added({"kind": "output.offset", "role": "output", "output": "q"})
    assert not role.add and len(role.effects) == 1 and "offset_q" in role.build().parameters
    assert role.without(role.effects[0]) == spec
    with pytest.raises(ModelError, match="no added term"):
        spec.without({"kind": "output.offset", "role": "output", "output": "q"})


# --- CLI ------------------------------------------------------------------------------------------------

def test_models_shows_a_user_model_file_with_its_roles(plain_file, capsys):
    assert main(["models", str(plain_file)]) == 0
    out = capsys.readouterr().out
    assert "user.emps_plain:" in out and "velocities  v→q" in out and "force eqs   dv/dt [m/s²]" in out
    assert main(["models", str(plain_file), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)[0]
    assert d["roles"]["force_equations"][0]["state"] == "v"
    assert main(["models", str(plain_file), "--effects"]) == 0
    out = capsys.readouterr().out
    assert "effects     12 candidates" in out and "coulomb@v" in out and "velocity:v" in out
    assert main(["models", "rig.tanks", "--effects", "--json"]) == 0
    names = [e["name"] for e in json.loads(capsys.readouterr().out)[0]["effects"]]
    assert "overflow@h1" in names and "coulomb@h1" not in names
    assert main(["models", "no/such/model.py"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_models_term_choice_lists_the_parameters_it_brings(capsys):
    assert main(["models", "trms.vertical", "--term", "actuator_main=lag"]) == 0
    out = capsys.readouterr().out
    assert "brought by  T_mr, K_w_m  (actuator_main=lag)" in out
    assert main(["models", "trms.vertical", "--term", "actuator_main=lag", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["brought_by_terms"] == ["T_mr", "K_w_m"]
    assert main(["models", "trms.vertical", "--term", "actuator_main=motor"]) == 2
    assert "--term actuator_main: unknown actuator term 'motor' (known: dc_motor, lag, lag_polynomial)" in \
        capsys.readouterr().err
    assert main(["models", "trms.vertical", "--term", "actuator=lag"]) == 2
    assert "no slot 'actuator' (slots: actuator_main, thrust_main, friction_pitch)" in capsys.readouterr().err
    assert main(["models", "trms.vertical", "--term", "actuator_main"]) == 2
    assert "expected SLOT=KIND" in capsys.readouterr().err
    assert main(["models", "rig.tanks", "--option", "n_tanks=3"]) == 0
    assert "h3 [m]" in capsys.readouterr().out


TWO_MASS = '''
"""Two carts on springs, only their separation measured (a strain-gauge reading): a user model whose second
mass has no extracted force and whose output measures no single state."""
from trms_id.models.base import System


class TwoMass(System):
    name = "user.two_mass"
    description = "two carts, spring-coupled, separation measured"

    def equations(self, b, options):
        x1 = b.state("x1", "m", "cart 1 position")
        v1 = b.state("v1", "m/s", "cart 1 velocity")
        x2 = b.state("x2", "m", "cart 2 position")
        v2 = b.state("v2", "m/s", "cart 2 velocity")
        f = b.input("f", "N", "force on cart 1")
        k = b.parameter("k", 50.0, 0.0, 1e4, unit="N/m")
        c = b.parameter("c", 1.0, 0.0, 1e3, unit="N·s/m")
        b.derivative("x1", v1)
        b.derivative("v1", f - k * (x1 - x2) - c * v1)
        b.derivative("x2", v2)
        b.derivative("v2", k * (x1 - x2) - k * x2 - c * v2)
        b.output("gap", x1 - x2, "m", "separation of the carts")


SYSTEM = TwoMass()
'''


def test_role_library_covers_unobserved_equations_and_mixed_outputs(tmp_path):
    """Friction on every velocity, cubic stiffness on every position, a coupling into every equation the input
    does not drive and the sensor effects on an output that mixes states: issue 13's library "on any user
    model", not only on the equations a residual force is extracted for."""
    from trms_id.effects.library import library_for

    path = tmp_path / "two_mass.py"
    path.write_text(TWO_MASS)
    spec = ModelSpec(load_system_file(path))
    model = spec.build()
    assert roles(model).output("gap").state is None
    names = set(library_for(model, spec).names())
    for state in ("v1", "v2"):
        assert {f"coulomb@{state}", f"stribeck@{state}"} <= names
    assert {"cubic@x1", "cubic@x2", "coupling@f>v2", "offset@gap", "scale@gap", "drift@gap"} <= names
    assert "coupling@f>v1" not in names  # the input drives that equation already
    for name in ("coulomb@v2", "cubic@x2", "offset@gap"):  # each embeds and changes the model
        eff = library_for(model, spec)[name]
        aug = spec.with_added(eff.spec(eff.shapes()[0])).build()
        assert set(aug.parameters.names) > set(model.parameters.names)


# --- speeds without a position (issue 13 item 4: "Coulomb friction on any velocity") ------------------------

def test_a_measured_speed_without_a_position_is_a_velocity_but_filters_and_hidden_rotor_speeds_are_not():
    """A shaft speed in rad/s that an output measures owns an acceleration equation even though no position
    state integrates it; a measured rate through a first-order bandwidth (fed by an input in its own unit) and
    the TRMS rotor speeds that no output measures stay storages."""
    r = roles(build_model(load_system_file(ROOT / "tests" / "models" / "dc_motor.py")))
    assert [(s.state, s.kind, s.partner, s.source) for s in r.states] == [
        ("i", "storage", None, "derived"), ("w", "velocity", None, "derived (unit)")]
    assert [(f.state, f.kind, f.output) for f in r.force_equations] == [("i", "storage", "current"),
                                                                         ("w", "velocity", "speed")]
    assert {s.state for s in roles(build_model("gyro.output")).storages} == {f"rate_filt_{a}" for a in "xyz"}
    assert {s.state for s in roles(build_model("trms.newton")).storages} == {"omega_m", "omega_t"}
    from trms_id.models.roles import is_speed_unit
    assert all(is_speed_unit(u) for u in ("rad/s", "m/s", "deg/s", "mm/s", "rpm", "rev/min"))
    assert not any(is_speed_unit(u) for u in ("rad/s²", "m", "V/s", "A", "1/s", "N·m/s", "m³/s"))

