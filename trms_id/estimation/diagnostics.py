"""Whether a fit can be trusted: trivial-predictor baselines, identifiability findings, start tally, residual whiteness.

A solver that reports success has found a point where the first-order optimality conditions hold;
it has not said that the point is useful. This module judges the fit on evidence the estimator
already has and names what it finds:

* **trivial predictors** (per output, pooled over the training experiments): the training mean
  (a constant) and the starting model's free run. A fit must explain at least
  :data:`EXPLAINED_MIN` of an output's variance *above its noise floor* (the noise variance is
  estimated from third differences, so an output that is pure noise is not held against the
  model); and its weighted free-run cost must not exceed that of the starting model (the solver
  went backwards). The starting model is judged on the total cost, not per output, because a
  multi-output fit may legitimately trade one output against another, and because a start at the
  truth cannot be beaten on any output;
* **identifiability**: a rank-deficient direction of the sensitivities (parameters *and*
  estimated initial states) makes the fit unreliable; parameters at a bound, 95 % intervals that
  cross a bound and poorly determined directions are warnings;
* **multistart agreement**: how many starts reached the best cost (within
  :data:`STARTS_AT_BEST_RTOL` relative);
* **residual whiteness** (Ljung–Box, per experiment and output, Bonferroni over all of them):
  coloured residuals make the Gauss–Newton standard errors too small.

:class:`FitDiagnostics` gathers the :class:`Finding` s; its ``status`` is ``converged``,
``unreliable`` (the solver succeeded but a finding of severity ``unreliable`` holds) or ``failed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping, Sequence

import numpy as np

#: Relative distance to the best cost within which a start counts as having reached it.
STARTS_AT_BEST_RTOL = 1e-6
#: Minimum fraction of an output's variance above its noise floor that a fit must explain.
EXPLAINED_MIN = 0.10
#: An output whose variance is within this factor of its noise variance carries no signal to explain.
NO_SIGNAL_RATIO = 1.25
#: The fit's weighted free-run cost may exceed the starting model's by at most this fraction.
START_COST_RTOL = 1e-3
#: A free run leaving [min − k·range, max + k·range] of the measured output (k = this) has diverged.
DIVERGED_RANGE_MULTIPLE = 10.0
#: Family-wise level of the Ljung–Box whiteness test over all experiments and outputs.
WHITENESS_ALPHA = 0.01
#: Ljung–Box lags (as MATLAB ``resid``), reduced to N/4 for short records.
WHITENESS_LAGS = 25

STATUSES = ("converged", "unreliable", "failed")


@dataclass(frozen=True)
class Finding:
    """One thing the judgement found.

    Attributes
    ----------
    kind : str
        ``trivial_predictor``, ``worse_than_start``, ``no_signal``, ``record_not_explained``,
        ``rank_deficient``, ``not_assessed``, ``at_bound``, ``interval_crosses_bound``,
        ``poorly_identifiable``, ``coloured_residuals``, ``diverged``, ``held_out_diverged``,
        ``held_out_fallback``, ``held_out_not_explained``, ``solver_failed``, ``bootstrap``, ``step_dependent``.
    severity : {"unreliable", "warning"}
        ``unreliable`` findings make a successful solve ``unreliable``; warnings are listed only.
    subject : str
        What it is about (a parameter, an output, an experiment, a direction).
    message : str
        A sentence for the report, the console and ``status.json``.
    """

    kind: str
    severity: str
    subject: str
    message: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "severity": self.severity, "subject": self.subject, "message": self.message}


@dataclass(frozen=True)
class OutputBaseline:
    """Free-run MSE of one output pooled over the training experiments, beside its trivial predictors (unit²).

    ``explained`` is the fraction of the variance above the noise floor that the fit removes,
    ``(mse_constant − mse_fit) / (mse_constant − noise_variance)``; None when the output carries no
    signal above its noise (or the fit is not finite).
    """

    output: str
    n: int
    mse_fit: float
    mse_constant: float
    mse_start: float
    noise_variance: float
    explained: float | None

    def to_dict(self) -> dict:
        return {"output": self.output, "n": self.n, "mse_fit": _safe(self.mse_fit),
                "mse_constant": _safe(self.mse_constant), "mse_start": _safe(self.mse_start),
                "noise_variance": _safe(self.noise_variance), "explained": _safe(self.explained)}


@dataclass(frozen=True)
class FitDiagnostics:
    """The judgement of a fit: findings, baselines, start tally and residual whiteness.

    Attributes
    ----------
    solver_success : bool
        Whether the solver reported success at the kept start.
    findings : tuple of Finding
    baselines : tuple of OutputBaseline
        Per measured output (pooled over the training experiments).
    starts_at_best, n_starts : int
        Starts whose final cost lies within ``STARTS_AT_BEST_RTOL`` of the best, out of all starts.
    cost_free_run, cost_start : float
        Weighted free-run cost ``½Σw·r²`` of the fit and of the starting model (NaN if not finite).
    whiteness : mapping experiment -> output -> float
        Ljung–Box p-value of the training free-run residuals.
    """

    solver_success: bool
    findings: tuple[Finding, ...] = ()
    baselines: tuple[OutputBaseline, ...] = ()
    starts_at_best: int = 1
    n_starts: int = 1
    cost_free_run: float = math.nan
    cost_start: float = math.nan
    whiteness: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    #: experiment -> :class:`~trms_id.integrators.StiffMode` of a step-dependent training record whose fastest
    #: mode sits near RK4's stability limit (the structured form of the ``step_dependent`` message)
    stiff_modes: Mapping[str, object] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """``failed`` (solver), ``unreliable`` (solver succeeded, an unreliable finding holds) or ``converged``."""
        if not self.solver_success:
            return "failed"
        return "unreliable" if self.problems else "converged"

    @property
    def problems(self) -> list[str]:
        """Messages of the findings that make the fit unreliable."""
        return [f.message for f in self.findings if f.severity == "unreliable"]

    @property
    def warnings(self) -> list[str]:
        """Messages of the findings that are listed but do not change the status."""
        return [f.message for f in self.findings if f.severity != "unreliable"]

    @property
    def coloured(self) -> bool:
        """True when some training residual failed the whiteness test."""
        return any(f.kind == "coloured_residuals" for f in self.findings)

    def with_findings(self, extra: Iterable[Finding]) -> "FitDiagnostics":
        """A copy with more findings (held-out checks made after the fit)."""
        return replace(self, findings=self.findings + tuple(extra))

    def tally(self) -> str:
        """``"3 of 8 starts reached the best cost"`` (empty for a single start)."""
        if self.n_starts <= 1:
            return ""
        return (f"{self.starts_at_best} of {self.n_starts} starts reached the best cost "
                f"(within {STARTS_AT_BEST_RTOL:g} relative)")

    def to_dict(self) -> dict:
        return {"status": self.status, "solver_success": self.solver_success,
                "problems": self.problems, "warnings": self.warnings,
                "findings": [f.to_dict() for f in self.findings],
                "baselines": [b.to_dict() for b in self.baselines],
                "starts_at_best": self.starts_at_best, "n_starts": self.n_starts,
                "cost_free_run": _safe(self.cost_free_run), "cost_start": _safe(self.cost_start),
                "whiteness": {e: {o: _safe(p) for o, p in d.items()} for e, d in self.whiteness.items()}}


def _safe(v) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


# --- pieces ------------------------------------------------------------------------------------

def starts_at_best(starts: Sequence, best_cost: float | None = None, rtol: float = STARTS_AT_BEST_RTOL) -> int:
    """Number of starts whose final cost is within ``rtol`` (relative) of the best cost.

    The one count of "k of n starts reached the best cost" (the estimator's result, its message, the
    diagnostics and status.json all use it). ``starts`` are
    :class:`~trms_id.estimation.result.StartRecord` s (or anything with ``cost``); ``best_cost`` is the
    cost of the start the estimator kept (it prefers converged starts), else the lowest finite cost. A
    start counts whether or not its solver converged: it reached the same cost.
    """
    costs = [float(s.cost) for s in starts if s.cost is not None and math.isfinite(float(s.cost))]
    if best_cost is None:
        best_cost = min(costs, default=math.nan)
    if not costs or not math.isfinite(best_cost):
        return 0
    return sum(c <= best_cost + rtol * abs(best_cost) + 1e-15 for c in costs)


def noise_variance(y: np.ndarray) -> float:
    """Measurement-noise variance of a smooth sampled signal from its third differences (unit²).

    For y = s + e with s smooth at the sample rate and e white, Δ³y ≈ Δ³e has variance 20σ²
    (binomial coefficients 1, 3, 3, 1); the robust (MAD) spread keeps steps from inflating it.
    (The residual tests of :mod:`trms_id.analysis.residuals` use the same estimate; it is restated
    here because the estimator may not import the analysis package.)
    """
    d3 = np.diff(np.asarray(y, dtype=float), 3)
    if d3.size < 4:
        return math.nan
    mad = float(np.median(np.abs(d3 - np.median(d3)))) * 1.4826
    return mad * mad / 20.0


def diverged(y_meas: np.ndarray, y_sim: np.ndarray | None, multiple: float = DIVERGED_RANGE_MULTIPLE) -> bool:
    """True when a free run is not finite or leaves the measured range widened by ``multiple`` ranges either side.

    Parameters
    ----------
    y_meas, y_sim : (N,) or (N, ny) arrays
        Measured and simulated output (same unit); ``y_sim`` None means the simulation failed.
    """
    if y_sim is None:
        return True
    ys = np.asarray(y_sim, dtype=float)
    if not np.all(np.isfinite(ys)):
        return True
    ym = np.asarray(y_meas, dtype=float)
    if ym.ndim == 1:
        ym, ys = ym[:, None], ys.reshape(-1, 1)
    lo, hi = np.nanmin(ym, axis=0), np.nanmax(ym, axis=0)
    span = np.maximum(hi - lo, 1e-12 * np.maximum(np.abs(hi), 1.0))
    return bool(np.any(ys < lo - multiple * span) or np.any(ys > hi + multiple * span))


def ljung_box_p(residual: np.ndarray, lags: int = WHITENESS_LAGS) -> float:
    """Ljung–Box p-value of a residual series; NaN if it cannot be computed.

    Q = N(N+2)·Σ_k r_k²/(N−k), k = 1..lags, referred to χ²(lags), with the autocorrelations r_k from an
    FFT (statsmodels ``acf(fft=True)``): ``acorr_ljungbox`` computes them directly, at a cost quadratic
    in the record length (seconds per output on a 10⁴-sample record, more than the fit itself).
    """
    from scipy import stats
    from statsmodels.tsa.stattools import acf

    e = np.asarray(residual, dtype=float).ravel()
    if e.size < 8 or not np.all(np.isfinite(e)) or np.std(e) == 0.0:
        return math.nan
    lags = int(max(1, min(lags, e.size // 4)))
    n = e.size
    r = acf(e, nlags=lags, fft=True)[1:]
    q = n * (n + 2) * float(np.sum(r ** 2 / (n - np.arange(1, lags + 1))))
    return float(stats.chi2.sf(q, lags))


def output_baselines(y_meas: Sequence[np.ndarray], y_fit: Sequence[np.ndarray | None],
                     y_start: Sequence[np.ndarray | None], outputs: Sequence[Sequence[str]]) -> tuple[OutputBaseline, ...]:
    """Per output, pooled over experiments: fit MSE, training-mean MSE, starting-model MSE and noise variance.

    Parameters
    ----------
    y_meas : sequence of (N_e, ny_e) arrays
        Measured outputs of each training experiment.
    y_fit, y_start : sequences of (N_e, ny_e) arrays or None
        Free runs of the fitted and the starting model (None: the simulation failed).
    outputs : sequence of sequences of str
        Column names of each experiment.
    """
    names: list[str] = []
    for outs in outputs:
        names.extend(o for o in outs if o not in names)
    rows = []
    for o in names:
        ys, fs, ss, noise, n_noise = [], [], [], 0.0, 0
        for ym, yf, y0, outs in zip(y_meas, y_fit, y_start, outputs):
            if o not in outs:
                continue
            j = list(outs).index(o)
            col = np.asarray(ym, dtype=float)[:, j]
            ys.append(col)
            fs.append(np.full(col.size, np.nan) if yf is None else np.asarray(yf, dtype=float)[:, j])
            ss.append(np.full(col.size, np.nan) if y0 is None else np.asarray(y0, dtype=float)[:, j])
            nv = noise_variance(col)
            if math.isfinite(nv):
                noise += nv * col.size
                n_noise += col.size
        y = np.concatenate(ys)
        f = np.concatenate(fs)
        s = np.concatenate(ss)
        mse_c = float(np.mean((y - np.mean(y)) ** 2))
        mse_f = float(np.mean((f - y) ** 2)) if np.all(np.isfinite(f)) else math.nan
        mse_s = float(np.mean((s - y) ** 2)) if np.all(np.isfinite(s)) else math.nan
        nv = min(noise / n_noise, mse_c) if n_noise else 0.0
        explained = None
        if math.isfinite(mse_f) and mse_c > NO_SIGNAL_RATIO * nv and mse_c > 0:
            explained = (mse_c - mse_f) / (mse_c - nv)
        rows.append(OutputBaseline(o, int(y.size), mse_f, mse_c, mse_s, nv, explained))
    return tuple(rows)


# --- findings ------------------------------------------------------------------------------------

def baseline_findings(baselines: Sequence[OutputBaseline], cost_fit: float, cost_start: float) -> list[Finding]:
    """Unreliable when an output is no better explained than by its training mean, or the fit is worse than its start."""
    out = []
    for b in baselines:
        if not math.isfinite(b.mse_fit):
            out.append(Finding("trivial_predictor", "unreliable", b.output,
                               f"output {b.output}: the fitted model's free run is not finite on the training data"))
        elif b.explained is None:
            out.append(Finding("no_signal", "warning", b.output,
                               f"output {b.output}: its variance ({b.mse_constant:.4g}) is within "
                               f"{NO_SIGNAL_RATIO:g}× its noise floor ({b.noise_variance:.4g}); there is nothing "
                               f"for a model to explain beyond its mean"))
        elif b.explained < EXPLAINED_MIN:
            out.append(Finding("trivial_predictor", "unreliable", b.output,
                               f"output {b.output}: the fit is no better than a constant — free-run MSE "
                               f"{b.mse_fit:.4g} against {b.mse_constant:.4g} for the training mean (it explains "
                               f"{100 * b.explained:.1f} % of the variance above the noise floor, less than "
                               f"{100 * EXPLAINED_MIN:g} %)"))
    if math.isfinite(cost_fit) and math.isfinite(cost_start) and cost_fit > cost_start * (1 + START_COST_RTOL):
        out.append(Finding("worse_than_start", "unreliable", "cost",
                           f"the fitted model's free run (weighted cost {cost_fit:.6g}) is worse than the starting "
                           f"model's ({cost_start:.6g}): the solver ended at a worse point than it started from"))
    return out


def record_findings(name: str, y_meas: np.ndarray, y_fit: np.ndarray | None, outputs: Sequence[str]) -> list[Finding]:
    """Warnings for a training record whose free run diverged or does not beat that record's own mean."""
    if diverged(y_meas, y_fit):
        return [Finding("diverged", "unreliable", name,
                        f"training experiment {name}: the fitted model's free run diverges (not finite or beyond "
                        f"{DIVERGED_RANGE_MULTIPLE:g}× the measured range)")]
    out = []
    for j, o in enumerate(outputs):
        y = np.asarray(y_meas, dtype=float)[:, j]
        f = np.asarray(y_fit, dtype=float)[:, j]
        mse_c = float(np.var(y))
        nv = min(noise_variance(y), mse_c) if y.size > 4 else 0.0
        if not (mse_c > NO_SIGNAL_RATIO * nv and mse_c > 0):
            continue
        mse_f = float(np.mean((f - y) ** 2))
        if (mse_c - mse_f) / (mse_c - nv) < EXPLAINED_MIN:
            out.append(Finding("record_not_explained", "warning", f"{name}.{o}",
                               f"training experiment {name}, output {o}: free-run MSE {mse_f:.4g} is no better "
                               f"than that record's own mean (MSE {mse_c:.4g})"))
    return out


