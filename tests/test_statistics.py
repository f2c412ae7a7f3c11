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
from trms_id.analysis.statistics import (AcceptanceThresholds, LRV_METHODS, adjust, ar_spectrum_along, autocovariance,
                                         bandwidth, effective_sample_size, long_run_variance, lr_test)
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


@pytest.mark.parametrize("basis", ["restored", "alternative"])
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


def _slow_regression(rng, phi, beta, runs):
    """A nominal of five slow columns (trend, quadratic, two sines) that absorbs slow noise, a slow candidate."""
    n = 500
    t = np.arange(n) / n
    X0 = np.column_stack([np.ones(n), t, t ** 2, np.sin(4 * np.pi * t), np.cos(4 * np.pi * t)])
    z = t * np.cos(2 * np.pi * t)
    X1 = np.column_stack([X0, z])
    out = {b: [] for b in ("restored", "null", "alternative")}
    for _ in range(runs):
        y = X0 @ np.ones(5) + beta * z + _ar1(rng, n, phi) + 0.5 * rng.standard_normal(n)
        e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
        e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
        for b in out:
            out[b].append(lr_test({"a": e0}, {"a": e1}, 1, basis=b).p)
    return {b: np.array(v) for b, v in out.items()}


def test_alternative_residual_lacks_the_noise_the_effect_absorbed():
    """AR(1) φ = 0.98 + white: the alternative's residual is orthogonal to the fitted change, so its κ is too small
    and the Wald-type test rejects a true null several times too often; the null and restored bases do not."""
    p = _slow_regression(np.random.default_rng(21), 0.98, 0.0, 200)
    assert np.mean(p["alternative"] < 0.01) >= 0.05
    for b in ("restored", "null"):
        assert np.mean(p[b] < 0.01) <= _band(200, 0.01)[1], b


def test_restored_basis_keeps_strong_effects_the_null_basis_hides():
    """White noise, a slow effect: the null residual carries the effect, its κ grows with it and the LM-type
    statistic saturates (p ≈ 0.1 for an effect ten times the noise); the restored basis stays significant."""
    rng = np.random.default_rng(22)
    n = 500
    t = np.arange(n) / n
    X0 = np.column_stack([np.ones(n), np.sin(2 * np.pi * 3 * t)])
    z = np.cos(2 * np.pi * 1.5 * t)
    X1 = np.column_stack([X0, z])
    for beta in (0.5, 1.0):
        p_null, p_restored = [], []
        for _ in range(10):
            y = X0 @ [0.3, 1.0] + beta * z + rng.standard_normal(n)
            e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
            e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
            p_null.append(lr_test({"a": e0}, {"a": e1}, 1, basis="null").p)
            r = lr_test({"a": e0}, {"a": e1}, 1, basis="restored")
            p_restored.append(r.p)
            assert 0.0 <= r.restored_share < 1.0
        assert max(p_restored) < 1e-4 and np.median(p_null) > 1e-3, (beta, p_restored, p_null)


