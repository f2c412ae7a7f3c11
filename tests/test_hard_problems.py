"""The solve strategy on problems where one shooting method alone fails (issue 12 item 2).

* single shooting from a start whose free run overflows fails; multiple shooting from the same start
  (nodes from the data) converges, and the fallback finds it without being asked;
* Gauss-Newton multiple shooting that stalls near feasibility hands over to single shooting
  (``on_stall="single_shooting"``) or switches to the exact Hessian only once the gaps are small;
* the multistart tally ``n_starts_at_best`` counts the starts that reached the best cost;
* compiled interval functions reproduce the interpreted ones.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from trms_id.data.synthetic import make_synthetic
from trms_id.estimation import EstimationOptions, EstimationProblem, Experiment, estimate, free_run
from trms_id.estimation.shooting import LeastSquaresNLP
from trms_id.models.base import ModelBuilder


def _first_order():
    """dx/dt = -a·x + b·u (a may be negative: an unstable system)."""
    bld = ModelBuilder("first_order")
    x = bld.state("x", "m", initial=0.0)
    u = bld.input("u", "V")
    a = bld.parameter("a", 0.5, -10.0, 10.0, unit="1/s")
    b = bld.parameter("b", 2.0, 0.0, 10.0, unit="m/(V·s)")
    bld.derivative("x", -a * x + b * u)
    bld.output("x", x, "m")
    return bld.build()


@pytest.fixture(scope="module")
def first_order_data():
    model = _first_order()
    t = np.arange(0.0, 60.0, 0.05)
    u = np.sign(np.sin(2 * np.pi * 0.05 * t))
    ds = make_synthetic(model, inputs={"u": u}, duration=t[-1], dt=0.05, noise={"x": {"sigma": 0.01}}, seed=3)
    exp = Experiment("fo", ds.t, ds.columns(["u"]), ds.columns(["x"]), ("x",), x0={"x": 0.0}, x0_free="none")
    return model, exp


def test_single_shooting_from_an_unstable_start_is_rescued_by_multiple_shooting(first_order_data):
    model, exp = first_order_data
    # a = -8: the start's free run grows like e^(8·60) and overflows; the truth is a = 0.5 (stable)
    start = model.parameters.with_values({"a": -8.0, "b": 1.0})
    plain = estimate(model, exp, start, EstimationOptions(method="single_shooting", fallback=False))
    assert not plain.success
    ms = estimate(model, exp, start, EstimationOptions(method="multiple_shooting", fallback=False))
    assert ms.success
    rescued = estimate(model, exp, start, EstimationOptions(method="single_shooting"))
    assert rescued.success, rescued.message
    phases = rescued.starts[0].phases
    assert [ph.method for ph in phases] == ["single_shooting", "multiple_shooting"]
    assert not phases[0].success and phases[1].success and phases[1].accepted
    assert "continued by multiple shooting" in rescued.message
    # the answer is reported in the single-shooting variables: the same optimum as multiple shooting
    assert rescued.cost == pytest.approx(ms.cost, rel=1e-6)
    assert rescued.values["a"] == pytest.approx(0.5, rel=0.05) and rescued.values["b"] == pytest.approx(2.0, rel=0.05)
    assert rescued.n_starts_at_best == 1 and rescued.best_start == 0
    assert rescued.to_dict()["starts"][0]["phases"][1]["method"] == "multiple_shooting"


def test_fallback_that_does_not_help_is_recorded_and_discarded(first_order_data):
    model, exp = first_order_data
    start = model.parameters.with_values({"a": -8.0, "b": 1.0})
    # one iteration each: both phases fail; the record keeps both and says which answer was kept
    res = estimate(model, exp, start, EstimationOptions(method="single_shooting", max_iter=1))
    assert not res.success
    phases = res.starts[0].phases
    assert len(phases) == 2 and sum(ph.accepted for ph in phases) >= 1
    assert phases[0].accepted
    assert res.iterations == sum(ph.iterations for ph in phases)


def _observe(nlp, seq):
    for k, (pr, du) in enumerate(seq):
        nlp.observe(k, pr, du)


def test_the_exact_hessian_waits_for_small_gaps_and_a_stall_can_stop_instead():
    stall = [(1.0, 1.0)] * 3 + [(1.0, 0.9)] * 3  # the KKT error does not halve over a window: a stall
    nlp = LeastSquaresNLP("gauss-newton")
    nlp.exact_max_infeasibility = 1e-2
    nlp.reset_hessian()
    _observe(nlp, stall)
    assert not nlp.use_exact  # gaps of 1 (scaled) are far from closed: keep Gauss-Newton
    _observe(nlp, [(1e-3, 0.9)] * 4)
    assert nlp.use_exact and nlp.switched_at is not None
    nlp.reset_hessian()
    nlp.stall_action = "stop"
    _observe(nlp, [(1e-3, 1.0)] * 3 + [(1e-3, 0.9)] * 3)
    assert not nlp.use_exact and nlp.stop_requested == 5


def _coulomb_model():
    """A mass with viscous and smoothed Coulomb friction (width 1e-3 m/s), force input, position measured."""
    import casadi as ca

    bld = ModelBuilder("coulomb_mass")
    q = bld.state("q", "m")
    v = bld.state("v", "m/s")
    u = bld.input("u", "N")
    m = bld.parameter("m", 1.0, 0.1, 10.0, unit="kg")
    fv = bld.parameter("fv", 2.0, 0.0, 100.0, unit="N·s/m")
    fc = bld.parameter("fc", 1.0, 0.0, 100.0, unit="N")
    bld.derivative("q", v)
    bld.derivative("v", (u - fv * v - fc * ca.tanh(v / 1e-3)) / m)
    bld.output("q", q, "m")
    return bld.build()


@pytest.fixture(scope="module")
def coulomb_data():
    model = _coulomb_model()
    t = np.arange(0.0, 8.0, 0.005)
    u = 3.0 * np.sin(2 * np.pi * 0.5 * t) + 1.0 * np.sin(2 * np.pi * 1.3 * t)
    ds = make_synthetic(model, inputs={"u": u}, duration=t[-1], dt=0.005, noise={"q": {"sigma": 1e-4}}, seed=1)
    exp = Experiment("c", ds.t, ds.columns(["u"]), ds.columns(["q"]), ("q",), x0={"q": 0.0, "v": 0.0},
                     x0_free="none")
    return model, exp


def test_a_stalled_gauss_newton_can_be_finished_by_single_shooting(coulomb_data):
    model, exp = coulomb_data
    start = model.parameters.with_values({"m": 0.7, "fv": 3.0, "fc": 0.6})
    ref = estimate(model, exp, start, EstimationOptions(hessian="exact", tol=1e-10))
    assert ref.success
    res = estimate(model, exp, start, EstimationOptions(on_stall="single_shooting", exact_max_gap=1e-2, tol=1e-10))
    assert res.success, res.message
    methods = [ph.method for ph in res.starts[0].phases]
    if len(methods) == 2:  # Gauss-Newton stalled: the record says so and single shooting finished
        assert res.starts[0].phases[0].status == "Gauss_Newton_Stalled"
        assert methods == ["multiple_shooting", "single_shooting"]
    assert res.cost == pytest.approx(ref.cost, rel=1e-8)
    for name in ("m", "fv", "fc"):
        assert res.values[name] == pytest.approx(ref.values[name], rel=1e-5)


def test_n_starts_at_best_counts_the_starts_at_the_best_cost(first_order_data):
    model, exp = first_order_data
    res = estimate(model, exp, model.parameters.with_values({"a": 1.0, "b": 1.0}),
                   EstimationOptions(multistart=4, seed=2))
    costs = np.array([s.cost for s in res.starts])
    best = res.starts[res.best_start].cost
    # converged or not, a start counts when it reached the kept start's cost (the one definition, shared
    # with the diagnostics that status.json and the report print)
    expected = int(np.sum([np.isfinite(s.cost) and s.cost <= best + 1e-6 * abs(best) for s in res.starts]))
    assert res.n_starts_at_best == expected >= 1
    assert res.diagnostics.starts_at_best == expected and res.diagnostics.n_starts == 4
    assert res.cost == pytest.approx(np.nanmin(costs[[s.success for s in res.starts]]))
    assert f"{expected} reached its cost" in res.message
    d = res.to_dict()
    assert d["n_starts_at_best"] == expected and d["best_start"] == res.best_start


def test_compiled_interval_functions_reproduce_the_interpreted_fit(coulomb_data, tmp_path, caplog):
    from trms_id.estimation.compiled import compiler

    if compiler() is None:
        pytest.skip("no C compiler")
    model, exp = coulomb_data
    short = Experiment("s", exp.t[:400], exp.u[:400], exp.y[:400], exp.outputs, exp.x0, "none")
    start = model.parameters.with_values({"m": 0.9, "fv": 2.2, "fc": 0.9})
    plain = estimate(model, short, start, EstimationOptions(shooting_interval=4))
    opts = EstimationOptions(shooting_interval=4, compile=True, compile_cache=str(tmp_path))
    with caplog.at_level(logging.INFO, logger="trms_id.estimation.compiled"):
        fast = estimate(model, short, start, opts)
    assert any("compiling interval_gn_4" in r.message for r in caplog.records)
    assert list(tmp_path.glob("interval_gn_4_*.so"))
    # the per-sample score sweep of the HAC covariance is compiled with them
    assert plain.uncertainty_method == fast.uncertainty_method == "hac"
    assert any("compiling score_step" in r.message for r in caplog.records)
    assert fast.iterations == plain.iterations
    for name in ("m", "fv", "fc"):
        assert fast.values[name] == pytest.approx(plain.values[name], rel=1e-10)
        assert fast.stderr[name] == pytest.approx(plain.stderr[name], rel=1e-8)
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="trms_id.estimation.compiled"):
        again = estimate(model, short, start, opts)  # from the cache: nothing is compiled again
    assert not any("compiling" in r.message for r in caplog.records)
    assert again.cost == fast.cost
    assert math.isfinite(again.cost)


@pytest.mark.parametrize("x0_free", ["none", "all"])
def test_the_start_baseline_reuses_the_initial_simulation_and_equals_a_fresh_free_run(coulomb_data, x0_free):
    # mse_start (the "no better than the starting model" baseline) comes from the free run build() already
    # made for the node guesses; it must equal a free run of the starting model from the initial-state guess
    model, exp = coulomb_data
    exp = Experiment(exp.name, exp.t, exp.u, exp.y, exp.outputs, {"q": 0.02, "v": 0.0}, x0_free)
    start = model.parameters.with_values({"m": 0.9, "fv": 2.2, "fc": 0.9})
    res = estimate(model, exp, start, EstimationOptions(shooting_interval=4))
    sim = free_run(model, exp, start, {"q": 0.02, "v": 0.0})
    expected = float(np.mean((sim["q"] - exp.y[:, 0]) ** 2))
    assert res.experiments[0].mse_start["q"] == expected
    assert res.experiments[0].mse["q"] < expected  # the fit moved away from the start
