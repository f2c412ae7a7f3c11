"""Effect terms: where they enter (channel), sign of their torque, and the library's re-embedding specs."""

import casadi as ca
import numpy as np
import pytest

from trms_id.effects import LIBRARY
from trms_id.errors import ModelError
from trms_id.models.registry import build_model

NOM = {"friction_yaw": "viscous"}


def _yaw_acc(add, x, u=0.0, values=None):
    m = build_model("trms.horizontal", terms=NOM, add=[add])
    p = m.parameters.with_values(values or {}).values
    xdot, _ = m.reduced_ode()
    f = ca.Function("f", [m.x, m.u, m.p], [xdot])
    xs = np.zeros(m.nx)
    for k, v in x.items():
        xs[m.state_names.index(k)] = v
    return float(f(xs, [u], p)[m.state_names.index("omega_h")]), m


def test_coulomb_opposes_motion():
    add = {"kind": "friction.coulomb", "at": "yaw", "viscous": False}
    a0, _ = _yaw_acc(add, {"omega_h": 0.5}, values={"fc_h": 0.0})
    a1, _ = _yaw_acc(add, {"omega_h": 0.5}, values={"fc_h": 1e-3})
    assert a1 < a0


def test_stopper_acts_only_beyond_limit_and_pushes_back():
    add = {"kind": "stopper.soft", "at": "yaw", "limit": 0.3, "width": 0.005}
    inside0, _ = _yaw_acc(add, {"alpha_h": 0.1}, values={"k_stop_h": 0.0})
    inside1, _ = _yaw_acc(add, {"alpha_h": 0.1}, values={"k_stop_h": 1.0})
    beyond0, _ = _yaw_acc(add, {"alpha_h": 0.35}, values={"k_stop_h": 0.0})
    beyond1, _ = _yaw_acc(add, {"alpha_h": 0.35}, values={"k_stop_h": 1.0})
    assert abs(inside1 - inside0) < 1e-6 * abs(beyond1 - beyond0)
    assert beyond1 < beyond0
    below, _ = _yaw_acc(add, {"alpha_h": -0.35}, values={"k_stop_h": 1.0})
    below0, _ = _yaw_acc(add, {"alpha_h": -0.35}, values={"k_stop_h": 0.0})
    assert below > below0


def test_cubic_cable_is_odd_in_angle():
    add = {"kind": "cable.cubic", "at": "cable"}
    ap, _ = _yaw_acc(add, {"alpha_h": 0.4}, values={"k3_cable": 1e-2})
    an, _ = _yaw_acc(add, {"alpha_h": -0.4}, values={"k3_cable": 1e-2})
    a0, _ = _yaw_acc(add, {"alpha_h": 0.4}, values={"k3_cable": 0.0})
    assert ap < a0 and ap == pytest.approx(-an)


def test_reverse_thrust_deficit_only_when_reversing():
    add = {"kind": "thrust_asymmetry.reverse", "at": "yaw"}
    fwd0, _ = _yaw_acc(add, {"omega_t": 100.0}, values={"kappa_rev_h": 0.0})
    fwd1, _ = _yaw_acc(add, {"omega_t": 100.0}, values={"kappa_rev_h": 1e-7})
    rev0, _ = _yaw_acc(add, {"omega_t": -100.0}, values={"kappa_rev_h": 0.0})
    rev1, _ = _yaw_acc(add, {"omega_t": -100.0}, values={"kappa_rev_h": 1e-7})
    assert fwd1 == pytest.approx(fwd0) and rev1 > rev0  # reverse (negative) torque weakened


def test_thrust_lag_adds_a_state_and_vanishes_at_zero_lever():
    add = {"kind": "delay.thrust_lag", "at": "yaw", "tau": 0.05}
    a0, m = _yaw_acc(add, {"omega_t": 100.0}, values={"kappa_lag_h": 0.0})
    assert "F_lag_h" in m.state_names
    a1, _ = _yaw_acc(add, {"omega_t": 100.0}, values={"kappa_lag_h": 0.2})
    assert a1 < a0  # lagged thrust (state at 0) lags the positive thrust


