"""Acceptance of a refitted candidate (discovery.md §1.7 as amended by §5) and the choice among those that pass.

A candidate's gain is always measured against the **best nominal found by any route** (:class:`Baseline`:
the nominal fit, or a null refit that ended lower). Rules, each giving a reason when it fails:

(a) the refit converged;
(b) the validation free-run error (Σ MSE/σ²) drops by ``min_improvement`` and on most validation experiments;
(c) a likelihood-ratio test on the training residuals, with effective sample sizes from the long-run variance
    (:func:`trms_id.analysis.statistics.lr_test`), is significant after the multiplicity correction over every
    column scored (:func:`trms_id.analysis.statistics.adjust`);
(d) every effect parameter's 95 % interval is finite and strictly inside its bounds;
(e) when the null refit (the nominal restarted from the candidate's optimum without the effect) ends
    significantly lower than the nominal, the candidate is judged against that null refit; a gain the null refit
    also reaches is an escape from a local optimum of the nominal, reported as "the nominal improved", never a
    discovery (:func:`trms_id.discovery.loop` applies this rule).
(f) an effect on a measured output (offset, gain, drift: one parameter for every record) explains each record's
    residual in the same sense (:func:`record_consistency`);

Residual whiteness (Ljung–Box Q before/after) is reported; it vetoes only with ``whiteness_veto``. Residual
stationarity (the KPSS statistic after the refit, :func:`residual_wander`) is reported; it vetoes only with
``stationarity_veto``.
A decoy is never accepted: one that passes every rule is a failure of the rules, reported and refused.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import stats

from ..analysis.statistics import AcceptanceThresholds, LRTest, format_p
from ..models.base import Model
from .evaluation import SplitEvaluation, normalised_residuals, total_q
from .options import DiscoveryOptions
from .ranking import Candidate
from .spec import ModelSpec


# --- statistics (trms_id.analysis.statistics) -------------------------------------------------------------

def thresholds(options: DiscoveryOptions) -> AcceptanceThresholds:
    """The acceptance statistics' settings for these options (level, validation margin, Ljung–Box veto)."""
    return AcceptanceThresholds(alpha=options.alpha, min_improvement=options.min_improvement,
                                ljung_box_veto=options.whiteness_veto)


