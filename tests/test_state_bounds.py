"""Physical state bounds (issue 12 item 4): config validation and their effect in both shooting methods.

The level model below cannot represent an emptied tank: it drains at a constant rate ``c``, while the data
(simulated by the project's own code from a Torricelli tank, whose outflow stops when it is empty) drain
along a convex curve to zero and stay there. The least-squares straight line through such data runs below
zero; with the level bounded at 0 the fit must keep every shooting node, and so the free run, at or above 0.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from trms_id.config import parse_config
from trms_id.data.synthetic import make_synthetic
from trms_id.errors import ConfigError, EstimationError
from trms_id.estimation import EstimationOptions, EstimationProblem, Experiment, estimate
from trms_id.models.base import ModelBuilder

DT = 0.5  # s
N = 241  # samples: a multiple of the shooting interval plus one, so the last sample is a shooting node


def _torricelli_tank():
    """Truth: dh/dt = k_in·u − k_out·sqrt(max(h, 0)) (m, m/s); the outflow stops when the tank is empty."""
    b = ModelBuilder("torricelli_tank")
    h = b.state("h", "m", "level", initial=0.5)
    u = b.input("u", "-", "inflow valve opening")
    k_in = b.parameter("k_in", 0.01, 0.0, 1.0, unit="m/s")
    k_out = b.parameter("k_out", 0.02, 0.0, 1.0, unit="m^0.5/s")
    b.derivative("h", k_in * u - k_out * ca.sqrt(ca.fmax(h, 0.0)))
    b.output("h", h, "m")
    return b.build()


def _drain_model(lower: float = -math.inf):
    """The user's model: constant-rate drain plus inflow, dh/dt = k_in·u − c; optionally declares h >= lower."""
    b = ModelBuilder("drain_tank")
    h = b.state("h", "m", "level", initial=0.5, lower=lower)
    u = b.input("u", "-", "inflow valve opening")
    k_in = b.parameter("k_in", 0.005, 0.0, 1.0, unit="m/s")
    c = b.parameter("c", 0.005, -1.0, 1.0, unit="m/s")
    b.derivative("h", k_in * u - c)
    b.output("h", h, "m")
    return b.build()


@pytest.fixture(scope="module")
def tank_data():
    t = np.arange(N) * DT
    # drained for the first 100 s (empty from ~71 s on), then the inflow opens for 20 s
    u = np.where((t >= 100.0) & (t < 120.0), 1.0, 0.0)
    ds = make_synthetic(_torricelli_tank(), inputs={"u": u}, duration=t[-1], dt=DT,
                        noise={"h": {"sigma": 2e-3}}, seed=5, name="tank")
    assert np.min(ds["h"][150:200]) < 0.01 and ds["h"][0] > 0.45  # empty, then refilled a little
    return Experiment("tank", ds.t, ds.columns(["u"]), ds.columns(["h"]), ("h",), x0={"h": 0.5}, x0_free="all")


def _fit(model, exp, method, **kw):
    opts = EstimationOptions(method=method, noise_sigma={"h": 2e-3}, **kw)
    res = estimate(model, exp, options=opts)
    return res, res.experiments[0].free_run["h"]


@pytest.mark.parametrize("method", ["multiple_shooting", "single_shooting"])
def test_unbounded_fit_goes_negative_and_the_bound_keeps_the_level_nonnegative(tank_data, method):
    free, h_free = _fit(_drain_model(), tank_data, method)
    assert free.success
    assert h_free.min() < -0.05  # the premise: without the bound the fitted level runs far below 0

    bounded, h_bounded = _fit(_drain_model(), tank_data, method, state_bounds={"h": {"lower": 0.0}})
    assert bounded.success, bounded.message
    nodes = h_bounded[::10]
    assert nodes.min() >= -1e-7
    # constant-rate drain: between two nodes the level is linear, so it cannot dip below the nodes
    assert h_bounded.min() >= -1e-6
    # the constraint costs fit quality: the unconstrained optimum is not admissible
    assert bounded.cost > free.cost * (1 + 1e-6)


@pytest.mark.parametrize("method", ["multiple_shooting", "single_shooting"])
def test_a_bound_declared_by_the_model_is_honoured_without_config(tank_data, method):
    res, h = _fit(_drain_model(lower=0.0), tank_data, method)
    assert res.success
    assert h.min() >= -1e-6
    # and a config entry can remove it again (lower: -inf overrides the model's 0)
    res2, h2 = _fit(_drain_model(lower=0.0), tank_data, method, state_bounds={"h": {"lower": -math.inf}})
    assert h2.min() < -0.05