def test_thrust_lag_with_a_fitted_time_constant_only_lengthens_it():
    """``fit_tau`` (the refit's T5): τ is a parameter started at the grid point, never below it, and at a value
    τ' the right-hand side is the fixed term's at tau = τ'."""
    add = {"kind": "delay.thrust_lag", "at": "yaw", "tau": 0.05}
    x = {"omega_t": 100.0, "F_lag_h": 0.01}
    _, m = _yaw_acc({**add, "fit_tau": True}, x)
    tau = m.parameters["tau_lag_h"]
    assert (tau.value, tau.lower, tau.upper, tau.vary) == (0.05, 0.05, 5.0, True)

    def rates(entry, values):
        m = build_model("trms.horizontal", terms=NOM, add=[entry])
        xdot, _ = m.reduced_ode()
        xs = np.zeros(m.nx)
        for k, v in x.items():
            xs[m.state_names.index(k)] = v
        return np.asarray(ca.Function("f", [m.x, m.u, m.p], [xdot])(xs, [0.0], m.parameters.with_values(values).values)).ravel()

    fitted = rates({**add, "fit_tau": True}, {"kappa_lag_h": 0.2, "tau_lag_h": 0.2})
    fixed = rates({**add, "tau": 0.2}, {"kappa_lag_h": 0.2})
    np.testing.assert_allclose(fitted, fixed, rtol=1e-12, atol=0)
    with pytest.raises(ModelError, match="fit_tau must be true or false"):
        build_model("trms.horizontal", terms=NOM, add=[{**add, "fit_tau": "yes"}])


def test_every_trms_yaw_effect_builds_on_horizontal_model():
    nominal = set(build_model("trms.horizontal", terms=NOM).parameters.names)
    for name in ("T1h", "T2", "T5h", "T6h", "T7h", "D1h", "D2h"):
        eff = LIBRARY[name]
        for shape in eff.shapes():
            m = build_model("trms.horizontal", terms=NOM, add=[eff.spec(shape)])
            added = [n for n in m.parameters.names if n not in nominal]
            assert added, (name, shape)  # the effect brings its own parameters ...
            new = ca.vertcat(*[m.p[m.parameters.index(n)] for n in added])
            assert ca.depends_on(m.ode, new), (name, shape)  # ... and they enter the dynamics


def test_two_dof_effects_enter_their_channel():
    m = build_model("trms.newton", terms={"gyroscopic": "off"}, add=[LIBRARY["T3"].spec(), LIBRARY["T4"].spec()])
    assert "k_g" in m.parameters and "k_d_m" in m.parameters
    jac = ca.jacobian(m.ode, ca.vertcat(m.p[m.parameters.index("k_d_m")]))
    rows = [m.state_names[i] for i in range(m.nx) if jac[i].nnz() > 0 and not jac[i].is_zero()]
    assert rows == ["omega_h"]  # the main-rotor drag reaction enters the yaw equation only


# --- the library on any model (discovery.md §5) -------------------------------------------------------

import textwrap  # noqa: E402
from pathlib import Path  # noqa: E402

from trms_id.effects import (TRMS_EFFECTS, coulomb_friction, effect_from_entry, library_for,  # noqa: E402
                             signal_scales)
from trms_id.errors import ConfigError, ModelError  # noqa: E402
from trms_id.models.registry import ModelSpec, load_system_file  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PLAIN = textwrap.dedent('''
    from trms_id.models.base import System

    class Plain(System):
        name = "user.plain"
        def equations(self, b, options):
            q, v = b.state("q", "m"), b.state("v", "m/s")
            u = b.input("u", "V")
            m = b.parameter("M", 95.0, 1.0, 1e3, unit="kg")
            fv = b.parameter("Fv", 200.0, 0.0, 1e4, unit="N·s/m")
            b.derivative("q", v)
            b.derivative("v", (35.15 * u - fv * v) / m)
            b.output("q", q, "m")

    SYSTEM = Plain()
    ''')