def identifiability_findings(estimates: Sequence, report, success: bool) -> list[Finding]:
    """Rank-deficient directions (unreliable), bounds, crossing intervals and weak directions (warnings).

    ``estimates`` are :class:`~trms_id.estimation.result.ParameterEstimate` s (shared and
    per-experiment), ``report`` an :class:`~trms_id.estimation.uncertainty.IdentifiabilityReport`.
    """
    out = []
    if not getattr(report, "assessed", True):
        reason = getattr(report, "reason", "") or "the sensitivities could not be computed"
        out.append(Finding("not_assessed", "unreliable" if success else "warning", "identifiability",
                           f"identifiability was not assessed: {reason}"))
    else:
        for c in report.confounded:
            out.append(Finding("rank_deficient", "unreliable", ", ".join(c.parameters), c.sentence))
        for c in report.weak:
            out.append(Finding("poorly_identifiable", "warning", ", ".join(c.parameters), c.sentence))
    for e in estimates:
        if e.at_bound:
            side = "lower" if abs(e.value - e.lower) <= abs(e.value - e.upper) else "upper"
            bound = e.lower if side == "lower" else e.upper
            out.append(Finding("at_bound", "warning", e.name,
                               f"{e.name} = {e.value:.6g} {e.unit} is at its {side} bound ({bound:g}): the data pull "
                               f"it outside the allowed range; its standard error does not describe a bounded optimum"))
        crosses = getattr(e, "crosses_bound", ())
        if crosses and e.interval95_symmetric is not None:
            lo, hi = e.interval95_symmetric
            which = " and ".join(f"{s} bound ({(e.lower if s == 'lower' else e.upper):g})" for s in crosses)
            out.append(Finding("interval_crosses_bound", "warning", e.name,
                               f"the 95 % interval of {e.name}, [{lo:.5g}, {hi:.5g}] {e.unit}, crosses its {which}; "
                               f"reported clipped to [{e.interval95[0]:.5g}, {e.interval95[1]:.5g}]"))
    return out


