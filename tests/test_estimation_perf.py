"""The estimator on a 60 000-sample, 2-DOF, six-state record (slow): convergence and recovery, no timing.

Its speed target is a benchmark figure (benchmarks/run.py), not a unit-test assertion.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from trms_id.models.base import ModelBuilder, System
from trms_id.models.registry import build_model
from trms_id.simulation import simulate
from trms_id.estimation import EstimationOptions, EstimationProblem, Experiment


class TwoDofRig(System):
    """A TRMS-shaped test rig: pitch and yaw beams driven by two first-order rotor lags.

    Not the project's TRMS model (that lives in trms_id.models); numbers are plausible defaults
    chosen for the benchmark, with the shape of Rahideh eqs. 6-13 (thrust ∝ ω|ω|, gravity,
    centrifugal and gyroscopic terms, viscous + smoothed Coulomb friction, cable spring, rotor
    cross-couplings).
    """

    name = "test.two_dof_rig"

    def equations(self, b: ModelBuilder, options) -> None:
        av = b.state("alpha_v", "rad", "pitch", initial=-0.3)
        ov = b.state("omega_v", "rad/s", "pitch rate")
        ah = b.state("alpha_h", "rad", "yaw")
        oh = b.state("omega_h", "rad/s", "yaw rate")
        wm = b.state("w_m", "rad/s", "main rotor speed")
        wt = b.state("w_t", "rad/s", "tail rotor speed")
        uv = b.input("u_v", "V")
        uh = b.input("u_h", "V")
        p = {}
        for name, value, lo, hi, vary in (
                ("kfv", 1.6e-5, 0.0, 1e-3, True), ("kfh", 1.8e-5, 0.0, 1e-3, True),
                ("ab", -0.02, -1.0, 1.0, True), ("c", 0.03, 0.0, 1.0, True),
                ("bv", 0.005, 0.0, 1.0, True), ("bh", 0.008, 0.0, 1.0, True),
                ("fcv", 0.002, 0.0, 1.0, True), ("fch", 0.003, 0.0, 1.0, True),
                ("kc", 0.01, 0.0, 1.0, True), ("kt", 2.6e-5, -1e-3, 1e-3, True), ("km", 2e-4, -1e-2, 1e-2, True),
                ("tm", 0.8, 0.01, 10.0, True), ("tt", 0.3, 0.01, 10.0, True),
                ("lm", 0.246, 0.0, 1.0, False), ("lt", 0.282, 0.0, 1.0, False), ("jv", 0.055, 1e-3, 1.0, False),
                ("d", 0.0058, 0.0, 1.0, False), ("e", 0.05, 0.0, 1.0, False), ("f", 0.0034, 0.0, 1.0, False),
                ("gm", 130.0, 1.0, 1e3, False), ("gt", 200.0, 1.0, 1e3, False)):
            p[name] = b.parameter(name, value, lo, hi, vary=vary, source="benchmark default")
        fv = p["kfv"] * wm * ca.fabs(wm)
        fh = p["kfh"] * wt * ca.fabs(wt)
        jh = p["d"] * ca.sin(av) ** 2 + p["e"] * ca.cos(av) ** 2 + p["f"]
        b.derivative("alpha_v", ov)
        b.derivative("omega_v", (p["lm"] * fv - p["bv"] * ov - p["fcv"] * ca.tanh(ov / 0.01)
                                 + 9.81 * (p["ab"] * ca.cos(av) - p["c"] * ca.sin(av))
                                 - 0.5 * (p["e"] - p["d"]) * oh ** 2 * ca.sin(2 * av)
                                 + 0.2 * fv * oh * ca.cos(av) + p["kt"] * wt) / p["jv"])
        b.derivative("alpha_h", oh)
        b.derivative("omega_h", (p["lt"] * fh * ca.cos(av) - p["bh"] * oh - p["fch"] * ca.tanh(oh / 0.01)
                                 - p["kc"] * ah + p["km"] * wm * ca.cos(av)) / jh)
        b.derivative("w_m", (p["gm"] * uv - wm) / p["tm"])
        b.derivative("w_t", (p["gt"] * uh - wt) / p["tt"])
        b.output("alpha_v", av, "rad")
        b.output("alpha_h", ah, "rad")


@pytest.mark.slow
def test_60000_sample_two_dof_fit_recovers_the_truth():
    # Was "..._is_fast_..." and only printed its times: the speed target (60 s) belongs to the benchmark
    # (benchmarks/run.py, target "1×60 s at 1 kHz: total time", a ratio-free figure on a quiet machine);
    # here what the fit must get right whatever the machine: convergence, recovery and honest intervals.
    model = build_model(TwoDofRig())
    n, dt = 60_000, 1e-3
    t = np.arange(n) * dt
    u = np.column_stack([0.6 + 0.3 * np.sin(2 * np.pi * 0.5 * t) + 0.2 * np.sign(np.sin(2 * np.pi * 0.2 * t)),
                         0.2 * np.sin(2 * np.pi * 0.5 * t) + 0.15 * np.sign(np.sin(2 * np.pi * 0.13 * t))])
    sim = simulate(model, t, u)
    y = sim.y + 1e-3 * np.random.default_rng(1).normal(size=sim.y.shape)
    exp = Experiment("run", t, u, y, ("alpha_v", "alpha_h"), x0={"alpha_v": -0.3})
    guess = {p.name: 1.2 * p.value for p in model.parameters.free()}
    prob = EstimationProblem(model, exp, model.parameters.with_values(guess), EstimationOptions())
    res = prob.solve()
    assert res.success, res.message
    # from a 20 % start Gauss-Newton converges in a few iterations (measured: 9), not the 200 allowed
    assert 0 < res.iterations <= 30, res.message
    # the noise level is recovered (σ = 1 mrad on both outputs): the residuals are white noise, nothing else
    rms = np.sqrt(np.mean([ex.mse[o] for ex in res.experiments for o in ex.mse]))
    assert rms == pytest.approx(1e-3, rel=0.05)
    # 13 correlated estimates: use a 99.99 % interval (|z| < 3.9) so the check fails only for a
    # wrong optimum or a miscalibrated covariance, not for one unlucky 2.6-sigma parameter ...
    iv = res.interval(0.9999)
    for p in model.parameters.free():
        assert iv[p.name][0] < p.value < iv[p.name][1], p.name
    # ... and the intervals are narrow (60 000 samples determine every free parameter to better than 1 %;
    # measured: 0.12 % at most), so the containment above is not bought with an inflated covariance.
    # (A 2 % gain error on alpha_h leaves 1 of the 13 truths inside and the residual rms 14 % high.)
    for e in res.estimates:
        assert e.stderr is not None and 0 < e.stderr < 0.01 * abs(e.value) + 1e-12, (e.name, e.value, e.stderr)
