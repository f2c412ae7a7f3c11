"""Tests of the estimator: recovery, method agreement, derivatives, uncertainty, identifiability, errors."""

from __future__ import annotations

import json
import math
import pickle
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from trms_id.errors import EstimationError
from trms_id.data import Dataset
from trms_id.integrators import IntegratorOptions
from trms_id.models.base import ModelBuilder, System
from trms_id.models.registry import build_model, load_system_file
from trms_id.simulation import simulate
from trms_id.estimation import (EstimationOptions, EstimationProblem, Experiment, IterationInfo, estimate,
                                free_run, metrics)
from trms_id.estimation.uncertainty import Entry, analyse, monomial

ROOT = Path(__file__).resolve().parents[1]


# --- small test systems ----------------------------------------------------------------------------
class MassSpringDamper(System):
    """m·ẍ = F − k·x − c·ẋ, optionally written as a DAE with the acceleration as algebraic variable."""

    name = "test.msd"
    description = "mass-spring-damper"

    def __init__(self, dae: bool = False) -> None:
        self.dae = dae

    def equations(self, b: ModelBuilder, options) -> None:
        x = b.state("x", "m", "position")
        v = b.state("v", "m/s", "velocity")
        f = b.input("F", "N", "applied force")
        m = b.parameter("m", 2.0, 0.1, 100.0, unit="kg", description="mass", source="test truth")
        k = b.parameter("k", 30.0, 0.0, 1e4, unit="N/m", description="stiffness", source="test truth")
        c = b.parameter("c", 1.5, 0.0, 100.0, unit="N·s/m", description="damping", source="test truth")
        b.derivative("x", v)
        if self.dae:
            a = b.algebraic("a", "m/s^2", "acceleration")
            b.residual("a", m * a - (f - k * x - c * v))
            b.derivative("v", a)
        else:
            b.derivative("v", (f - k * x - c * v) / m)
        b.output("x", x, "m", "position")


class ProductDecay(System):
    """ẋ = −a·b²·x + u: a and b enter only through a·b² (structurally non-identifiable)."""

    name = "test.product"

    def equations(self, b: ModelBuilder, options) -> None:
        x = b.state("x", "-", initial=1.0)
        u = b.input("u")
        a = b.parameter("a", 2.0, 0.01, 100.0)
        bb = b.parameter("b", 1.5, 0.01, 100.0)
        b.derivative("x", -a * bb ** 2 * x + u)
        b.output("x", x)


def _msd_data(model, x0, seed, T=10.0, dt=0.01, noise=1e-3, p=None, integrator=None):
    t = np.arange(0.0, T, dt)
    rng = np.random.default_rng(seed)
    u = 5.0 * np.sin(2 * np.pi * 0.7 * t + seed) + 3.0 * np.sign(np.sin(2 * np.pi * 0.23 * t + 0.1))
    sim = simulate(model, t, u[:, None], p, x0, integrator)
    return t, u, sim["x"] + noise * rng.normal(size=t.size)


def _msd_experiments(model, noise=1e-3, T=10.0, dt=0.01, integrator=None):
    exps = []
    for i, x0 in enumerate(({"x": 0.3, "v": 0.0}, {"x": -0.2, "v": 1.0})):
        t, u, y = _msd_data(model, x0, i, T=T, dt=dt, noise=noise, integrator=integrator)
        exps.append(Experiment(f"run{i}", t, u, y, ("x",), x0={"x": 0.0}))
    return exps


MSD_TRUTH = {"m": 2.0, "k": 30.0, "c": 1.5}
MSD_GUESS = {"m": 3.0, "k": 20.0, "c": 1.0}
EMPS_TRUTH = {"M": 95.0, "Fv": 203.5, "Fc": 20.2, "offset": 3.2}
EMPS_GUESS = {"M": 70.0, "Fv": 150.0, "Fc": 30.0, "offset": 0.0}


@pytest.fixture(scope="module")
def emps():
    return build_model(load_system_file(ROOT / "configs" / "models" / "emps.py"))


@pytest.fixture(scope="module")
def msd():
    return build_model(MassSpringDamper())


def _emps_experiment(model, noise, seed=0):
    dt = 0.002  # 500 Hz: the smoothed Coulomb term (width 1e-3 m/s) is stiff near zero velocity
    t = np.arange(0.0, 10.0, dt)
    u = 1.5 * np.sin(2 * np.pi * 0.3 * t) + 0.5 * np.sin(2 * np.pi * 1.1 * t)
    sim = simulate(model, t, u[:, None], EMPS_TRUTH)
    y = sim["q"] + noise * np.random.default_rng(seed).normal(size=t.size)
    return Experiment("emps_open_loop", t, u, y, ("q",))


