"""Inputs between samples (issue 13 item 5): zero- or first-order hold, per experiment, in simulate, fit and discover.

Data whose inputs vary within a sample (a logger that interpolates, a DAC with a ramp) are biased under a
zero-order hold: the truth then does not reproduce the record. Synthetic records come from the project's own
simulator with a fine first-order-hold integration from declared parameters and a seed; the fits are compared
with that truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from trms_id.config import parse_config
from trms_id.errors import ConfigError, ModelError
from trms_id.estimation import EstimationOptions, Experiment, estimate
from trms_id.estimation.freerun import free_run
from trms_id.integrators import IntegratorOptions, sample_step_inputs, step_inputs, transition
from trms_id.models.base import ModelBuilder, System
from trms_id.models.registry import build_model
from trms_id.simulation import simulate


class Oscillator(System):
    """m·ẍ = F − k·x − c·ẋ (a mass–spring–damper)."""

    name = "test.hold_msd"
    description = "mass-spring-damper"

    def equations(self, b: ModelBuilder, options) -> None:
        x = b.state("x", "m", "position")
        v = b.state("v", "m/s", "velocity")
        f = b.input("F", "N", "applied force")
        m = b.parameter("m", 2.0, 0.1, 20.0, unit="kg", source="test truth")
        k = b.parameter("k", 30.0, 1.0, 300.0, unit="N/m", source="test truth")
        c = b.parameter("c", 1.5, 0.01, 20.0, unit="N·s/m", source="test truth")
        b.derivative("x", v)
        b.derivative("v", (f - k * x - c * v) / m)
        b.output("x", x, "m", "position")


TRUTH = {"m": 2.0, "k": 30.0, "c": 1.5}
GUESS = {"m": 2.6, "k": 24.0, "c": 1.0}


@pytest.fixture(scope="module")
def osc():
    return build_model(Oscillator())


def _record(model, hold: str, seed: int = 0, dt: float = 0.05, noise: float = 1e-5):
    """A 12 s record at a coarse rate (the input moves a lot within a sample), simulated with 32 RK4 substeps."""
    t = np.arange(0.0, 12.0, dt)
    u = 4.0 * np.sin(2 * np.pi * 0.9 * t) + 2.0 * np.sin(2 * np.pi * 0.23 * t)
    sim = simulate(model, t, u[:, None], TRUTH, {"x": 0.1, "v": 0.0}, IntegratorOptions(substeps=32, hold=hold))
    y = sim["x"] + noise * np.random.default_rng(seed).normal(size=t.size)
    return t, u, y


def test_first_order_hold_with_a_constant_input_is_the_zero_order_hold(osc):
    zoh, foh = transition(osc, 0.05), transition(osc, 0.05, IntegratorOptions(hold="foh"))
    x, p = np.array([0.3, -0.2]), osc.parameters.values
    a = np.asarray(zoh(x, np.zeros(0), [1.7], p)[0]).ravel()
    b = np.asarray(foh(x, np.zeros(0), [1.7, 1.7], p)[0]).ravel()
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
    U = np.arange(6.0).reshape(3, 2)
    np.testing.assert_array_equal(step_inputs(U, "zoh"), U[:-1])
    np.testing.assert_array_equal(step_inputs(U, "foh"), np.hstack([U[:-1], U[1:]]))
    np.testing.assert_array_equal(sample_step_inputs(U, "foh")[-1], np.r_[U[-1], U[-1]])


def test_first_order_hold_integrates_a_ramp_exactly():
    """ẋ = u with u a ramp: x is a parabola, which RK4 with linearly interpolated inputs integrates exactly."""
    class Integrator(System):
        name = "test.integrator"

        def equations(self, b, options):
            x = b.state("x", "m", "position")
            u = b.input("u", "m/s", "velocity command")
            b.derivative("x", u)
            b.output("x", x, "m", "position")

    model = build_model(Integrator())
    t = np.arange(0.0, 1.0001, 0.1)
    u = 3.0 * t
    foh = simulate(model, t, u[:, None], None, {"x": 0.0}, IntegratorOptions(hold="foh"))
    zoh = simulate(model, t, u[:, None], None, {"x": 0.0})
    np.testing.assert_allclose(foh["x"], 1.5 * t ** 2, rtol=0, atol=1e-12)
    assert np.max(np.abs(zoh["x"] - 1.5 * t ** 2)) > 0.1  # held inputs lag the ramp by half a sample


@pytest.mark.parametrize("method", ["multiple_shooting", "single_shooting"])
def test_a_first_order_hold_record_is_fitted_to_the_truth_only_with_a_first_order_hold(osc, method):
    t, u, y = _record(osc, "foh")
    fits = {}
    for hold in ("zoh", "foh"):
        exp = Experiment("run", t, u, y, ("x",), x0={"x": 0.1, "v": 0.0}, x0_free="none", input_hold=hold)
        res = estimate(osc, [exp], osc.parameters.with_values(GUESS),
                       EstimationOptions(method=method, tol=1e-10, fallback=False))
        assert res.success, res.message
        fits[hold] = max(abs(res.values[k] - v) / v for k, v in TRUTH.items())
    assert fits["foh"] < 2e-3  # noise and a 1-substep integration of 32-substep data
    assert fits["zoh"] > 10 * fits["foh"], fits


def test_free_run_and_the_estimator_use_the_experiments_hold(osc):
    t, u, y = _record(osc, "foh", noise=0.0)
    exp = Experiment("run", t, u, y, ("x",), x0={"x": 0.1, "v": 0.0}, x0_free="none", input_hold="foh")
    sim = free_run(osc, exp, TRUTH, None, IntegratorOptions(substeps=32))
    np.testing.assert_allclose(sim.y[:, 0], y, rtol=0, atol=1e-12)
    held = Experiment("run", t, u, y, ("x",), x0={"x": 0.1, "v": 0.0}, x0_free="none")
    assert np.max(np.abs(free_run(osc, held, TRUTH, None, IntegratorOptions(substeps=32)).y[:, 0] - y)) > 1e-3
    with pytest.raises(Exception, match="input_hold"):
        Experiment("run", t, u, y, ("x",), input_hold="cubic")
    with pytest.raises(ModelError, match="first-order hold needs the rk4 method"):
        exp.integrator(IntegratorOptions(method="cvodes"))


def test_config_entries_choose_their_hold(tmp_path):
    from trms_id.data import Dataset, write_dataset
    from trms_id.pipeline import load_data

    model = build_model("trms.vertical")
    t = np.arange(0.0, 2.0, 0.01)
    ds = Dataset("rec", t, {"u_v": np.sin(t), "alpha_v": 0.01 * t}, {"u_v": "V", "alpha_v": "rad"})
    write_dataset(ds, tmp_path)
    cfg = parse_config({"model": "trms.vertical", "data": {"train": [{"file": "rec.csv", "input_hold": "foh"}],
                                                           "validation": ["rec.csv"]}}, tmp_path / "c.yaml")
    loaded = load_data(cfg, model)
    assert loaded.experiments["train"][0].input_hold == "foh"
    assert loaded.experiments["validation"][0].input_hold is None
    with pytest.raises(ConfigError, match=r"data\.train\[0\]\.input_hold: 'spline' is not one of zoh, foh"):
        parse_config({"model": "trms.vertical", "data": {"train": [{"file": "rec.csv", "input_hold": "spline"}]}},
                     tmp_path / "c.yaml")
    with pytest.raises(ConfigError, match=r"estimation\.integrator\.hold"):
        parse_config({"model": "trms.vertical", "data": {"train": ["rec.csv"]},
                      "estimation": {"integrator": {"hold": "x"}}}, tmp_path / "c.yaml")


def test_discovery_scores_simulate_with_the_experiments_hold(osc):
    """The score test behind discover's ranking: at the truth its residual is the noise only under the record's
    own hold."""
    from trms_id.analysis.score import output_sensitivities

    t, u, y = _record(osc, "foh", noise=0.0)
    p = osc.parameters.with_values(TRUTH).values
    res = {}
    for hold in ("zoh", "foh"):
        exp = Experiment("run", t, u, y, ("x",), x0={"x": 0.1, "v": 0.0}, x0_free="none", input_hold=hold)
        sens = output_sensitivities(osc, p, ["k"], [], [exp], [{"x": 0.1, "v": 0.0}], [()], {"x": 1e-3},
                                    IntegratorOptions(substeps=32))
        res[hold] = float(np.max(np.abs(sens.r)))
    assert res["foh"] < 1e-8 < 1e-2 < res["zoh"], res