def whiteness_findings(pvalues: Mapping[str, Mapping[str, float]], method: str,
                       alpha: float = WHITENESS_ALPHA) -> list[Finding]:
    """A warning naming each training residual that fails Ljung–Box (Bonferroni over all of them)."""
    tests = [(e, o, p) for e, d in pvalues.items() for o, p in d.items() if p is not None and math.isfinite(p)]
    if not tests:
        return []
    m = len(tests)
    failing = [(e, o, p) for e, o, p in tests if p * m < alpha]
    if not failing:
        return []
    listed = ", ".join(f"{e}/{o} (p = {p:.2g})" for e, o, p in failing[:6]) + (" …" if len(failing) > 6 else "")
    if method in ("gauss_newton", "sandwich"):
        advice = ("the Gauss–Newton standard errors assume white residuals and are too small; set "
                  "estimation.uncertainty.method: hac (or block_bootstrap)") if method == "gauss_newton" else \
                 ("the sandwich standard errors ignore serial correlation; set estimation.uncertainty.method: hac")
    else:
        advice = f"the {method} standard errors account for serial correlation"
    return [Finding("coloured_residuals", "warning", "residuals",
                    f"training residuals are not white (Ljung–Box, {WHITENESS_LAGS} lags, Bonferroni over {m}): "
                    f"{listed}; {advice}")]