# --- recovery ---------------------------------------------------------------------------------------
def test_emps_noise_free_recovers_friction_parameters_exactly(emps):
    exp = _emps_experiment(emps, noise=0.0)
    res = estimate(emps, exp, emps.parameters.with_values(EMPS_GUESS), EstimationOptions(tol=1e-10))
    assert res.success, res.message
    for name, truth in EMPS_TRUTH.items():
        assert res.values[name] == pytest.approx(truth, rel=1e-6, abs=1e-6), name
    assert res.cost < 1e-10


def test_emps_noisy_truth_inside_99_percent_interval_and_stderr_matches_finite_differences(emps):
    sigma = 2e-4
    exp = _emps_experiment(emps, noise=sigma, seed=1)
    res = estimate(emps, exp, emps.parameters.with_values(EMPS_GUESS))
    assert res.success, res.message
    iv = res.interval(0.99)
    for name, truth in EMPS_TRUTH.items():
        lo, hi = iv[name]
        assert lo < truth < hi, (name, lo, truth, hi)
    # Residual variance estimate: weights are 1/var(q), so sigma2 ≈ sigma² / var(q).
    assert res.sigma2 == pytest.approx(sigma ** 2 / np.var(exp.y), rel=0.05)
    # Independent check of the covariance: central finite differences of the free run.
    names = list(res.covariance_names)
    fitted = res.parameters.value_dict()
    x0 = dict(res.experiments[0].x0)
    w = 1.0 / np.var(exp.y)
    cols = []
    for name in names + ["q", "v"]:
        h = 1e-6 * max(abs(fitted.get(name, x0.get(name, 0.0))), 1e-3)
        ys = []
        for sgn in (1, -1):
            p, xx = dict(fitted), dict(x0)
            (p if name in p else xx)[name] = (p if name in p else xx)[name] + sgn * h
            ys.append(free_run(emps, exp, p, xx)["q"])
        cols.append(np.sqrt(w) * (ys[0] - ys[1]) / (2 * h))
    J = np.column_stack(cols)
    r = np.sqrt(w) * (free_run(emps, exp, fitted, x0)["q"] - exp.y[:, 0])
    s2 = r @ r / (r.size - J.shape[1])
    cov = s2 * np.linalg.inv(J.T @ J)
    for k, name in enumerate(names):
        # the Gauss–Newton formula σ̂²(JᵀJ)⁻¹ is what the finite differences check (the reported stderr is
        # HAC by default, floored at this value)
        gn = {e.name: e.stderr_gauss_newton for e in res.estimates}
        assert gn[name] == pytest.approx(math.sqrt(cov[k, k]), rel=0.02), name
        assert res.stderr[name] >= gn[name] * (1 - 1e-9), name


def test_msd_noise_free_two_experiments_recover_parameters_and_initial_states_exactly(msd):
    exps = _msd_experiments(msd, noise=0.0, T=5.0)
    res = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS), EstimationOptions(tol=1e-10))
    assert res.success, res.message
    for name, truth in MSD_TRUTH.items():
        assert res.values[name] == pytest.approx(truth, rel=1e-7), name
    for fit, truth in zip(res.experiments, ({"x": 0.3, "v": 0.0}, {"x": -0.2, "v": 1.0})):
        for s, v in truth.items():
            assert fit.x0[s] == pytest.approx(v, abs=1e-8), (fit.name, s)
        assert fit.max_gap < 1e-8


def test_msd_two_experiments_share_parameters_with_own_initial_states(msd):
    exps = _msd_experiments(msd, noise=1e-3)
    res = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS))
    assert res.success, res.message
    iv = res.interval(0.99)
    for name, truth in MSD_TRUTH.items():
        assert iv[name][0] < truth < iv[name][1], name
    truths = ({"x": 0.3, "v": 0.0}, {"x": -0.2, "v": 1.0})
    for fit, truth in zip(res.experiments, truths):
        for s, v in truth.items():
            assert abs(fit.x0[s] - v) < 3.0 * fit.x0_stderr[s], (fit.name, s)
        # free run of the fitted model reproduces the data to the noise level
        assert fit.mse["x"] == pytest.approx(1e-6, rel=0.15)
    # cost is 1/2 Σ w r² with the pooled default weight 1/var(y)
    w = 1.0 / np.var(np.concatenate([e.y[:, 0] for e in exps]))
    mse_cost = 0.5 * w * sum(f.mse["x"] * e.n for f, e in zip(res.experiments, exps))
    assert res.cost == pytest.approx(mse_cost, rel=1e-6)
    assert res.n_residuals == sum(e.n for e in exps)