def test_restored_share_is_the_first_critical_share():
    """On slow coloured noise with effects from none to strong: w* < 1 exactly when the restored change is of
    critical size there (w*²·T = q, up to the bisection tolerance or an AR-order jump, never below q), w* = 1
    only with T ≤ q; the restored test rejects at its level whenever the null basis does, and, where T(w) is
    non-increasing, never more than the alternative basis."""
    from trms_id.analysis.statistics import _kappa

    rng = np.random.default_rng(23)
    n = 500
    t = np.arange(n) / n
    X0 = np.column_stack([np.ones(n), np.sin(2 * np.pi * 3 * t)])
    z = np.cos(2 * np.pi * 1.5 * t)
    X1 = np.column_stack([X0, z])
    seen = {"interior": 0, "monotone": 0}
    for phi, beta in [(0.0, b) for b in (0.0, 0.2, 0.4, 1.0)] + [(0.98, b) for b in (0.0, 1.0, 3.0)]:
        for _ in range(5):
            noise = _ar1(rng, n, phi) + 0.5 * rng.standard_normal(n) if phi else rng.standard_normal(n)
            y = X0 @ [0.3, 1.0] + beta * z + noise
            e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
            e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
            r = lr_test({"a": e0}, {"a": e1}, 1, basis="restored")
            r_null = lr_test({"a": e0}, {"a": e1}, 1, basis="null")
            r_alt = lr_test({"a": e0}, {"a": e1}, 1, basis="alternative")
            q = stats.f.isf(0.01, 1, r.reference_dof)
            w = r.restored_share
            assert 0.0 < w <= 1.0
            if w < 1.0:
                seen["interior"] += 1
                # reached from below in steps of ≤ 1e-4 in w (monotone case) or from above by bisection
                assert r.p < 0.01 and w * w * r.stat >= q * (1 - 2e-3), (beta, w, r.stat, q)
            else:
                assert r.stat <= q * (1 + 1e-9) and r.stat == pytest.approx(r_null.stat, rel=1e-12)
            if r_null.p < 0.01:
                assert r.p < 0.01
            log_ratio = math.log(np.sum(e0 ** 2) / np.sum(e1 ** 2))
            T = [n / _kappa((e1 + s * (e0 - e1))[:, None], "prewhiten", {})[0] * log_ratio
                 for s in np.linspace(0, 1, 26)]
            if np.all(np.diff(T) <= 1e-12 * max(T)):
                seen["monotone"] += 1
                assert r_null.stat - 1e-9 <= r.stat <= r_alt.stat + 1e-9
    assert seen["interior"] >= 3 and seen["monotone"] >= 3, seen  # both branches were exercised


def test_restored_share_bisects_when_the_statistic_rises():
    """A statistic that dips and rises again in w (a strong effect): the iteration's first step overshoots the
    set w²·T(w) ≥ q and bisection returns its first crossing; a non-increasing T gives the fixed point."""
    from trms_id.analysis.statistics import _restored_share

    q = 10.0

    def run(T):
        return _restored_share(lambda w: (T(w), math.inf, {}), lambda nu: q, T(0.0), math.inf, {})

    w, (stat, _, _) = run(lambda w: 40.0 * (1 - w) ** 2 + 30.0 * w ** 2)  # min 17 at w = 4/7; w²T = q at ≈ 0.62
    grid = np.linspace(0, 1, 100001)
    first = grid[np.argmax(grid ** 2 * (40.0 * (1 - grid) ** 2 + 30.0 * grid ** 2) >= q)]
    assert w == pytest.approx(first, abs=2e-4) and w * w * stat >= q
    w, (stat, _, _) = run(lambda w: 40.0 / (1 + 3 * w))  # non-increasing: w²·40/(1 + 3w) = q
    assert w == pytest.approx((3 + math.sqrt(9 + 16)) / 8, abs=2e-3) and w * w * stat == pytest.approx(q, rel=5e-3)
    w, (stat, _, _) = run(lambda w: 5.0 + 0.0 * w)  # never critical: everything restored
    assert w == 1.0 and stat == 5.0


def test_restored_and_null_bases_cannot_reject_a_strong_slow_effect_on_coloured_noise():
    """AR(1) φ = 0.9 noise, a slow effect at β/se ≈ 11: with d in the residual κ grows with the effect, the statistic
    is bounded whatever its size, and the null and restored bases never reject; the default (alternative) always
    does. This is why neither is the default, and why their low level on slow noise is no evidence of calibration."""
    rng = np.random.default_rng(24)
    n = 500
    t = np.arange(n) / n
    X0 = np.column_stack([np.ones(n), np.sin(2 * np.pi * 3 * t)])
    z = np.cos(2 * np.pi * 1.5 * t)
    X1 = np.column_stack([X0, z])
    hits = {"alternative": 0, "restored": 0, "null": 0}
    stats_by_beta = {}
    for beta in (3.0, 6.0):
        for _ in range(12):
            y = X0 @ [0.3, 1.0] + beta * z + _ar1(rng, n, 0.9)
            e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
            e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
            for b in hits:
                r = lr_test({"a": e0}, {"a": e1}, 1, basis=b)
                hits[b] += r.p < 0.01
                stats_by_beta.setdefault((b, beta), []).append(r.stat)
    assert hits["alternative"] == 24 and hits["restored"] <= 2 and hits["null"] <= 2, hits
    # doubling the effect raises the alternative basis' statistic (n·log(RSS₀/RSS₁) grows with it) but lowers the
    # null basis' (κ grows faster than the log-ratio)
    ratio = {b: np.median(stats_by_beta[(b, 6.0)]) / np.median(stats_by_beta[(b, 3.0)]) for b in ("alternative", "null")}
    assert ratio["null"] < 1.0 < ratio["alternative"], ratio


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