#: a fit whose weighted free-run error grows more than this factor when the integration step is halved follows
#: the integrator's discretisation (an unstable or inaccurate step), not the model's ODE
STEP_DEPENDENT_RATIO = 4.0


def step_findings(name: str, y_meas: np.ndarray, y_fit: np.ndarray | None, y_fine: np.ndarray | None,
                  weights: Sequence[float], substeps: int) -> list[Finding]:
    """``step_dependent`` (unreliable) when the free run at half the step fits the record far worse than the fit's.

    An ODE's solution does not depend on the step that integrates it; a fitted model's free run that does
    (a two-mass drive whose fitted shaft damping put the load speed at RK4's stability limit: angle MSE 0.007
    at one substep, 1.1e5 at two, stop 26) is an artifact of the integrator that no effect should be blamed
    on. ``y_fine``: the free run with ``2·substeps`` (None where it could not be simulated).
    """
    if y_fit is None or not np.all(np.isfinite(y_fit)):
        return []  # a diverged fit is reported as such (record_findings)
    w = np.asarray(weights, dtype=float)
    coarse = float(np.sum(w * np.mean((np.asarray(y_meas) - y_fit) ** 2, axis=0)))
    fine = math.inf if y_fine is None or not np.all(np.isfinite(y_fine)) else \
        float(np.sum(w * np.mean((np.asarray(y_meas) - y_fine) ** 2, axis=0)))
    if not fine > STEP_DEPENDENT_RATIO * coarse:
        return []
    grew = "is not finite" if not math.isfinite(fine) else f"fits {fine / coarse:.3g}× worse"
    return [Finding("step_dependent", "unreliable", name,
                    f"training experiment {name}: the free run depends on the integration step — with half the "
                    f"step ({substeps} → {2 * substeps} substeps) it {grew}: the fit follows the integrator's "
                    "discretisation, not the model's equations; raise estimation.integrator.substeps and fit again")]


