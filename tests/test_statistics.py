"""Acceptance statistics: long-run variance and effective sample size of known processes, the LR test's level on
plain regressions, multiplicity, thresholds, the drift noise kinds, and the level benchmark against its committed rows."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st_h
from scipy import stats
from scipy.signal import lfilter

from trms_id.analysis import residuals
from trms_id.analysis.statistics import (AcceptanceThresholds, LRV_METHODS, adjust, autocovariance, bandwidth,
                                         effective_sample_size, long_run_variance, lr_test)
from trms_id.data.noise import corrupt
from trms_id.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def _ar1(rng, n, phi, sd=1.0):
    """Stationary AR(1) of marginal standard deviation ``sd``."""
    e = rng.standard_normal(n) * sd * math.sqrt(1 - phi ** 2)
    return lfilter([1.0], [1.0, -phi], e, zi=[phi * sd * rng.standard_normal()])[0]


# --- long-run variance and effective sample size ---------------------------------------------------

def test_autocovariance_matches_the_direct_sum():
    x = np.random.default_rng(0).standard_normal(257)
    g = autocovariance(x, 5)
    xc = x - x.mean()
    direct = [float(np.dot(xc[: x.size - k], xc[k:])) / x.size for k in range(6)]
    assert np.allclose(g, direct, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("phi, mix, tol", [
    (0.0, 0.0, {"newey_west": 0.05, "batch_means": 0.12, "prewhiten": 0.05}),
    (0.5, 0.0, {"newey_west": 0.15, "batch_means": 0.12, "prewhiten": 0.06}),
    (0.9, 0.0, {"newey_west": 0.25, "batch_means": 0.15, "prewhiten": 0.08}),
    # 0.5 white + AR(1): an ARMA(1,1) whose lag-1 correlation is the white share's, not the pole's
    (0.9, 0.5, {"newey_west": 0.40, "batch_means": 0.15, "prewhiten": 0.12}),
])
def test_long_run_variance_of_ar1_processes(phi, mix, tol):
    """σ²_LR = mix² + sd²·(1 + φ)/(1 − φ), averaged over 60 series of 2000 samples, per method."""
    rng = np.random.default_rng(int(100 * phi + 10 * mix))
    truth = mix ** 2 + (1 + phi) / (1 - phi)
    est = {m: [] for m in LRV_METHODS}
    for _ in range(60):
        x = _ar1(rng, 2000, phi) + mix * rng.standard_normal(2000)
        for m in LRV_METHODS:
            est[m].append(long_run_variance(x, m))
    for m in LRV_METHODS:
        assert abs(np.mean(est[m]) / truth - 1) < tol[m], (m, np.mean(est[m]), truth)


def test_effective_sample_size_of_mixed_noise_where_lag_one_fails():
    """0.5 white + AR(1) φ = 0.9: the truth is N·γ₀/σ²_LR = N·1.25/19.25; the old lag-1 rule gave 2.5 times that."""
    rng = np.random.default_rng(5)
    n = 3000
    truth = n * 1.25 / 19.25
    new, old = [], []
    for _ in range(40):
        x = _ar1(rng, n, 0.9) + 0.5 * rng.standard_normal(n)
        new.append(residuals.effective_sample_size(x))
        rho = np.corrcoef(x[:-1], x[1:])[0, 1]
        old.append(n * (1 - rho) / (1 + rho))
    assert abs(np.mean(new) / truth - 1) < 0.15
    assert np.mean(old) / truth > 2.0  # the failure issue 13 measured


@pytest.mark.parametrize("method", LRV_METHODS)
def test_effective_sample_size_is_bounded(method):
    rng = np.random.default_rng(7)
    n = 500
    assert effective_sample_size(np.ones(n), method) == n  # constant: no information about colour
    white = effective_sample_size(rng.standard_normal(n), method)
    assert 0.6 * n < white <= n
    neg = effective_sample_size(_ar1(rng, n, -0.6), method)  # anti-correlated: ESS would exceed N
    assert neg == pytest.approx(n) if method != "batch_means" else 0.5 * n < neg <= n
    walk = effective_sample_size(np.cumsum(rng.standard_normal(n)), method)
    assert 1.0 <= walk < 0.05 * n


def test_bandwidth_rules():
    rng = np.random.default_rng(8)
    x = rng.standard_normal(1000)
    assert bandwidth(x, "nw1994") == math.floor(4 * 10 ** (2 / 9))
    assert bandwidth(x, 7) == 7
    assert bandwidth(_ar1(rng, 1000, 0.95), "andrews") > 5 * bandwidth(x, "andrews")  # grows with persistence
    with pytest.raises(ConfigError, match="bandwidth: unknown rule 'silverman'"):
        bandwidth(x, "silverman")


def test_long_run_variance_errors_name_the_problem():
    with pytest.raises(ConfigError, match="unknown method 'parzen'"):
        long_run_variance(np.zeros(10), "parzen")
    with pytest.raises(ConfigError, match="non-finite"):
        long_run_variance(np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ConfigError, match="batches: must be an integer ≥ 2"):
        long_run_variance(np.zeros(10), "batch_means", batches=1)
    with pytest.raises(ConfigError, match="at least 2 samples"):
        long_run_variance(np.zeros(1))


# --- the LR test on plain regressions --------------------------------------------------------------

def _regression_pvalues(rng, noise, runs, **options):
    """Null: y = X₀β + e; alternative adds a slow column z. p-values of lr_test and of the uncorrected test."""
    n = 500
    t = np.arange(n) / n
    X0 = np.column_stack([np.ones(n), np.sin(2 * np.pi * 3 * t)])
    X1 = np.column_stack([X0, np.cos(2 * np.pi * 1.5 * t)])
    p_new, p_white = [], []
    for _ in range(runs):
        y = X0 @ [0.3, 1.0] + noise(rng, n)
        e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
        e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
        r = lr_test({"a": e0}, {"a": e1}, 1, **options)
        p_new.append(r.p)
        p_white.append(stats.chi2.sf(r.lr_white, 1))
    return np.array(p_new), np.array(p_white)


def _band(runs, level=0.05, q=0.999):
    """Two-sided binomial band (q) of the rejection rate of ``runs`` tests at ``level``."""
    return (stats.binom.ppf((1 - q) / 2, runs, level) / runs, stats.binom.ppf((1 + q) / 2, runs, level) / runs)


@pytest.mark.parametrize("basis", ["score", "residual"])
def test_lr_test_level_on_white_noise(basis):
    p, p_white = _regression_pvalues(np.random.default_rng(11), lambda r, n: r.standard_normal(n), 300, basis=basis)
    lo, hi = _band(300)
    assert lo <= np.mean(p < 0.05) <= hi
    assert np.mean(p_white < 0.05) == pytest.approx(np.mean(p < 0.05), abs=0.03)


@pytest.mark.parametrize("phi", [0.9, 0.97])
def test_lr_test_holds_its_level_on_ar1_noise(phi):
    """AR(1) noise (N_eff ≈ 26 and 8 of 500): the uncorrected LR rejects a true null most of the time; the default
    (prewhitened residual LRV, F reference) stays at 5 %; a χ² reference with the same LRV rejects more often."""
    p, p_white = _regression_pvalues(np.random.default_rng(12), lambda r, n: _ar1(r, n, phi), 200)
    p_chi2, _ = _regression_pvalues(np.random.default_rng(12), lambda r, n: _ar1(r, n, phi), 200, reference="chi2")
    assert np.mean(p_white < 0.05) > 0.6
    assert np.mean(p < 0.05) <= _band(200)[1] and np.mean(p < 0.01) <= _band(200, 0.01)[1]
    assert np.mean(p_chi2 < 0.05) > np.mean(p < 0.05)


def test_lr_test_detects_a_real_effect_under_colour():
    rng = np.random.default_rng(13)
    n = 500
    t = np.arange(n) / n
    X0 = np.column_stack([np.ones(n), np.sin(2 * np.pi * 3 * t)])
    z = np.cos(2 * np.pi * 1.5 * t)
    X1 = np.column_stack([X0, z])
    hits = 0
    for _ in range(50):
        y = X0 @ [0.3, 1.0] + 1.5 * z + _ar1(rng, n, 0.9)  # β/se(β) ≈ 5.4 with σ²_LR = 19
        e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
        e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
        hits += lr_test({"a": e0}, {"a": e1}, 1).p < 0.01
    assert hits >= 40


def test_lr_test_pools_experiments_and_outputs():
    rng = np.random.default_rng(14)
    e1 = {k: rng.standard_normal((300, 2)) for k in ("a", "b")}
    e0 = {k: v + 0.2 * np.sin(np.arange(300) / 20.0)[:, None] for k, v in e1.items()}
    r = lr_test(e0, e1, 2)
    assert r.n == 600 and 1.0 <= r.n_eff <= 600
    assert r.lr_white == pytest.approx(sum(600 * math.log(np.sum(e0[k] ** 2) / np.sum(e1[k] ** 2)) for k in e0))
    assert r.stat <= r.lr_white + 1e-9 and r.p < 1e-6
    assert set(r.per_experiment) == {"a", "b"} and r.to_dict()["df"] == 2


def test_lr_test_non_finite_and_no_gain():
    e = np.random.default_rng(15).standard_normal(100)
    assert lr_test({"a": e}, {"a": e}, 1).p == 1.0  # identical fits: no evidence
    bad = e.copy()
    bad[3] = np.nan
    assert lr_test({"a": e}, {"a": bad}, 1).p == 1.0  # the augmented model diverged
    r = lr_test({"a": bad}, {"a": e}, 1)  # the nominal diverged, the augmented did not
    assert r.p == 0.0 and math.isinf(r.stat)
    assert lr_test({"a": e}, {"a": 1.1 * e}, 1).p == 1.0  # the alternative fits worse


def test_lr_test_batch_means_uses_the_f_reference():
    rng = np.random.default_rng(16)
    e1 = rng.standard_normal(400)
    e0 = e1 + 0.1 * np.linspace(-1, 1, 400)
    r = lr_test({"a": e0}, {"a": e1}, 1, method="batch_means", batches=8)
    assert r.reference == "F" and r.reference_dof == 7
    assert r.p == pytest.approx(stats.f.sf(r.stat, 1, 7))


def test_lr_test_errors_name_the_field():
    e = np.zeros(10)
    with pytest.raises(ConfigError, match="df must be a positive integer"):
        lr_test({"a": e}, {"a": e}, 0)
    with pytest.raises(ConfigError, match="experiment 'b' has no alternative residual"):
        lr_test({"a": e, "b": e}, {"a": e}, 1)
    with pytest.raises(ConfigError, match="unknown basis 'gls'"):
        lr_test({"a": e}, {"a": e}, 1, basis="gls")
    with pytest.raises(ConfigError, match="unknown option 'bandwith'"):
        lr_test({"a": e}, {"a": e}, 1, bandwith=3)
    with pytest.raises(ConfigError, match=r"shape \(10, 1\) ≠ alt \(9, 1\)"):
        lr_test({"a": e}, {"a": e[:9]}, 1)


# --- multiplicity ----------------------------------------------------------------------------------

def test_adjust_values():
    assert adjust(0.001, 17) == pytest.approx(0.017)
    assert adjust(0.2, 17) == 1.0
    assert adjust(0.001, 17, "holm") == pytest.approx(0.017)
    holm = adjust([0.001, 0.004, 0.03], 10, "holm")
    assert np.allclose(holm, [0.01, 0.036, 0.24])
    assert np.allclose(adjust([0.001, 0.004, 0.03], 10), [0.01, 0.04, 0.3])
    with pytest.raises(ConfigError, match="m \\(every column scored\\) must be an integer ≥ the 3 tested"):
        adjust([0.1, 0.2, 0.3], 2)
    with pytest.raises(ConfigError, match="p-values must lie in \\[0, 1\\]"):
        adjust(1.5, 3)
    with pytest.raises(ConfigError, match="unknown method 'fdr'"):
        adjust(0.1, 3, "fdr")


@settings(max_examples=100, deadline=None)
@given(ps=st_h.lists(st_h.floats(0.0, 1.0), min_size=1, max_size=6), extra=st_h.integers(0, 30),
       bump=st_h.floats(0.0, 1.0), i=st_h.integers(0, 5))
def test_adjust_is_bounded_and_monotone(ps, extra, bump, i):
    m = len(ps) + extra
    for method in ("bonferroni", "holm"):
        a = adjust(ps, m, method)
        assert np.all((a >= np.asarray(ps) - 1e-15) & (a <= 1.0))
        assert np.all(adjust(ps, m + 1, method) >= a - 1e-15)  # more columns scored: never smaller
        up = list(ps)
        up[i % len(ps)] = min(1.0, up[i % len(ps)] + bump)
        assert np.all(adjust(up, m, method) >= a - 1e-15)  # a larger p-value: never smaller
    assert np.all(adjust(ps, m, "holm") <= adjust(ps, m, "bonferroni") + 1e-15)


# --- thresholds ------------------------------------------------------------------------------------

def test_acceptance_thresholds_validate_and_round_trip():
    t = AcceptanceThresholds()
    assert AcceptanceThresholds.from_mapping(t.to_dict()) == t
    assert t.lr_options()["basis"] in ("score", "residual")
    with pytest.raises(ConfigError, match="acceptance.alpah: unknown acceptance option"):
        AcceptanceThresholds.from_mapping({"alpah": 0.05})
    with pytest.raises(ConfigError, match="acceptance.alpha: must be a number in \\(0, 1\\)"):
        AcceptanceThresholds(alpha=1.5)
    with pytest.raises(ConfigError, match="acceptance.lrv_method: unknown method"):
        AcceptanceThresholds(lrv_method="kernel")
    with pytest.raises(ConfigError, match="acceptance.ljung_box_veto: must be true or false"):
        AcceptanceThresholds(ljung_box_veto="no")
    e = np.random.default_rng(1).standard_normal(200)
    assert t.lr_test({"a": e + 0.01}, {"a": e}, 1).p == lr_test({"a": e + 0.01}, {"a": e}, 1, **t.lr_options()).p
    assert t.adjust(0.001, 5) == pytest.approx(0.005)


# --- drift noise kinds (trms_id.data.noise, used by the level benchmark) --------------------------

def test_sine_drift_and_random_walk_noise():
    n, dt = 1000, 0.01
    base = {"sigma": 0.1, "ar1_sigma": 0.2, "ar1_phi": 0.9}
    y0 = corrupt({"y": np.zeros(n)}, {"y": base}, seed=3, dt=dt)["y"]
    yd = corrupt({"y": np.zeros(n)}, {"y": {**base, "drift_amplitude": 0.5, "drift_period": 40.0}}, seed=3, dt=dt)["y"]
    d = yd - y0  # the earlier streams are unchanged: the difference is the drift alone
    tk = np.arange(n) * dt
    fit = np.linalg.lstsq(np.column_stack([np.sin(2 * np.pi * tk / 40), np.cos(2 * np.pi * tk / 40)]), d, rcond=None)
    assert np.hypot(*fit[0]) == pytest.approx(0.5, rel=1e-9) and fit[1][0] < 1e-20
    phases = {round(float(np.arctan2(*np.linalg.lstsq(np.column_stack([np.sin(2 * np.pi * tk / 40),
                                                                       np.cos(2 * np.pi * tk / 40)]),
                                                      corrupt({"y": np.zeros(n)}, {"y": {"drift_amplitude": 1.0,
                                                                                         "drift_period": 40.0}},
                                                              seed=s, dt=dt)["y"], rcond=None)[0][::-1])), 6)
              for s in range(5)}
    assert len(phases) == 5  # a random phase per seed
    ends = np.array([corrupt({"y": np.zeros(n)}, {"y": {"walk_sigma": 2.0}}, seed=s, dt=dt)["y"][-1]
                     for s in range(400)])
    assert np.std(ends) == pytest.approx(2.0 * math.sqrt((n - 1) * dt), rel=0.12)
    with pytest.raises(ConfigError, match="noise.y.drift_amplitude: a sinusoidal drift needs drift_period"):
        corrupt({"y": np.zeros(5)}, {"y": {"drift_amplitude": 1.0}}, seed=0, dt=dt)


# --- the level benchmark ---------------------------------------------------------------------------

@pytest.mark.slow
def test_quick_level_benchmark_matches_the_committed_rows(tmp_path):
    """--quick reruns the first seeds of each row; its rejection counts must lie in the binomial band of the full run."""
    committed = json.loads((ROOT / "benchmarks" / "discovery_level.json").read_text())
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "discovery_level.py"), "--quick",
                           "--no-sensitivity", "--out", str(tmp_path)], capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    quick = json.loads((tmp_path / "discovery_level.json").read_text())["results"]
    full = committed["results"]
    assert quick["default"] == full["default"]
    for table in ("level", "power"):
        for row, q in quick[table].items():
            f = full[table][row]
            # the quick seeds are the full run's first seeds: their count should match; allow the binomial
            # 99.9 % band around the full run's rate (solver round-off on another machine can flip a run)
            n = q["runs"]
            p = min(max(f["rate"], 1.0 / f["runs"]), 1 - 1.0 / f["runs"])
            lo, hi = stats.binom.ppf(0.0005, n, p), stats.binom.ppf(0.9995, n, p)
            assert lo <= q["rejections"] <= hi, (table, row, q, f)
            assert q["rejections"] == f["first_seeds"]["rejections"] or abs(q["rejections"] -
                                                                             f["first_seeds"]["rejections"]) <= 2
    for row in ("white", "ar1_0.9", "mix_0.995", "drift"):
        assert full["level"][row]["rate"] <= 0.02, (row, full["level"][row])