def test_ar_spectrum_along_a_direction_matches_the_toeplitz_quadratic_form():
    """dᵀΣ̂d from the frequency domain equals the quadratic form with the AR model's exact autocovariance; on AR(1)
    φ = 0.9 a sinusoid at ω = 0.075 rad/sample is inflated by S(ω)/γ(0) ≈ 12.6 (not the long-run 19), and a
    long record's estimate is within its own delta-method spread of that truth."""
    from scipy.linalg import toeplitz

    rng = np.random.default_rng(31)
    n, phi = 4000, 0.9
    e = _ar1(rng, n, phi)
    d = np.sin(0.075 * np.arange(n))
    q, nu, p = ar_spectrum_along(e, d, order=1)
    # the same AR(1) model's autocovariance γ(k) = s²φ̂^|k|/(1 − φ̂²), summed in the time domain
    x = e - e.mean()
    f = x[1:] @ x[:-1] * 2 / (x[1:] @ x[1:] + x[:-1] @ x[:-1])  # Burg's first reflection coefficient
    s2 = np.mean(x ** 2) * (1 - f * f)
    exact = d @ toeplitz(s2 * f ** np.arange(n) / (1 - f * f)) @ d
    assert p == 1 and q == pytest.approx(exact, rel=1e-6)
    truth = (1 - phi ** 2) / abs(1 - phi * np.exp(-0.075j)) ** 2
    assert truth == pytest.approx(12.6, abs=0.1)
    kappa = q / (np.var(e) * (d @ d))
    assert abs(math.log(kappa / truth)) < 3 * math.sqrt(2 / nu)
    assert 50 < nu < 5000  # finite: the AR model's uncertainty at ω


def test_direction_basis_holds_its_level_and_keeps_power_on_a_fast_change():
    """A change at 0.6 Hz (50 Hz sampling) on AR(1) φ = 0.9 noise: the direction basis charges the noise spectrum
    at the change's frequency, the alternative basis its long-run variance. Both hold the 5 % level on 300
    nulls; the direction basis has more power on the same effect."""
    n = 750
    t = np.arange(n) * 0.02
    X0 = np.column_stack([np.ones(n), np.sin(2 * np.pi * 0.2 * t), np.cos(2 * np.pi * 0.2 * t)])
    z = np.sin(2 * np.pi * 0.6 * t)
    X1 = np.column_stack([X0, z])

    def pvals(beta, runs, seed):
        rng = np.random.default_rng(seed)
        out = {"alternative": [], "direction": []}
        for _ in range(runs):
            y = X0 @ [0.1, 1.0, 0.5] + beta * z + _ar1(rng, n, 0.9)
            e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
            e1 = y - X1 @ np.linalg.lstsq(X1, y, rcond=None)[0]
            for b in out:
                out[b].append(lr_test({"a": e0}, {"a": e1}, 1, basis=b).p)
        return {b: np.asarray(v) for b, v in out.items()}

    null = pvals(0.0, 300, 32)
    assert np.mean(null["direction"] < 0.05) <= _band(300)[1]
    effect = pvals(0.6, 60, 33)
    assert np.mean(effect["direction"] < 0.01) > np.mean(effect["alternative"] < 0.01) + 0.15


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
    with pytest.raises(ConfigError, match="restore_alpha must be a number in \\(0, 1\\)"):
        lr_test({"a": e}, {"a": e}, 1, restore_alpha=0.0)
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
    assert t.lr_options()["basis"] == "alternative" and t.lr_options()["restore_alpha"] == t.alpha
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
    """--quick reruns the committed run's first seeds (10 nulls per target row, 5 + 3 power runs on white noise):
    every run must reproduce the committed fits (white LR) and the committed p-value, seed by seed."""
    committed = json.loads((ROOT / "benchmarks" / "discovery_level.json").read_text())
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "discovery_level.py"), "--quick",
                           "--no-sensitivity", "--workers", "1", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    quick = json.loads((tmp_path / "discovery_level.json").read_text())["results"]
    full = committed["results"]
    assert quick["default"] == full["default"] == AcceptanceThresholds().lr_options()
    checked = 0
    for table in ("level", "power", "power_strong"):
        for row, q in quick[table].items():
            f = full[table][row]["first_seeds"]
            mine = q["first_seeds"]
            assert mine["seeds"] == f["seeds"] and len(f["seeds"]) > 0, (table, row)
            # same seeds → the same fits and the same statistic; the tolerance only absorbs solver round-off
            # across machines (independent runs would give unrelated p-values, uniform on [0, 1] under the null)
            assert [v is None for v in mine["lr_white"]] == [v is None for v in f["lr_white"]], (table, row)
            assert np.allclose([v for v in mine["lr_white"] if v is not None],
                               [v for v in f["lr_white"] if v is not None], rtol=1e-4, atol=1e-6), (table, row)
            assert np.allclose(mine["p"], f["p"], rtol=1e-3, atol=1e-7), (table, row, mine["p"], f["p"])
            assert mine["rejections"] == f["rejections"]
            checked += len(f["seeds"])
    assert checked == 48
    # discover's decision (LR and the held-out rule): the same held-out scores and decision p-values, seed by seed
    for table, rows in quick["decision"].items():
        for row, q in rows.items():
            f, mine = full["decision"][table][row]["first_seeds"], q["first_seeds"]
            for key in ("v0", "v1"):
                assert [v is None for v in mine[key]] == [v is None for v in f[key]], (table, row, key)
                assert np.allclose([v for v in mine[key] if v is not None], [v for v in f[key] if v is not None],
                                   rtol=1e-4), (table, row, key)
            assert np.allclose(mine["p"], f["p"], rtol=1e-3, atol=1e-7), (table, row)
    level = full["level"]
    for row in ("white", "ar1_0.9", "mix_0.995", "drift"):  # the target rows: ≥ 500 Monte-Carlo nulls each
        assert level[row]["runs"] >= 500, (row, level[row])
        k, n = level[row]["rejections"], level[row]["runs"]
        lo, hi = level[row]["ci95"]
        assert lo == pytest.approx(stats.beta.ppf(0.025, k, n - k + 1) if k else 0.0)
        assert hi == pytest.approx(stats.beta.ppf(0.975, k + 1, n - k) if k < n else 1.0)


