"""Acceptance statistics of ``discover`` that hold on coloured residuals: long-run variance, LR test, multiplicity.

Free-run residuals of a grey-box fit are rarely white: slow sensor drift, coloured disturbances and the
model error itself make neighbouring samples correlated, and a likelihood-ratio test that counts every
sample as independent rejects a true null far more often than its nominal level (issue 13: 52 % at 1 %
for 0.5 white + AR(1) φ = 0.995 noise with a lag-1 correction). This module replaces the count of samples by
an *effective* count computed from a long-run-variance (LRV) estimate:

* :func:`long_run_variance` — σ²_LR = Σ_k γ(k) = lim Var(Σ x)/N, by Newey–West (Bartlett kernel),
  batch means, or AR prewhitening (Andrews & Monahan 1992);
* :func:`effective_sample_size` — N·γ(0)/σ²_LR, bounded to [1, N];
* :func:`lr_test` — the Gaussian likelihood-ratio statistic of a nested pair of fits, each experiment's
  sample count replaced by its effective sample size (by default from the augmented fit's residual; other
  bases for comparison), referred to an F distribution whose denominator degrees of freedom are those of
  the LRV estimate (few effective samples → a heavier tail);
* :func:`adjust` — Bonferroni or Holm over every column scored to choose the refits, not only the refits;
* :class:`AcceptanceThresholds` — α, margins and the statistic's settings, fixed before any benchmark ran.

Pure NumPy/SciPy; no model or estimator import, so the functions can be checked on plain arrays.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import stats
from scipy.signal import lfilter

from ..errors import ConfigError

LRV_METHODS = ("newey_west", "batch_means", "prewhiten")
BANDWIDTH_RULES = ("andrews", "nw1994")
BASES = ("restored", "null", "alternative", "score", "direction")
REFERENCES = ("F", "chi2")
ADJUST_METHODS = ("bonferroni", "holm")


# --- long-run variance -----------------------------------------------------------------------------

def autocovariance(x: np.ndarray, max_lag: int, *, demean: bool = True) -> np.ndarray:
    """Biased sample autocovariance γ̂(0…max_lag) = (1/N)·Σ_t x_t x_{t+k} of a 1-D signal (FFT, O(N log N)).

    The 1/N (not 1/(N−k)) normalisation keeps the estimated autocovariance sequence positive
    semi-definite, which every kernel LRV estimator below relies on.
    """
    x = np.asarray(x, dtype=float).ravel()
    n = x.size
    if demean:
        x = x - x.mean()
    max_lag = int(min(max(max_lag, 0), n - 1))
    nfft = 1 << int(math.ceil(math.log2(max(2 * n - 1, 1))))
    f = np.fft.rfft(x, nfft)
    acov = np.fft.irfft(f * np.conj(f), nfft)[: max_lag + 1] / n
    return acov


def bandwidth(x: np.ndarray, rule: str | int = "andrews", *, demean: bool = True) -> int:
    """Truncation lag L of the Bartlett (Newey–West) kernel.

    Parameters
    ----------
    x : (N,) array
        The series.
    rule : {"andrews", "nw1994"} or int
        ``"andrews"``: Andrews (1991) AR(1) plug-in for the Bartlett kernel,
        L = 1.1447·(α̂·N)^{1/3} with α̂ = 4ρ̂²/((1 − ρ̂)²(1 + ρ̂)²) and ρ̂ the lag-1 autocorrelation —
        grows with the persistence of the series; ``"nw1994"``: the fixed rule L = 4·(N/100)^{2/9}
        (Newey & West 1994); an integer is used as given.
    """
    n = np.asarray(x).size
    if isinstance(rule, (int, np.integer)) and not isinstance(rule, bool):
        if rule < 0:
            raise ConfigError(f"bandwidth: must be a non-negative integer, got {rule!r}")
        return int(min(rule, n - 1))
    if rule == "nw1994":
        return int(min(math.floor(4.0 * (n / 100.0) ** (2.0 / 9.0)), n - 1))
    if rule == "andrews":
        g = autocovariance(x, 1, demean=demean)
        rho = float(np.clip(g[1] / g[0], -0.999, 0.999)) if g[0] > 0 else 0.0
        a = 4.0 * rho ** 2 / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
        return int(min(math.ceil(1.1447 * (a * n) ** (1.0 / 3.0)), n - 1))
    raise ConfigError(f"bandwidth: unknown rule {rule!r} (choose from {', '.join(BANDWIDTH_RULES)} or an integer)")


def _newey_west(x: np.ndarray, lag: int, demean: bool) -> float:
    g = autocovariance(x, lag, demean=demean)
    w = 1.0 - np.arange(1, g.size) / (lag + 1.0)
    return float(g[0] + 2.0 * np.sum(w * g[1:]))


def _kernel_relvar(lag: int, n: int) -> float:
    """Relative variance Var(σ̂²)/σ⁴ of a Bartlett-window estimate: (4/3)·L/N (Andrews 1991), at least 2/N."""
    return max(2.0, 4.0 * lag / 3.0) / n


def _burg(x: np.ndarray, max_order: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Burg's AR estimates of every order 0…max_order: (coefficients per order, innovation variances).

    Convention x_t = Σ_i a_i·x_{t−i} + u_t. Burg's reflection coefficients have |k| < 1, so every fitted
    model is stationary (1 − Σa > 0) and, unlike Yule–Walker, Burg is nearly unbiased close to a unit
    root — the case that matters here. O(N·max_order).
    """
    f = x[1:].copy()
    b = x[:-1].copy()
    a = np.zeros(0)
    e = float(x @ x) / x.size
    coefs, var = [a], [e]
    for m in range(max_order):
        den = float(f @ f) + float(b @ b)
        if den <= 0.0:
            break
        k = 2.0 * float(f @ b) / den
        nxt = np.empty(m + 1)
        nxt[:m] = a - k * a[::-1]
        nxt[m] = k
        a = nxt
        e *= 1.0 - k * k
        f, b = f[1:] - k * b[1:], b[:-1] - k * f[:-1]
        coefs.append(a)
        var.append(e)
        if f.size < 2:
            break
    return coefs, np.asarray(var)