@pytest.fixture()
def plain(tmp_path):
    path = tmp_path / "plain.py"
    path.write_text(PLAIN)
    return path


def _new_params_enter(spec, eff, base_names):
    for shape in eff.shapes():
        m = eff.embed(spec, shape).build()
        added = [n for n in m.parameters.names if n not in base_names and m.parameters[n].vary]
        assert added, (eff.name, shape)
        new = ca.vertcat(*[m.p[m.parameters.index(n)] for n in added])
        assert ca.depends_on(ca.vertcat(m.ode, m.y), new), (eff.name, shape)


def test_a_plain_user_model_gets_the_generic_library_and_every_effect_embeds(plain):
    """The EMPS case of issue 13: a model without sites scored zero candidates; now its roles carry them."""
    spec = ModelSpec(load_system_file(plain))
    model = spec.build()
    lib = library_for(model, spec)
    assert lib.names() == ("coulomb@v", "stribeck@v", "D.drag@v", "D.bias@v", "cubic@q", "delay@u", "lag@u",
                           "deadzone@u", "saturation@u", "offset@q", "scale@q", "drift@q")
    assert not any(n in lib for n in TRMS_EFFECTS.names())
    base = set(model.parameters.names)
    for eff in lib:
        assert eff.role_bound and eff.binds is not None and eff.key
        _new_params_enter(spec, eff, base)
    assert lib["coulomb@v"].partners["D.drag@v"] and lib["delay@u"].partners["lag@u"]
    assert lib["deadzone@u"].partners == {"coulomb@v": lib["deadzone@u"].partners["coulomb@v"]}
    assert [e.acts_on for e in lib].count("input") == 4 and [e.acts_on for e in lib].count("output") == 3


def test_process_and_rig_models_get_storage_and_coupling_effects():
    spec = ModelSpec("rig.tanks")
    lib = library_for(spec.build(), spec)
    assert {"overflow@h1", "overflow@h2", "D.bias@h2", "coupling@u>h2", "delay@u", "offset@h2"} <= set(lib.names())
    assert not any(n.startswith(("coulomb@", "cubic@")) for n in lib.names())  # no velocity in a tank
    base = set(spec.build().parameters.names)
    for eff in lib:
        _new_params_enter(spec, eff, base)
    arm = ModelSpec("rig.rotor_arm")
    names = library_for(arm.build(), arm).names()
    assert "coulomb@omega" in names and "cubic@theta" in names and "overflow@w" not in names  # hidden lag state


def test_trms_effects_are_instances_of_the_generic_ones_and_not_duplicated():
    t1 = LIBRARY["T1h"]
    generic = coulomb_friction("omega_h", site="yaw")
    assert (t1.key, t1.binds) == (generic.key, generic.binds) == ("coulomb", ("velocity", "omega_h"))
    assert t1.spec({"width": 0.01}) == generic.spec({"width": 0.01})  # the same site entry
    assert LIBRARY["T2"].binds == ("position", "alpha_h") and LIBRARY["D2h"].key == "drag"
    spec = ModelSpec("trms.horizontal", terms=NOM)
    assert library_for(spec.build(), spec).names() == ("T1h", "T5h", "T6h", "T7h", "D1h", "D2h", "T2")  # auto
    lib = library_for(spec.build(), spec, generic=True)
    assert {"T1h", "T2", "T5h", "T6h", "T7h", "D1h", "D2h"} <= set(lib.names())
    for dup in ("coulomb@omega_h", "cubic@alpha_h", "D.bias@omega_h", "D.drag@omega_h"):
        assert dup not in lib  # the TRMS instance stands for the generic effect
    assert "stribeck@omega_h" in lib and "delay@u_h" in lib
    site_only = library_for(spec.build(), spec, generic=False)
    assert site_only.names() == ("T1h", "T5h", "T6h", "T7h", "D1h", "D2h", "T2")
    assert library_for(spec.build(), spec, generic=["delay"]).names()[-1] == "delay@u_h"
    with pytest.raises(ModelError, match="unknown generic kind"):
        library_for(spec.build(), spec, generic=["friction"])
    gyro = ModelSpec("gyro.nonlinear", options={"time_scale": 1e-5, "drive": "ideal"})
    assert library_for(gyro.build(), gyro).names() == ("G1", "G2", "G3", "G4", "G5", "RB", "DG1")