def diagnose(success: bool, estimates: Sequence, report, baselines: Sequence[OutputBaseline],
             starts: Sequence, cost_free_run: float, cost_start: float,
             whiteness: Mapping[str, Mapping[str, float]], uncertainty_method: str,
             extra: Iterable[Finding] = (), best_cost: float | None = None) -> FitDiagnostics:
    """Everything judged on the training data (held-out checks are added by the caller).

    Parameters
    ----------
    success : bool
        Solver success at the kept start.
    estimates : sequence of ParameterEstimate
        Shared and per-experiment estimates.
    report : IdentifiabilityReport
    baselines : sequence of OutputBaseline
    starts : sequence of StartRecord
    cost_free_run, cost_start : float
        Weighted free-run cost of the fit and of the starting model.
    whiteness : mapping experiment -> output -> Ljung–Box p-value
    uncertainty_method : str
        The covariance method used (selects the advice on coloured residuals).
    extra : iterable of Finding
        Findings made elsewhere (per-record checks).
    best_cost : float, optional
        Cost of the kept start (default: the lowest), for :func:`starts_at_best`.
    """
    findings: list[Finding] = []
    if success:
        findings += baseline_findings(baselines, cost_free_run, cost_start)
    findings += list(extra) if success else [f for f in extra if f.severity == "warning"]
    findings += identifiability_findings(estimates, report, success)
    findings += whiteness_findings(whiteness, uncertainty_method)
    n_best = starts_at_best(starts, best_cost) if starts else 1
    return FitDiagnostics(bool(success), tuple(findings), tuple(baselines), n_best, max(len(starts), 1),
                          float(cost_free_run), float(cost_start),
                          {e: dict(d) for e, d in whiteness.items()})


