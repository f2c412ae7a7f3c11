"""Residual whiteness and independence tests (autocorrelation band, Ljung–Box, input cross-correlation, noise floor).

The tests follow Ljung, *System Identification* (2nd ed.) §16.6 and MATLAB ``resid``: the
normalised autocorrelation r_ee(k), k = 1…L, of a white residual of length N is approximately
N(0, 1/N), so it should stay inside ±z_{1−α/2}/√N; the portmanteau statistic
Q = N(N+2)·Σ r_ee(k)²/(N−k) is χ²(L) (Ljung–Box 1978); the cross-correlation r_ue(k) of the
residual with an input at lags k = 0…L is N(0, 1/N) when the residual is independent of past
inputs, so N·Σ r_ue(k)² ≈ χ²(L+1) for a white input and a band test otherwise. All p-values of one
:class:`ResidualTests` are combined by Bonferroni.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy import stats

from . import statistics as _statistics

DEFAULT_LAGS = 25  # MATLAB resid
DEFAULT_LEVEL = 0.99  # MATLAB resid confidence band


def autocorrelation(e: np.ndarray, lags: int) -> np.ndarray:
    """Normalised autocorrelation r(0…lags) of a 1-D signal (mean removed); r(0) = 1."""
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = e.size
    den = float(np.dot(e, e))
    if den == 0.0:
        return np.r_[1.0, np.zeros(lags)]
    return np.array([float(np.dot(e[: n - k], e[k:])) / den for k in range(lags + 1)])


def cross_correlation(u: np.ndarray, e: np.ndarray, lags: int) -> np.ndarray:
    """Normalised cross-correlation r_ue(k) = Σ u(t−k)·e(t) / (‖u‖‖e‖), k = 0…lags (means removed)."""
    u = np.asarray(u, dtype=float) - np.mean(u)
    e = np.asarray(e, dtype=float) - np.mean(e)
    n = e.size
    den = math.sqrt(float(np.dot(u, u)) * float(np.dot(e, e)))
    if den == 0.0:
        return np.zeros(lags + 1)
    return np.array([float(np.dot(u[: n - k], e[k:])) / den for k in range(lags + 1)])


def ljung_box(r: np.ndarray, n: int) -> tuple[float, float]:
    """(Q, p-value) of the Ljung–Box statistic from autocorrelations r(0…L) of n samples."""
    lags = r.size - 1
    k = np.arange(1, lags + 1)
    q = float(n * (n + 2) * np.sum(r[1:] ** 2 / (n - k)))
    return q, float(stats.chi2.sf(q, lags))


def effective_sample_size(e: np.ndarray, method: str = _statistics.AcceptanceThresholds.lrv_method) -> float:
    """N·γ̂(0)/σ̂²_LR bounded to [1, N], with σ̂²_LR the long-run variance (``analysis.statistics``).

    The lag-1 AR(1) correction used before underestimated the colour of mixed white + slow noise (its
    ρ₁ is the white share's, not the slow pole's) and let the LR test reject a true null at 11–52 % for a
    nominal 1 % (issue 13); the long-run variance counts every lag.
    """
    return _statistics.effective_sample_size(e, method)


def noise_sigma_estimate(y: np.ndarray) -> float:
    """Measurement-noise σ of a smooth sampled signal from its third differences.

    For y = s + e with s smooth at the sample rate and e white, Δ³y ≈ Δ³e with variance 20σ²
    (binomial coefficients 1, 3, 3, 1); a robust (MAD) spread keeps steps from inflating it.
    """
    d3 = np.diff(np.asarray(y, dtype=float), 3)
    if d3.size < 4:
        return float("nan")
    mad = float(np.median(np.abs(d3 - np.median(d3)))) * 1.4826
    return mad / math.sqrt(20.0)


@dataclass(frozen=True)
class ResidualTests:
    """Residual tests of one residual signal (one output of one experiment).

    Attributes
    ----------
    n : int
        Number of samples.
    lags : int
        Maximum lag L.
    level : float
        Confidence level of the bands (0.99 as MATLAB ``resid``).
    acf : (L+1,) array
        Normalised autocorrelation r_ee(0…L).
    band : float
        Half-width z/√N of the whiteness band.
    acf_outside : int
        Number of lags 1…L with |r_ee| above the band.
    acf_p : float
        p-value of that count (binomial with the per-lag exceedance probability 1 − level).
    ljung_box_q, ljung_box_p : float
        Ljung–Box Q over lags 1…L and its χ²(L) p-value.
    xcorr : mapping input -> (L+1,) array
        Cross-correlation r_ue(0…L) with each input.
    xcorr_p : mapping input -> float
        p-value of max_k |r_ue(k)|·√N (Šidák over the L+1 lags).
    mse : float
        Mean squared residual (output unit²).
    sigma : float or None
        Noise σ used for the noise-floor test (given or estimated).
    floor_p : float or None
        p-value of N_eff·MSE/σ² under χ²(N_eff) (small: MSE above the noise floor).
    """

    n: int
    lags: int
    level: float
    acf: np.ndarray = field(repr=False)
    band: float
    acf_outside: int
    acf_p: float
    ljung_box_q: float
    ljung_box_p: float
    xcorr: Mapping[str, np.ndarray] = field(repr=False)
    xcorr_p: Mapping[str, float]
    mse: float
    sigma: float | None
    floor_p: float | None

    @property
    def p_values(self) -> dict[str, float]:
        out = {"acf_band": self.acf_p, "ljung_box": self.ljung_box_p}
        out.update({f"xcorr[{k}]": v for k, v in self.xcorr_p.items()})
        if self.floor_p is not None:
            out["noise_floor"] = self.floor_p
        return out

    @property
    def min_p(self) -> float:
        return min(self.p_values.values())

    def to_dict(self) -> dict:
        return {"n": self.n, "lags": self.lags, "level": self.level, "band": self.band,
                "acf_outside": self.acf_outside, "acf_p": self.acf_p, "ljung_box_q": self.ljung_box_q,
                "ljung_box_p": self.ljung_box_p, "xcorr_p": dict(self.xcorr_p),
                "xcorr_max": {k: float(np.max(np.abs(v))) for k, v in self.xcorr.items()},
                "mse": self.mse, "sigma": self.sigma, "floor_p": self.floor_p}


def residual_tests(e: np.ndarray, inputs: Mapping[str, np.ndarray] | None = None, *, lags: int = DEFAULT_LAGS,
                   level: float = DEFAULT_LEVEL, sigma: float | None = None) -> ResidualTests:
    """Run the residual tests on one residual signal.

    Parameters
    ----------
    e : (N,) array
        Residual y − ŷ (output unit).
    inputs : mapping name -> (N,) array, optional
        Inputs for the cross-correlation test (constant inputs are skipped).
    lags : int
        Maximum lag L (25 as MATLAB ``resid``); reduced to N/4 for short records.
    level : float
        Band confidence level in (0, 1).
    sigma : float, optional
        Known noise σ (output unit); enables the noise-floor test.
    """
    e = np.asarray(e, dtype=float).ravel()
    n = e.size
    lags = int(max(1, min(lags, n // 4)))
    r = autocorrelation(e, lags)
    z = float(stats.norm.ppf(0.5 + level / 2))
    band = z / math.sqrt(n)
    outside = int(np.sum(np.abs(r[1:]) > band))
    acf_p = float(stats.binom.sf(outside - 1, lags, 1.0 - level)) if outside > 0 else 1.0
    q, qp = ljung_box(r, n)
    xc: dict[str, np.ndarray] = {}
    xp: dict[str, float] = {}
    for name, u in (inputs or {}).items():
        u = np.asarray(u, dtype=float).ravel()
        if u.size != n or np.std(u) == 0.0:
            continue
        c = cross_correlation(u, e, lags)
        xc[name] = c
        # Largest standardised cross-correlation over L+1 lags; Šidák correction for the max.
        p1 = 2.0 * float(stats.norm.sf(float(np.max(np.abs(c))) * math.sqrt(n)))
        xp[name] = float(1.0 - (1.0 - min(p1, 1.0)) ** (lags + 1))
    mse = float(np.mean(e ** 2))
    floor_p = None
    if sigma is not None and sigma > 0:
        neff = effective_sample_size(e)
        floor_p = float(stats.chi2.sf(neff * mse / sigma ** 2, neff))
    return ResidualTests(n, lags, level, r, band, outside, acf_p, q, qp, xc, xp, mse, sigma, floor_p)


@dataclass(frozen=True)
class Detection:
    """Combined verdict of several residual tests (Bonferroni over every p-value).

    ``detected`` is True when the smallest p-value times the number of tests is below ``alpha``.
    """

    detected: bool
    alpha: float
    n_tests: int
    min_p: float
    adjusted_p: float
    failing: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"detected": self.detected, "alpha": self.alpha, "n_tests": self.n_tests, "min_p": self.min_p,
                "adjusted_p": self.adjusted_p, "failing": list(self.failing)}


def combine(tests: Mapping[str, ResidualTests], alpha: float = 0.01,
            include: Sequence[str] | None = None) -> Detection:
    """Bonferroni combination of the tests of several residuals (keys name experiment/output).

    ``include`` limits the p-value kinds used (e.g. ``("ljung_box", "noise_floor")``); default all.
    """
    ps: dict[str, float] = {}
    for key, t in tests.items():
        for kind, p in t.p_values.items():
            base = kind.split("[")[0]
            if include is not None and base not in include:
                continue
            ps[f"{key}:{kind}"] = p
    if not ps:
        return Detection(False, alpha, 0, 1.0, 1.0, ())
    m = len(ps)
    min_p = min(ps.values())
    adjusted = min(1.0, min_p * m)
    failing = tuple(sorted(k for k, p in ps.items() if p * m < alpha))
    return Detection(adjusted < alpha, alpha, m, min_p, adjusted, failing)