def test_grids_and_bounds_follow_the_data_scales(plain):
    model = ModelSpec(load_system_file(plain)).build()
    t = np.arange(0, 2, 0.01)
    x = np.column_stack([0.1 * np.sin(t), 0.1 * np.cos(t)])
    sc = signal_scales(model, t, x, u=np.full((t.size, 1), 2.0), y=x[:, :1])
    lib = library_for(model, scales=sc)
    rms_v = float(np.sqrt(np.mean(x[:, 1] ** 2)))
    assert lib["coulomb@v"].grid["width"] == pytest.approx((0.003 * rms_v, 0.01 * rms_v, 0.03 * rms_v), rel=1e-2)
    assert lib["delay@u"].grid["delay"] == pytest.approx((0.01, 0.03, 0.1, 0.3))  # 1, 3, 10, 30 samples
    assert lib["saturation@u"].grid["level"] == pytest.approx((1.0, 1.4, 1.8))  # fractions of the peak input
    unscaled = library_for(model)
    assert unscaled["delay@u"].grid["delay"] == (0.02, 0.06, 0.2, 0.6)
    # without a state trajectory the velocity scale is the RMS of d(measured position)/dt
    from_y = signal_scales(model, t, u=np.full((t.size, 1), 2.0), y=x[:, :1])
    assert from_y.size("v") == pytest.approx(rms_v, rel=1e-3) and from_y.size("q") == pytest.approx(sc.size("q"))


def test_user_candidates_from_the_config_and_the_model_file(plain, tmp_path):
    path = tmp_path / "withcands.py"
    path.write_text(PLAIN + textwrap.dedent('''
        CANDIDATES = [{"name": "cogging", "kind": "forcing.bias", "role": "velocity", "state": "v",
                       "title": "magnet cogging (as a bias)", "decoy": True}]
        '''))
    spec = ModelSpec(load_system_file(path))
    cands = [{"name": "spring", "kind": "stiffness.linear", "role": "position", "state": "q",
              "grid": {"center": [0.0, 0.1]}, "partners": {"cubic@q": "large deflections"}}]
    lib = library_for(spec.build(), spec, user_candidates=cands)
    assert lib.names()[-2:] == ("cogging", "spring")
    assert lib["cogging"].decoy and lib["spring"].shapes() == [{"center": 0.0}, {"center": 0.1}]
    assert "k_spring_q" in lib["spring"].embed(spec, {"center": 0.1}).build().parameters
    with pytest.raises(ModelError, match=r"model.candidates\[0\].state: model user.plain has no state 'x'"):
        library_for(spec.build(), spec, user_candidates=[{**cands[0], "state": "x"}])
    with pytest.raises(ModelError, match="candidate name\\(s\\) coulomb@v used twice"):
        library_for(spec.build(), spec, user_candidates=[{**cands[0], "name": "coulomb@v"}])
    with pytest.raises(ConfigError, match=r"model.candidates\[0\]: unknown stiffness term 'quartic'"):
        effect_from_entry({**cands[0], "kind": "stiffness.quartic"}, "model.candidates[0]", error=ConfigError)
    with pytest.raises(ConfigError, match=r"model.candidates\[0\].grid.center: expected a non-empty list"):
        effect_from_entry({**cands[0], "grid": {"center": 0.1}}, "model.candidates[0]", error=ConfigError)