def _ar_select(x: np.ndarray, order: int | None, max_order: int | None) -> tuple[np.ndarray, float]:
    """(AR coefficients, innovation variance) of the given order, or of the order minimising
    AIC = N·log σ̂²_p + 2p up to ``max_order`` (default: the Schwert (1989) rule 12·(N/100)^{1/4}, ≤ N/10)."""
    if max_order is None:
        max_order = int(min(math.floor(12.0 * (x.size / 100.0) ** 0.25), x.size // 10))
    coefs, var = _burg(x, max_order if order is None else int(order))
    if order is not None:
        return coefs[-1], float(var[-1])
    i = int(np.argmin(x.size * np.log(np.maximum(var, 1e-300)) + 2.0 * np.arange(var.size)))
    return coefs[i], float(var[i])


def _lag_covariance(x: np.ndarray, p: int) -> np.ndarray:
    """Γ̂_p: the p × p Toeplitz matrix of the sample autocovariances γ̂(0…p−1) of an already demeaned series."""
    g = autocovariance(x, p - 1, demean=False)
    return g[np.abs(np.subtract.outer(np.arange(p), np.arange(p)))]


@dataclass(frozen=True)
class LongRunVariance:
    """A long-run-variance estimate with its approximate degrees of freedom.

    Attributes
    ----------
    value : float
        σ̂²_LR (unit of the series squared); ``inf`` when a prewhitening filter has a unit root.
    dof : float
        ν of the approximation σ̂²_LR/σ²_LR ≈ χ²_ν/ν: B − 1 for B batch means; 2/Var(log σ̂²_LR) otherwise, by
        the delta method — for ``prewhiten`` from the AR coefficients' covariance σ̂²_u·Γ̂_p⁻¹/N (the sum of
        AR coefficients near 1 makes ν small: the data then say little about the long-run variance), for
        Newey–West from the Bartlett window's (4/3)·L/N.
    gamma0 : float
        Sample variance γ̂(0) of the series (about its mean when demeaned).
    n : int
        Number of samples.
    method : str
        Estimator.
    bandwidth : int or None
        Bartlett truncation lag (of the innovations for ``prewhiten``).
    order : int or None
        AR order of ``prewhiten``.
    """

    value: float
    dof: float
    gamma0: float
    n: int
    method: str
    bandwidth: int | None = None
    order: int | None = None

    @property
    def effective_sample_size(self) -> float:
        """N·γ̂(0)/σ̂²_LR bounded to [1, N]."""
        if self.gamma0 == 0.0 or not self.value > 0:
            return float(self.n)
        return float(np.clip(self.n * self.gamma0 / self.value, 1.0, self.n))

    def to_dict(self) -> dict:
        return asdict(self)


def _prewhiten(x: np.ndarray, order: int | None, max_order: int | None, rule: str | int) -> LongRunVariance:
    n = x.size
    a, _ = _ar_select(x, order, max_order)
    p = a.size
    u = lfilter(np.r_[1.0, -a], [1.0], x)[p:]
    # Andrews–Monahan: the AR filter takes the bulk of the colour; a Bartlett window on its innovations
    # takes what is left, and 1/(1 − Σa)² recolours to frequency zero.
    lag = bandwidth(u, rule, demean=False)
    lrv_u = max(_newey_west(u, lag, demean=False), 0.0)
    big_a = 1.0 - float(np.sum(a))
    relvar = _kernel_relvar(lag, u.size)
    if p:
        try:
            var_sum = float(np.mean(u ** 2)) * float(np.sum(np.linalg.solve(_lag_covariance(x, p), np.ones(p)))) / n
        except np.linalg.LinAlgError:
            var_sum = math.inf
        relvar += 4.0 * max(var_sum, 0.0) / big_a ** 2 if big_a > 0 else math.inf
    # Burg's fit is stationary, so 1 − Σa > 0; it is tiny near a unit root (a drift), where the LRV is
    # huge, its dof small, and the effective sample size falls to its lower bound of 1.
    value = lrv_u / big_a ** 2 if big_a > 0 else math.inf
    return LongRunVariance(float(value), float(2.0 / relvar) if relvar > 0 else float(n), float(np.mean(x ** 2)),
                           n, "prewhiten", lag, p)


def estimate_long_run_variance(e: np.ndarray, method: str = "prewhiten", *,
                               bandwidth_rule: str | int = "andrews", batches: int = 10,
                               order: int | None = None, max_order: int | None = None,
                               demean: bool = True) -> LongRunVariance:
    """Long-run variance σ²_LR = Σ_{k=−∞}^{∞} γ(k) of a stationary series, with its degrees of freedom.

    Parameters
    ----------
    e : (N,) array
        The series (e.g. a normalised residual, dimensionless).
    method : {"newey_west", "batch_means", "prewhiten"}
        ``"newey_west"``: Bartlett-kernel sum of autocovariances up to the lag ``bandwidth_rule`` gives;
        ``"batch_means"``: ``batches`` contiguous batches of length b, σ²_LR = b·Var(batch mean);
        ``"prewhiten"``: Burg AR(p) fit (p by AIC up to ``max_order``, or ``order``), Bartlett window on its
        innovations, recoloured by 1/(1 − Σa)² (Andrews & Monahan 1992).
    bandwidth_rule : {"andrews", "nw1994"} or int
        See :func:`bandwidth` (Newey–West, and the innovations' window of ``prewhiten``).
    batches : int
        Number of batches of ``batch_means`` (≥ 2).
    order, max_order : int, optional
        AR order of ``prewhiten`` (default: AIC up to the Schwert rule 12·(N/100)^{1/4}, ≤ N/10).
    demean : bool
        Remove the sample mean first.

    Returns
    -------
    LongRunVariance
    """
    x = np.asarray(e, dtype=float).ravel()
    n = x.size
    if n < 2:
        raise ConfigError(f"long_run_variance: need at least 2 samples, got {n}")
    if not np.all(np.isfinite(x)):
        raise ConfigError("long_run_variance: the series has non-finite values")
    if demean:
        x = x - x.mean()
    g0 = float(np.mean(x ** 2))
    if method == "newey_west":
        lag = bandwidth(x, bandwidth_rule, demean=False)
        return LongRunVariance(max(_newey_west(x, lag, False), 0.0), 2.0 / _kernel_relvar(lag, n), g0, n,
                               method, lag)
    if method == "batch_means":
        if isinstance(batches, bool) or not isinstance(batches, (int, np.integer)) or batches < 2:
            raise ConfigError(f"batches: must be an integer ≥ 2, got {batches!r}")
        b = n // int(batches)
        if b < 1:
            raise ConfigError(f"batches: {batches} batches need at least {batches} samples, got {n}")
        m = x[n - b * batches:].reshape(int(batches), b).mean(axis=1)  # drop the first samples if N % B ≠ 0
        value = b * (float(np.var(m, ddof=1)) if demean else float(np.mean(m ** 2)))
        return LongRunVariance(value, float(batches - 1 if demean else batches), g0, n, method)
    if method == "prewhiten":
        r = _prewhiten(x, order, max_order, bandwidth_rule)
        return replace(r, gamma0=g0)
    raise ConfigError(f"long_run_variance: unknown method {method!r} (choose from {', '.join(LRV_METHODS)})")


def long_run_variance(e: np.ndarray, method: str = "prewhiten", **tuning: Any) -> float:
    """σ̂²_LR of :func:`estimate_long_run_variance` (unit of ``e`` squared); ``tuning`` as there."""
    return estimate_long_run_variance(e, method, **tuning).value


def effective_sample_size(e: np.ndarray, method: str = "prewhiten", **tuning: Any) -> float:
    """N·γ̂(0)/σ̂²_LR bounded to [1, N]: the number of independent samples with the same variance of the mean.

    ``tuning`` goes to :func:`estimate_long_run_variance` (unknown keys raise). A white series gives ≈ N; an
    AR(1) series with pole φ gives ≈ N·(1 − φ)/(1 + φ).
    """
    x = np.asarray(e, dtype=float).ravel()
    if x.size < 2:
        return float(max(x.size, 1))
    return estimate_long_run_variance(x, method, **tuning).effective_sample_size


# --- likelihood-ratio test -------------------------------------------------------------------------

@dataclass(frozen=True)
class LRTest:
    """Likelihood-ratio test of a nested pair of fits with effective sample sizes.

    Attributes
    ----------
    stat : float
        The Gaussian LR with each experiment's sample count replaced by its effective sample size
        (Σ_e n_eff,e·n_out,e·log(RSS_null,e/RSS_alt,e)); ``inf`` when the null fit is non-finite and the
        alternative finite.
    df : int
        Number of added parameters k.
    p : float
        Upper tail of the reference: k·F(k, ν) (default) or χ²_k.
    lr_white : float
        The same statistic with every sample counted (Σ_e N_e·n_out,e·log(RSS_null/RSS_alt)).
    n : int
        Number of samples (time points) over the experiments.
    n_eff : float
        Σ_e n_eff,e: in [1, n], except with ``basis="direction"`` (up to n², see :func:`lr_test`).
    basis, method : str
        How n_eff was computed (see :func:`lr_test`).
    reference : str
        ``"F"`` or ``"chi2"``.
    reference_dof : float or None
        ν of the F reference: the degrees of freedom of the long-run-variance estimates, pooled over
        outputs and experiments by Satterthwaite's rule (None for χ²).
    per_experiment : mapping name -> dict
        rss_null, rss_alt, n, n_eff, dof of each experiment.
    restored_share : float or None
        Share w ∈ [0, 1] of the fitted change d = e_null − e_alt put back into the residual κ is estimated from
        (``"restored"``: w*; ``"null"``: 1; None for the other bases and when the alternative gained nothing).
    """

    stat: float
    df: int
    p: float
    lr_white: float
    n: int
    n_eff: float
    basis: str
    method: str
    reference: str = "F"
    reference_dof: float | None = None
    per_experiment: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    restored_share: float | None = None

    def to_dict(self) -> dict:
        return {"stat": self.stat, "df": self.df, "p": self.p, "lr_white": self.lr_white, "n": self.n,
                "n_eff": self.n_eff, "basis": self.basis, "method": self.method, "reference": self.reference,
                "reference_dof": self.reference_dof,
                "per_experiment": {k: dict(v) for k, v in self.per_experiment.items()},
                "restored_share": self.restored_share}


def _as_2d(r: Any, name: str, side: str) -> np.ndarray:
    a = np.asarray(r, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 2:
        raise ConfigError(f"lr_test: {side}[{name!r}] must be an (N,) or (N, outputs) array with N ≥ 2, "
                          f"got shape {np.shape(r)}")
    return a


def _satterthwaite(weights: Sequence[float], dofs: Sequence[float]) -> float:
    """ν of Σ w_i·X_i with X_i ~ χ²_{ν_i}/ν_i independent: (Σ w)²/Σ(w²/ν)."""
    w = np.asarray(weights, dtype=float)
    v = np.asarray(dofs, dtype=float)
    den = float(np.sum(w ** 2 / v))
    return float(np.sum(w) ** 2 / den) if den > 0 else math.inf


def _kappa(residual: np.ndarray, method: str, tuning: Mapping[str, Any]) -> tuple[float, float]:
    """(κ = Σ_o σ̂²_LR,o / Σ_o γ̂₀,o bounded to [1, N], pooled dof) of an (N, outputs) residual."""
    ests = [estimate_long_run_variance(residual[:, j], method, **tuning) for j in range(residual.shape[1])]
    g0 = sum(e.gamma0 for e in ests)
    lrv = sum(e.value for e in ests)
    if not (g0 > 0 and lrv > 0):
        return 1.0, math.inf
    nu = _satterthwaite([e.value for e in ests], [e.dof for e in ests])
    return min(max(lrv / g0, 1.0), float(residual.shape[0])), nu


def _score_kappa(r0: np.ndarray, r1: np.ndarray, method: str, tuning: Mapping[str, Any]) -> tuple[float, float]:
    """(κ, dof) of the score series s_t = Σ_o d_{t,o}·e_alt,t,o along the fitted change d = e_null − e_alt."""
    n, n_out = r1.shape
    d = r0 - r1
    u = float(np.sum(d ** 2))
    if not u > 0:
        return 1.0, math.inf
    s2 = float(np.sum(r1 ** 2)) / (n * n_out)
    est = estimate_long_run_variance(np.sum(d * r1, axis=1), method, **tuning)
    return min(max(n * est.value / (s2 * u), 1.0), float(n)), est.dof


def ar_spectrum_along(e: np.ndarray, d: np.ndarray, *, max_order: int | None = None,
                      order: int | None = None) -> tuple[float, float, int]:
    """(dᵀΣ̂d, its degrees of freedom, AR order): the variance of the projection of noise like ``e`` on ``d``.

    Σ̂ is the Toeplitz covariance of the Burg AR(p) model of ``e`` (p by AIC up to the Schwert rule, or
    ``order``), evaluated in the frequency domain: dᵀΣ̂d = (1/2π)∫|D(ω)|²·σ̂²_u/|Â(e^{iω})|² dω, on a zero-padded
    FFT grid of at least 8N points (the model's autocovariance aliases by less than its value at lag 8N). The
    degrees of freedom ν = 2/Var(log dᵀΣ̂d) come from the delta method with the AR coefficients' covariance
    σ̂²_u·Γ̂_p⁻¹/N and Var(σ̂²_u)/σ̂⁴_u = 2/N.

    Unlike a long-run variance (the spectrum at frequency zero), this weighs the noise spectrum by the
    spectrum of the tested direction: a change d at 0.6 Hz on AR(1) φ = 0.9 noise at 50 Hz is inflated by
    S(0.6 Hz)/γ(0) ≈ 12.6, not by S(0)/γ(0) = 19, and a change confined to frequencies where slow noise is
    weak is not charged for that noise at all.
    """
    x = np.asarray(e, dtype=float).ravel()
    x = x - x.mean()
    d = np.asarray(d, dtype=float).ravel()
    n = x.size
    a, s2 = _ar_select(x, order, max_order)
    p = a.size
    nfft = 1 << int(math.ceil(math.log2(8 * n)))
    om = 2.0 * math.pi * np.arange(nfft // 2 + 1) / nfft
    d2 = np.abs(np.fft.rfft(d, nfft)) ** 2
    w = np.full(om.size, 2.0)  # rfft halves: interior frequencies count twice
    w[0] = w[-1] = 1.0
    phase = np.exp(-1j * np.outer(om, np.arange(1, p + 1)))
    big_a = 1.0 - phase @ a if p else np.ones(om.size, dtype=complex)
    spec = s2 / np.abs(big_a) ** 2
    q = float(np.sum(w * d2 * spec)) / nfft
    if not q > 0:
        return 0.0, math.inf, p
    relvar = 2.0 / n
    if p:
        # ∂S/∂a_i = 2σ²·Re(conj(A)·e^{−iωi})/|A|⁴
        ds = 2.0 * s2 * np.real(np.conj(big_a)[:, None] * phase) / (np.abs(big_a) ** 4)[:, None]
        grad = (w[:, None] * d2[:, None] * ds).sum(axis=0) / nfft / q
        try:
            relvar += float(grad @ np.linalg.solve(_lag_covariance(x, p), grad)) * s2 / n
        except np.linalg.LinAlgError:
            return q, 1.0, p
    return q, float(2.0 / relvar), p


def _direction_kappa(r0: np.ndarray, r1: np.ndarray, tuning: Mapping[str, Any]) -> tuple[float, float]:
    """(κ_d = Σ_o d_oᵀΣ̂_o d_o / Σ_o γ̂₀,o·|d_o|², pooled dof) along the fitted change d = e_null − e_alt, Σ̂_o the AR
    model of output o's alternative residual; κ_d is bounded to [1/N, N] (it may fall below 1: a change at
    frequencies where the noise is weaker than on average)."""
    n = r1.shape[0]
    d = r0 - r1
    num, den, weights, dofs = 0.0, 0.0, [], []
    for j in range(r1.shape[1]):
        dj = d[:, j]
        u = float(dj @ dj)
        if not u > 0:
            continue
        q, nu, _ = ar_spectrum_along(r1[:, j], dj, max_order=tuning.get("max_order"), order=tuning.get("order"))
        num += q
        den += float(np.var(r1[:, j])) * u
        weights.append(q)
        dofs.append(nu)
    if not (num > 0 and den > 0):
        return 1.0, math.inf
    return min(max(num / den, 1.0 / n), float(n)), _satterthwaite(weights, dofs)


def lr_test(null: Mapping[str, np.ndarray], alt: Mapping[str, np.ndarray], df: int, *,
            basis: str = "alternative", method: str = "prewhiten", reference: str = "F", restore_alpha: float = 0.01,
            **tuning: Any) -> LRTest:
    """Likelihood-ratio test of an augmented fit against its nominal, sample counts corrected for colour.

    The statistic is Σ_e n_eff,e·n_out,e·log(RSS_null,e/RSS_alt,e) with n_eff,e = N_e/κ_e, κ_e = σ̂²_LR/γ̂₀ the
    variance inflation of experiment e's noise, referred to k·F(k, ν) (or χ²_k).

    Parameters
    ----------
    null, alt : mapping experiment -> (N,) or (N, outputs) array
        Training residuals (y − ŷ)/σ of the nominal (null) and the augmented (alternative) fit, each output
        divided by its noise σ (dimensionless), on the same experiments and samples.
    df : int
        Number of parameters the alternative adds (k ≥ 1).
    basis : {"alternative", "restored", "null", "score"}
        Which residual κ is estimated from (d = e_null − e_alt is the change of the fit).

        ``"alternative"`` (default): the augmented fit's residual e_alt (a Wald-type test). It keeps its power
        on effects of any size, but it is (for a linear model exactly) orthogonal to d, so it lacks the noise
        the test is about: when slow noise is what the added effect absorbs, κ(e_alt) is too small and the
        test over-rejects on very slow noise (the 0.5 white + AR(1) φ = 0.995 row of
        ``benchmarks/discovery_level.md``).

        ``"null"``: the nominal's residual e_null (a Lagrange-multiplier-type test). The noise along d is in it,
        but so is a real effect. For a slow d the statistic is bounded whatever the effect size: restoring
        energy E of a slow shape raises κ by about c·E (c the shape's long-run variance per unit energy), so
        T = |d|²/κ < 1/c, and when 1/c is below the critical value the test cannot reject at all — its small
        rejection rate on slow noise is then incapacity, not calibration.

        ``"restored"``: κ of e_alt + w*·d, w* = min({w ∈ [0, 1] : w²·T(w) ≥ q} ∪ {1}), T(w) the statistic with
        κ from e_alt + w·d and q its critical value at ``restore_alpha``: d put back into the residual at most
        at the size the noise could give it at that level — all of it (the null basis) when the test does not
        reject, a critical-size share when it does. At level ``restore_alpha`` it rejects whenever the null
        basis does and, when T is non-increasing in w, only when the alternative basis does. It inherits the
        null basis' bound: w²·T(w) ≈ E/(κ₀ + c·E) < 1/c, so a slow effect on coloured noise is lost however
        strong it is (tests/test_statistics.py: 0 of 50 rejections of β/se ≈ 11 on AR(1) 0.9 noise). Kept
        for the benchmark's sensitivity table, not the default.

        ``"score"``: κ of the score series s_t = Σ_o d_{t,o}·e_alt,t,o (a HAC Wald test along d; liberal in
        small samples).

        ``"direction"``: κ_d = dᵀΣ̂d/(γ̂₀·|d|²), Σ̂ the covariance of the AR model of e_alt
        (:func:`ar_spectrum_along`): the variance inflation of the noise's projection on the fitted change
        itself, the noise spectrum weighed by the change's spectrum rather than taken at frequency zero. For
        k = 1 and a linear model this is the exact Wald test of the least-squares estimate with an AR noise
        covariance. κ_d may be below 1 (a change where the noise is weaker than on average, e.g. a fast change
        on a random walk), so n_eff may exceed n. ``method`` is not used (the AR model is the estimator);
        ``order`` and ``max_order`` tune it. The reference's ν is the delta-method dof of dᵀΣ̂d.
    method : {"prewhiten", "newey_west", "batch_means"}
        Long-run-variance estimator (:func:`estimate_long_run_variance`).
    reference : {"F", "chi2"}
        ``"F"``: the statistic over k is referred to F(k, ν), ν the long-run variance's degrees of freedom —
        an estimated σ²_LR from few effective samples is uncertain, and a χ² reference then rejects too often
        (a t- rather than a normal reference; Satterthwaite). ``"chi2"``: χ²_k, as if σ²_LR were known.
    restore_alpha : float
        Level whose critical value q caps the restored share of d (``"restored"`` only). The p-value is
        calibrated for decisions at this level: a smaller cap level restores more of d (more conservative).
        :meth:`AcceptanceThresholds.lr_options` passes the family-wise α; a decision after Bonferroni over m
        columns is taken at α/m.
    **tuning
        ``bandwidth_rule``, ``batches``, ``order``, ``max_order`` of :func:`estimate_long_run_variance`.

    Returns
    -------
    LRTest
    """
    if isinstance(df, bool) or not isinstance(df, (int, np.integer)) or df < 1:
        raise ConfigError(f"lr_test: df must be a positive integer, got {df!r}")
    if basis not in BASES:
        raise ConfigError(f"lr_test: unknown basis {basis!r} (choose from {', '.join(BASES)})")
    if method not in LRV_METHODS:
        raise ConfigError(f"lr_test: unknown method {method!r} (choose from {', '.join(LRV_METHODS)})")
    if reference not in REFERENCES:
        raise ConfigError(f"lr_test: unknown reference {reference!r} (choose from {', '.join(REFERENCES)})")
    if isinstance(restore_alpha, bool) or not isinstance(restore_alpha, (int, float)) or not 0 < restore_alpha < 1:
        raise ConfigError(f"lr_test: restore_alpha must be a number in (0, 1), got {restore_alpha!r}")
    unknown = [k for k in tuning if k not in ("bandwidth_rule", "batches", "order", "max_order")]
    if unknown:
        raise ConfigError(f"lr_test: unknown option {unknown[0]!r}")
    missing = [k for k in null if k not in alt]
    if missing or not null:
        raise ConfigError(f"lr_test: experiment {missing[0]!r} has no alternative residual" if missing
                          else "lr_test: no experiments")
    arrays = {}
    for name in null:
        r0, r1 = _as_2d(null[name], name, "null"), _as_2d(alt[name], name, "alt")
        if r0.shape != r1.shape:
            raise ConfigError(f"lr_test: experiment {name!r}: null residual shape {r0.shape} ≠ alt {r1.shape}")
        arrays[name] = (r0, r1)
    n_total = sum(r1.shape[0] for _, r1 in arrays.values())

    def result(stat, p, lr_white, n_eff, nu, per, share=None):
        return LRTest(float(stat), int(df), float(p), float(lr_white), n_total, float(n_eff), basis, method,
                      reference, nu if reference == "F" else None, per, share)

    if any(not np.all(np.isfinite(r1)) for _, r1 in arrays.values()):
        return result(0.0, 1.0, 0.0, 1.0, None, {})  # the augmented model failed somewhere: no evidence for it
    if any(not np.all(np.isfinite(r0)) for r0, _ in arrays.values()):
        return result(math.inf, 0.0, math.inf, n_total, None, {})  # it made a diverging nominal finite
    terms = {}
    for name, (r0, r1) in arrays.items():
        rss0, rss1 = float(np.sum(r0 ** 2)), float(np.sum(r1 ** 2))
        if rss1 <= 0.0:  # an exact fit: infinitely better if the nominal was not exact too
            return result(math.inf if rss0 > 0 else 0.0, 0.0 if rss0 > 0 else 1.0, math.inf, n_total, None, {})
        terms[name] = (rss0, rss1, r1.shape[1] * (math.log(rss0 / rss1) if rss0 > 0 else 0.0))
    lr_white = float(sum(r0.shape[0] * terms[k][2] for k, (r0, _) in arrays.items()))

    def evaluate(w: float) -> tuple[float, float, dict]:
        """(statistic, pooled dof, per-experiment facts) with κ from the basis' residual (restored share w)."""
        stat, weights, dofs, per = 0.0, [], [], {}
        for name, (r0, r1) in arrays.items():
            n = r1.shape[0]
            if basis == "score":
                kappa, nu = _score_kappa(r0, r1, method, tuning)
            elif basis == "direction":
                kappa, nu = _direction_kappa(r0, r1, tuning)
            else:
                kappa, nu = _kappa(r1 + w * (r0 - r1), method, tuning)
            neff = n / kappa
            stat += neff * terms[name][2]
            weights.append(neff * r1.shape[1])
            dofs.append(nu)
            per[name] = {"rss_null": terms[name][0], "rss_alt": terms[name][1], "n": n, "n_eff": neff, "dof": nu}
        return stat, _satterthwaite(weights, dofs), per

    def critical(nu: float) -> float:
        if reference == "F" and math.isfinite(nu):
            return float(df * stats.f.isf(restore_alpha, df, max(nu, 1.0)))
        return float(stats.chi2.isf(restore_alpha, df))

    w = 1.0 if basis == "null" else 0.0
    stat, nu_total, per = evaluate(w)
    share: float | None = 1.0 if basis == "null" else None
    if basis == "restored" and stat > 0:
        w, (stat, nu_total, per) = _restored_share(evaluate, critical, stat, nu_total, per)
        share = w
    n_eff = float(sum(v["n_eff"] for v in per.values()))
    if stat <= 0.0:
        p = 1.0
    elif reference == "F" and math.isfinite(nu_total):
        p = float(stats.f.sf(stat / df, df, max(nu_total, 1.0)))
    else:
        p = float(stats.chi2.sf(stat, df))
    return result(stat, p, lr_white, n_eff, nu_total, per, share)


#: tolerance on the restored share w and the iteration cap of :func:`_restored_share`
_SHARE_TOL = 1e-4
_SHARE_ITER = 60


def _restored_share(evaluate, critical, stat0: float, nu0: float, per0: dict) -> tuple[float, tuple]:
    """w* = min({w ∈ [0, 1] : w²·T(w) ≥ q(ν(w))} ∪ {1}) and the statistic there, given T(0) = ``stat0``.

    ``evaluate(w)`` gives (T, ν, per-experiment facts) with κ from e_alt + w·d; ``critical(ν)`` the critical value.
    The fixed-point iteration w ← min(1, √(q/T(w))) from w = 0 rises monotonically and stays below w* whenever
    T is non-increasing in w (restoring d adds the slow noise it absorbed, so κ grows): every interval it steps
    over has w²·T(w) < q, and it converges onto w* (exact then). T is not monotone when the restored change
    dominates the residual (a strong effect: the AR fit of a smooth curve gives an erratic κ, and T dips and
    rises again); a step that lands where w²·T(w) > q has then crossed the set, and w* is taken as the sign
    change of w²·T(w) − q that bisection finds on that step. A crossing inside a step that lands below q again is
    not seen (the result is then a share above w*).
    """
    lo, at_lo = 0.0, (stat0, nu0, per0)
    for _ in range(_SHARE_ITER):
        st, nu, _ = at_lo
        w = 1.0 if st <= 0 else min(1.0, math.sqrt(critical(nu) / st))
        at_w = evaluate(w)
        if w * w * at_w[0] > critical(at_w[1]) * (1 + 1e-12):  # overshoot: T rose along the step
            hi, at_hi = w, at_w
            while hi - lo > _SHARE_TOL:
                mid = 0.5 * (lo + hi)
                at_mid = evaluate(mid)
                if mid * mid * at_mid[0] >= critical(at_mid[1]):
                    hi, at_hi = mid, at_mid
                else:
                    lo = mid
            return hi, at_hi
        if w >= 1.0 or w - lo <= _SHARE_TOL:
            return w, at_w
        lo, at_lo = w, at_w
    return lo, at_lo  # not converged within the cap (a contraction rate near 1): the last share, just below w*


# --- multiplicity ----------------------------------------------------------------------------------

def adjust(p: float | Sequence[float], m: int | None = None, method: str = "bonferroni") -> float | np.ndarray:
    """Family-wise adjusted p-value(s) over m hypotheses, m counting every column scored to choose the refits.

    Choosing the refits by a score over m candidate columns and then testing only the chosen ones is a
    test of all m: the union bound (Bonferroni) holds whatever the choice was. Holm's step-down is
    uniformly more powerful and still controls the family-wise error: the columns not refitted enter with
    p = 1 (Holm is monotone in every p-value, so this can only remove rejections).

    Parameters
    ----------
    p : float or sequence of float
        p-value(s) of the hypotheses actually tested (each in [0, 1]).
    m : int, optional
        Size of the family, ≥ the number of p-values (default: that number).
    method : {"bonferroni", "holm"}
        For a single p-value both give min(1, m·p) (Holm's first step).

    Returns
    -------
    float or (len(p),) array
        Adjusted p-values in [0, 1], in the order given; non-decreasing in each p and in m.
    """
    if method not in ADJUST_METHODS:
        raise ConfigError(f"adjust: unknown method {method!r} (choose from {', '.join(ADJUST_METHODS)})")
    scalar = np.ndim(p) == 0
    ps = np.atleast_1d(np.asarray(p, dtype=float))
    if ps.ndim != 1 or np.any(~np.isfinite(ps)) or np.any(ps < 0) or np.any(ps > 1):
        raise ConfigError(f"adjust: p-values must lie in [0, 1], got {p!r}")
    k = ps.size
    if m is None:
        m = k
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < max(k, 1):
        raise ConfigError(f"adjust: m (every column scored) must be an integer ≥ the {k} tested, got {m!r}")
    if method == "bonferroni" or k <= 1:
        out = np.minimum(1.0, ps * m)
    else:
        order = np.argsort(ps, kind="stable")
        steps = np.minimum(1.0, (m - np.arange(k)) * ps[order])
        out = np.empty(k)
        out[order] = np.maximum.accumulate(steps)
    return float(out[0]) if scalar else out


def format_p(p: float, spec: str = ".3g") -> str:
    """A p-value as text: ``"< 1e-300"`` where it underflowed to 0 (a float cannot hold it, and "p = 0" reads as
    an impossibility), ``"—"`` where there is none."""
    if p is None or not isinstance(p, (int, float, np.floating)) or math.isnan(p):
        return "—"
    if p < 1e-300:
        return "< 1e-300"
    return format(float(p), spec)


# --- thresholds ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class AcceptanceThresholds:
    """The acceptance rule's numbers, fixed before any benchmark was run (discovery.md §5), with their reasons.

    Parameters
    ----------
    alpha : float
        Family-wise level of the LR test after :func:`adjust`: 0.01, the level MATLAB ``resid`` uses for its
        residual bands and the one the loop has always used, so the benchmark's level is checked at the same
        nominal value the user sees.
    multiplicity : {"bonferroni", "holm"}
        Correction over every scored column. Bonferroni: the loop tests the refits one at a time, and
        for the smallest p-value Holm equals Bonferroni.
    min_improvement : float
        Relative drop of the validation error an effect must give on most validation experiments: 0.05, a
        practical-difference margin (smaller gains are within the run-to-run spread of free-run errors on
        coloured data and are not worth a new term).
    basis, lrv_method, reference : str
        How the LR test's effective sample size is computed and what it is referred to (:func:`lr_test`).
    bandwidth_rule : str or int
        Newey–West truncation rule (:func:`bandwidth`).
    batches : int
        Batches of the batch-means estimator.
    ljung_box_veto : bool
        Whether a refit whose residual Ljung–Box Q does not fall is refused (True) or Q is only reported
        (False). Q measures whiteness over 25 lags, not the fit of the tested direction; under coloured noise it
        moves by chance, and a real effect can raise it (issue 13: an input delay that cut validation MSE
        10.9 % raised Q 4.50e5 → 4.63e5).
    """

    alpha: float = 0.01
    multiplicity: str = "bonferroni"
    min_improvement: float = 0.05
    basis: str = "alternative"
    lrv_method: str = "prewhiten"
    reference: str = "F"
    bandwidth_rule: str | int = "andrews"
    batches: int = 10
    ljung_box_veto: bool = False

    def __post_init__(self) -> None:
        for name in ("alpha", "min_improvement"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
                raise ConfigError(f"acceptance.{name}: must be a number in (0, 1), got {v!r}")
        if self.multiplicity not in ADJUST_METHODS:
            raise ConfigError(f"acceptance.multiplicity: unknown method {self.multiplicity!r} "
                              f"(choose from {', '.join(ADJUST_METHODS)})")
        if self.basis not in BASES:
            raise ConfigError(f"acceptance.basis: unknown basis {self.basis!r} (choose from {', '.join(BASES)})")
        if self.reference not in REFERENCES:
            raise ConfigError(f"acceptance.reference: unknown reference {self.reference!r} "
                              f"(choose from {', '.join(REFERENCES)})")
        if self.lrv_method not in LRV_METHODS:
            raise ConfigError(f"acceptance.lrv_method: unknown method {self.lrv_method!r} "
                              f"(choose from {', '.join(LRV_METHODS)})")
        if not (self.bandwidth_rule in BANDWIDTH_RULES or (isinstance(self.bandwidth_rule, int)
                                                          and not isinstance(self.bandwidth_rule, bool)
                                                          and self.bandwidth_rule >= 0)):
            raise ConfigError(f"acceptance.bandwidth_rule: expected one of {', '.join(BANDWIDTH_RULES)} or a "
                              f"non-negative integer, got {self.bandwidth_rule!r}")
        if isinstance(self.batches, bool) or not isinstance(self.batches, int) or self.batches < 2:
            raise ConfigError(f"acceptance.batches: must be an integer ≥ 2, got {self.batches!r}")
        if not isinstance(self.ljung_box_veto, bool):
            raise ConfigError(f"acceptance.ljung_box_veto: must be true or false, got {self.ljung_box_veto!r}")

    @classmethod
    def from_mapping(cls, spec: Mapping[str, Any] | None, where: str = "acceptance") -> "AcceptanceThresholds":
        """Thresholds from a config mapping; unknown keys are ConfigErrors naming ``where.key``."""
        spec = dict(spec or {})
        allowed = set(cls.__dataclass_fields__)
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown acceptance option (allowed: {', '.join(sorted(allowed))})")
        return cls(**spec)

    def lr_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`lr_test` these thresholds select."""
        out: dict[str, Any] = {"basis": self.basis, "method": self.lrv_method, "reference": self.reference,
                               "restore_alpha": self.alpha}
        if self.lrv_method == "batch_means":
            out["batches"] = self.batches
        else:
            out["bandwidth_rule"] = self.bandwidth_rule
        return out

    def lr_test(self, null: Mapping[str, np.ndarray], alt: Mapping[str, np.ndarray], df: int) -> LRTest:
        """:func:`lr_test` with these settings."""
        return lr_test(null, alt, df, **self.lr_options())

    def adjust(self, p: float | Sequence[float], m: int | None = None) -> float | np.ndarray:
        """:func:`adjust` with this multiplicity method."""
        return adjust(p, m, self.multiplicity)

    def to_dict(self) -> dict:
        return asdict(self)