def identifiability_lines(report, estimates: Sequence, success: bool,
                          near_pairs: Sequence[tuple[str, str]] = (), near_threshold: float = 0.99) -> list[str]:
    """The sentences of an identifiability summary that never lies.

    Names every rank-deficient and weak direction, every parameter at a bound, every 95 %
    interval crossing a bound, every nearly confounded pair; says "All free parameters are locally
    identifiable" only when none of these holds, the analysis was done and the solver succeeded.
    """
    lines = []
    if not success:
        lines.append("The solver did not converge: the sensitivities below describe the last iterate, not an "
                     "optimum, and say nothing about identifiability at the solution.")
    assessed = getattr(report, "assessed", True)
    if not assessed:
        reason = getattr(report, "reason", "") or "the sensitivities could not be computed"
        lines.append(f"Identifiability not assessed: {reason}.")
    lines += [c.sentence for c in tuple(report.confounded) + tuple(report.weak)]
    for f in identifiability_findings(estimates, report, success):
        if f.kind in ("at_bound", "interval_crosses_bound"):
            lines.append(f.message)
    for a, b in near_pairs:
        lines.append(f"{a} and {b} are nearly confounded (|correlation| > {near_threshold:g}): the data fix a "
                     f"combination of them far better than either one; read their intervals, not their values, or "
                     f"add an experiment that moves them differently")
    if not lines:
        lines.append("All free parameters are locally identifiable from these data.")
    return lines