def test_config_candidates_are_checked_at_load(tmp_path, plain):
    import yaml

    from trms_id.config import load_config

    good = {"name": "c", "kind": "forcing.bias", "role": "velocity", "state": "v"}
    cfg = {"model": {"file": str(plain), "candidates": [good]}, "data": {"train": ["x.csv"]}}
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    (tmp_path / "x.csv").write_text("t,u,q\n0,0,0\n")
    assert load_config(p).model.candidates == (good,)
    cfg["model"]["candidates"] = [{**good, "role": "speed"}]
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match=r"model.candidates\[0\].role: unknown role 'speed'"):
        load_config(p)


def test_effect_augments_a_built_model_and_round_trips_as_a_dict(plain):
    model = ModelSpec(load_system_file(plain)).build()
    lib = library_for(model)
    aug = lib["delay@u"].augment(model, {"delay": 0.05})
    assert "tau_d_u" in aug.parameters and aug.structure["effects"][0]["delay"] == 0.05
    with pytest.raises(ModelError, match="bound to site 'yaw'"):
        LIBRARY["T1h"].augment(build_model("trms.horizontal"))
    d = lib["coulomb@v"].to_dict()
    assert d["where"] == "velocity:v" and d["binds"] == ["velocity", "v"] and d["acts_on"] == "equation"


@pytest.mark.slow
def test_discovery_loop_finds_coulomb_friction_on_a_plain_user_model(plain):
    """End to end with the discovery loop: EMPS-like data with Coulomb friction (the site model of
    configs/models/emps.py, F_c = 20.4 N), nominal = the plain model without friction; the generic library
    names coulomb@v and the refit recovers F_c/M."""
    from trms_id.analysis.discovery import DiscoveryOptions, discover
    from trms_id.analysis.discovery import ModelSpec as LoopSpec
    from trms_id.data.synthetic import make_synthetic
    from trms_id.effects import merge_scales
    from trms_id.estimation import EstimationOptions, Experiment
    from trms_id.integrators import IntegratorOptions

    rk = IntegratorOptions("rk4", substeps=2)
    truth = build_model(load_system_file(ROOT / "configs" / "models" / "emps.py"))
    sigma = 2e-5
    splits, k = {}, 0
    for split, waves in {"train": [(1.0, 0.5), (0.7, 1.1)], "validation": [(0.9, 0.8)]}.items():
        splits[split] = []
        for amp, f in waves:
            ds = make_synthetic(truth, inputs={"u": {"type": "sine", "amplitude": amp, "frequency": f}},
                                true_params={"M": 95.0, "Fv": 203.5, "Fc": 20.4, "offset": 0.0}, duration=4.0,
                                dt=0.01, noise={"q": {"sigma": sigma}}, seed=k, integrator=rk, name=f"{split}{k}")
            k += 1
            splits[split].append(Experiment(ds.name, ds.t, ds.columns(["u"]), ds.columns(["q"]), ("q",), {}, "all"))
    spec = LoopSpec(load_system_file(plain))
    model = spec.build()
    scales = merge_scales([signal_scales(model, e.t, u=e.u, y=e.y) for e in splits["train"]])
    res = discover(spec, model.parameters, splits, EstimationOptions(integrator=rk, shooting_interval=10,
                                                                    noise_sigma={"q": sigma}),
                   DiscoveryOptions(top_k=2, max_additions=1), library=library_for(model, spec, scales=scales))
    assert res.found == ("coulomb@v",)
    fitted = res.final_result.parameters.value_dict()
    assert fitted["fc_v"] * fitted["M"] == pytest.approx(20.4, rel=0.1)  # F_c = (F_c/M)·M
