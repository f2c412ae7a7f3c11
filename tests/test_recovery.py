"""Recovery of declared parameters from synthetic data for every parameter family of issue 3.

Each case simulates a model with :func:`trms_id.data.synthetic.make_synthetic` from a declared truth,
then fits it with :func:`trms_id.estimation.estimate` from perturbed starting values:

* noise-free data: every free parameter within ``NOISE_FREE_RTOL`` (relative) of the truth — the
  data generator and the estimator use the same integrator and step, so the model is exact and only
  the IPOPT tolerance limits the error;
* noisy data (white Gaussian noise of known σ, the fit weighted by 1/σ²): every free parameter (and
  every estimated initial state) inside its reported 99 % interval value ± 2.576·stderr, the
  intervals informative (relative stderr < 0.5, so "inside" is not trivial) and the residual
  variance σ̂² ≈ 1 (the weights are the noise).

The free parameters of each case are chosen to be identifiable from its data; everything else is
fixed at the truth (said per case). The stderr calibration behind the 99 % checks was verified by
Monte Carlo (``test_interval_coverage_is_calibrated`` here; 30-seed runs of the thrust case gave
z-score standard deviations 0.98–1.02 during development), so a fixed seed outside its interval
would be a real failure, not bad luck to be "tuned away".
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import pytest
import yaml

from trms_id.cli import main
from trms_id.data import write_dataset

from trms_id.estimation import EstimationOptions, Experiment, estimate
from trms_id.integrators import IntegratorOptions
from trms_id.models.base import Model
from trms_id.models.registry import build_model
from trms_id.data.synthetic import make_synthetic

Z99 = 2.576  # two-sided 99 % normal quantile
NOISE_FREE_RTOL = 1e-6
RK4_2 = IntegratorOptions("rk4", substeps=2)

# --- gyro time base -------------------------------------------------------------------------------
# ω_n/2π = 10 kHz (the models' default). time_scale T = 10 µs makes the model time τ = t/T, so one
# drive period is 10 τ-units and the grid, the step and IPOPT see O(1) numbers (gyro.py docstring).
GYRO_T = 1e-5
W_N = 2 * math.pi * 10e3
GYRO_PERIOD = 2 * math.pi / W_N / GYRO_T  # drive period in τ-units
GYRO_SPP = 20  # samples per drive period (brief: ≥ 20)
GYRO_PERIODS = 60  # short record: Q = 150 decays by e every Q/π ≈ 48 periods, enough to see ω_xn and Q_x


# --- inputs ---------------------------------------------------------------------------------------
def _sine(amplitude: float, frequency: float, phase: float = 0.0, offset: float = 0.0) -> dict:
    return {"type": "sine", "amplitude": amplitude, "frequency": frequency, "phase": phase, "offset": offset}


def _up_down(amplitude: float) -> list:
    """Step to +amplitude at 1 s, then to −amplitude at 10 s (both rotation senses of the rotor)."""
    return [{"type": "step", "amplitude": amplitude, "start": 1.0},
            {"type": "step", "amplitude": -2 * amplitude, "start": 10.0}]


TAIL_SINE = {"u_h": _sine(4.0, 0.1)}
TAIL_STEPS = {"u_h": _up_down(3.0)}
# Release from a yaw deflection with the rotor off: the only way to visit α_h < 0, because the
# reverse tail thrust (k_fhn = 2.2e-7, Rahideh Table 2) is eight times weaker than the forward one.
TAIL_RELEASE = {"u_h": 0.0}
# Yaw friction levels small enough that the tail rotor moves the beam by ~1 rad (with the model
# defaults b_h = 0.01, F_c = 0.002 N·m the beam hardly leaves the stiction band at 4 V).
LOW_YAW_FRICTION = {"b_h": 0.004, "fc_h": 0.0005}


@dataclass(frozen=True)
class Case:
    """One recovery problem: model, truth, free parameters with starts, experiments, noise."""

    id: str
    model: Mapping[str, Any]  # build_model keyword arguments
    truth: Mapping[str, float]  # data-generating values (free and fixed parameters)
    start: Mapping[str, float]  # the free parameters and their initial guesses
    experiments: tuple  # (inputs, x0 or None) per experiment
    sigma: Mapping[str, float]  # measured outputs and their noise σ (output units)
    dt: float = 0.02
    duration: float = 20.0
    integrator: IntegratorOptions = RK4_2
    x0_free: tuple[str, ...] | str = "none"
    shooting_interval: int = 10
    note: str = ""
    marks: tuple = field(default=())

    @property
    def outputs(self) -> tuple[str, ...]:
        return tuple(self.sigma)


CASES = [
    # --- friction (Rahideh Fig. 7) on the locked-pitch yaw axis; cable stiffness fixed at 2e-3 N·m/rad
    Case("friction.viscous", {"name": "trms.horizontal", "terms": {"friction_yaw": "viscous"}},
         {"b_h": 0.004, "k_cable": 0.0025}, {"b_h": 0.006, "k_cable": 0.002},
         ((TAIL_SINE, None), (TAIL_STEPS, None)), {"alpha_h": 1e-3},
         note="viscous coefficient and cable stiffness; rotor chain fixed at Rahideh Table 2"),
    Case("friction.coulomb", {"name": "trms.horizontal", "terms": {"friction_yaw": "coulomb"}},
         {"b_h": 0.004, "fc_h": 0.0006}, {"b_h": 0.006, "fc_h": 0.0003},
         ((TAIL_SINE, None), (TAIL_STEPS, None)), {"alpha_h": 1e-3}, note="viscous + Coulomb"),
    Case("friction.stribeck", {"name": "trms.horizontal", "terms": {"friction_yaw": "stribeck"}},
         {"b_h": 0.004, "fc_h": 0.0005, "fs_h": 0.001, "omega_s_h": 0.1},
         {"b_h": 0.006, "fc_h": 0.0003, "fs_h": 0.0015, "omega_s_h": 0.15},
         ((TAIL_SINE, None), (TAIL_STEPS, None)), {"alpha_h": 1e-3},
         note="viscous, Coulomb, breakaway level and Stribeck velocity: the rate sweeps through Ω_s "
              "at every reversal"),
    Case("friction.coulomb@pitch", {"name": "trms.vertical"},
         {"b_v": 0.006, "fc_v": 0.001}, {"b_v": 0.01, "fc_v": 0.002},
         (({"u_v": _sine(3.0, 0.3)}, None), ({"u_v": _up_down(4.0)}, None)), {"alpha_v": 1e-3},
         x0_free=("alpha_v",), note="pitch friction against gravity; initial pitch angle estimated"),
    # --- cable torque M_cable(α_h), friction fixed at the low levels
    Case("cable.polynomial", {"name": "trms.horizontal", "terms": {"cable": {"kind": "polynomial", "degree": 3}}},
         {**LOW_YAW_FRICTION, "c1_cable": 0.002, "c2_cable": 0.0003, "c3_cable": 0.0008},
         {"c1_cable": 0.003, "c2_cable": 0.0, "c3_cable": 0.0},
         ((TAIL_SINE, None), (TAIL_STEPS, None), (TAIL_RELEASE, {"alpha_h": -0.8})), {"alpha_h": 1e-3},
         note="cubic cable; the release experiment covers negative angles so the even term separates"),
    Case("cable.table", {"name": "trms.horizontal",
                         "terms": {"cable": {"kind": "table", "knots": 4, "range": [-0.6, 1.2]}}},
         {**LOW_YAW_FRICTION, "tau0_cable": -0.0014, "tau1_cable": 0.0001, "tau2_cable": 0.0011,
          "tau3_cable": 0.0026},
         {"tau0_cable": -0.001, "tau1_cable": 0.0, "tau2_cable": 0.001, "tau3_cable": 0.002},
         ((TAIL_SINE, None), (TAIL_STEPS, None), (TAIL_RELEASE, {"alpha_h": -0.8})), {"alpha_h": 1e-3},
         note="piecewise-linear knot table; knots at −0.6, 0, 0.6, 1.2 rad, all visited by the data"),
    Case("cable.table.cubic", {"name": "trms.horizontal",
                               "terms": {"cable": {"kind": "table", "knots": 4, "range": [-0.6, 1.2],
                                                   "interpolation": "cubic"}}},
         {**LOW_YAW_FRICTION, "tau0_cable": -0.0014, "tau1_cable": 0.0001, "tau2_cable": 0.0011,
          "tau3_cable": 0.0026},
         {"tau0_cable": -0.001, "tau1_cable": 0.0, "tau2_cable": 0.001, "tau3_cable": 0.002},
         ((TAIL_SINE, None), (TAIL_STEPS, None), (TAIL_RELEASE, {"alpha_h": -0.8})), {"alpha_h": 1e-3},
         note="natural cubic spline through the same knots"),
    # --- polynomial thrust and speed maps (Chalupa eqs. 18–23). F(P(u)) is invariant under P → λP,
    # c_k → c_k/λ^k, so one of the two maps is fixed in each case (their product is not identifiable).
    Case("thrust.polynomial", {"name": "trms.horizontal", "terms": {
        "actuator_tail": {"kind": "lag_polynomial", "degree": 3}, "friction_yaw": "viscous",
        "thrust_tail": {"kind": "polynomial", "form": "plain", "degree": 3, "omega_ref": 150.0}}},
         {"b_h": 0.004, "thrust_c1_t": 0.006, "thrust_c2_t": 0.02, "thrust_c3_t": 0.012},
         {"thrust_c1_t": 0.004, "thrust_c2_t": 0.015, "thrust_c3_t": 0.018},
         (({"u_h": _sine(5.0, 0.1)}, None), ({"u_h": _up_down(4.0)}, None)), {"alpha_h": 1e-3},
         note="cubic thrust in ω/ω_ref, speed map fixed; both rotation senses excite the even term"),
    Case("actuator.lag_polynomial", {"name": "trms.horizontal", "terms": {
        "actuator_tail": {"kind": "lag_polynomial", "degree": 3}, "friction_yaw": "viscous",
        "thrust_tail": {"kind": "polynomial", "form": "plain", "degree": 3, "omega_ref": 150.0}}},
         {"b_h": 0.004, "T_tr": 0.2, "speed_c1_t": 250.0, "speed_c3_t": -80.0},
         {"T_tr": 0.15, "speed_c1_t": 220.0, "speed_c3_t": -50.0},
         (({"u_h": _sine(5.0, 0.1)}, None), ({"u_h": _up_down(4.0)}, None)), {"alpha_h": 1e-3},
         note="lag time constant and odd speed-map coefficients (c2 = 0 fixed), thrust map fixed"),
    Case("trms.chalupa", {"name": "trms.chalupa", "terms": {
        "actuator_main": {"kind": "lag_polynomial", "degree": 3},
        "actuator_tail": {"kind": "lag_polynomial", "degree": 3},
        "thrust_main": {"kind": "polynomial", "form": "plain", "degree": 3, "omega_ref": 125.0},
        "thrust_tail": {"kind": "polynomial", "form": "plain", "degree": 3, "omega_ref": 180.0}}},
         {"thrust_c1_m": 0.05, "thrust_c2_m": 0.05, "thrust_c3_m": 0.2, "thrust_c1_t": 0.008,
          "thrust_c2_t": 0.03, "thrust_c3_t": 0.03, "b_v": 0.008, "b_h": 0.006, "K_c_m": 0.25, "T_p_m": 0.8},
         {"thrust_c1_m": 0.0434, "thrust_c2_m": 0.042, "thrust_c3_m": 0.259, "thrust_c1_t": 0.0069,
          "thrust_c2_t": 0.026, "thrust_c3_t": 0.041, "b_v": 0.01, "b_h": 0.01, "K_c_m": 0.2, "T_p_m": 1.0},
         (({"u_v": _sine(1.0, 0.5), "u_h": _sine(1.0, 0.2)}, None),
          ({"u_v": {"type": "square", "amplitude": 1.0, "frequency": 0.2},
            "u_h": {"type": "square", "amplitude": 1.5, "frequency": 0.1}}, None)),
         {"alpha_v": 1e-3, "alpha_h": 1e-3}, x0_free=("alpha_v", "alpha_h"),
         note="2-DOF grey box: both thrust polynomials, both frictions and the main→yaw coupling filter; "
              "speed maps fixed; initial angles estimated"),
    # --- identified transfer functions (Chalupa eqs. 24–25), canonical states start at rest
    Case("trms.tf", {"name": "trms.tf"},
         {"K_v": 0.35, "a_1": 1.5, "a_2": 0.4, "a_3": 0.45, "K_h": 0.8, "b_1": 3.5, "b_2": 5.5},
         {"K_v": 0.3, "a_1": 1.43, "a_2": 0.3835, "a_3": 0.3954, "K_h": 1.0, "b_1": 3.992, "b_2": 5.1},
         (({"u_v": {"type": "step", "amplitude": 1.0, "start": 0.5},
            "u_h": {"type": "step", "amplitude": 1.0, "start": 2.0}}, None),
          ({"u_v": _sine(1.0, 0.25), "u_h": _sine(1.0, 0.1)}, None)),
         {"alpha_v": 1e-3, "alpha_h": 1e-3}, dt=0.05, duration=30.0,
         note="all seven coefficients from a step and a sine record; starts are the seed's defaults"),
    # --- vibratory gyro (seed 002 §4): ideal drive θ_z = Z_0·cos(ω_zn·t), sense axis x
    Case("gyro.linear", {"name": "gyro.linear", "options": {"drive": "ideal", "time_scale": GYRO_T}},
         {"omega_xn": W_N * 1.004, "omega_zn": W_N, "Q_x": 150.0, "J_zz": 1.8e-13},
         {"omega_xn": W_N * 0.98, "omega_zn": W_N * 1.01, "Q_x": 100.0, "J_zz": 2e-13},
         (({"rate_x": 0.0, "rate_y": 1.0}, None),
          ({"rate_x": 0.0, "rate_y": _sine(2.0, 1.0 / (20 * GYRO_PERIOD))}, None)),
         {"theta_x": 2e-8, "theta_z": 1e-6}, dt=GYRO_PERIOD / GYRO_SPP, duration=GYRO_PERIODS * GYRO_PERIOD,
         note="ω_xn (0.4 % mismatch), ω_zn, Q_x and the Coriolis gain J_zz/J_xx (J_xx fixed) from a "
              "constant and a slowly varying rate; the y axis is not measured, its parameters fixed"),
    Case("gyro.anisoelastic", {"name": "gyro.anisoelastic", "options": {"drive": "ideal", "time_scale": GYRO_T}},
         {"omega_xn": W_N * 1.004, "omega_zn": W_N, "Q_x": 150.0, "J_zz": 1.8e-13, "kappa_xz": 2e-4,
          "nu_xz": 0.5},
         {"omega_xn": W_N * 0.99, "Q_x": 100.0, "J_zz": 2e-13, "kappa_xz": 0.0, "nu_xz": 0.0},
         (({"rate_x": 0.0, "rate_y": 0.0}, None), ({"rate_x": 0.0, "rate_y": 1.0}, None)),
         {"theta_x": 2e-8, "theta_z": 1e-6}, dt=GYRO_PERIOD / GYRO_SPP, duration=GYRO_PERIODS * GYRO_PERIOD,
         note="quadrature κ_xz and zero-rate output ν_xz next to ω_xn, Q_x, J_zz: two rate levels "
              "(0 and 1 rad/s) separate ν_xz from the Coriolis gain (models.md §4); ω_zn fixed"),
    # --- packaged gyro output (models.md §5): three axes with misalignment and g-sensitivity
    Case("gyro.output", {"name": "gyro.output", "options": {"misalignment": True, "g_sensitivity": "axis"}},
         {"sf_x": 0.012, "sf_y": -0.008, "sf_z": 0.02, "bias_x": 0.015, "bias_y": -0.01, "bias_z": 0.005,
          "tau_x": 0.004, "tau_y": 0.0035, "tau_z": 0.005, "gamma_xy": 0.01, "gamma_xz": -0.005,
          "gamma_yx": 0.004, "gamma_yz": 0.008, "gamma_zx": -0.006, "gamma_zy": 0.003,
          "bg_x": 2e-4, "bg_y": -1e-4, "bg_z": 3e-4},
         {"sf_x": 0.0, "sf_y": 0.0, "sf_z": 0.0, "bias_x": 0.0, "bias_y": 0.0, "bias_z": 0.0,
          "tau_x": 0.0038, "tau_y": 0.0038, "tau_z": 0.0038, "gamma_xy": 0.0, "gamma_xz": 0.0,
          "gamma_yx": 0.0, "gamma_yz": 0.0, "gamma_zx": 0.0, "gamma_zy": 0.0,
          "bg_x": 0.0, "bg_y": 0.0, "bg_z": 0.0},
         (({"rate_x": _sine(2.0, 1.3), "rate_y": _sine(1.5, 2.1, 0.5), "rate_z": _sine(3.0, 0.7, 1.0),
            "acc_x": _sine(9.81, 0.4), "acc_y": _sine(5.0, 0.25, 1.0), "acc_z": [9.81, _sine(3.0, 0.6)]}, None),
          ({"rate_x": {"type": "multisine", "amplitude": 2.0, "band": [0.5, 20.0], "period": 2.0, "seed": 1},
            "rate_y": {"type": "multisine", "amplitude": 2.0, "band": [0.5, 20.0], "period": 2.0, "seed": 2},
            "rate_z": {"type": "multisine", "amplitude": 2.0, "band": [0.5, 20.0], "period": 2.0, "seed": 3},
            "acc_x": 0.0, "acc_y": 9.81, "acc_z": 0.0}, None)),
         {"rate_meas_x": 5e-3, "rate_meas_y": 5e-3, "rate_meas_z": 5e-3}, dt=0.002, duration=4.0,
         integrator=IntegratorOptions("rk4", substeps=1), x0_free="all",
         note="all 18 output-level errors; filter states estimated (their guess is the first sample)"),
]


# --- machinery -------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _model(case_id: str) -> Model:
    case = _CASES[case_id]
    return build_model(**case.model)


_CASES = {c.id: c for c in CASES}


def _datasets(case: Case, noisy: bool, seed: int):
    model = _model(case.id)
    out = []
    for k, (inputs, x0) in enumerate(case.experiments):
        noise = {o: {"sigma": s} for o, s in case.sigma.items()} if noisy else None
        out.append(make_synthetic(model, inputs=inputs, duration=case.duration, dt=case.dt,
                                  true_params=case.truth, x0=x0, noise=noise, seed=seed + k,
                                  integrator=case.integrator, name=f"{case.id}-{k}"))
    return out


def _free_states(case: Case) -> tuple[str, ...]:
    if case.x0_free == "all":
        return _model(case.id).state_names
    return () if case.x0_free == "none" else tuple(case.x0_free)


def _experiments(case: Case, datasets) -> list[Experiment]:
    model = _model(case.id)
    exps = []
    free = _free_states(case)
    for ds in datasets:
        # Fixed initial states at their true values; estimated ones get no hint (the estimator
        # guesses them from the first measured sample, or the model default).
        x0 = {s: v for s, v in ds.meta["x0"].items() if s not in free}
        exps.append(Experiment(ds.name, ds.t, ds.columns(model.input_names), ds.columns(case.outputs),
                               case.outputs, x0, case.x0_free))
    return exps


def _fit(case: Case, noisy: bool, seed: int = 100, **option_changes):
    model = _model(case.id)
    P = model.parameters
    unknown = [n for n in list(case.truth) + list(case.start) if n not in P]
    assert not unknown, f"case {case.id}: unknown parameter(s) {unknown}"
    for p in P:
        P = P.updated(p.name, vary=p.name in case.start,
                      value=case.start.get(p.name, case.truth.get(p.name, p.value)))
    options = EstimationOptions(**{"integrator": case.integrator, "shooting_interval": case.shooting_interval,
                                   "noise_sigma": dict(case.sigma), **option_changes})
    datasets = _datasets(case, noisy, seed)
    result = estimate(model, _experiments(case, datasets), P, options)
    truth = {**model.parameters.value_dict(), **case.truth}
    return result, truth, datasets


def _params(cases):
    return [pytest.param(c, id=c.id, marks=c.marks) for c in cases]


# --- noise-free: near-exact --------------------------------------------------------------------------
@pytest.mark.parametrize("case", _params(CASES))
def test_noise_free_data_give_the_truth(case):
    result, truth, datasets = _fit(case, noisy=False)
    assert result.success, result.message
    assert not result.identifiability.confounded, result.identifiability.sentences()
    errors = {e.name: abs(e.value - truth[e.name]) / abs(truth[e.name]) for e in result.estimates}
    assert max(errors.values()) < NOISE_FREE_RTOL, errors
    for fit, ds in zip(result.experiments, datasets):  # estimated initial states too
        for state in _free_states(case):
            true_x0 = ds.meta["x0"][state]
            assert abs(fit.x0[state] - true_x0) <= NOISE_FREE_RTOL * (1.0 + abs(true_x0)), (fit.name, state)
    # not a trivial pass: the fit started away from the truth
    assert max(abs(case.start[n] - truth[n]) / abs(truth[n]) for n in case.start) > 0.005


# --- noisy: truth inside the reported 99 % interval -----------------------------------------------
@pytest.mark.parametrize("case", _params(CASES))
def test_noisy_data_put_the_truth_inside_the_99_percent_interval(case):
    result, truth, datasets = _fit(case, noisy=True)
    assert result.success, result.message
    # weights are 1/σ² of the actual noise, so the residual variance estimate is ≈ 1 (±10 %: with
    # ≥ 2000 residuals its sampling spread is ≈ 3 %)
    assert 0.9 < result.sigma2 < 1.1, result.sigma2
    outside = {}
    for e in result.estimates:
        assert e.stderr is not None and e.interval95 is not None, f"{e.name} reported not identifiable"
        assert e.stderr < 0.5 * abs(truth[e.name]), f"{e.name}: uninformative interval, stderr {e.stderr:g}"
        if abs(e.value - truth[e.name]) > Z99 * e.stderr:
            outside[e.name] = (e.value, truth[e.name], e.stderr)
    assert not outside, f"truth outside value ± 2.576·stderr: {outside}"
    # estimated initial states: inside their intervals too
    for fit, ds in zip(result.experiments, datasets):
        for state, se in fit.x0_stderr.items():
            true_x0 = ds.meta["x0"][state]
            assert se is not None, f"{fit.name}.x0[{state}] reported not identifiable"
            assert abs(fit.x0[state] - true_x0) <= Z99 * se, (fit.name, state, fit.x0[state], true_x0, se)
        assert set(fit.x0_stderr) == set(_free_states(case))


# --- interval calibration ---------------------------------------------------------------------------
@pytest.mark.slow
def test_interval_coverage_is_calibrated():
    """Over 20 noise seeds the z-scores (estimate − truth)/stderr have unit spread and the 95 % intervals
    cover the truth about 95 % of the time: the intervals are neither optimistic nor padded."""
    case = _CASES["friction.viscous"]
    z = []
    covered = 0
    for seed in range(20):
        result, truth, _ = _fit(case, noisy=True, seed=1000 + 10 * seed)
        assert result.success, result.message
        for e in result.estimates:
            z.append((e.value - truth[e.name]) / e.stderr)
            lo, hi = e.interval95
            covered += lo <= truth[e.name] <= hi
    z = np.array(z)
    assert 0.7 < z.std() < 1.35, z
    assert abs(z.mean()) < 0.6, z
    assert covered >= 0.85 * z.size, (covered, z.size)


# --- multiple vs single shooting -------------------------------------------------------------------------
def test_multiple_and_single_shooting_agree_on_the_2dof_newton_model():
    case = Case("trms.newton", {"name": "trms.newton"},
                {"b_v": 0.008, "b_h": 0.006, "k_cable": 0.0025, "k_fvp": 1.7e-5, "fc_h": 0.0008},
                {"b_v": 0.01, "b_h": 0.01, "k_cable": 0.002, "k_fvp": 1.62e-5},
                (({"u_v": _sine(1.0, 0.5), "u_h": _sine(2.0, 0.2)}, None),
                 ({"u_v": {"type": "square", "amplitude": 1.0, "frequency": 0.2},
                   "u_h": {"type": "square", "amplitude": 3.0, "frequency": 0.1}}, None)),
                {"alpha_v": 1e-3, "alpha_h": 1e-3}, duration=15.0, x0_free=("alpha_v", "alpha_h"))
    _CASES[case.id] = case
    ms, truth, _ = _fit(case, noisy=True, method="multiple_shooting")
    ss, _, _ = _fit(case, noisy=True, method="single_shooting")
    assert ms.success and ss.success, (ms.message, ss.message)
    assert ms.method == "multiple_shooting" and ss.method == "single_shooting"
    for a, b in zip(ms.estimates, ss.estimates):
        assert a.name == b.name
        assert abs(a.value - b.value) <= 1e-6 * abs(a.value) + 1e-3 * a.stderr, (a.name, a.value, b.value)
        assert b.stderr == pytest.approx(a.stderr, rel=1e-4), a.name
        assert abs(a.value - truth[a.name]) <= Z99 * a.stderr, a.name
    assert ss.cost == pytest.approx(ms.cost, rel=1e-7)
    for fa, fb in zip(ms.experiments, ss.experiments):
        for o in fa.outputs:
            assert fb.mse[o] == pytest.approx(fa.mse[o], rel=1e-5)
        for s in fa.x0_stderr:
            assert fb.x0[s] == pytest.approx(fa.x0[s], abs=1e-3 * fa.x0_stderr[s])
    # the multiple-shooting solution is continuous: its predictions are the free run
    assert max(f.max_gap for f in ms.experiments) < 1e-6


# --- identifiability warnings --------------------------------------------------------------------------
# trms.vertical with a first-order lag actuator ω = K_w·u_lag: with forward rotation only (u_v ≥ 0)
# the thrust is F = k_fvp·K_w²·u_lag², so only k_fvp·K_w² is identifiable when ω is not measured.
CONFOUNDED = Case("confounded.thrust_speed_gain", {"name": "trms.vertical", "terms": {"actuator_main": "lag"}},
                  {"k_fvp": 1.7e-5, "K_w_m": 12.0, "b_v": 0.008},
                  {"k_fvp": 1.5e-5, "K_w_m": 12.39, "b_v": 0.01},
                  (({"u_v": _sine(2.0, 0.3, offset=3.0)}, None),
                   ({"u_v": {"type": "step", "amplitude": 4.0, "start": 1.0}}, None)),
                  {"alpha_v": 1e-3}, x0_free=("alpha_v",))
_CASES[CONFOUNDED.id] = CONFOUNDED


@pytest.mark.parametrize("noisy", [False, True], ids=["noise-free", "noisy"])
def test_identifiability_report_names_thrust_coefficient_and_speed_gain(noisy):
    result, truth, _ = _fit(CONFOUNDED, noisy=noisy)
    rep = result.identifiability
    assert rep.rank == len(rep.names) - 1
    assert len(rep.confounded) == 1, rep.sentences()
    conf = rep.confounded[0]
    assert set(conf.parameters) == {"k_fvp", "K_w_m"}
    # only k·K² is identifiable: in log coordinates the null direction is d log k = −2·d log K
    assert conf.parameters["K_w_m"] / conf.parameters["k_fvp"] == pytest.approx(-0.5, abs=1e-3)
    sentence = conf.sentence
    assert sentence in rep.sentences()
    assert "k_fvp" in sentence and "K_w_m" in sentence and "confounded" in sentence, sentence
    assert conf.combination in ("K_w_m·k_fvp^0.5", "k_fvp·K_w_m^2"), conf.combination
    assert f"only {conf.combination} is identifiable" in sentence
    est = {e.name: e for e in result.estimates}
    # no arbitrary numbers for the confounded pair ...
    for name in ("k_fvp", "K_w_m"):
        assert est[name].stderr is None and est[name].interval95 is None
        i = result.covariance_names.index(name)
        assert np.isnan(result.covariance[i, i])
    # ... but the identifiable combination and the other parameter are right
    product = est["k_fvp"].value * est["K_w_m"].value ** 2
    assert product == pytest.approx(truth["k_fvp"] * truth["K_w_m"] ** 2, rel=5e-3 if noisy else 1e-6)
    assert est["b_v"].stderr is not None
    assert abs(est["b_v"].value - truth["b_v"]) <= (Z99 * est["b_v"].stderr if noisy else 1e-6 * truth["b_v"])
    assert sentence in result.summary()


def test_trms_id_fit_writes_the_confounded_pair_into_the_run_folder(tmp_path, capsys):
    """The same warning end to end: datasets on disk, a YAML config, ``trms-id fit``, report.md/result.json."""
    model = _model(CONFOUNDED.id)
    paths = [write_dataset(ds, tmp_path / "data") for ds in _datasets(CONFOUNDED, noisy=True, seed=7)]
    config = {
        "name": "confounded",
        "model": {"name": "trms.vertical", "terms": {"actuator_main": "lag"}},
        "parameters": {p.name: ({"value": CONFOUNDED.start[p.name], "vary": True} if p.name in CONFOUNDED.start
                                else {"value": CONFOUNDED.truth.get(p.name, p.value), "vary": False})
                       for p in model.parameters if p.vary or p.name in CONFOUNDED.start},
        "data": {"outputs": ["alpha_v"], "train": [str(p) for p in paths]},
        "estimation": {"integrator": {"method": "rk4", "substeps": 2}, "noise_sigma": {"alpha_v": 1e-3},
                       "initial_states": {"default": "fixed", "alpha_v": "estimate"}},
        "report": {"plots": False},
    }
    cfg = tmp_path / "fit.yaml"
    cfg.write_text(yaml.safe_dump(config))
    run = tmp_path / "run"
    # a rank-deficient fit must not be trusted as it stands: exit 1, status "unreliable" naming the pair
    assert main(["fit", str(cfg), "--quiet", "--out", str(run)]) == 1, capsys.readouterr().err
    res = json.loads((run / "result.json").read_text())
    sentences = res["identifiability"]["sentences"]
    assert len(sentences) == 1 and "k_fvp" in sentences[0] and "K_w_m" in sentences[0], sentences
    assert "confounded" in sentences[0]
    assert sentences[0] in (run / "report.md").read_text()
    status = json.loads((run / "status.json").read_text())
    assert status["status"] == "unreliable" and sentences[0] in status["problems"], status


def test_zero_rate_output_and_coriolis_gain_are_reported_not_separable_at_one_rate():
    """models.md §4: with Ω_y constant, ν_xz·θ̇_z and (J_zz/J_xx)·Ω_y·θ̇_z force the sense axis alike."""
    base = _CASES["gyro.anisoelastic"]
    case = Case("confounded.zro", base.model, base.truth,
                {"omega_xn": W_N * 0.99, "Q_x": 100.0, "J_zz": 2e-13, "nu_xz": 0.0},
                (({"rate_x": 0.0, "rate_y": 1.0}, None),), base.sigma, dt=base.dt, duration=base.duration)
    _CASES[case.id] = case
    result, truth, _ = _fit(case, noisy=True)
    names = [set(c.parameters) for c in result.identifiability.confounded]
    assert {"J_zz", "nu_xz"} in names, result.identifiability.sentences()
    est = {e.name: e for e in result.estimates}
    assert est["J_zz"].stderr is None and est["nu_xz"].stderr is None
    # the resonator itself is still identified
    for name in ("omega_xn", "Q_x"):
        assert abs(est[name].value - truth[name]) <= Z99 * est[name].stderr, name