def test_a_long_record_gets_a_longer_shooting_interval_and_the_same_fit(msd, caplog):
    """max_nodes caps the node count (the KKT ordering grows faster than linearly with it); the fit is the
    same optimum with fewer nodes."""
    import logging

    from trms_id.estimation import EstimationProblem
    from trms_id.estimation.options import effective_shooting_interval

    exps = _msd_experiments(msd, noise=1e-3)
    n = sum(e.n for e in exps)
    capped = EstimationOptions(shooting_interval=5, max_nodes=max(1, n // 40), tol=1e-10)
    assert effective_shooting_interval(capped, n) == -(-n // capped.max_nodes) > 5
    assert effective_shooting_interval(EstimationOptions(shooting_interval=5), n) == 5
    guess = msd.parameters.with_values(MSD_GUESS)
    with caplog.at_level(logging.INFO, logger="trms_id.estimation.problem"):
        prob = EstimationProblem(msd, exps, guess, capped)
    assert prob._interval == effective_shooting_interval(capped, n)
    assert f"shooting interval {prob._interval} samples (configured 5)" in caplog.text
    a = estimate(msd, exps, guess, capped)
    b = estimate(msd, exps, guess, EstimationOptions(shooting_interval=5, tol=1e-10))
    assert a.success and b.success
    for name in MSD_TRUTH:
        assert a.values[name] == pytest.approx(b.values[name], rel=1e-6)


# --- agreement between methods -----------------------------------------------------------------------
def test_multiple_and_single_shooting_agree(msd):
    exps = _msd_experiments(msd, noise=1e-3)
    guess = msd.parameters.with_values(MSD_GUESS)
    ms = estimate(msd, exps, guess, EstimationOptions(method="multiple_shooting", tol=1e-10))
    ss = estimate(msd, exps, guess, EstimationOptions(method="single_shooting", tol=1e-10))
    assert ms.success and ss.success
    for name in MSD_TRUTH:
        assert ms.values[name] == pytest.approx(ss.values[name], rel=1e-6)
        assert ms.stderr[name] == pytest.approx(ss.stderr[name], rel=1e-4)
    assert ms.cost == pytest.approx(ss.cost, rel=1e-8)
    for a, b in zip(ms.experiments, ss.experiments):
        for s in ("x", "v"):
            assert a.x0[s] == pytest.approx(b.x0[s], rel=1e-5, abs=1e-8)


@pytest.mark.parametrize("method", ["multiple_shooting", "single_shooting"])
def test_exact_and_gauss_newton_hessians_reach_the_same_optimum(msd, method):
    exps = _msd_experiments(msd, noise=1e-3, T=4.0)
    res = {h: estimate(msd, exps, msd.parameters.with_values(MSD_GUESS),
                       EstimationOptions(method=method, hessian=h, exact_fallback=False, tol=1e-11))
           for h in ("gauss-newton", "exact")}
    assert all(r.success for r in res.values()), [r.message for r in res.values()]
    gn, ex = res["gauss-newton"], res["exact"]
    assert "exact Hessian" not in gn.message  # pure Gauss-Newton all the way
    for name in MSD_TRUTH:
        assert gn.values[name] == pytest.approx(ex.values[name], rel=1e-7), name
    assert ex.cost == pytest.approx(gn.cost, rel=1e-9)


def _emps_short(emps):
    exp = _emps_experiment(emps, noise=2e-4, seed=2)
    return Experiment(exp.name, exp.t[:2500], exp.u[:2500], exp.y[:2500], exp.outputs)


def test_gauss_newton_stall_on_coulomb_friction_switches_to_the_exact_hessian(emps):
    # Multiple shooting through the smoothed Coulomb law (width 1e-3 m/s): near the optimum the
    # neglected constraint curvature makes pure Gauss-Newton cycle between two iterates.
    exp = _emps_short(emps)
    guess = emps.parameters.with_values({"M": 85.0, "Fv": 190.0, "Fc": 22.0, "offset": 1.0})
    pure = estimate(emps, exp, guess, EstimationOptions(exact_fallback=False, max_iter=40, fallback=False))
    hybrid = estimate(emps, exp, guess, EstimationOptions(on_stall="exact"))
    exact = estimate(emps, exp, guess, EstimationOptions(hessian="exact"))
    assert not pure.success and pure.status == "Maximum_Iterations_Exceeded"
    assert [ph.method for ph in pure.starts[0].phases] == ["multiple_shooting"]
    assert hybrid.success and "exact Hessian from iteration" in hybrid.message
    assert exact.success
    for name in EMPS_TRUTH:
        assert abs(hybrid.values[name] - exact.values[name]) < 1e-3 * exact.stderr[name], name
    # a cost change of 1/2 corresponds to one standard error; 1e-9 is numerically "the same"
    assert hybrid.cost == pytest.approx(exact.cost, abs=1e-9)
    # With the shooting fallback (the default) the cycling Gauss-Newton multiple-shooting estimate is
    # refined by single shooting, which converges to the same optimum.
    rescued = estimate(emps, exp, guess, EstimationOptions(exact_fallback=False, max_iter=40))
    phases = rescued.starts[0].phases
    assert [ph.method for ph in phases] == ["multiple_shooting", "single_shooting"]
    assert phases[0].status == "Maximum_Iterations_Exceeded" and phases[1].success and phases[1].accepted
    assert rescued.success and "continued by single shooting" in rescued.message
    assert rescued.cost == pytest.approx(exact.cost, rel=1e-7)


def test_serial_and_threaded_interval_maps_give_identical_fits(msd):
    exps = _msd_experiments(msd, noise=1e-3, T=3.0)
    guess = msd.parameters.with_values(MSD_GUESS)
    a = estimate(msd, exps, guess, EstimationOptions(threads=1))
    b = estimate(msd, exps, guess, EstimationOptions(threads=2))
    assert a.iterations == b.iterations
    for name in MSD_TRUTH:
        assert a.values[name] == b.values[name]


# --- derivatives against CasADi's own AD ---------------------------------------------------------------
def _reference_derivatives(nlp, w, lam_f, lam_g):
    ws, f, g, r = nlp.symbolic()
    lam = ca.MX.sym("lam", g.numel())
    lag = lam_f * f + (ca.dot(lam, g) if g.numel() else 0)
    jr = ca.jacobian(r, ws)
    fun = ca.Function("ref", [ws, lam], [f, g, ca.gradient(f, ws), ca.jacobian(g, ws),
                                         lam_f * ca.mtimes(jr.T, jr) / nlp.n_res, ca.hessian(lag, ws)[0]])
    return [np.asarray(ca.densify(v)) for v in fun(w, lam_g)]


def _dense(sp, nz):
    return np.asarray(ca.densify(ca.DM(sp, nz)))


@pytest.mark.parametrize("method", ["multiple_shooting", "single_shooting"])
def test_structured_derivatives_match_casadi_ad(msd, method):
    # 37 samples with 5-sample intervals: a partial last interval (2 samples) in each experiment.
    exps = [Experiment(e.name, e.t[:37], e.u[:37], e.y[:37], e.outputs, e.x0)
            for e in _msd_experiments(msd, noise=1e-3, T=1.0)]
    opts = EstimationOptions(method=method, shooting_interval=5)
    prob = {h: EstimationProblem(msd, exps, msd.parameters.with_values(MSD_GUESS),
                                 EstimationOptions(method=method, shooting_interval=5, hessian=h))
            for h in ("gauss-newton", "exact")}
    for p in prob.values():
        p.build()
    nlp = prob["gauss-newton"]._nlp
    rng = np.random.default_rng(5)
    w0, _, _ = prob["gauss-newton"]._initial_point(prob["gauss-newton"]._nlp, np.array([MSD_GUESS[n] for n in ("m", "k", "c")]), True)
    w = w0 + 0.05 * rng.normal(size=w0.size)
    lam_f, lam_g = 0.7, rng.normal(size=nlp.m)
    f_ref, g_ref, grad_ref, jac_ref, hgn_ref, hex_ref = _reference_derivatives(nlp, w, lam_f, lam_g)
    f, g = nlp.nominal(w)
    assert f == pytest.approx(f_ref.item(), rel=1e-12)
    np.testing.assert_allclose(g, g_ref.ravel(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(nlp.derivatives(w)["grad"], grad_ref.ravel(), rtol=1e-9, atol=1e-12)
    if nlp.m:
        jnz = np.zeros(nlp.jac_sparsity.nnz())
        nlp._jacobian(jnz)
        np.testing.assert_allclose(_dense(nlp.jac_sparsity, jnz), jac_ref, rtol=1e-9, atol=1e-12)
    for h, ref in (("gauss-newton", hgn_ref), ("exact", hex_ref)):
        n2 = prob[h]._nlp
        hnz = np.zeros(n2.hess_sparsity.nnz())
        n2._hessian(w, lam_f, lam_g, hnz)
        np.testing.assert_allclose(_dense(n2.hess_sparsity, hnz), np.triu(ref), rtol=1e-8, atol=1e-10, err_msg=h)
    assert opts.shooting_interval == 5


class EncoderMsd(MassSpringDamper):
    """The mass-spring-damper measured by an encoder: counts = gain·x + offset."""

    name = "test.msd_encoder"

    def equations(self, b: ModelBuilder, options) -> None:
        super().equations(b, options)
        gain = b.constant("gain", 1000.0, unit="count/m", description="encoder gain", source="test")
        b.output("counts", gain * b["x"] + 5.0, "count", "encoder reading")


def test_nodes_start_from_affinely_measured_states_and_smoothed_rates():
    model = build_model(EncoderMsd())
    t = np.arange(0.0, 4.0, 0.001)
    u = 5.0 * np.sin(2 * np.pi * 0.7 * t)
    sim = simulate(model, t, u[:, None], None, {"x": 0.1})
    y = sim["counts"] + 1.0 * np.random.default_rng(3).normal(size=t.size)  # 1 count = 1 mm noise
    exp = Experiment("enc", t, u, y, ("counts",))
    prob = EstimationProblem(model, exp, model.parameters.with_values(MSD_GUESS))
    prob.build()
    w0, _, _ = prob._initial_point(prob._nlp, np.array([MSD_GUESS[n] for n in ("m", "k", "c")]), True)
    nodes = prob._nlp.nodes(w0, 0).reshape(-1, 2) * prob._x_scale
    samples = prob._grids[0].node_samples
    np.testing.assert_allclose(nodes[:, 0], (y[samples] - 5.0) / 1000.0)       # x from the counts
    v_err = nodes[:, 1] - sim["v"][samples]                                      # v from smoothed slopes
    assert np.sqrt(np.mean(v_err ** 2)) < 0.1 * np.sqrt(np.mean(sim["v"] ** 2))
    res = prob.solve()
    iv = res.interval(0.99)
    for name, truth in MSD_TRUTH.items():
        assert iv[name][0] < truth < iv[name][1], name


# --- identifiability -------------------------------------------------------------------------------------
def test_product_of_parameters_is_reported_as_confounded():
    model = build_model(ProductDecay())
    t = np.arange(0.0, 5.0, 0.01)
    u = np.sin(2 * np.pi * 0.5 * t)
    y = simulate(model, t, u[:, None])["x"] + 1e-3 * np.random.default_rng(0).normal(size=t.size)
    exp = Experiment("decay", t, u, y, ("x",), x0_free="none")
    res = estimate(model, exp, model.parameters.with_values({"a": 1.0, "b": 1.0}))
    rep = res.identifiability
    assert not rep.identifiable and rep.rank == 1
    (conf,) = rep.confounded
    assert set(conf.parameters) == {"a", "b"}
    assert conf.combination == "a·b^2"
    assert conf.sentence == "a and b are confounded: only a·b^2 is identifiable"
    assert res.stderr["a"] is None and res.stderr["b"] is None
    assert res.interval95["a"] is None
    # the identifiable combination itself is fitted correctly
    assert res.values["a"] * res.values["b"] ** 2 == pytest.approx(2.0 * 1.5 ** 2, rel=2e-3)
    assert "only a·b^2 is identifiable" in res.summary()


def test_identifiability_analysis_on_a_known_jacobian():
    # Columns: p1, p2 = 2·p1 in relative coordinates (p1·p2² invariant would be (2,-1)), p3 independent.
    rng = np.random.default_rng(1)
    base = rng.normal(size=(200, 2))
    jrel = np.column_stack([base[:, 0], 0.5 * base[:, 0], base[:, 1]])   # d r / d log p
    values = np.array([2.0, 4.0, 1.0])
    scale = np.array([1.0, 1.0, 1.0])
    J = jrel / (values / scale)   # scaled-coordinate Jacobian
    entries = [Entry(n, v, s, True) for n, v, s in zip(("p1", "p2", "p3"), values, scale)]
    unc = analyse(J.T @ J, ssr=2.0, n_res=200, entries=entries)
    (conf,) = unc.report.confounded
    assert set(conf.parameters) == {"p1", "p2"}
    # invariant: moving log p1 by +1 and log p2 by −2 leaves the outputs unchanged → p1^2·p2 ... check:
    # d log y = 1·dlog p1 + 0.5·dlog p2 = 0 along (1, −2); invariant combination p1·p2^0.5.
    assert conf.combination == "p1·p2^0.5"
    assert unc.identifiable.tolist() == [False, False, True]
    assert math.isfinite(unc.stderr[2]) and math.isnan(unc.stderr[0])
    assert monomial(["a", "b"], [1.0, -1.0]) == "a/b"


# --- failures and errors -----------------------------------------------------------------------------------
def test_solver_failure_is_a_result_not_an_exception(msd):
    exps = _msd_experiments(msd, noise=1e-3, T=3.0)
    res = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS), EstimationOptions(max_iter=1))
    assert res.success is False
    assert res.status == "Maximum_Iterations_Exceeded"
    assert "Maximum_Iterations_Exceeded" in res.message
    assert set(res.parameters.names) == {"m", "k", "c"}
    assert all(math.isfinite(v) for v in res.values.values())
    json.dumps(res.to_dict(), allow_nan=False)


def test_bad_inputs_raise_estimation_error_naming_the_field(msd):
    t = np.arange(0.0, 1.0, 0.01)
    u = np.zeros(t.size)
    y = np.zeros(t.size)
    good = Experiment("e", t, u, y, ("x",))
    cases = [
        (lambda: Experiment("e", t, u, np.zeros((t.size, 2)), ("x",)), r"experiment 'e': field y has shape"),
        (lambda: Experiment("e", t, u, np.where(t > 0.5, np.nan, y), ("x",)), r"field y column 'x' contains NaN"),
        (lambda: Experiment("e", t, np.full(t.size, np.inf), y, ("x",)), r"field u contains NaN or inf"),
        (lambda: Experiment("e", t ** 2, u, y, ("x",)), r"field t must be uniform"),
        (lambda: Experiment("e", t, u, y, ()), r"field outputs is empty"),
        (lambda: Experiment("e", t, u, y, ("x",), x0={"x": "a"}), r"field x0\['x'\] is not a number"),
        (lambda: EstimationProblem(msd, Experiment("e", t, u, y, ("pos",))), r"field outputs names unknown output 'pos'"),
        (lambda: EstimationProblem(msd, Experiment("e", t, np.zeros((t.size, 2)), y, ("x",))), r"field u has 2 column"),
        (lambda: EstimationProblem(msd, Experiment("e", t, u, y, ("x",), x0={"z": 1.0})), r"field x0 names unknown state 'z'"),
        (lambda: EstimationProblem(msd, Experiment("e", t, u, y, ("x",), x0_free=("x", "w"))),
         r"field x0_free names unknown state 'w'"),
        (lambda: EstimationProblem(msd, [good, good]), r"experiment name 'e' used twice"),
        # (with free initial states the same problem is an initial-state-only fit, which is allowed)
        (lambda: EstimationProblem(msd, [Experiment("e", t, u, y, ("x",), x0_free="none")],
                                   msd.parameters.updated("m", vary=False).updated("k", vary=False)
                                   .updated("c", vary=False)), r"no free parameter .* and no estimated initial state"),
        (lambda: EstimationProblem(msd, [good], {"mass": 1.0}), r"has no parameter 'mass'"),
        (lambda: EstimationProblem(msd, [good], {"m": 1000.0}), r"parameters: .*outside its bounds"),
        (lambda: EstimationProblem(msd, [good], None, EstimationOptions(output_weights={"v": 1.0})),
         r"options.output_weights.v: not a measured output"),
        (lambda: EstimationOptions(method="shooting"), r"options.method: unknown method 'shooting'"),
        (lambda: EstimationOptions(hessian="bfgs"), r"options.hessian"),
        (lambda: EstimationOptions(shooting_interval=0), r"options.shooting_interval: must be a positive integer"),
        (lambda: EstimationOptions(noise_sigma={"x": -1.0}), r"options.noise_sigma.x: must be a positive number"),
        (lambda: EstimationOptions.from_mapping({"metod": "x"}), r"estimation.metod: unknown estimation option"),
        (lambda: EstimationProblem(msd, []), r"at least one experiment"),
        (lambda: EstimationProblem("msd", [good]), r"model must be a trms_id Model"),
    ]
    for make, pattern in cases:
        with pytest.raises(EstimationError, match=pattern):
            make()


def test_experiment_from_dataset_uses_model_names(msd):
    t = np.arange(0.0, 1.0, 0.01)
    ds = Dataset("bench", t, {"F": np.sin(t), "x": 0.1 + 0 * t, "v": 0.2 + 0 * t})
    exp = Experiment.from_dataset(ds, msd)
    assert exp.outputs == ("x",) and exp.u.shape == (t.size, 1)
    assert exp.x0 == {"x": pytest.approx(0.1), "v": pytest.approx(0.2)}
    with pytest.raises(EstimationError, match=r"experiment 'bench': field u: .*missing column 'F'"):
        Experiment.from_dataset(Dataset("bench", t, {"x": t}), msd)


# --- options and reporting ------------------------------------------------------------------------------------
def test_progress_callback_reports_every_iteration_cheaply(msd):
    exps = _msd_experiments(msd, noise=1e-3)
    guess = msd.parameters.with_values(MSD_GUESS)
    seen: list[IterationInfo] = []
    prob = EstimationProblem(msd, exps, guess)
    res = prob.solve(progress=seen.append)
    assert [i.iteration for i in seen] == list(range(res.iterations + 1))
    assert all(math.isfinite(i.objective) and i.inf_pr >= 0 and i.inf_du >= 0 for i in seen)
    assert seen[-1].objective == pytest.approx(res.cost, rel=1e-9)
    assert seen[-1].inf_pr < 1e-6
    # overhead of the callback: same problem with and without (printed, not asserted)
    prob2 = EstimationProblem(msd, exps, guess)
    t0 = time.perf_counter()
    prob2.solve()
    t_plain = time.perf_counter() - t0
    t0 = time.perf_counter()
    prob2.solve(progress=lambda info: None)
    t_cb = time.perf_counter() - t0
    print(f"\nprogress callback overhead: {t_cb - t_plain:+.4f} s over {res.iterations} iterations")


@pytest.mark.parametrize("exc", [ValueError, KeyboardInterrupt])
def test_a_failing_progress_callback_stops_the_solve_and_reraises(msd, exc):
    exps = _msd_experiments(msd, noise=1e-3, T=2.0)
    seen = []

    def boom(info):
        seen.append(info.iteration)
        if info.iteration == 2:
            raise exc("stop")

    with pytest.raises(exc, match="stop"):
        estimate(msd, exps, msd.parameters.with_values(MSD_GUESS), progress=boom)
    assert seen == [0, 1, 2]


def test_multistart_records_every_start_and_keeps_the_best(msd):
    exps = _msd_experiments(msd, noise=1e-3, T=4.0)
    res = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS), EstimationOptions(multistart=3, seed=7))
    assert len(res.starts) == 3
    assert res.starts[0].initial == MSD_GUESS
    assert res.starts[1].initial != res.starts[2].initial
    for s in res.starts:
        for name, v in s.initial.items():
            p = msd.parameters[name]
            assert p.lower <= v <= p.upper
    ok = [s.cost for s in res.starts if s.success]
    assert res.cost == pytest.approx(min(ok))
    again = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS), EstimationOptions(multistart=3, seed=7))
    assert [s.initial for s in again.starts] == [s.initial for s in res.starts]


