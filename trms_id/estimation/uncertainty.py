"""Covariance of the estimates (Gauss–Newton, sandwich, HAC, block bootstrap) and an identifiability report.

The Fisher matrix is ``F = J^T J`` of the weighted free-run residuals with respect to the free
parameters and the free initial states (single-shooting sensitivities at the estimate). It is
analysed in *relative* coordinates — ``d r / d log p`` for parameters with a nonzero value, the
scaled variable otherwise — and with unit-norm columns, so singular values compare directions
independently of units. Directions with a relative singular value below ``tol`` are not
identifiable from the data: their parameters get no standard error (``None``) and the report
names the combination that *is* identifiable, e.g. a null direction (2, -1) in (log a, log b)
leaves ``a·b^2`` unchanged; a null direction of more entries is named as the combination of
relative changes it leaves undetermined (``δk1/k1 + 0.5·δk2/k2 − 0.5·δk3/k3 + 2.8·δh1(0)/m``).

Covariance methods (:class:`UncertaintyOptions`):

* ``gauss_newton`` — ``σ̂²·F⁺``: right for white residuals of constant variance;
* ``sandwich`` — ``F⁺ (Σ_t s_t s_tᵀ) F⁺`` with the per-sample scores ``s_t = J_tᵀ r_t`` (summed over
  the outputs of a sample): robust to unequal variances, not to serial correlation;
* ``hac`` — Newey–West: the meat is the long-run covariance of the scores, a Bartlett-kernel sum
  of their autocovariances (statsmodels ``S_hac_simple``) with the bandwidth of Andrews (1991)
  from AR(1) fits of the scores, after VAR(1) prewhitening (Andrews & Monahan 1992) by default;
  each experiment is its own series (experiments are independent);
* ``block_bootstrap`` — circular blocks of the free-run residuals of each experiment added to the
  fitted free run, refitted from the optimum ``resamples`` times; the covariance of the refits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np

#: Null-direction weights (max |w| = 1) below this do not count as involving the parameter.
INVOLVED = 0.1

UNCERTAINTY_METHODS = ("gauss_newton", "sandwich", "hac", "block_bootstrap")
#: Chosen by evidence: see ``experiments/uncertainty_calibration.md`` (coverage on white and
#: AR(1)-coloured synthetic noise) and ``experiments/real_data_fits.md`` §6.
DEFAULT_UNCERTAINTY_METHOD = "hac"
#: Largest |eigenvalue| kept in the VAR(1) prewhitening filter (Andrews & Monahan 1992 use 0.97);
#: larger ones are shrunk to it so that (I − A)⁻¹ stays bounded.
PREWHITEN_MAX_EIGENVALUE = 0.97
#: Largest |AR(1) coefficient| used in the plug-in bandwidth (keeps the formula finite for near unit roots).
BANDWIDTH_MAX_RHO = 0.99


@dataclass(frozen=True)
class UncertaintyOptions:
    """How the covariance of the estimates is computed (config ``estimation.uncertainty``).

    Parameters
    ----------
    method : {"gauss_newton", "sandwich", "hac", "block_bootstrap"}
        See the module docstring.
    bandwidth : int or None
        ``hac``: number of lags of the Bartlett kernel; None chooses it from the data (Andrews 1991,
        AR(1) plug-in), per experiment.
    prewhiten : bool
        ``hac``: VAR(1) prewhitening of the scores before the kernel sum, recoloured afterwards.
    resamples : int
        ``block_bootstrap``: number of resamples B (each a refit).
    block_length : int or None
        ``block_bootstrap``: samples per circular block; None chooses it from the residuals'
        AR(1) coefficient (the rate-optimal length of Politis & White 2004 for an AR(1)).
    seed : int
        ``block_bootstrap``: seed of the block draws.
    """

    method: str = DEFAULT_UNCERTAINTY_METHOD
    bandwidth: int | None = None
    prewhiten: bool = True
    resamples: int = 100
    block_length: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        from ..errors import EstimationError

        def fail(name: str, msg: str) -> None:
            raise EstimationError(f"options.uncertainty.{name}: {msg}")

        if self.method not in UNCERTAINTY_METHODS:
            fail("method", f"unknown method {self.method!r} (choose from {', '.join(UNCERTAINTY_METHODS)})")
        for name, lo in (("bandwidth", 0), ("block_length", 1)):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
                fail(name, f"must be an integer >= {lo} or None (chosen from the data), got {v!r}")
        if isinstance(self.resamples, bool) or not isinstance(self.resamples, int) or self.resamples < 2:
            fail("resamples", f"must be an integer >= 2, got {self.resamples!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            fail("seed", f"must be an integer, got {self.seed!r}")
        if not isinstance(self.prewhiten, bool):
            fail("prewhiten", f"must be true or false, got {self.prewhiten!r}")

    #: keys each method accepts besides ``method`` (others raise in :meth:`from_mapping`)
    KEYS = {"gauss_newton": (), "sandwich": (), "hac": ("bandwidth", "prewhiten"),
            "block_bootstrap": ("resamples", "block_length", "seed")}

    @classmethod
    def from_mapping(cls, spec: Mapping | None, where: str = "estimation.uncertainty") -> "UncertaintyOptions":
        """Options from a config mapping; unknown keys, and keys of another method, raise naming ``where.<key>``."""
        from ..errors import EstimationError

        spec = dict(spec or {})
        method = spec.get("method", DEFAULT_UNCERTAINTY_METHOD)
        if method not in UNCERTAINTY_METHODS:
            raise EstimationError(f"{where}.method: unknown method {method!r} "
                                  f"(choose from {', '.join(UNCERTAINTY_METHODS)})")
        allowed = cls.KEYS[method]
        for k in spec:
            if k != "method" and k not in allowed:
                raise EstimationError(f"{where}.{k}: not an option of method {method!r} "
                                      f"(its options: {', '.join(allowed) or 'none'})")
        if spec.get("bandwidth") == "auto":
            spec["bandwidth"] = None
        if spec.get("block_length") == "auto":
            spec["block_length"] = None
        try:
            return cls(**spec)
        except EstimationError as exc:
            raise EstimationError(str(exc).replace("options.uncertainty", where, 1)) from None

    def to_dict(self) -> dict:
        """The options as a config writes them (``auto`` where the value is chosen from the data)."""
        keys = ("method",) + self.KEYS[self.method]
        return {k: ("auto" if getattr(self, k) is None else getattr(self, k)) for k in keys}


@dataclass(frozen=True)
class Entry:
    """One estimated quantity: name, physical = scaled * scale, and whether to use log coordinates."""

    name: str
    value: float
    scale: float
    relative: bool
    unit: str = ""


@dataclass(frozen=True)
class Confounding:
    """A direction in parameter space the data cannot (or can hardly) resolve.

    Attributes
    ----------
    parameters : mapping name -> weight
        The direction in naming coordinates (δp/p for parameters; δx/|x| for an initial state well
        away from zero, δx/scale otherwise — see :func:`natural_size`), normalised to
        max |weight| = 1; only involved entries are listed.
    singular_value : float
        Its singular value relative to the largest one.
    kind : {"non-identifiable", "poorly identifiable"}
    combination : str or None
        The identifiable combination for two entries (e.g. ``"a·b^2"`` or ``"a + 2·b"``).
    sentence : str
        A readable statement of the finding.
    """

    parameters: Mapping[str, float]
    singular_value: float
    kind: str
    combination: str | None
    sentence: str

    def to_dict(self) -> dict:
        return {"parameters": dict(self.parameters), "singular_value": _safe(self.singular_value),
                "kind": self.kind, "combination": self.combination, "sentence": self.sentence}


@dataclass(frozen=True)
class IdentifiabilityReport:
    """Rank and conditioning of the (column-normalised) sensitivity matrix, and what it cannot resolve."""

    names: tuple[str, ...]
    rank: int
    condition_number: float
    singular_values: tuple[float, ...]  # relative to the largest, descending
    confounded: tuple[Confounding, ...] = ()
    weak: tuple[Confounding, ...] = ()
    #: False when the sensitivities could not be computed (``reason`` says why): rank and
    #: directions are then unknown, not "full".
    assessed: bool = True
    reason: str = ""

    @property
    def identifiable(self) -> bool:
        """True only when the analysis was done and found no non-identifiable direction."""
        return self.assessed and not self.confounded

    def sentences(self) -> list[str]:
        out = [] if self.assessed else [f"identifiability not assessed: {self.reason or 'no sensitivities'}"]
        return out + [c.sentence for c in self.confounded + self.weak]

    def to_dict(self) -> dict:
        return {"names": list(self.names), "rank": self.rank if self.assessed else None, "size": len(self.names),
                "assessed": self.assessed, "reason": self.reason,
                "condition_number": _safe(self.condition_number),
                "singular_values": [_safe(s) for s in self.singular_values],
                "confounded": [c.to_dict() for c in self.confounded], "weak": [c.to_dict() for c in self.weak],
                "sentences": self.sentences()}


def not_assessed(names: Sequence[str], reason: str) -> IdentifiabilityReport:
    """The report when no sensitivities are available (solver failure, non-finite point)."""
    return IdentifiabilityReport(tuple(names), 0, math.inf, (), assessed=False, reason=reason)


@dataclass(frozen=True)
class Uncertainty:
    """Covariance (physical units) of all entries and the identifiability report."""

    covariance: np.ndarray
    stderr: np.ndarray  # NaN where not identifiable
    identifiable: np.ndarray  # bool per entry
    sigma2: float
    dof: int
    report: IdentifiabilityReport = field(repr=False)
    method: str = "gauss_newton"
    #: what the method chose or did (bandwidths, prewhitening, resamples, block length)
    details: Mapping[str, object] = field(default_factory=dict)


def _safe(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def _fmt_exp(e: float) -> str:
    r = round(e * 2) / 2
    if abs(e - r) < 0.03 * max(1.0, abs(e)):
        e = r
        return str(int(e)) if float(e).is_integer() else f"{e:g}"
    return f"{e:.3g}"


def monomial(names: Sequence[str], exps: Sequence[float]) -> str:
    """``a·b^2``, ``a/b``, ``a^0.5/b^2`` from names and exponents."""
    num, den = [], []
    for n, e in zip(names, exps):
        txt = _fmt_exp(abs(e))
        if txt == "0":
            continue
        term = n if txt == "1" else f"{n}^{txt}"
        (num if e > 0 else den).append(term)
    top = "·".join(num) if num else "1"
    return top + ("/" + "/".join(den) if den else "")


def natural_size(entry: Entry) -> float:
    """The size a change of an entry is measured against when a direction is named.

    Parameters in log coordinates: their value (δp/p). Other entries (initial states): their value
    when it is well away from zero (at least 0.1 of the state's scale), so that a scaling symmetry
    reads as equal relative changes; otherwise the state's scale (the RMS of its trajectory).
    """
    if entry.relative and entry.value != 0.0:
        return abs(entry.value)
    return abs(entry.value) if abs(entry.value) >= 0.1 * entry.scale else entry.scale


def _log_like(entry: Entry) -> bool:
    return entry.value != 0.0 and natural_size(entry) == abs(entry.value)


def _coordinate(name: str, entry: Entry) -> str:
    """The coordinate an entry is named in: δp/p for parameters, δx/(size unit) for states."""
    if entry.relative:
        return f"δ{name}/{name}"
    unit = f" {entry.unit}" if entry.unit else ""
    return f"δ{name}/({natural_size(entry):.3g}{unit})"


def direction_text(names: Sequence[str], weights: Sequence[float], entries: Sequence[Entry]) -> str:
    """A direction as a signed combination of relative changes, e.g. ``δk1/k1 + 0.5·δk2/k2 − δh1/(18.9 m)``.

    ``weights`` are in the naming coordinates of :func:`natural_size`."""
    out = []
    for k, (n, w, e) in enumerate(zip(names, weights, entries)):
        mag = _fmt_exp(abs(w))
        term = _coordinate(n, e) if mag == "1" else f"{mag}·{_coordinate(n, e)}"
        sign = ("−" if w < 0 else "") if k == 0 else (" − " if w < 0 else " + ")
        out.append(sign + term)
    return "".join(out)


def _describe(names: list[str], weights: list[float], entries: list[Entry], s_rel: float, kind: str,
              zero_column: bool = False) -> Confounding:
    params = dict(zip(names, weights))
    combo = None
    if len(names) == 1:
        # "does not influence" only for a sensitivity column that is exactly zero; a numerically singular
        # direction also has s_rel 0, but one of its partners was too small to list, not absent
        sentence = (f"{names[0]} does not influence the measured outputs" if zero_column
                    else f"{names[0]} is {'not' if kind == 'non-identifiable' else 'hardly'} identifiable "
                         f"from these data (relative singular value {s_rel:.2g})")
    else:
        listed = ", ".join(names[:-1]) + " and " + names[-1]
        verb = "are confounded" if kind == "non-identifiable" else "are nearly confounded"
        if len(names) == 2:
            (na, nb), (ea, eb) = names, entries
            wa, wb = weights
            if _log_like(ea) and _log_like(eb):
                combo = monomial([na, nb], [1.0, -wa / wb])
            elif not _log_like(ea) and not _log_like(eb):
                # invariant c_a·a + c_b·b with c ⟂ the null direction in physical units
                ca_, cb_ = wb * natural_size(eb), -wa * natural_size(ea)
                ratio = cb_ / ca_
                combo = f"{na} {'+' if ratio >= 0 else '−'} {_fmt_exp(abs(ratio))}·{nb}"
        if combo is not None:
            sentence = f"{listed} {verb}: only {combo} is identifiable"
        else:
            direction = direction_text(names, weights, entries)
            what = "is not determined by the data" if kind == "non-identifiable" else "is hardly determined"
            sentence = (f"{listed} {verb}: the combination {direction} {what} (the outputs do not change along "
                        f"it); fix one of them or add an experiment that separates them")
        if kind != "non-identifiable":
            sentence += f" (relative singular value {s_rel:.2g})"
    return Confounding(params, float(s_rel), kind, combo, sentence)


def analyse(fisher: np.ndarray, ssr: float, n_res: int, entries: Sequence[Entry],
            tol: float = 1e-6, weak_tol: float = 1e-3, meat: np.ndarray | None = None,
            method: str = "gauss_newton", details: Mapping[str, object] | None = None) -> Uncertainty:
    """Covariance and identifiability from the Gauss-Newton matrix in scaled coordinates.

    Parameters
    ----------
    fisher : (n, n) array
        ``J^T J`` of the weighted residuals with respect to the scaled variables.
    ssr : float
        Sum of squared weighted residuals at the estimate.
    n_res : int
        Number of residuals.
    entries : sequence of Entry
        What each variable is (name, physical value, scale, log coordinates or not).
    tol, weak_tol : float
        Relative singular values under which a direction is non-identifiable / poorly identifiable.
    meat : (n, n) array, optional
        Covariance of the summed scores ``Σ_t s_t`` in the same scaled coordinates (``sandwich`` /
        ``hac``); the covariance is then ``F⁺ meat F⁺ · n_res/(n_res − n)`` instead of ``σ̂² F⁺``, with
        each standard error floored at its Gauss–Newton value (correlations from the sandwich).
    method : str
        Name of the covariance method (recorded in the result).
    details : mapping, optional
        What the method chose (recorded).
    """
    n = len(entries)
    F = np.array(fisher, dtype=float)
    names = [e.name for e in entries]
    scale = np.array([e.scale for e in entries])
    # d p / d log|p| = p, so the relative column is the scaled one times p/scale (signed).
    rel = np.array([e.value / e.scale if (e.relative and e.value != 0.0) else 1.0 for e in entries])
    Fr = F * np.outer(rel, rel)
    d = np.sqrt(np.clip(np.diag(Fr), 0.0, None))
    dof = n_res - n
    sigma2 = ssr / dof if dof > 0 else math.nan
    details = dict(details or {})
    if not np.isfinite(Fr).all():
        nan = np.full((n, n), np.nan)
        rep = not_assessed(names, "the sensitivity matrix is not finite at the solution")
        return Uncertainty(nan, np.full(n, np.nan), np.zeros(n, bool), sigma2, dof, rep, method, details)
    live = d > 0
    confounded, weak = [], []
    for i in np.where(~live)[0]:
        confounded.append(_describe([names[i]], [1.0], [entries[i]], 0.0, "non-identifiable", zero_column=True))
    idx = np.where(live)[0]
    Fn = Fr[np.ix_(idx, idx)] / np.outer(d[idx], d[idx])
    lam, V = np.linalg.eigh(Fn)
    order = np.argsort(lam)[::-1]
    lam, V = lam[order], V[:, order]
    s = np.sqrt(np.clip(lam, 0.0, None))
    smax = s[0] if s.size else 0.0
    s_rel = s / smax if smax > 0 else np.zeros_like(s)
    keep = s_rel > tol
    rank = int(keep.sum())
    cond = (s[0] / s[-1]) if s.size and s[-1] > 0 else math.inf
    identifiable = live.copy()
    for j in range(s.size):
        if s_rel[j] > weak_tol:
            continue
        kind = "non-identifiable" if not keep[j] else "poorly identifiable"
        v = V[:, j] / d[idx]  # back to relative coordinates
        # Named in natural coordinates: δp/p for parameters, δx/|x| or δx/scale for states (see natural_size).
        v = v * np.array([1.0 if entries[i].relative and entries[i].value != 0.0
                          else entries[i].scale / natural_size(entries[i]) for i in idx])
        v = v / np.max(np.abs(v))
        # Involved: a large share either of the direction's output effect (normalised coordinates, where
        # an initial state with a large trajectory scale may carry a small natural weight) or of its
        # natural weights. Either alone can drop a partner and misname a pair as a single entry.
        vn = np.abs(V[:, j]) / np.max(np.abs(V[:, j]))
        inv = np.where((np.abs(v) >= INVOLVED) | (vn >= INVOLVED))[0]
        # Sign convention: the first involved entry gets a positive weight.
        v = v * np.sign(v[inv[0]])
        conf = _describe([names[idx[i]] for i in inv], [float(v[i]) for i in inv], [entries[idx[i]] for i in inv],
                         float(s_rel[j]), kind)
        (confounded if kind == "non-identifiable" else weak).append(conf)
        if kind == "non-identifiable":
            identifiable[idx[inv]] = False
    # Truncated pseudo-inverse in normalised coordinates, then back to physical units.
    Vr, lr = V[:, keep], lam[keep]
    pinv = (Vr / lr) @ Vr.T if rank else np.zeros((idx.size, idx.size))
    if meat is None:
        covn = sigma2 * pinv
    else:
        # Same coordinate change as the Fisher matrix: relative, then column-normalised.
        Mr = np.asarray(meat, dtype=float) * np.outer(rel, rel)
        Mn = Mr[np.ix_(idx, idx)] / np.outer(d[idx], d[idx])
        covn = pinv @ Mn @ pinv * (n_res / dof if dof > 0 else math.nan)
        # Never below the white-noise (Gauss–Newton) standard error: initial states and other
        # directions informed by a short transient have few effective samples, and there the
        # kernel estimate is biased low (the high-leverage bias of HC0). Positive serial
        # correlation — what output-error residuals show — only ever widens the interval.
        gn = sigma2 * pinv
        se_r = np.sqrt(np.clip(np.diag(covn), 0.0, None))
        se_g = np.sqrt(np.clip(np.diag(gn), 0.0, None))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = np.where(np.outer(se_r, se_r) > 0, covn / np.outer(se_r, se_r), 0.0)
        floor = se_g > se_r
        se = np.where(floor, se_g, se_r)
        covn = corr * np.outer(se, se)
        np.fill_diagonal(covn, se ** 2)
        details["floored_at_gauss_newton"] = [names[idx[i]] for i in np.where(floor & (se_g > 0))[0]]
    cov_rel = np.full((n, n), np.nan)
    cov_rel[np.ix_(idx, idx)] = covn / np.outer(d[idx], d[idx])
    conv = rel * scale  # physical change per unit of the relative coordinate
    cov = cov_rel * np.outer(conv, conv)
    cov[~identifiable, :] = np.nan
    cov[:, ~identifiable] = np.nan
    stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    stderr[~np.isfinite(np.diag(cov))] = np.nan
    report = IdentifiabilityReport(tuple(names), rank, float(cond),
                                   tuple(float(x) for x in s_rel), tuple(confounded), tuple(weak))
    return Uncertainty(cov, stderr, identifiable, float(sigma2), int(dof), report, method, details)


def with_covariance(unc: Uncertainty, covariance: np.ndarray, method: str,
                    details: Mapping[str, object]) -> Uncertainty:
    """``unc`` with another covariance (physical units), e.g. from a bootstrap; non-identifiable entries stay NaN."""
    cov = np.array(covariance, dtype=float)
    cov[~unc.identifiable, :] = np.nan
    cov[:, ~unc.identifiable] = np.nan
    stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    stderr[~np.isfinite(np.diag(cov))] = np.nan
    return replace(unc, covariance=cov, stderr=stderr, method=method, details=dict(details))


# --- long-run covariance of the scores (HAC) -------------------------------------------------------

def ar1_bandwidth(x: np.ndarray) -> float:
    """Andrews (1991) plug-in bandwidth of the Bartlett kernel from AR(1) fits of the columns of ``x``.

    ``S_T = 1.1447·(α̂(1)·T)^{1/3}`` with ``α̂(1) = Σ_a 4ρ_a²σ_a⁴/((1−ρ_a)⁶(1+ρ_a)²) / Σ_a σ_a⁴/(1−ρ_a)⁴``
    over the columns a (each standardised to unit variance, so that no column dominates by its
    unit). For a single AR(1) series this is also the rate-optimal circular-block length of
    Politis & White (2004), ``1.1447·(2ρ/(1−ρ²))^{2/3}·T^{1/3}``.

    Parameters
    ----------
    x : (T,) or (T, k) array
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    T = x.shape[0]
    if T < 4:
        return 0.0
    num = den = 0.0
    for a in range(x.shape[1]):
        col = x[:, a]
        sd = float(np.std(col))
        if sd == 0.0 or not math.isfinite(sd):
            continue
        col = col / sd
        prev, nxt = col[:-1], col[1:]
        rho = float(np.dot(prev, nxt) / np.dot(prev, prev))
        rho = max(-BANDWIDTH_MAX_RHO, min(BANDWIDTH_MAX_RHO, rho))
        s2 = float(np.mean((nxt - rho * prev) ** 2))
        num += 4 * rho ** 2 * s2 ** 2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += s2 ** 2 / (1 - rho) ** 4
    if den == 0.0:
        return 0.0
    return 1.1447 * (num / den * T) ** (1.0 / 3.0)


def long_run_covariance(scores: np.ndarray, bandwidth: int | None = None,
                        prewhiten: bool = True) -> tuple[np.ndarray, dict]:
    """Newey–West long-run covariance ``Σ_l w_l Γ_l`` (sum scale) of one score series.

    Parameters
    ----------
    scores : (T, k) array
        Per-sample scores (their sum is the gradient of the cost).
    bandwidth : int, optional
        Bartlett lags; None: :func:`ar1_bandwidth` of the (prewhitened) scores.
    prewhiten : bool
        Fit ``s_t = s_{t−1}·A + u_t`` by least squares, take the long-run covariance of ``u`` and
        recolour it with ``(I − Aᵀ)⁻¹`` (Andrews & Monahan 1992); eigenvalues of A beyond
        :data:`PREWHITEN_MAX_EIGENVALUE` in modulus are shrunk to it.

    Returns
    -------
    (k, k) array and a dict with the lags used and whether the scores were prewhitened.
    """
    from statsmodels.stats.sandwich_covariance import S_hac_simple, weights_bartlett

    s = np.asarray(scores, dtype=float)
    T, k = s.shape
    active = np.where(np.any(s != 0.0, axis=0))[0]
    out = np.zeros((k, k))
    info: dict = {"lags": 0, "prewhitened": False, "samples": int(T)}
    if active.size == 0 or T < 2:
        return out, info
    x = s[:, active]
    B = None
    if prewhiten and T > 4 * active.size + 10:
        A, *_ = np.linalg.lstsq(x[:-1], x[1:], rcond=None)
        w, Vec = np.linalg.eig(A)
        big = np.abs(w) > PREWHITEN_MAX_EIGENVALUE
        if np.any(big):
            # |w| only where the root is shrunk: a zero root elsewhere made "invalid value in divide" leak out
            w = np.where(big, w / np.where(big, np.abs(w), 1.0) * PREWHITEN_MAX_EIGENVALUE, w)
            A = np.real(Vec @ np.diag(w) @ np.linalg.inv(Vec))
        u = x[1:] - x[:-1] @ A
        B = np.linalg.inv(np.eye(active.size) - A.T)
        x = u
        info["prewhitened"] = True
    lags = int(bandwidth) if bandwidth is not None else int(ar1_bandwidth(x))
    lags = max(0, min(lags, x.shape[0] - 1))
    S = S_hac_simple(x, nlags=lags, weights_func=weights_bartlett)
    if B is not None:
        S = B @ S @ B.T * (T / (T - 1))
    out[np.ix_(active, active)] = 0.5 * (S + S.T)
    info["lags"] = lags
    return out, info


def score_meat(scores: Sequence[np.ndarray], method: str, bandwidth: int | None = None,
               prewhiten: bool = True) -> tuple[np.ndarray, dict]:
    """Covariance of the total score over independent experiments (``sandwich``: lag 0; ``hac``: long run).

    ``scores`` holds one (N_e, n) array per experiment, columns in the estimator's variable order.
    """
    n = scores[0].shape[1]
    M = np.zeros((n, n))
    per = []
    for s in scores:
        if method == "sandwich":
            M += s.T @ s
            continue
        S, info = long_run_covariance(s, bandwidth, prewhiten)
        M += S
        per.append(info)
    details: dict = {}
    if method == "hac":
        details = {"kernel": "bartlett", "bandwidth": "given" if bandwidth is not None else "andrews_ar1",
                   "prewhiten": bool(prewhiten), "lags": [p["lags"] for p in per]}
    return M, details