@pytest.mark.parametrize("method", ["multiple_shooting", "single_shooting"])
def test_initial_state_fit_respects_the_bound_and_projects_an_outside_start(tank_data, method, caplog):
    # Held-out style fit: parameters fixed, only h(0) estimated, on the refill (from empty). With the inflow
    # gain fixed 1.5x too large and no drain the model overpredicts the rise, so the least-squares h(0)
    # lies below 0; the start value -0.3 is outside the bound and gets projected.
    t = tank_data.t[200:] - tank_data.t[200]
    refill = Experiment("refill", t, tank_data.u[200:], tank_data.y[200:], ("h",), x0={"h": -0.3}, x0_free="all")
    model = _drain_model()
    params = model.parameters.updated("k_in", value=0.015, vary=False).updated("c", value=0.0, vary=False)
    opts = dict(method=method, noise_sigma={"h": 2e-3})
    free = EstimationProblem(model, refill, params, EstimationOptions(**opts)).solve()
    assert free.experiments[0].x0["h"] < -0.01  # premise: the data pull h(0) negative
    with caplog.at_level("WARNING"):
        res = EstimationProblem(model, refill, params,
                                EstimationOptions(**opts, state_bounds={"h": {"lower": 0.0}})).solve()
    assert res.success
    assert res.experiments[0].x0["h"] >= -1e-8
    assert res.experiments[0].x0["h"] < 1e-4  # at the bound
    assert any("outside the state bounds" in r.message and "projected" in r.message for r in caplog.records)


def test_state_bounds_options_are_validated():
    with pytest.raises(EstimationError, match=r"options.state_bounds.h.lower: lower \(1\) must be < upper"):
        EstimationOptions(state_bounds={"h": {"lower": 1.0, "upper": 0.0}})
    with pytest.raises(EstimationError, match=r"options.state_bounds.h.low: unknown key"):
        EstimationOptions(state_bounds={"h": {"low": 1.0}})
    with pytest.raises(EstimationError, match=r"options.state_bounds.h.upper: must be a number"):
        EstimationOptions(state_bounds={"h": {"upper": float("nan")}})
    with pytest.raises(EstimationError, match=r"options.state_bounds.h.lower: inf leaves no admissible"):
        EstimationOptions(state_bounds={"h": {"lower": math.inf}})
    with pytest.raises(EstimationError, match=r"options.state_bounds.h: must be a mapping"):
        EstimationOptions(state_bounds={"h": 0.0})
    exp = Experiment("e", np.arange(5.0), np.zeros(5), np.zeros(5), ("h",))
    with pytest.raises(EstimationError, match=r"options.state_bounds.level: model drain_tank has no state 'level'"):
        EstimationProblem(_drain_model(), exp, options=EstimationOptions(state_bounds={"level": {"lower": 0.0}}))\
            .build()
    # merged with the model's own bound (h >= 0), an upper bound below it leaves nothing
    with pytest.raises(EstimationError, match=r"options.state_bounds.h.upper: the range \[0, -1\] is empty"):
        EstimationProblem(_drain_model(lower=0.0), exp,
                          options=EstimationOptions(state_bounds={"h": {"upper": -1.0}})).build()


def _config(bounds, folder):
    (folder / "x.csv").write_text("t,u_v,alpha_v\n0,0,0\n0.1,0,0\n")
    return parse_config({"model": "trms.vertical", "data": {"train": ["x.csv"]},
                         "estimation": {"state_bounds": bounds}}, folder / "fit.yaml")


@pytest.mark.parametrize("bounds, message", [
    ({"alpha_v": {"lower": 1.0, "upper": -1.0}}, r"estimation.state_bounds.alpha_v.lower: lower \(1\) must be < upper"),
    ({"alpha_v": {"lower": ".nan"}}, r"estimation.state_bounds.alpha_v.lower: expected a number"),
    ({"alpha_v": {"lower": float("nan")}}, r"estimation.state_bounds.alpha_v.lower: expected a finite number"),
    ({"alpha_v": {"upper": "-inf"}}, r"estimation.state_bounds.alpha_v.upper: -inf leaves no admissible value"),
    ({"alpha_v": {"min": 0.0}}, r"estimation.state_bounds.alpha_v.min: unknown key"),
    ({"alpha_v": {}}, r"estimation.state_bounds.alpha_v: give lower and/or upper"),
    ({"alpha_v": 3}, r"estimation.state_bounds.alpha_v: expected a mapping"),
])
def test_config_state_bounds_errors_name_the_field(bounds, message, tmp_path):
    with pytest.raises(ConfigError, match=message):
        _config(bounds, tmp_path)


def test_config_state_bounds_unknown_state_names_the_field(tmp_path):
    from trms_id import pipeline

    cfg = _config({"alpha": {"lower": 0.0}}, tmp_path)
    model = pipeline.model_from_config(cfg.model)
    with pytest.raises(ConfigError, match=r"estimation.state_bounds.alpha: model trms.vertical has no state 'alpha'"):
        pipeline.load_data(cfg, model)
    ok = _config({"alpha_v": {"lower": -0.5, "upper": "inf"}}, tmp_path)
    assert ok.estimation.state_bounds == {"alpha_v": {"lower": -0.5, "upper": math.inf}}
    assert pipeline.estimation_options(ok).state_bounds == {"alpha_v": {"lower": -0.5, "upper": math.inf}}