def test_parameter_pushed_against_a_bound_is_flagged(emps):
    exp = _emps_experiment(emps, noise=2e-4)
    params = emps.parameters.with_values(EMPS_GUESS).updated("Fc", upper=15.0, value=10.0)
    res = estimate(emps, exp, params)
    est = {e.name: e for e in res.estimates}
    assert est["Fc"].at_bound and est["Fc"].value == pytest.approx(15.0, abs=1e-3)
    assert not est["M"].at_bound
    assert "AT BOUND" in res.summary()


def test_noise_sigma_sets_the_weights(msd):
    exps = _msd_experiments(msd, noise=1e-3, T=4.0)
    res = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS), EstimationOptions(noise_sigma={"x": 1e-3}))
    # with the true noise level as weight the residual variance estimate is ≈ 1
    assert res.sigma2 == pytest.approx(1.0, rel=0.1)
    assert res.cost == pytest.approx(0.5 * res.n_residuals, rel=0.1)


def test_result_is_json_safe_and_summarises(msd):
    exps = _msd_experiments(msd, noise=1e-3, T=3.0)
    res = estimate(msd, exps, msd.parameters.with_values(MSD_GUESS))
    d = json.loads(json.dumps(res.to_dict(trajectories=True), allow_nan=False))
    assert d["success"] is True and d["estimates"][0]["name"] == "m"
    assert len(d["experiments"][0]["free_run"]["x"]) == exps[0].n
    assert d["correlation"]["matrix"][0][0] == pytest.approx(1.0)
    text = res.summary()
    for name in ("m", "k", "c", "run0", "NRMSE"):
        assert name in text
    # results and options travel to worker processes (fleets): they must pickle
    again = pickle.loads(pickle.dumps(res))
    assert again.values == res.values and again.summary() == text
    opts = EstimationOptions(noise_sigma={"x": 1e-3}, ipopt_options={"mu_strategy": "adaptive"})
    assert pickle.loads(pickle.dumps(opts)) == opts