def test_an_underflowed_p_value_reads_as_a_bound_not_as_zero():
    """A likelihood-ratio p below the smallest float is stored as 0.0; the report must not print "p = 0"."""
    from scipy import stats

    from trms_id.analysis.statistics import format_p

    p = float(stats.chi2.sf(5000.0, 1))  # far below 1e-308: underflows
    assert p == 0.0
    assert format_p(p) == "< 1e-300"
    assert format_p(3.2e-164) == "3.2e-164" and format_p(0.0123) == "0.0123"
    assert format_p(None) == "—" and format_p(float("nan")) == "—"


def _records(y_nom, y, y_after, names):
    """SplitEvaluation records (one output ``y``) of a baseline and of a refit on the same measured records."""
    def recs(y_sim):
        return {split: {n: {"y": y[n][:, None], "y_sim": y_sim[n][:, None], "outputs": ("y",)} for n in ns}
                for split, ns in names.items()}
    return recs(y_nom), recs(y_after)


@pytest.mark.parametrize("seed", range(5))
def test_record_consistency_tells_a_shared_sensor_drift_from_per_record_wander(seed):
    """A drift r·t shared by three records (two training, one validation) under white noise, refitted as one
    slope: the change explains each record (gains near 1) and the records agree (p < 0.01)."""
    from trms_id.discovery.acceptance import record_consistency
    from trms_id.discovery.evaluation import SplitEvaluation

    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 100.0, 500)
    names = {"train": ("a", "b"), "validation": ("c",)}
    flat = [n for ns in names.values() for n in ns]
    nom = {n: np.sin(0.1 * t + i) for i, n in enumerate(flat)}
    y = {n: nom[n] + 0.01 * t + 0.05 * rng.standard_normal(t.size) for n in flat}
    # the refit: one slope for every record (least squares over the training records), as output.drift does
    tt = np.concatenate([t for n in names["train"]])
    rr = np.concatenate([y[n] - nom[n] for n in names["train"]])
    after = {n: nom[n] + (tt @ rr / (tt @ tt)) * t for n in flat}
    before_recs, after_recs = _records(nom, y, after, names)
    gains, p = record_consistency(SplitEvaluation(before_recs), SplitEvaluation(after_recs), {"y": 0.05})
    assert set(gains) == {"train:a", "train:b", "validation:c"}
    assert all(abs(g - 1.0) < 0.1 for g in gains.values()) and p < 0.01


