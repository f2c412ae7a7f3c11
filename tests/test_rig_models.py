"""Rig models beyond the TRMS (issue 14 item 3): analytic checks, recovery of a declared truth, shooting agreement.

Each rig model is checked three ways, like the TRMS models:

* an analytic property of its equations (steady state, small-signal frequency or time constant, energy);
* recovery: data simulated by :func:`trms_id.data.synthetic.make_synthetic` from a declared truth, fitted
  from perturbed starting values — noise-free to 1e-6 relative (generator and estimator share the
  integrator, so only the IPOPT tolerance limits the error), noisy with the truth inside the 99 % interval;
* multiple and single shooting reach the same estimate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trms_id.data.synthetic import make_synthetic
from trms_id.errors import ModelError
from trms_id.estimation import EstimationOptions, Experiment, estimate
from trms_id.integrators import IntegratorOptions
from trms_id.models.registry import build_model
from trms_id.models.rig_tanks import signed_root
from trms_id.models.roles import roles
from trms_id.simulation import simulate

Z99 = 2.576
RK4_2 = IntegratorOptions("rk4", substeps=2)


def _steps(amplitudes, period, start=0.5):
    """A staircase: amplitude a_k from start + k·period on (each entry is a step of the difference)."""
    out, prev = [], 0.0
    for k, a in enumerate(amplitudes):
        out.append({"type": "step", "amplitude": a - prev, "start": start + k * period})
        prev = a
    return out


# --- analytic checks ---------------------------------------------------------------------------------

def test_rotor_arm_rests_where_thrust_balances_gravity_and_oscillates_at_its_small_signal_frequency():
    m = build_model("rig.rotor_arm")
    p = m.parameters.value_dict()
    t = np.arange(0, 80, 0.01)  # ≥ 40 decay times 2/b
    U = 0.4
    sim = simulate(m, t, {"u": np.full(t.size, U)}, integrator=RK4_2)
    lift = p["k_t1"] * U + p["k_t2"] * U * abs(U)
    assert sim.y[-1, 0] == pytest.approx(p["theta_0"] + math.asin(lift / p["a_g"]), abs=1e-6)
    # free decay from a small deflection, rotor off: θ̈ + b·θ̇ + a_g·θ ≈ 0
    free = simulate(m, t[:1000], {"u": np.zeros(1000)}, x0={"theta": 0.01}, integrator=RK4_2)
    th = free.y[:, 0]
    ups = np.where((th[:-1] < 0) & (th[1:] >= 0))[0]
    tz = free.t[ups] - th[ups] * (free.t[ups + 1] - free.t[ups]) / (th[ups + 1] - th[ups])
    period = float(np.mean(np.diff(tz)))
    wd = math.sqrt(p["a_g"] - p["b_arm"] ** 2 / 4)
    assert period == pytest.approx(2 * math.pi / wd, rel=2e-3)


def test_rotor_arm_actuator_lag_is_first_order_and_can_be_switched_off():
    m = build_model("rig.rotor_arm", options={"pendulum": False})
    t = np.arange(0, 1, 0.001)
    sim = simulate(m, t, {"u": np.ones(t.size)}, integrator=RK4_2)
    w = sim.x[:, m.state_names.index("w")]
    T = m.parameters["T_a"].value
    assert np.interp(T, t, w) == pytest.approx(1 - math.exp(-1), abs=1e-4)
    direct = build_model("rig.rotor_arm", options={"actuator": "none"})
    assert "w" not in direct.state_names and "T_a" not in direct.parameters
    with pytest.raises(ModelError, match="model.options.actuator"):
        build_model("rig.rotor_arm", options={"actuator": "motor"})


def test_dc_motor_speed_settles_at_the_static_formula_with_the_mechanical_time_constant():
    m = build_model("rig.dc_motor", terms={"friction": {"kind": "coulomb", "b": 1e-5, "fc": 2e-3, "width": 0.01}})
    p = m.parameters.value_dict()
    V = 6.0
    t = np.arange(0, 1.0, 1e-3)
    sim = simulate(m, t, {"V": np.full(t.size, V)}, integrator=RK4_2)
    k, R = p["k_m"], p["R"]
    damp = k ** 2 / R + p["b_load"]
    w_ss = (k * V / R - p["fc_load"]) / damp
    assert sim.y[-1, 0] == pytest.approx(w_ss, rel=1e-5)
    tau = p["J"] / damp
    # away from zero speed the Coulomb term is a constant torque: ω(t) = ω_ss·(1 − e^(−t/τ)) + O(width)
    assert np.interp(tau, t, sim.y[:, 0]) == pytest.approx(w_ss * (1 - math.exp(-1)), rel=1e-3)
    # the current is quasi-static: i = (V − k·ω)/R at every sample
    assert np.allclose(sim.z[:, 0], (V - k * sim.x[:, 0]) / R, atol=1e-9)


def test_dc_motor_current_state_tends_to_the_quasi_static_model_for_small_inductance():
    fr = {"friction": {"kind": "coulomb", "b": 1e-5, "fc": 2e-3, "width": 0.5}}
    t = np.arange(0, 0.3, 1e-4)
    u = {"V": np.where(t > 0.01, 6.0, 0.0)}
    qs = simulate(build_model("rig.dc_motor", terms=fr), t, u)
    errs = []
    for L in (1e-3, 1e-4):  # L/R = 0.5 ms, 50 µs (RK4 steps of 25 µs stay stable)
        st = build_model("rig.dc_motor", terms=fr, options={"current": "state", "position": True})
        sim = simulate(st, t, u, p={"L": L}, integrator=IntegratorOptions("rk4", substeps=4))
        errs.append(np.max(np.abs(sim.y[:, 0] - qs.y[:, 0])))
        assert np.allclose(sim.x[:, st.state_names.index("theta")][-1],
                           np.sum(sim.x[:-1, st.state_names.index("omega")]) * 1e-4, rtol=2e-2)
    assert errs[1] < 0.2 * errs[0] and errs[1] < 1e-2 * np.max(qs.y)  # first order in L/R


def test_msd_conserves_energy_without_damping_and_deflects_by_force_over_stiffness():
    m = build_model("rig.msd", terms={"friction": "off"})
    p = m.parameters.value_dict()
    t = np.arange(0, 10, 1e-3)
    sim = simulate(m, t, {"u": np.zeros(t.size)}, x0={"x": 0.05, "v": 0.3}, integrator=RK4_2)
    x, v = sim.x[:, 0], sim.x[:, 1]
    energy = 0.5 * p["m"] * v ** 2 + 0.5 * p["k"] * x ** 2
    assert np.ptp(energy) < 1e-8 * energy[0]
    damped = build_model("rig.msd")
    F = 3.0
    t30 = np.arange(0, 30, 1e-3)  # 30 decay times 1/(ζ·ω_n)
    sim = simulate(damped, t30, {"u": np.full(t30.size, F)}, integrator=RK4_2)
    assert sim.y[-1, 0] == pytest.approx(F / p["k"], rel=1e-6)
    # free oscillation frequency ω_n·√(1 − ζ²)
    free = simulate(damped, t[:3000], {"u": np.zeros(3000)}, x0={"x": 0.01}, integrator=RK4_2)
    xs = free.y[:, 0]
    ups = np.where((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    period = float(np.mean(np.diff(free.t[ups])))
    wn = math.sqrt(p["k"] / p["m"])
    zeta = damped.parameters["c"].value / (2 * math.sqrt(p["k"] * p["m"]))
    assert period == pytest.approx(2 * math.pi / (wn * math.sqrt(1 - zeta ** 2)), rel=2e-3)


def test_tanks_settle_at_the_torricelli_levels_with_the_linearised_time_constant():
    m = build_model("rig.tanks", options={"n_tanks": 3, "measure": "all"})
    p = m.parameters.value_dict()
    U = 5.0
    t = np.arange(0, 600, 0.5)
    sim = simulate(m, t, {"u": np.full(t.size, U)}, integrator=RK4_2)
    for i in (1, 2, 3):
        h_ss = (p["k_p"] * U / p[f"c{i}"]) ** 2
        assert sim.y[-1, i - 1] == pytest.approx(h_ss, rel=1e-4)
    # a small step of the pump about the steady state: tank 1 answers as a first-order lag τ = 2√h/c
    h1 = (p["k_p"] * U / p["c1"]) ** 2
    tau = 2 * math.sqrt(h1) / p["c1"]
    t2 = np.arange(0, 5 * tau, 0.05)
    x0 = {f"h{i}": (p["k_p"] * U / p[f"c{i}"]) ** 2 for i in (1, 2, 3)}
    step = simulate(m, t2, {"u": np.full(t2.size, U * 1.01)}, x0=x0, integrator=RK4_2)
    rise = step.y[:, 0] - h1
    final = (p["k_p"] * U * 1.01 / p["c1"]) ** 2 - h1
    assert np.interp(tau, t2, rise) == pytest.approx(final * (1 - math.exp(-1)), rel=1e-2)


def test_tank_levels_are_bounded_below_and_the_root_is_smooth_at_empty():
    m = build_model("rig.tanks")
    lo, hi = m.state_bounds
    assert np.all(lo == 0.0) and np.all(np.isinf(hi))
    eps = 1e-3
    h = np.array([-1e-2, -1e-6, 0.0, 1e-6, 1e-2, 0.1])
    s = np.array([float(signed_root(v, eps)) for v in h])
    assert s[2] == 0.0 and s[0] < 0 < s[-1] and s[1] == pytest.approx(-s[3])  # odd: drains back to 0
    assert np.allclose(s[4:], np.sqrt(h[4:]), rtol=2.5e-3)  # √h for h ≥ 10·ε
    import casadi as ca

    x = ca.SX.sym("h")
    slope = float(ca.Function("d", [x], [ca.jacobian(signed_root(x, eps), x)])(0.0))
    assert slope == pytest.approx(eps ** -0.5)  # finite Jacobian at an empty tank
    with pytest.raises(ModelError, match="n_tanks"):
        build_model("rig.tanks", options={"n_tanks": 0})


def test_rig_roles_are_the_physical_ones():
    arm = roles(build_model("rig.rotor_arm"))
    assert [(s.state, s.kind) for s in arm.states] == [("theta", "position"), ("omega", "velocity"), ("w", "storage")]
    assert [f.state for f in arm.force_equations] == ["omega"]  # never the hidden actuator state
    motor = roles(build_model("rig.dc_motor"))  # the site declares ω a velocity although it has no position
    assert motor.state("omega").kind == "velocity" and motor.state("omega").source == "declared"
    tanks = roles(build_model("rig.tanks", options={"n_tanks": 3}))
    assert [s.kind for s in tanks.states] == ["storage"] * 3
    assert [(f.state, f.kind, f.unit) for f in tanks.force_equations] == [("h3", "storage", "m/s")]


# --- recovery and shooting agreement ------------------------------------------------------------------

CASES = {
    "rotor_arm": dict(
        model={"name": "rig.rotor_arm"},
        truth={"T_a": 0.12, "k_t1": 3.0, "k_t2": 9.0, "a_g": 35.0, "b_arm": 0.6},
        start={"T_a": 0.1, "k_t1": 4.0, "k_t2": 8.0, "a_g": 40.0, "b_arm": 0.5},
        inputs=({"u": _steps([0.3, 0.8, -0.5, 0.5, 0.0], 2.0)},
                {"u": {"type": "sine", "amplitude": 0.6, "frequency": 0.7, "offset": 0.2}}),
        sigma={"theta": 2e-3}, dt=0.01, duration=10.0, x0_free="none"),
    "dc_motor": dict(
        model={"name": "rig.dc_motor", "terms": {"friction": {"kind": "coulomb", "b": 1e-5, "fc": 2e-3,
                                                               "width": 0.5}}},
        truth={"k_m": 0.045, "J": 1.2e-4, "b_load": 2e-4, "fc_load": 3e-3},  # J fixed (see rig_dc_motor.py)
        start={"k_m": 0.05, "b_load": 1e-4, "fc_load": 2e-3},
        inputs=({"V": _steps([4.0, 10.0, -6.0, 2.0], 0.3, start=0.05)},
                {"V": {"type": "sine", "amplitude": 8.0, "frequency": 2.0}}),
        sigma={"omega": 0.5}, dt=2e-3, duration=1.2, x0_free="none"),
    "msd": dict(
        model={"name": "rig.msd"},
        truth={"m": 1.3, "k": 80.0, "c": 3.0},
        start={"m": 1.0, "k": 100.0, "c": 2.0},
        inputs=({"u": {"type": "prbs", "amplitude": 5.0, "frequency": 5.0, "order": 7, "seed": 3}},),
        sigma={"x": 1e-3}, dt=0.005, duration=8.0, x0_free=("x", "v")),
    "tanks": dict(
        model={"name": "rig.tanks"},
        truth={"k_p": 0.004, "c1": 0.045, "c2": 0.055},
        start={"k_p": 0.0045, "c1": 0.05, "c2": 0.05},
        inputs=({"u": _steps([6.0, 2.0, 8.0, 4.0], 150.0, start=5.0)},),
        sigma={"h2": 2e-3}, dt=1.0, duration=600.0, x0_free="none"),
}


def _fit(case_id: str, noisy: bool, method: str = "multiple_shooting", seed: int = 7):
    c = CASES[case_id]
    model = build_model(c["model"]["name"], terms=c["model"].get("terms"))
    outputs = tuple(c["sigma"])
    datasets = [make_synthetic(model, inputs=inp, duration=c["duration"], dt=c["dt"], true_params=c["truth"],
                               noise={o: {"sigma": s} for o, s in c["sigma"].items()} if noisy else None,
                               seed=seed + k, integrator=RK4_2, name=f"{case_id}-{k}")
                for k, inp in enumerate(c["inputs"])]
    free_x0 = () if c["x0_free"] == "none" else tuple(c["x0_free"])
    exps = [Experiment(ds.name, ds.t, ds.columns(model.input_names), ds.columns(outputs), outputs,
                       {s: v for s, v in ds.meta["x0"].items() if s not in free_x0}, c["x0_free"])
            for ds in datasets]
    P = model.parameters
    for prm in P:
        P = P.updated(prm.name, vary=prm.name in c["start"],
                      value=c["start"].get(prm.name, c["truth"].get(prm.name, prm.value)))
    opts = EstimationOptions(integrator=RK4_2, shooting_interval=10, noise_sigma=dict(c["sigma"]), method=method)
    return estimate(model, exps, P, opts), {**model.parameters.value_dict(), **c["truth"]}


@pytest.mark.parametrize("case_id", list(CASES))
def test_rig_noise_free_data_give_the_truth(case_id):
    result, truth = _fit(case_id, noisy=False)
    assert result.success, result.message
    errors = {e.name: abs(e.value - truth[e.name]) / abs(truth[e.name]) for e in result.estimates}
    assert set(errors) == set(CASES[case_id]["start"])
    assert max(errors.values()) < 1e-6, errors


@pytest.mark.parametrize("case_id", list(CASES))
def test_rig_noisy_fit_covers_the_truth_and_single_shooting_agrees(case_id):
    ms, truth = _fit(case_id, noisy=True)
    ss, _ = _fit(case_id, noisy=True, method="single_shooting")
    assert ms.success and ss.success, (ms.message, ss.message)
    for a, b in zip(ms.estimates, ss.estimates):
        assert a.name == b.name
        assert a.stderr is not None and a.stderr < 0.5 * abs(truth[a.name]), (a.name, a.stderr)
        assert abs(a.value - truth[a.name]) <= Z99 * a.stderr, (a.name, a.value, truth[a.name], a.stderr)
        assert abs(a.value - b.value) <= 1e-5 * abs(a.value) + 1e-2 * a.stderr, (a.name, a.value, b.value)
    assert ss.cost == pytest.approx(ms.cost, rel=1e-6)