def test_metrics_against_hand_computed_values():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    ys = y + np.array([0.1, -0.1, 0.1, -0.1])
    m = metrics(y, ys, ["pos"])["pos"]
    assert m["mse"] == pytest.approx(0.01)
    assert m["nrmse"] == pytest.approx(0.1 / np.std(y))
    assert m["fit_percent"] == pytest.approx(100 * (1 - 0.2 / np.sqrt(5.0)))


# --- DAE models ---------------------------------------------------------------------------------------------
def test_dae_model_fits_like_the_ode_with_rk4_and_collocation(msd):
    dae = build_model(MassSpringDamper(dae=True))
    assert dae.is_dae
    exps = _msd_experiments(msd, noise=1e-3, T=4.0)
    guess = {"m": 3.0, "k": 20.0, "c": 1.0}
    ode_fit = estimate(msd, exps, msd.parameters.with_values(guess))
    dae_fit = estimate(dae, exps, dae.parameters.with_values(guess))
    for name in MSD_TRUTH:
        assert dae_fit.values[name] == pytest.approx(ode_fit.values[name], rel=1e-9)
    # IDAS and collocation keep the algebraic variable (MX interval functions); short records.
    short = [Experiment(e.name, e.t[:60], e.u[:60], e.y[:60], e.outputs, e.x0) for e in exps]
    rk = estimate(dae, short, dae.parameters.with_values(guess))
    for method, rel in (("collocation", 2e-3), ("idas", 1e-4)):
        fit = estimate(dae, short, dae.parameters.with_values(guess),
                       EstimationOptions(integrator=IntegratorOptions(method=method, substeps=2)))
        assert fit.success, (method, fit.message)
        for name in MSD_TRUTH:
            # same data, two discretisations of the same DAE: agreement to discretisation error,
            # far below the statistical uncertainty
            assert fit.values[name] == pytest.approx(rk.values[name], rel=rel), (method, name)
            assert abs(fit.values[name] - rk.values[name]) < 0.05 * rk.stderr[name]