def train_residuals(ev: SplitEvaluation, sigma: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Normalised training residuals (y − ŷ)/σ per experiment (the LR test's input)."""
    return normalised_residuals(ev, "train", sigma)


def lr_test(null_ev: SplitEvaluation, alt_ev: SplitEvaluation, sigma: Mapping[str, float], k: int, n_tests: int,
            options: DiscoveryOptions) -> tuple[LRTest, float]:
    """LR test of ``alt_ev``'s fit against ``null_ev``'s (effective sample sizes from the long-run variance) and
    its p-value adjusted over ``n_tests`` columns scored (:func:`trms_id.analysis.statistics.adjust`)."""
    thr = thresholds(options)
    null, alt = train_residuals(null_ev, sigma), train_residuals(alt_ev, sigma)
    common = {n: null[n] for n in null if n in alt}
    test = thr.lr_test(common, {n: alt[n] for n in common}, max(int(k), 1))
    return test, float(thr.adjust(test.p, max(int(n_tests), 1)))


# --- the best nominal -----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Baseline:
    """The best nominal fit found so far (the reference of every gain) and where it came from."""

    spec: ModelSpec
    model: Model = field(repr=False)
    result: Any = field(repr=False)
    evaluation: SplitEvaluation = field(repr=False)
    tests: Mapping[str, Any] = field(repr=False)
    source: str
    sigma: Mapping[str, float] = field(repr=False)

    @property
    def cost(self) -> float:
        return float(self.result.cost)

    @property
    def val(self) -> float:
        return self.evaluation.score("validation", self.sigma)

    @property
    def per_val(self) -> dict[str, float]:
        return self.evaluation.per_experiment("validation", self.sigma)

    @property
    def q(self) -> float:
        return total_q(self.tests)


# --- one refitted candidate -----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class NullRefit:
    """The nominal refitted from a candidate's optimum with the effect removed."""

    cost: float
    val: float
    success: bool
    status: str
    improved_nominal: bool  # ended lower (training cost) than the baseline it was compared with
    error: str | None = None

    def to_dict(self) -> dict:
        return {"cost": _finite(self.cost), "val_score": _finite(self.val), "success": self.success,
                "status": self.status, "improved_nominal": self.improved_nominal, "error": self.error}


@dataclass(frozen=True, eq=False)
class Refit:
    """A candidate re-embedded and refitted without disturbance, with its acceptance tests."""

    candidate: Candidate
    spec: ModelSpec
    model: Model = field(repr=False)
    result: Any = field(repr=False)
    evaluation: SplitEvaluation | None = field(repr=False)
    val_before: float
    val_after: float
    val_improved: int
    val_count: int
    lr_stat: float
    lr_p: float
    lr_p_adjusted: float
    params_ok: bool
    residuals_improved: bool
    q_before: float
    q_after: float
    accepted: bool
    reasons: tuple[str, ...]
    tests: Mapping[str, Any] = field(repr=False, default_factory=dict)
    null: NullRefit | None = None
    error: str | None = None
    wall_time: float = 0.0
    baseline: str = "nominal fit"
    n_tests: int = 1  # columns scored: the multiplicity of the LR test
    passed_rules: bool = False  # passed every rule (before the decoy refusal and the choice among passing ones)
    record_gains: Mapping[str, float] = field(default_factory=dict)  # rule (f), output effects only
    consistency_p: float = math.nan
    wander: float = math.nan  # largest KPSS statistic / its 1 % critical value over the training residuals
    wander_series: str = ""  # where it was largest (experiment/output)

    @property
    def val_drop(self) -> float:
        return 1.0 - self.val_after / self.val_before if self.val_before > 0 else 0.0

    def effect_estimates(self) -> list[dict]:
        if self.result is None:
            return []
        return [e.to_dict() for e in self.result.estimates if e.name in self.candidate.fitted]

    def to_dict(self) -> dict:
        return {"name": self.candidate.effect.name, "success": bool(self.result is not None and self.result.success),
                "status": None if self.result is None else str(self.result.status), "error": self.error,
                "baseline": self.baseline, "val_score_before": _finite(self.val_before),
                "val_score_after": _finite(self.val_after), "val_drop": _finite(self.val_drop),
                "val_improved": self.val_improved, "val_count": self.val_count,
                "lr_stat": _finite(self.lr_stat), "lr_p": self.lr_p, "lr_p_adjusted": self.lr_p_adjusted,
                "params_ok": self.params_ok, "residuals_improved": self.residuals_improved,
                "ljung_box_q_before": _finite(self.q_before), "ljung_box_q_after": _finite(self.q_after),
                "passed_rules": self.passed_rules, "accepted": self.accepted, "reasons": list(self.reasons),
                "record_gains": dict(self.record_gains) or None, "consistency_p": _finite(self.consistency_p),
                "kpss_ratio": _finite(self.wander), "kpss_series": self.wander_series or None,
                "null_refit": None if self.null is None else self.null.to_dict(),
                "effect_parameters": self.effect_estimates(), "wall_time": self.wall_time,
                "mse_after": ({s: self.evaluation.mse(s) for s in ("train", "validation", "test")}
                              if self.evaluation is not None else None)}


def _finite(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def record_consistency(before: SplitEvaluation, after: SplitEvaluation,
                       sigma: Mapping[str, float] | None) -> tuple[dict[str, float], float]:
    """Per-record gains of a refit and the one-sided p-value that the records agree on it.

    For each training and validation record k, with r_k = y − ŷ_before (the baseline's residual) and
    d_k = ŷ_after − ŷ_before (what the refit changed), g_k = ⟨r_k, d_k⟩ / ⟨d_k, d_k⟩ (σ-weighted): 1 when the
    change explains the record's residual, 0 when it is unrelated to it, negative when it goes the wrong way.
    An effect shared by every record (a sensor's offset, gain or drift) gives g_k near 1 on each; a fit that
    averages per-record wander (a random walk per record) gives gains of both signs. The p-value is the
    one-sided t-test of mean g > 0 across the K records (K − 1 dof); NaN with fewer than two records whose
    change is not zero (the rule then does not apply).
    """
    gains: dict[str, float] = {}
    for split in ("train", "validation"):
        for name, rb in before.records.get(split, {}).items():
            ra = after.records.get(split, {}).get(name)
            if ra is None:
                continue
            sig = np.array([float((sigma or {}).get(o, 1.0)) for o in rb["outputs"]])
            r = (np.asarray(rb["y"]) - np.asarray(rb["y_sim"])) / sig
            d = (np.asarray(ra["y_sim"]) - np.asarray(rb["y_sim"])) / sig
            dd = float(np.sum(d * d))
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(d))) or dd <= 0:
                continue
            gains[f"{split}:{name}"] = float(np.sum(r * d)) / dd
    g = np.array(list(gains.values()))
    if g.size < 2:
        return gains, math.nan
    sd = float(np.std(g, ddof=1))
    if sd == 0:
        return gains, 0.0 if float(np.mean(g)) > 0 else 1.0
    t = float(np.mean(g)) / (sd / math.sqrt(g.size))
    return gains, float(stats.t.sf(t, g.size - 1))


def residual_wander(ev: SplitEvaluation, sigma: Mapping[str, float]) -> tuple[float, str]:
    """Largest KPSS level-stationarity statistic over the training residual series, over its 1 % critical value.

    Each (y − ŷ)/σ series of each training record and output gets the KPSS test (statsmodels ``kpss``,
    constant only, automatic lag). A ratio ≥ 1 rejects stationarity at 1 % on that series: the residual wanders
    like a random walk. The test is oversized at these lengths: two white 500-sample records reach it in 5 of
    100 draws, not 2 (tests/test_statistics.py), one reason the veto is opt-in. Returns
    (ratio, "experiment/output"); (NaN, "") when no series can be tested (too short, constant, non-finite).
    """
    from statsmodels.tsa.stattools import kpss

    worst, where = math.nan, ""
    for name, r in normalised_residuals(ev, "train", sigma).items():
        outputs = ev.records["train"][name]["outputs"]
        for j, o in enumerate(outputs):
            x = np.asarray(r[:, j], dtype=float)
            if x.size < 20 or not np.all(np.isfinite(x)) or float(np.ptp(x)) == 0.0:
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the p-value table's range: only the statistic is used here
                try:
                    stat, _, _, crit = kpss(x, regression="c", nlags="auto")
                except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
                    continue
            ratio = float(stat) / float(crit["1%"])
            if math.isfinite(ratio) and not ratio <= worst:
                worst, where = ratio, f"{name}/{o}"
    return worst, where


def params_admissible(result, names: Sequence[str]) -> bool:
    """"Not at a bound, finite CI": every 95 % interval of ``names`` lies strictly inside the parameter's bounds.

    The refined shape parameters (:attr:`Effect.refine`: an overflow level, a fitted lag) are held to the same
    rule as the amplitudes. Their bounds are declared (an overflow level between 0 and 1.5 × the largest
    level seen), and a looser rule for them (finite interval, interior estimate) let a poorly pinned overflow
    level pass beside a level offset in the generic suite (vessels level offset correct 12 → 10 of 20 at s = 3).
    (The estimator's own at_bound flag is relative to the bound *width*, which for a one-sided bound
    [0, 10] flags every small physical value.)"""
    ests = {e.name: e for e in result.estimates}

    def inside(n: str) -> bool:
        e = ests.get(n)
        return (e is not None and e.interval95 is not None and all(math.isfinite(v) for v in e.interval95)
                and e.interval95[0] > e.lower and e.interval95[1] < e.upper)

    return all(inside(n) for n in names)


def assess(candidate: Candidate, spec: ModelSpec, model: Model, outcome, baseline: Baseline,
           options: DiscoveryOptions, n_tests: int, null: NullRefit | None = None) -> Refit:
    """Apply rules (a)–(e) to one refit outcome (:class:`~trms_id.discovery.refit.FitOutcome`) against ``baseline``."""
    sigma = baseline.sigma
    val_before, per_before, q_before = baseline.val, baseline.per_val, baseline.q
    if not outcome.ok:
        return Refit(candidate, spec, model, outcome.result, outcome.evaluation, val_before, math.inf, 0,
                     len(per_before), math.nan, 1.0, 1.0, False, False, q_before, math.inf, False,
                     (f"refit failed: {outcome.error}",), outcome.tests, null, outcome.error, outcome.wall_time,
                     baseline.source, n_tests)
    res, ev = outcome.result, outcome.evaluation
    val_after = ev.score("validation", sigma)
    per_after = ev.per_experiment("validation", sigma)
    improved = sum(per_after.get(k, math.inf) < per_before[k] for k in per_before)
    test, lr_adj = lr_test(baseline.evaluation, ev, sigma, len(candidate.fitted), n_tests, options)
    lr, lr_p = test.stat, test.p
    ok_params = params_admissible(res, candidate.fitted)
    q_after = total_q(outcome.tests)
    reasons = []
    if not res.success:
        reasons.append(f"refit did not converge ({res.status})")
    if not ev.finite("train"):
        reasons.append("refit free run not finite on the training data")
    if outcome.step_dependent:
        reasons.append(f"refit follows the integrator: {outcome.step_dependent}")  # an artifact, no evidence
    drop = 1.0 - val_after / val_before if val_before > 0 and math.isfinite(val_after) else 0.0
    if not (drop >= options.min_improvement and improved * 2 > len(per_before)):
        reasons.append(f"validation error dropped by {100 * drop:.1f} % on {improved}/{len(per_before)} "
                       f"experiments (needs ≥ {100 * options.min_improvement:.0f} % on most)")
    if not lr_adj < options.alpha:
        reasons.append(f"likelihood-ratio test not significant (p = {format_p(lr_adj)} after correcting for "
                       f"{n_tests} columns scored)")
    if not ok_params:
        reasons.append("effect parameter at a bound or without a finite confidence interval")
    gains, consistency_p = {}, math.nan
    if candidate.effect.acts_on == "output" and options.consistency_alpha > 0:
        gains, consistency_p = record_consistency(baseline.evaluation, ev, sigma)
        if math.isfinite(consistency_p) and consistency_p >= options.consistency_alpha:  # NaN: cannot apply
            reasons.append(f"the records disagree on this output effect: per-record gains "
                           f"{', '.join(f'{v:.2g}' for v in gains.values())} (1: the change explains that "
                           f"record's residual), p = {format_p(consistency_p)} for a shared effect")
    if thresholds(options).ljung_box_veto and not q_after < q_before:
        reasons.append("residual whiteness did not improve (Ljung–Box Q)")
    wander, wander_at = residual_wander(ev, sigma) if ev.finite("train") else (math.nan, "")
    if options.stationarity_veto and wander >= 1.0:
        reasons.append(f"the training residual still wanders like a random walk (KPSS rejects stationarity at "
                       f"1 % on {wander_at}, statistic {wander:.2g}× the critical value): a gain over a "
                       "wandering residual is a spurious regression")
    passed = not reasons
    return Refit(candidate, spec, model, res, ev, val_before, val_after, improved, len(per_before), lr, lr_p, lr_adj,
                 ok_params, q_after < q_before, q_before, q_after, passed, tuple(reasons), outcome.tests, null, None,
                 outcome.wall_time, baseline.source, n_tests, passed, gains, consistency_p, wander, wander_at)


# --- the choice among passing candidates ----------------------------------------------------------------

def heldout_difference_p(a: Refit, b: Refit, sigma: Mapping[str, float] | None = None, blocks: int = 10) -> float:
    """Two-sided p-value that two refits predict the validation experiments equally well (Diebold–Mariano).

    d_k = Σ_o (e_a,k,o² − e_b,k,o²)/σ_o² per sample. Free-run errors are slow, so d is strongly
    autocorrelated: its mean is tested with batch means — each validation experiment is cut into
    ``blocks`` contiguous blocks, and the block means of d get a one-sample t-test (dof = blocks − 1).
    """
    means = []
    for name, ra in a.evaluation.records.get("validation", {}).items():
        rb = b.evaluation.records["validation"].get(name)
        if rb is None:
            continue
        sig = np.array([float((sigma or {}).get(o, 1.0)) for o in ra["outputs"]])
        d = np.sum(((ra["y"] - ra["y_sim"]) / sig) ** 2 - ((rb["y"] - rb["y_sim"]) / sig) ** 2, axis=1)
        if not np.all(np.isfinite(d)):
            return 0.0
        nb = max(2, min(blocks, d.size // 5))
        means += [float(np.mean(c)) for c in np.array_split(d, nb)]
    m = np.asarray(means)
    if m.size < 2:
        return 1.0
    sd = float(np.std(m, ddof=1))
    if sd == 0:
        return 1.0 if float(np.mean(m)) == 0 else 0.0
    t = float(np.mean(m)) / (sd / math.sqrt(m.size))
    return float(2.0 * stats.t.sf(abs(t), m.size - 1))


@dataclass(frozen=True)
class Selection:
    """The outcome of :func:`select`: the chosen refit, a tie, and the rule failures (decoys that passed)."""

    chosen: Any
    ambiguous: tuple[str, ...] = ()
    separating: str = ""
    rule_failures: tuple[str, ...] = ()

    def __iter__(self):  # (chosen, ambiguous, separating), as select() returned before
        return iter((self.chosen, self.ambiguous, self.separating))


def select(refits: Sequence[Refit], options: DiscoveryOptions,
           sigma: Mapping[str, float] | None = None) -> Selection:
    """Choose among the refitted candidates that passed every acceptance rule (discovery.md §1.7, §5).

    Rules, on validation data only:

    * a decoy is never chosen. A decoy that would have been chosen — it passes every rule and no physical
      effect does, or it beats the best passing physical effect by more than ``decoy_margin`` (relative
      validation error) — is a failure of the rules, reported in ``rule_failures`` and refused, and so is that
      physical effect (a non-physical term explains the residual better, so it is not specific evidence); a
      passing decoy that a physical effect matches within the margin simply loses to it;
    * among physical effects, the passing one with the lowest validation error leads;
    * a passing candidate that is confusable with the leader (|ρ| > ``confusable_rho`` of the projected
      output signatures, or a declared partner) and whose validation error is within ``ambiguity_margin``
      of it (or within ``ambiguity_max`` without a significant held-out difference, see
      :func:`heldout_difference_p`) is a tie: nothing is chosen, and the experiment that separates them is named.
    """
    passing = sorted([r for r in refits if r.accepted], key=lambda r: r.val_after)
    if not passing:
        return Selection(None)
    decoys = [r for r in passing if r.candidate.effect.decoy]
    real = [r for r in passing if not r.candidate.effect.decoy]

    def failure(r: Refit) -> str:
        return (f"decoy {r.candidate.effect.name} ({r.candidate.effect.title}) would have been accepted "
                f"(validation drop {100 * r.val_drop:.1f} %, LR p = {format_p(r.lr_p_adjusted)}): a failure of the rules; "
                "refused")

    if not real:
        return Selection(None, rule_failures=(failure(decoys[0]),))
    best = real[0]
    if decoys and decoys[0].val_after * (1.0 + options.decoy_margin) < best.val_after:
        d = decoys[0].candidate.effect.name
        return Selection(None, rule_failures=(failure(decoys[0]),
            f"{best.candidate.effect.name} refused as well: decoy {d} explains the validation data more than "
            f"{100 * options.decoy_margin:.0f} % better, so the physical effect is not specific evidence"))
    failures: tuple[str, ...] = ()

    def tie(r: Refit) -> bool:
        a, b = best.candidate, r.candidate
        related = (b.effect.name in {n for n, _ in a.confusable} or a.effect.name in {n for n, _ in b.confusable}
                   or b.effect.name in a.effect.partners or a.effect.name in b.effect.partners)
        rel = abs(r.val_after - best.val_after) / max(best.val_after, 1e-300)
        if not related:
            return False
        if rel < options.ambiguity_margin:
            return True
        return rel < options.ambiguity_max and heldout_difference_p(best, r, sigma) > options.ambiguity_alpha

    ties = [r for r in real if r is not best and tie(r)]
    if not ties:
        return Selection(best, rule_failures=failures)
    amb = (best.candidate.effect.name,) + tuple(r.candidate.effect.name for r in ties)
    sep = "; ".join(f"{best.candidate.effect.name} vs {r.candidate.effect.name}: "
                    f"{best.candidate.effect.separating_experiment(r.candidate.effect.name)}" for r in ties)
    return Selection(None, amb, sep, failures)


def refused(refit: Refit, reason: str) -> Refit:
    """``refit`` marked not accepted, with ``reason`` added."""
    return replace(refit, accepted=False, reasons=refit.reasons + (reason,))
