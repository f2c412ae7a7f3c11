"""The discovery loop (discovery.md §1): nominal fit → residual tests → residual force → ranked library → refit → accept.

Selection uses validation experiments only; test experiments are evaluated for the report and never
enter a decision. Every "after" number comes from a refit of the augmented physical model (hard
continuity, no disturbance), never from the disturbance fit.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np
from scipy import stats

from ..effects import Effect, EffectLibrary, default_library
from ..errors import EstimationError, ModelError
from ..estimation import EstimationOptions, Experiment, estimate, free_run, metrics
from ..models.base import Model, System
from ..models.registry import build_model
from ..params import ParameterSet
from .force import ForceResult, explicit_rhs, extract_force, mechanical_dofs
from .score import projector
from .residuals import Detection, ResidualTests, combine, effective_sample_size, noise_sigma_estimate, residual_tests

log = logging.getLogger(__name__)

SPLITS = ("train", "validation", "test")
VERDICTS = ("found", "nothing_missing", "ambiguous")


@dataclass(frozen=True)
class ModelSpec:
    """How to build a model: system (registry name or System), slot terms, added terms, options."""

    system: str | System
    terms: Mapping[str, Any] = field(default_factory=dict)
    add: tuple[Mapping[str, Any], ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)

    def build(self) -> Model:
        return build_model(self.system, terms=dict(self.terms), add=tuple(self.add), options=dict(self.options))

    def with_added(self, entry: Mapping[str, Any]) -> "ModelSpec":
        return replace(self, add=tuple(self.add) + (dict(entry),))

    def without(self, entry: Mapping[str, Any]) -> "ModelSpec":
        """The spec with the first ``add`` entry equal to ``entry`` removed (ModelError if there is none)."""
        adds = [dict(a) for a in self.add]
        target = dict(entry)
        for i, a in enumerate(adds):
            if a == target:
                return replace(self, add=tuple(adds[:i] + adds[i + 1:]))
        raise ModelError(f"model {self.system_name}: no added term {target!r} to remove")

    @property
    def system_name(self) -> str:
        return self.system if isinstance(self.system, str) else self.system.name

    def to_dict(self) -> dict:
        return {"name": self.system_name, "terms": dict(self.terms), "add": [dict(a) for a in self.add],
                "options": dict(self.options)}


@dataclass(frozen=True)
class DiscoveryOptions:
    """Settings of the loop (all decisions are deterministic).

    Parameters
    ----------
    max_additions : int
        Upper bound on accepted effects.
    top_k : int
        Candidates re-embedded and refitted per iteration.
    alpha : float
        Family-wise level of the residual tests and of the likelihood-ratio test (Bonferroni inside).
    min_improvement : float
        Relative drop of the validation free-run error (Σ MSE/σ² over outputs) an effect must give.
    confusable_rho : float
        |ρ| of projected candidate columns above which two candidates are confusable.
    ambiguity_margin : float
        Relative validation-error difference under which two confusable passing candidates are a tie.
    decoy_margin : float
        Relative validation-error margin by which a decoy must beat every passing physical effect.
    ambiguity_max : float
        Between ``ambiguity_margin`` and this relative difference, two confusable passing candidates are a tie
        unless their validation errors differ significantly at level ``ambiguity_alpha`` (Diebold–Mariano test
        with batch-means variance); above it they are never a tie. 0.25 is a practical-difference threshold:
        with one or two validation records the test has little power, and a candidate whose validation error
        is a quarter or more above the best is not a competitor worth reporting as a tie.
    ambiguity_alpha : float
        Level of that test.
    lags : int
        Lags of the residual tests.
    library : tuple of str or None
        Effect names to consider (default: every effect that fits the model's sites).
    min_partial_r2 : float
        Candidates explaining less of the projected residual force are not refitted.
    weak_window : int
        Shooting intervals averaged into one row of the weak-form regression (ŵ and the columns alike);
        longer windows suppress the noise ŵ picks up at the discrepancy λ.
    """

    max_additions: int = 2
    top_k: int = 3
    alpha: float = 0.01
    min_improvement: float = 0.05
    confusable_rho: float = 0.9
    ambiguity_margin: float = 0.05
    decoy_margin: float = 0.2
    ambiguity_max: float = 0.25
    ambiguity_alpha: float = 0.05
    lags: int = 25
    library: tuple[str, ...] | None = None
    min_partial_r2: float = 0.0
    weak_window: int = 5

    def __post_init__(self) -> None:
        for name in ("max_additions", "top_k", "lags", "weak_window"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise EstimationError(f"discovery.{name}: must be a positive integer, got {v!r}")
        for name in ("alpha", "min_improvement", "confusable_rho", "ambiguity_margin", "decoy_margin",
                     "ambiguity_max", "ambiguity_alpha", "min_partial_r2"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0 <= v < 1:
                raise EstimationError(f"discovery.{name}: must be a number in [0, 1), got {v!r}")

    @classmethod
    def from_mapping(cls, spec: Mapping | None, where: str = "discovery") -> "DiscoveryOptions":
        spec = dict(spec or {})
        allowed = set(cls.__dataclass_fields__)
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            raise EstimationError(f"{where}.{unknown[0]}: unknown discovery option (allowed: {', '.join(sorted(allowed))})")
        if "library" in spec and spec["library"] is not None:
            spec["library"] = tuple(spec["library"])
        return cls(**spec)


# --- evaluation -----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class SplitEvaluation:
    """Free-run errors of one fitted model on every split."""

    records: Mapping[str, Mapping[str, dict]]  # split -> experiment -> {metrics, t, y, y_sim, u, outputs}

    def mse(self, split: str) -> dict[str, float]:
        """MSE per output averaged over the split's experiments."""
        per: dict[str, list[float]] = {}
        for rec in self.records.get(split, {}).values():
            for o, m in rec["metrics"].items():
                per.setdefault(o, []).append(m["mse"])
        return {o: float(np.mean(v)) for o, v in per.items()}

    def nrmse(self, split: str) -> dict[str, float]:
        per: dict[str, list[float]] = {}
        for rec in self.records.get(split, {}).values():
            for o, m in rec["metrics"].items():
                per.setdefault(o, []).append(m["nrmse"])
        return {o: float(np.mean(v)) for o, v in per.items()}

    def score(self, split: str, sigma: Mapping[str, float]) -> float:
        """Σ_o MSE_o/σ_o² averaged over experiments (dimensionless; 1 per output at the noise floor)."""
        vals = [sum(m["mse"] / sigma[o] ** 2 for o, m in rec["metrics"].items())
                for rec in self.records.get(split, {}).values()]
        return float(np.mean(vals)) if vals else math.nan

    def per_experiment(self, split: str, sigma: Mapping[str, float]) -> dict[str, float]:
        return {name: sum(m["mse"] / sigma[o] ** 2 for o, m in rec["metrics"].items())
                for name, rec in self.records.get(split, {}).items()}

    def to_dict(self) -> dict:
        return {split: {"mse": self.mse(split), "nrmse": self.nrmse(split),
                        "experiments": {n: {o: {k: float(v) for k, v in m.items()} for o, m in r["metrics"].items()}
                                        for n, r in recs.items()}}
                for split, recs in self.records.items() if recs}


def evaluate_splits(model: Model, params: ParameterSet, splits: Mapping[str, Sequence[Experiment]],
                    fit=None, options: EstimationOptions | None = None) -> SplitEvaluation:
    """Free-run simulation of every experiment: training from the fitted initial states, held-out from their own x0."""
    integ = (options or EstimationOptions()).integrator
    fitted = {e.name: dict(e.x0) for e in fit.experiments} if fit is not None else {}
    out: dict[str, dict] = {}
    for split, exps in splits.items():
        out[split] = {}
        for exp in exps:
            x0 = fitted.get(exp.name, exp.x0) if split == "train" else exp.x0
            x0 = {k: v for k, v in x0.items() if k in model.state_names}
            try:
                sim = free_run(model, exp, params, x0, integ)
                y_sim = np.column_stack([sim[o] for o in exp.outputs])
            except (RuntimeError, ModelError) as exc:  # a diverging free run is an (infinitely) bad fit
                log.info("free run of %s failed: %s", exp.name, exc)
                y_sim = np.full_like(exp.y, np.nan)
            met = metrics(exp.y, y_sim, exp.outputs)
            for o in met:
                if not math.isfinite(met[o]["mse"]):
                    met[o]["mse"] = math.inf
            out[split][exp.name] = {"metrics": met, "t": exp.t, "y": exp.y, "y_sim": y_sim,
                                    "u": {n: exp.u[:, i] for i, n in enumerate(model.input_names)},
                                    "outputs": exp.outputs}
    return SplitEvaluation(out)


def run_residual_tests(ev: SplitEvaluation, split: str, sigma: Mapping[str, float], lags: int,
                       level: float = 0.99) -> dict[str, ResidualTests]:
    out = {}
    for name, rec in ev.records.get(split, {}).items():
        for j, o in enumerate(rec["outputs"]):
            e = rec["y"][:, j] - rec["y_sim"][:, j]
            if not np.all(np.isfinite(e)):
                continue
            out[f"{name}/{o}"] = residual_tests(e, rec["u"], lags=lags, level=level, sigma=sigma.get(o))
    return out


# --- candidates -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Candidate:
    """One library effect scored on the residual force (best grid point)."""

    effect: Effect
    shape: Mapping[str, Any]
    parameters: tuple[str, ...]
    estimate: tuple[float, ...]
    partial_r2: float
    f_stat: float
    p_value: float
    admissible_sign: bool
    column: np.ndarray = field(repr=False, compare=False)
    grid_scores: tuple[tuple[str, float], ...] = ()
    confusable: tuple[tuple[str, float], ...] = ()
    score: float = math.nan  # output-space score (LM) statistic, the ranking key when available
    score_p: float = math.nan  # χ²_k tail of the score statistic (white-residual reference; ranking only)
    ranked_by: str = "force"

    def entry(self) -> dict:
        return self.effect.spec(self.shape)

    def to_dict(self) -> dict:
        return {"name": self.effect.name, "title": self.effect.title, "decoy": self.effect.decoy,
                "site": self.effect.site, "shape": dict(self.shape), "parameters": list(self.parameters),
                "regression_estimate": list(self.estimate), "partial_r2": self.partial_r2, "f_stat": self.f_stat,
                "p_value": self.p_value, "admissible_sign": self.admissible_sign,
                "score": _finite(self.score), "score_p_value": _finite(self.score_p), "ranked_by": self.ranked_by,
                "grid_scores": [{"shape": s, "score": v} for s, v in self.grid_scores],
                "confusable": [{"name": n, "rho": r} for n, r in self.confusable]}


def _finite(v: float) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def _columns(model: Model, params: np.ndarray, names: Sequence[str], force: ForceResult,
             base_states: Sequence[str]) -> np.ndarray:
    """Interval-averaged ∂(rate equations)/∂θ along x̂ for parameters ``names``; rows = (experiment, interval, dof)."""
    xdot, _ = explicit_rhs(model)
    idx = [model.parameters.index(n) for n in names]
    pth = ca.vertcat(*[model.p[i] for i in idx])
    state_pos = {s: i for i, s in enumerate(model.state_names)}
    rates = [state_pos[base_states[d]] for _, _, d in force.dofs]
    jac = ca.jacobian(ca.vertcat(*[xdot[r] for r in rates]), pth)
    fj = ca.Function("cols", [model.x, model.u, model.p], [ca.vec(jac)])
    fx = ca.Function("fx", [model.x, model.u, model.p], [xdot])
    extra = [i for i, s in enumerate(model.state_names) if s not in base_states]
    base_idx = [state_pos[s] for s in base_states]
    rows = []
    for fit in force.fits:
        n = fit.x.shape[0]
        X = np.zeros((n, model.nx))
        X[:, base_idx] = fit.x
        if extra:
            # Hidden states of the candidate (a lag filter, say) integrated along the smoothed trajectory.
            dt = float(np.mean(np.diff(fit.t)))
            e = np.array([model.states[i].initial for i in extra])
            sub = 4
            for k in range(n):
                X[k, extra] = e
                for _ in range(sub):
                    xk = X[k].copy()
                    xk[extra] = e
                    e = e + dt / sub * np.asarray(fx(xk, fit.u[k], params)).ravel()[extra]
        J = np.asarray(fj.map(n)(X.T, fit.u.T, ca.repmat(ca.DM(params), 1, n))).T  # (n, ndof*k) column-major
        J = J.reshape(n, len(idx), len(rates)).transpose(0, 2, 1)  # (n, ndof, k)
        M = fit.interval
        n_int = fit.w.shape[0]
        avg = J[: n_int * M].reshape(n_int, M, len(rates), len(idx)).mean(axis=1)  # weak form
        rows.append((avg / force.w_scale[None, :, None]).reshape(n_int * len(rates), len(idx)))
    return np.vstack(rows)


def _target(force: ForceResult) -> np.ndarray:
    return np.concatenate([(f.w / force.w_scale[None, :]).ravel() for f in force.fits])


def _blocks(force: ForceResult, A: np.ndarray, window: int) -> np.ndarray:
    """Average rows (experiment, interval, dof) over ``window`` consecutive intervals of each experiment."""
    nd = len(force.dofs)
    out, off = [], 0
    A = A.reshape(A.shape[0], -1)
    for f in force.fits:
        n_int = f.w.shape[0]
        blk = A[off:off + n_int * nd].reshape(n_int, nd, -1)
        off += n_int * nd
        nb = n_int // window
        if nb < 1:
            out.append(blk.mean(axis=0, keepdims=True).reshape(nd, -1))
            continue
        out.append(blk[: nb * window].reshape(nb, window, nd, -1).mean(axis=1).reshape(nb * nd, -1))
    return np.vstack(out)


def rank_candidates(spec: ModelSpec, model: Model, params: ParameterSet, force: ForceResult,
                    library: EffectLibrary, options: DiscoveryOptions,
                    score_data: Mapping[str, Any] | None = None) -> list[Candidate]:
    """Score every applicable effect (every grid point) and rank them.

    Two scores per grid point: the partial R² of the residual force ŵ after projecting out the nominal
    sensitivity columns (force space, weak form), and — when ``score_data`` is given — the output-space
    score (LM) statistic of :mod:`trms_id.analysis.score` (AD sensitivities ∂y/∂ξ at ξ = 0, nominal
    parameter and initial-state columns projected out). The output-space score is the ranking key when
    available: it measures what the effect does to the *measured* output along the whole free run, which
    the interval-averaged force regression only approximates (an effect whose force is small but
    persistent, e.g. a cubic cable, moves the output a lot).

    ``score_data``: ``{"experiments", "x0s" (fitted, name -> value), "x0_free" (names), "sigma", "integrator"}``.
    """
    from .score import output_sensitivities, score_test

    pvals = params.values
    free = [p.name for p in params if p.vary]
    win = options.weak_window
    A0 = _columns(model, pvals, free, force, model.state_names) if free else np.zeros((_target(force).size, 0))
    A0 = _blocks(force, A0, win)
    proj = projector(A0)
    wv = _blocks(force, _target(force), win).ravel()
    r = proj(wv)
    rss0 = float(r @ r)
    n = r.size
    p0 = A0.shape[1]
    existing = set(model.parameters.names)
    out: list[Candidate] = []
    out_proj = None
    for eff in library:
        best = None
        grid_scores = []
        for shape in eff.shapes():
            try:
                aug = spec.with_added(eff.spec(shape)).build()
            except ModelError as exc:
                log.debug("effect %s does not apply to %s: %s", eff.name, model.name, exc)
                break
            new = [p.name for p in aug.parameters if p.name not in existing and p.vary]
            if not new:
                break
            pa = aug.parameters.with_values({**params.value_dict(), **{k: 0.0 for k in new}})
            lo = np.array([aug.parameters[k].lower for k in new])
            hi = np.array([aug.parameters[k].upper for k in new])
            C = _blocks(force, _columns(aug, pa.values, new, force, model.state_names), win)
            Cp = np.column_stack([proj(C[:, j]) for j in range(C.shape[1])])
            if np.linalg.norm(Cp) <= 1e-6 * max(np.linalg.norm(C), 1e-300):
                grid_scores.append((str(shape), 0.0))
                continue  # already in the model (exactly collinear with a nominal column)
            beta = np.linalg.lstsq(Cp, r, rcond=None)[0]
            admissible = bool(np.all((beta >= lo) & (beta <= hi)))
            if not admissible:
                beta = np.clip(beta, lo, hi)  # the physical sign is a bound: score the admissible part only
            fitted = Cp @ beta
            rss1 = float(np.sum((r - fitted) ** 2))
            r2 = max(0.0, 1.0 - rss1 / rss0) if rss0 > 0 else 0.0
            k = len(new)
            dof = max(n - p0 - k, 1)
            fst = ((rss0 - rss1) / k) / (rss1 / dof) if rss1 > 0 else math.inf
            pv = float(stats.f.sf(fst, k, dof)) if math.isfinite(fst) else 0.0
            cand = Candidate(eff, dict(shape), tuple(new), tuple(float(b) for b in beta), r2, float(fst), pv,
                             admissible, fitted if np.any(fitted) else Cp[:, 0])
            key = r2
            if score_data is not None:
                try:
                    sens = output_sensitivities(aug, pa.values, free, new, score_data["experiments"],
                                                score_data["x0s"], score_data["x0_free"], score_data["sigma"],
                                                score_data.get("integrator"))
                    if out_proj is None:
                        out_proj = projector(sens.J0)  # J₀ is the same for every candidate
                    st = score_test(sens, lo, hi, out_proj)
                    cand = replace(cand, estimate=st.beta, admissible_sign=st.admissible, column=st.column,
                                   score=st.lm, score_p=float(stats.chi2.sf(st.lm, k)), ranked_by="output score")
                    key = st.lm
                except (ModelError, RuntimeError, ValueError, IndexError) as exc:
                    log.info("score test of %s %s failed (%s); force ranking kept", eff.name, shape, exc)
            grid_scores.append((str(shape), float(key)))
            if best is None or key > best[0]:
                best = (key, cand)
        if best is not None:
            out.append(replace(best[1], grid_scores=tuple(grid_scores)))
    # Candidates whose score test failed rank after every scored one (the two scores are not comparable).
    out.sort(key=lambda c: (c.ranked_by != "output score", -(c.score if c.ranked_by == "output score"
                                                              else c.partial_r2)))
    # Confusability: correlation of the projected (fitted) signatures — output space when available.
    final = []
    for c in out:
        conf = []
        for d in out:
            if d is c or d.column.shape != c.column.shape:
                continue
            a, b = c.column, d.column
            den = np.linalg.norm(a) * np.linalg.norm(b)
            rho = float(a @ b / den) if den > 0 else 0.0
            if abs(rho) > options.confusable_rho:
                conf.append((d.effect.name, rho))
        final.append(replace(c, confusable=tuple(conf)))
    return final


# --- refit and acceptance ---------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Refit:
    """A candidate re-embedded and refitted without disturbance, with its acceptance tests."""

    candidate: Candidate
    spec: ModelSpec
    model: Model = field(repr=False)
    result: Any = field(repr=False)
    evaluation: SplitEvaluation = field(repr=False)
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

    @property
    def val_drop(self) -> float:
        return 1.0 - self.val_after / self.val_before if self.val_before > 0 else 0.0

    def effect_estimates(self) -> list[dict]:
        out = []
        for e in self.result.estimates:
            if e.name in self.candidate.parameters:
                out.append(e.to_dict())
        return out

    def to_dict(self) -> dict:
        return {"name": self.candidate.effect.name, "success": bool(self.result.success),
                "val_score_before": self.val_before, "val_score_after": self.val_after,
                "val_drop": self.val_drop, "val_improved": self.val_improved, "val_count": self.val_count,
                "lr_stat": self.lr_stat, "lr_p": self.lr_p, "lr_p_adjusted": self.lr_p_adjusted,
                "params_ok": self.params_ok, "residuals_improved": self.residuals_improved,
                "ljung_box_q_before": self.q_before, "ljung_box_q_after": self.q_after,
                "accepted": self.accepted, "reasons": list(self.reasons),
                "effect_parameters": self.effect_estimates(),
                "mse_after": {s: self.evaluation.mse(s) for s in SPLITS}}


def _start_parameters(aug: Model, fitted: ParameterSet, cand: Candidate | None) -> ParameterSet:
    P = aug.parameters
    for p in fitted:
        if p.name in P:
            P = P.updated(p.name, value=p.value, lower=p.lower, upper=p.upper, vary=p.vary, scale=p.scale)
    if cand is not None:
        for name, val in zip(cand.parameters, cand.estimate):
            q = P[name]
            v = float(np.clip(val, q.lower, q.upper))
            scale = abs(v) if v != 0 else q.typical
            P = P.updated(name, value=v, vary=True, scale=scale)
    return P


def _train_rss(ev: SplitEvaluation, sigma: Mapping[str, float]) -> dict[str, tuple[float, float, int]]:
    """Per training experiment: (Σ normalised squared residual, effective sample size, N)."""
    out = {}
    for name, rec in ev.records.get("train", {}).items():
        e = (rec["y"] - rec["y_sim"]) / np.array([sigma[o] for o in rec["outputs"]])[None, :]
        if not np.all(np.isfinite(e)):
            out[name] = (math.inf, 1.0, e.shape[0])
            continue
        neff = float(np.mean([effective_sample_size(e[:, j]) for j in range(e.shape[1])]))
        out[name] = (float(np.sum(e ** 2)), neff, e.shape[0])
    return out


def _total_q(tests: Mapping[str, ResidualTests]) -> float:
    return float(sum(t.ljung_box_q for t in tests.values()))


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


def select(refits: Sequence[Refit], options: DiscoveryOptions,
           sigma: Mapping[str, float] | None = None) -> tuple[Refit | None, tuple[str, ...], str]:
    """Choose among the refitted candidates that passed every acceptance rule (discovery.md §1.7).

    Returns (chosen, ambiguous names, separating experiment). Rules, on validation data only:

    * the passing candidate with the lowest validation error leads;
    * a decoy never wins against a passing physical effect unless its validation error is lower by more
      than ``decoy_margin`` (relative); if it is, yet a physical effect also passes, the verdict is
      ambiguous between them — a decoy is only chosen outright when no physical effect passes;
    * a passing candidate that is confusable with the leader (|ρ| > ``confusable_rho`` of the projected
      output signatures, or a declared partner) and whose validation error is within ``ambiguity_margin``
      of it (or within ``ambiguity_max`` without a significant held-out difference, see
      :func:`heldout_difference_p`) is a tie: nothing is chosen, and the experiment that separates them is named.
    """
    passing = sorted([r for r in refits if r.accepted], key=lambda r: r.val_after)
    if not passing:
        return None, (), ""
    real = [r for r in passing if not r.candidate.effect.decoy]
    best = passing[0]
    if best.candidate.effect.decoy and real:
        rb = real[0]
        if rb.val_after <= best.val_after * (1.0 + options.decoy_margin):
            best = rb  # a physically admissible effect explains the residual about as well: prefer physics
        else:
            names = (best.candidate.effect.name, rb.candidate.effect.name)
            return None, names, (f"{names[0]} vs {names[1]}: "
                                 f"{best.candidate.effect.separating_experiment(names[1])}")

    def tie(r: Refit) -> bool:
        a, b = best.candidate, r.candidate
        related = (b.effect.name in {n for n, _ in a.confusable} or a.effect.name in {n for n, _ in b.confusable}
                   or b.effect.name in a.effect.partners or a.effect.name in b.effect.partners)
        rel = abs(r.val_after - best.val_after) / max(best.val_after, 1e-300)
        if not related or b.effect.decoy:
            return False
        if rel < options.ambiguity_margin:
            return True
        # Within the wider margin, a tie unless the held-out errors differ significantly (Diebold–Mariano
        # test on the squared-error difference, batch means for its autocorrelation).
        return rel < options.ambiguity_max and heldout_difference_p(best, r, sigma) > options.ambiguity_alpha

    ties = [r for r in passing if r is not best and tie(r)]
    if not ties:
        return best, (), ""
    amb = (best.candidate.effect.name,) + tuple(r.candidate.effect.name for r in ties)
    sep = "; ".join(f"{best.candidate.effect.name} vs {r.candidate.effect.name}: "
                    f"{best.candidate.effect.separating_experiment(r.candidate.effect.name)}" for r in ties)
    return None, amb, sep


# --- re-testing earlier additions (discovery.md §1.8) -----------------------------------------------

@dataclass(frozen=True)
class Addition:
    """An effect term in the current model that the loop added (``iteration`` ≥ 0) or was seeded with (−1)."""

    name: str
    entry: Mapping[str, Any]
    parameters: tuple[str, ...]
    iteration: int


@dataclass(frozen=True)
class Retest:
    """Likelihood-ratio and validation re-test of an earlier addition after a later acceptance.

    ``lr_stat`` = Σ_train N_eff·log(RSS_without/RSS_with) (N_eff of the model with the effect, as in the
    acceptance test), χ²_k reference, Bonferroni over the additions re-tested in that round; ``val_drop`` =
    1 − val_with/val_without, the relative validation error the addition still saves. The addition is kept
    only if both the LR test and the validation rule of acceptance (``min_improvement`` on most validation
    experiments) still pass.
    """

    name: str
    iteration: int
    lr_stat: float
    lr_p: float
    lr_p_adjusted: float
    val_with: float
    val_without: float
    val_improved: int
    val_count: int
    kept: bool
    reasons: tuple[str, ...]

    @property
    def val_drop(self) -> float:
        return 1.0 - self.val_with / self.val_without if self.val_without > 0 else 0.0

    def to_dict(self) -> dict:
        return {"name": self.name, "iteration": self.iteration, "lr_stat": self.lr_stat, "lr_p": self.lr_p,
                "lr_p_adjusted": self.lr_p_adjusted, "val_score_with": self.val_with,
                "val_score_without": self.val_without, "val_drop": self.val_drop, "val_improved": self.val_improved,
                "val_count": self.val_count, "kept": self.kept, "reasons": list(self.reasons)}


def _lr(rss_small: Mapping[str, tuple], rss_big: Mapping[str, tuple]) -> float:
    """Gaussian LR statistic of the bigger model on the training MSEs, sample size corrected for colour."""
    lr = 0.0
    for name, (r0, _, _) in rss_small.items():
        r1, neff, _ = rss_big[name]
        if math.isfinite(r0) and math.isfinite(r1) and r1 > 0:
            lr += neff * math.log(r0 / r1)
        elif not math.isfinite(r0) and math.isfinite(r1):
            return math.inf
    return lr


def retest_additions(additions: Sequence[Addition], spec: ModelSpec, result: Any, ev: SplitEvaluation,
                     splits: Mapping[str, Sequence[Experiment]], est: EstimationOptions, sigma: Mapping[str, float],
                     options: DiscoveryOptions, iteration: int):
    """Re-test every addition in ``additions`` against the current model (refit without it).

    Returns ``(retests, fits)``, both in the order of ``additions``; ``fits[i] = (spec, model, result,
    evaluation)`` of the model without addition i.
    """
    rss_with = _train_rss(ev, sigma)
    val_with = ev.score("validation", sigma)
    per_with = ev.per_experiment("validation", sigma)
    m = max(len(additions), 1)
    out, fits = [], []
    for a in additions:
        spec0 = spec.without(a.entry)
        model0 = spec0.build()
        res0 = estimate(model0, splits["train"], _start_parameters(model0, result.parameters, None), est)
        ev0 = evaluate_splits(model0, res0.parameters, splits, res0, est)
        lr = _lr(_train_rss(ev0, sigma), rss_with)
        k = max(len(a.parameters), 1)
        lr_p = float(stats.chi2.sf(lr, k)) if math.isfinite(lr) else 0.0
        lr_adj = min(1.0, lr_p * m)
        val_without = ev0.score("validation", sigma)
        per_without = ev0.per_experiment("validation", sigma)
        improved = sum(per_with[n] < per_without[n] for n in per_with)
        drop = 1.0 - val_with / val_without if val_without > 0 else 0.0
        reasons = []
        if not res0.success:
            reasons.append(f"refit without {a.name} did not converge ({res0.status}); kept")
        else:
            if not lr_adj < options.alpha:
                reasons.append(f"likelihood-ratio test no longer significant (p = {lr_adj:.3g} after Bonferroni)")
            if not (drop >= options.min_improvement and improved * 2 > len(per_with)):
                reasons.append(f"validation error with it only {100 * drop:.1f} % lower on {improved}/{len(per_with)} "
                               f"experiments (needs ≥ {100 * options.min_improvement:.0f} % on most)")
        kept = not res0.success or not reasons
        out.append(Retest(a.name, iteration, lr, lr_p, lr_adj, val_with, val_without, improved, len(per_with), kept,
                          tuple(reasons)))
        fits.append((spec0, model0, res0, ev0))
    return out, fits


# --- the loop ---------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Iteration:
    index: int
    detection: Detection
    tests: Mapping[str, ResidualTests] = field(repr=False)
    force: ForceResult | None = field(repr=False)
    candidates: tuple[Candidate, ...]
    refits: tuple[Refit, ...]
    accepted: Refit | None
    ambiguous: tuple[str, ...]
    separating: str
    wall_time: float
    retests: tuple[Retest, ...] = ()

    def to_dict(self) -> dict:
        return {"index": self.index, "detection": self.detection.to_dict(),
                "retests": [r.to_dict() for r in self.retests],
                "residual_tests": {k: v.to_dict() for k, v in self.tests.items()},
                "force": None if self.force is None else self.force.to_dict(),
                "candidates": [c.to_dict() for c in self.candidates],
                "refits": [r.to_dict() for r in self.refits],
                "accepted": None if self.accepted is None else self.accepted.candidate.effect.name,
                "ambiguous": list(self.ambiguous), "separating_experiment": self.separating,
                "wall_time": self.wall_time}


@dataclass(frozen=True, eq=False)
class DiscoveryResult:
    """Everything the loop found and how (see :func:`trms_id.reporting.discovery_report.write_discovery`)."""

    verdict: str
    nominal_spec: ModelSpec
    final_spec: ModelSpec
    nominal_model: Model = field(repr=False)
    final_model: Model = field(repr=False)
    nominal_result: Any = field(repr=False)
    final_result: Any = field(repr=False)
    before: SplitEvaluation = field(repr=False)
    after: SplitEvaluation = field(repr=False)
    iterations: tuple[Iteration, ...]
    accepted: tuple[Refit, ...]
    ambiguous: tuple[str, ...]
    separating: str
    sigma: Mapping[str, float]
    sigma_source: str
    final_tests: Mapping[str, ResidualTests] = field(repr=False)
    unexplained: bool
    options: DiscoveryOptions
    wall_time: float
    dropped: tuple[Retest, ...] = ()
    initial: tuple[str, ...] = ()

    @property
    def found(self) -> tuple[str, ...]:
        return tuple(r.candidate.effect.name for r in self.accepted)

    @property
    def top_candidate(self) -> str | None:
        if not self.iterations or not self.iterations[0].candidates:
            return None
        return self.iterations[0].candidates[0].effect.name


def _sigma(experiments: Sequence[Experiment], options: EstimationOptions) -> tuple[dict[str, float], str]:
    outputs = sorted({o for e in experiments for o in e.outputs})
    if all(o in options.noise_sigma for o in outputs):
        return {o: float(options.noise_sigma[o]) for o in outputs}, "config (estimation.noise_sigma)"
    out = {}
    for o in outputs:
        if o in options.noise_sigma:
            out[o] = float(options.noise_sigma[o])
            continue
        vals = [noise_sigma_estimate(e.y[:, e.outputs.index(o)]) for e in experiments if o in e.outputs]
        v = float(np.median(vals))
        out[o] = v if v > 0 and math.isfinite(v) else 1.0
    return out, "estimated from third differences of the measured outputs"


def _detect(tests: Mapping[str, ResidualTests], alpha: float) -> Detection:
    return combine(tests, alpha)


def discover(spec: ModelSpec, parameters: ParameterSet | None, splits: Mapping[str, Sequence[Experiment]],
             estimation: EstimationOptions | None = None, options: DiscoveryOptions | None = None,
             library: EffectLibrary | None = None,
             initial_additions: Sequence[str | tuple[str, Mapping[str, Any]]] = ()) -> DiscoveryResult:
    """Run the discovery loop.

    Parameters
    ----------
    spec : ModelSpec
        The nominal model structure.
    parameters : ParameterSet, optional
        Start values, bounds and free flags of the nominal parameters (default: the model's).
    splits : mapping split -> experiments
        ``train`` (fit), ``validation`` (selection; required), ``test`` (reported only).
    estimation : EstimationOptions
        Options of every fit; ``noise_sigma`` (if given for all outputs) is the noise level.
    options : DiscoveryOptions
    library : EffectLibrary, optional
        Default: :func:`trms_id.effects.default_library` (restricted by ``options.library``).
    initial_additions : sequence of effect names or (name, shape options) pairs
        Effects added by an earlier discovery run (looked up in the unrestricted ``library``): they are
        part of the starting model, and like every addition of this run they are re-tested after each new
        acceptance and dropped when no longer significant (discovery.md §1.8).
    """
    t_start = time.perf_counter()
    estimation = estimation or EstimationOptions()
    options = options or DiscoveryOptions()
    library = library or default_library()
    full_library = library
    active: list[Addition] = []
    base_names = set(spec.build().parameters.names) if initial_additions else set()
    for item in initial_additions:
        name, shape = (item, {}) if isinstance(item, str) else (item[0], dict(item[1]))
        try:
            eff = full_library[name]
        except KeyError as exc:
            raise EstimationError(f"initial_additions (--previous): {exc.args[0]}") from None
        spec = spec.with_added(eff.spec(shape))
        new_names = tuple(n for n in spec.build().parameters.names if n not in base_names)
        base_names |= set(new_names)
        active.append(Addition(name, eff.spec(shape), new_names, -1))
    if options.library is not None:
        try:
            library = library.subset(options.library)
        except KeyError as exc:
            raise EstimationError(f"discovery.library: {exc.args[0]}") from None
    for s in ("train", "validation"):
        if not splits.get(s):
            raise EstimationError(f"data.{s}: discovery needs at least one {s} experiment (selection is on "
                                  "validation, never on the training data)")
    splits = {s: tuple(splits.get(s, ())) for s in SPLITS}
    model0 = spec.build()
    params0 = parameters if parameters is not None else model0.parameters
    if active and parameters is not None:
        params0 = _start_parameters(model0, parameters, None)  # the seeded terms start at their defaults
    sigma, sigma_source = _sigma(list(splits["train"]) + list(splits["validation"]), estimation)
    est = replace(estimation, noise_sigma={**sigma, **dict(estimation.noise_sigma)})

    result0 = estimate(model0, splits["train"], params0, est)
    ev0 = evaluate_splits(model0, result0.parameters, splits, result0, est)
    cur_spec, cur_model, cur_result, cur_ev = spec, model0, result0, ev0
    iterations: list[Iteration] = []
    accepted: list[Refit] = []
    ambiguous: tuple[str, ...] = ()
    separating = ""
    unexplained = False
    n_refits = 0
    dropped: list[Retest] = []
    accepted_at: list[int] = []
    initial_names = tuple(a.name for a in active)
    for it in range(options.max_additions + 1):
        t_it = time.perf_counter()
        tests = run_residual_tests(cur_ev, "train", sigma, options.lags)
        det = _detect(tests, options.alpha)
        if not det.detected or it == options.max_additions:
            iterations.append(Iteration(it, det, tests, None, (), (), None, (), "", time.perf_counter() - t_it))
            break
        cur_params = cur_result.parameters
        x0s = [np.array([f.x0.get(s, 0.0) for s in cur_model.state_names]) for f in cur_result.experiments]
        force = extract_force(cur_model, cur_params.values, splits["train"], x0s, sigma,
                              interval=est.shooting_interval, integrator=est.integrator)
        score_data = {"experiments": splits["train"], "integrator": est.integrator, "sigma": sigma,
                      "x0s": [dict(f.x0) for f in cur_result.experiments],
                      "x0_free": [e.free_states(cur_model) for e in splits["train"]]}
        cands = rank_candidates(cur_spec, cur_model, cur_params, force, library, options, score_data)
        eligible = [c for c in cands if c.partial_r2 >= options.min_partial_r2 and c.admissible_sign]
        top = eligible[: options.top_k]
        if any(c.effect.decoy for c in top):
            # A decoy must be compared with a physical effect: refit the best-ranked physical one too.
            real = [c for c in eligible if not c.effect.decoy]
            if real and real[0] not in top:
                top.append(real[0])
        refits = []
        q_before = _total_q(tests)
        val_before = cur_ev.score("validation", sigma)
        per_before = cur_ev.per_experiment("validation", sigma)
        rss_before = _train_rss(cur_ev, sigma)
        n_refits += len(top)
        for c in top:
            aug_spec = cur_spec.with_added(c.entry())
            aug = aug_spec.build()
            P = _start_parameters(aug, cur_params, c)
            res = estimate(aug, splits["train"], P, est)
            ev = evaluate_splits(aug, res.parameters, splits, res, est)
            val_after = ev.score("validation", sigma)
            per_after = ev.per_experiment("validation", sigma)
            improved = sum(per_after[k] < per_before[k] for k in per_before)
            lr = _lr(rss_before, _train_rss(ev, sigma))
            k = len(c.parameters)
            lr_p = float(stats.chi2.sf(lr, k)) if math.isfinite(lr) else 0.0
            lr_adj = min(1.0, lr_p * max(n_refits, 1))
            ests = {e.name: e for e in res.estimates}
            # "Not at a bound, finite CI": the whole 95 % interval must lie strictly inside the bounds. (The
            # estimator's own at_bound flag is relative to the bound *width*, which for a one-sided bound
            # [0, 10] flags every small physical value.)
            params_ok = all(n in ests and ests[n].interval95 is not None
                            and all(math.isfinite(v) for v in ests[n].interval95)
                            and ests[n].interval95[0] > ests[n].lower and ests[n].interval95[1] < ests[n].upper
                            for n in c.parameters)
            tests_after = run_residual_tests(ev, "train", sigma, options.lags)
            q_after = _total_q(tests_after)
            reasons = []
            if not res.success:
                reasons.append(f"refit did not converge ({res.status})")
            drop = 1.0 - val_after / val_before if val_before > 0 else 0.0
            if not (drop >= options.min_improvement and improved * 2 > len(per_before)):
                reasons.append(f"validation error dropped by {100 * drop:.1f} % on {improved}/{len(per_before)} "
                               f"experiments (needs ≥ {100 * options.min_improvement:.0f} % on most)")
            if not lr_adj < options.alpha:
                reasons.append(f"likelihood-ratio test not significant (p = {lr_adj:.3g} after Bonferroni)")
            if not params_ok:
                reasons.append("effect parameter at a bound or without a finite confidence interval")
            if not q_after < q_before:
                reasons.append("residual whiteness did not improve (Ljung–Box Q)")
            refits.append(Refit(c, aug_spec, aug, res, ev, val_before, val_after, improved, len(per_before), lr,
                                lr_p, lr_adj, params_ok, q_after < q_before, q_before, q_after, not reasons,
                                tuple(reasons)))
        chosen, amb, sep = select(refits, options, sigma)
        iterations.append(Iteration(it, det, tests, force, tuple(cands), tuple(refits), chosen, amb, sep,
                                    time.perf_counter() - t_it))
        if chosen is None:
            if amb:
                ambiguous, separating = amb, sep
            else:
                unexplained = True  # residuals not white, yet no library effect passes: say so, name nothing
            break
        accepted.append(chosen)
        accepted_at.append(it)
        active.append(Addition(chosen.candidate.effect.name, chosen.candidate.entry(), chosen.candidate.parameters, it))
        cur_spec, cur_model, cur_result, cur_ev = chosen.spec, chosen.model, chosen.result, chosen.evaluation
        # §1.8: re-test every earlier addition against the new model; drop the least significant failing one
        # and re-test the rest on the model without it, until all pass.
        retests: list[Retest] = []
        while True:
            earlier = [a for a in active if a.iteration != it]
            if not earlier:
                break
            rts, fits = retest_additions(earlier, cur_spec, cur_result, cur_ev, splits, est, sigma, options, it)
            retests += rts
            failing = [i for i, r in enumerate(rts) if not r.kept]
            if not failing:
                break
            worst = max(failing, key=lambda i: (rts[i].lr_p_adjusted, -rts[i].val_drop))
            log.info("dropping %s at iteration %d: %s", rts[worst].name, it, "; ".join(rts[worst].reasons))
            dropped.append(rts[worst])
            cur_spec, cur_model, cur_result, cur_ev = fits[worst]
            active = [a for a in active if a is not earlier[worst]]
        if retests:
            iterations[-1] = replace(iterations[-1], retests=tuple(retests))
    kept = {(a.name, a.iteration) for a in active}
    accepted = [r for r, i in zip(accepted, accepted_at) if (r.candidate.effect.name, i) in kept]
    if accepted:
        verdict = "found"
    elif ambiguous:
        verdict = "ambiguous"
    else:
        verdict = "nothing_missing"
    final_tests = run_residual_tests(cur_ev, "train", sigma, options.lags)
    return DiscoveryResult(verdict, spec, cur_spec, model0, cur_model, result0, cur_result, ev0, cur_ev,
                           tuple(iterations), tuple(accepted), ambiguous, separating, sigma, sigma_source,
                           final_tests, unexplained, options, time.perf_counter() - t_start, tuple(dropped),
                           initial_names)