# --- performance sanity -------------------------------------------------------------------------------------
def test_performance_30s_at_100hz_second_order_fit(msd):
    t = np.arange(0.0, 30.0, 0.01)
    u = 5.0 * np.sin(2 * np.pi * 0.7 * t) + 3.0 * np.sign(np.sin(2 * np.pi * 0.23 * t))
    y = simulate(msd, t, u[:, None], None, {"x": 0.1})["x"] + 1e-3 * np.random.default_rng(4).normal(size=t.size)
    exp = Experiment("long", t, u, y, ("x",))
    res = estimate(msd, exp, msd.parameters.with_values(MSD_GUESS))
    assert res.success
    print(f"\n30 s @ 100 Hz MSD: build {res.wall_time_build:.3f} s, solve {res.wall_time_solve:.3f} s "
          f"({res.iterations} iterations), analysis {res.wall_time_analysis:.3f} s")


def test_small_well_determined_value_near_a_zero_bound_is_not_flagged():
    # Coulomb friction 0.5 N inside [0, 1e4], started at 0: the relative rule alone (1e-4 of the bound scale)
    # would call it "at bound" (within 1 N of 0); it is 0.5 N away from 0 with a much smaller standard error.
    from trms_id.models.registry import build_model, load_system_file
    from trms_id.data.synthetic import make_synthetic

    emps = build_model(load_system_file(Path(__file__).resolve().parents[1] / "configs" / "models" / "emps.py"))
    ds = make_synthetic(emps, inputs={"u": {"type": "sine", "amplitude": 1.0, "frequency": 0.5}},
                        true_params={"Fc": 0.5}, duration=6.0, dt=0.01, noise={"q": {"sigma": 1e-5}}, seed=4)
    exp = Experiment.from_dataset(ds, emps)
    params = emps.parameters.with_values({"Fc": 0.0})
    res = estimate(emps, [exp], params, EstimationOptions(noise_sigma={"q": 1e-5}))
    fc = {e.name: e for e in res.estimates}["Fc"]
    assert res.success and fc.stderr is not None and fc.stderr < 0.1
    assert fc.value == pytest.approx(0.5, abs=4 * fc.stderr)
    assert not fc.at_bound