def test_record_consistency_refuses_most_per_record_random_walks():
    """A random walk per record, fitted as one pooled drift (the generic suite's drift null): the per-record
    gains scatter, and in 200 draws fewer than a fifth are called shared at 5 % (30 here)."""
    from trms_id.discovery.acceptance import record_consistency
    from trms_id.discovery.evaluation import SplitEvaluation

    t = np.linspace(0.0, 100.0, 500)
    names = {"train": ("a", "b"), "validation": ("c",)}
    flat = [n for ns in names.values() for n in ns]
    shared = 0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        nom = {n: np.zeros_like(t) for n in flat}
        y = {n: np.cumsum(rng.standard_normal(t.size)) * 0.01 + 0.05 * rng.standard_normal(t.size) for n in flat}
        tt = np.concatenate([t for n in names["train"]])
        rr = np.concatenate([y[n] for n in names["train"]])
        after = {n: (tt @ rr / (tt @ tt)) * t for n in flat}
        before_recs, after_recs = _records(nom, y, after, names)
        _, p = record_consistency(SplitEvaluation(before_recs), SplitEvaluation(after_recs), {"y": 0.05})
        shared += p < 0.05
    # three independent walks agree in sign and size rarely: about a quarter share the sign, fewer the size
    assert shared < 0.2 * 200, shared
    # fewer than two records with a change: the rule cannot apply
    one = {"train": ("a",), "validation": ()}
    b1, a1 = _records({"a": np.zeros_like(t)}, {"a": t * 0.01}, {"a": t * 0.01}, one)
    assert math.isnan(record_consistency(SplitEvaluation(b1), SplitEvaluation(a1), {"y": 1.0})[1])


def test_residual_wander_tells_a_random_walk_left_over_from_white_noise():
    """KPSS on the training residuals after a refit (``residual_wander``): white residuals stay under the 1 %
    critical value in most draws (5 of 100 draws of two records reach it: the test is oversized at N = 500;
    the bound allows 8), residuals that still carry a random walk per record exceed it in most (96 of 100; the
    generic suite's drift null after a pooled drift fit)."""
    from trms_id.discovery.acceptance import residual_wander
    from trms_id.discovery.evaluation import SplitEvaluation

    t = np.linspace(0.0, 100.0, 500)
    names = {"train": ("a", "b"), "validation": ("c",)}
    flat = [n for ns in names.values() for n in ns]
    over = {"white": 0, "walk": 0}
    for seed in range(100):
        rng = np.random.default_rng(seed)
        for kind in over:
            noise = {n: 0.05 * rng.standard_normal(t.size) for n in flat}
            if kind == "walk":
                noise = {n: noise[n] + 0.01 * np.cumsum(rng.standard_normal(t.size)) for n in flat}
            y = {n: np.sin(0.1 * t) + noise[n] for n in flat}
            fitted = {n: np.sin(0.1 * t) for n in flat}
            recs, _ = _records(fitted, y, fitted, names)
            ratio, where = residual_wander(SplitEvaluation(recs), {"y": 0.05})
            assert math.isfinite(ratio) and where.startswith(("a/", "b/"))  # training records only
            over[kind] += ratio >= 1.0
    assert over["white"] <= 8, over
    assert over["walk"] >= 70, over


def test_residual_wander_skips_what_it_cannot_test():
    """A constant, a too-short or a non-finite series is skipped; with none left the result is (NaN, "")."""
    from trms_id.discovery.acceptance import residual_wander
    from trms_id.discovery.evaluation import SplitEvaluation

    names = {"train": ("a", "b", "c")}
    t = np.arange(10.0)
    y = {"a": np.ones(300), "b": np.r_[np.nan, np.zeros(299)], "c": t}
    recs, _ = _records({"a": np.zeros(300), "b": np.zeros(300), "c": np.zeros(10)}, y, y, names)
    ratio, where = residual_wander(SplitEvaluation(recs), {"y": 1.0})
    assert math.isnan(ratio) and where == ""