def test_a_warm_start_is_not_pushed_off_its_bound():
    """A continuation starts where the stopped fit ended, often with parameters at bounds: with
    ``warm_start`` IPOPT's first iterate is that point (its cost is the free-run cost there), while its cold
    default moves it first (1 % bound push), which on the measured helicopter landed on a diverging free run."""
    from pathlib import Path

    from trms_id.data.synthetic import make_synthetic
    from trms_id.discovery import ModelSpec
    from trms_id.estimation import free_run
    from trms_id.estimation.options import warm_start
    from trms_id.models.registry import load_system_file

    model = ModelSpec(load_system_file(Path(__file__).resolve().parent / "models" / "first_order.py")).build()
    ds = make_synthetic(model, inputs={"u": [{"type": "square", "amplitude": 1.0, "frequency": 0.2}]},
                        true_params={"K": 2.0, "T": 0.5, "b": 0.3}, duration=10.0, dt=0.05,
                        noise={"y": {"sigma": 0.01}}, seed=2, name="lag")
    exp = Experiment("lag", ds.t, ds.columns(["u"]), ds.columns(["y"]), ("y",), {"x": 0.0}, ())
    start = model.parameters.with_values({"K": 1.5, "b": 0.3}).updated("T", value=0.2, lower=0.2)  # at its bound
    opts = EstimationOptions(method="single_shooting", noise_sigma={"y": 0.01})
    y0 = free_run(model, exp, start, {"x": 0.0}, opts.integrator)["y"]
    cost0 = 0.5 * float(np.sum(((y0 - exp.y[:, 0]) / 0.01) ** 2))
    cold = EstimationProblem(model, [exp], start, opts).solve()
    warm = EstimationProblem(model, [exp], start, warm_start(opts)).solve()
    assert warm.history[0].objective == pytest.approx(cost0, rel=1e-9)
    assert abs(cold.history[0].objective - cost0) > 1e-3 * cost0  # the cold start was moved
    assert warm.success and warm.cost == pytest.approx(cold.cost, rel=1e-6)  # the same optimum either way
    # the user's own IPOPT options win
    assert warm_start(EstimationOptions(ipopt_options={"bound_push": 0.1})).ipopt_options["bound_push"] == 0.1
