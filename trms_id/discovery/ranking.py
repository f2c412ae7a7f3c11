"""Scoring and ranking the candidate effects (discovery.md §1.5 as amended by §5).

Two pieces of evidence per candidate, both computed at the current nominal fit without a refit:

* the **force-space** partial R² of the residual force ŵ (weak form: interval- and window-averaged) on the
  candidate's column after projecting out the nominal parameter-sensitivity columns;
* the **output-space** score (LM) statistic of :mod:`trms_id.analysis.score` (AD sensitivities ∂y/∂ξ at ξ = 0,
  nominal parameter and initial-state columns projected out).

An output-space score computed at a nominal fit that has already absorbed the effect can point elsewhere
(the nominal moved its own parameters to mimic the effect), while the force-space fit, which sees the
acceleration the model lacks sample by sample, still points at it; the reverse happens for small persistent
forces that move the output a lot. Neither is reliable alone, so the candidates are ordered by their better
rank of the two (ties: the sum of both ranks, then the score rank), and the refit set is the union of both
top-k lists (:func:`refit_order`). Nominal parameters driven to their bounds are a sign that the nominal is
absorbing a missing effect: they are reported, and they widen the refit set.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np
from scipy import stats

from ..analysis.accumulate import accumulate
from ..analysis.force import ForceResult, explicit_rhs
from ..analysis.score import (Sensitivities, bounded_estimate, candidate_columns, output_sensitivities,
                              projector, score_test)
from ..effects import Effect, EffectLibrary
from ..errors import ModelError, TrmsIdError
from ..models.base import Model
from ..params import ParameterSet
from .options import DiscoveryOptions
from .refit import start_parameters
from .spec import ModelSpec

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Candidate:
    """One library effect scored at the nominal fit (its best grid point).

    ``score`` is the output-space LM statistic (NaN when the score test could not be computed) and
    ``partial_r2`` the force-space partial R² of the same grid point (NaN without a residual force);
    ``rank_score``/``rank_force`` are the candidate's places in each ranking (None: not ranked by it).
    """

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
    score: float = math.nan
    score_p: float = math.nan  # χ²_k tail of the score statistic (white-residual reference; ranking only)
    ranked_by: str = "force"
    rank_score: int | None = None
    rank_force: int | None = None
    columns_scored: int = 1
    refined: tuple[str, ...] = ()  # shape parameters the refit frees (Effect.refine), set by the refit

    @property
    def fitted(self) -> tuple[str, ...]:
        """Every parameter the effect adds in its refit: the scored ones and the refined shape parameters."""
        return tuple(self.parameters) + tuple(self.refined)

    def entry(self, refine: bool = False) -> dict:
        return self.effect.spec(self.shape, refine=refine)

    def to_dict(self) -> dict:
        return {"name": self.effect.name, "title": self.effect.title, "decoy": self.effect.decoy,
                "site": self.effect.site, "shape": dict(self.shape), "parameters": list(self.parameters),
                "refined": list(self.refined),
                "regression_estimate": list(self.estimate), "partial_r2": _finite(self.partial_r2),
                "f_stat": _finite(self.f_stat), "p_value": _finite(self.p_value),
                "admissible_sign": self.admissible_sign, "score": _finite(self.score),
                "score_p_value": _finite(self.score_p), "ranked_by": self.ranked_by,
                "rank_score": self.rank_score, "rank_force": self.rank_force,
                "grid_scores": [{"shape": s, "score": v} for s, v in self.grid_scores],
                "confusable": [{"name": n, "rho": r} for n, r in self.confusable]}


def _finite(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


# --- weak-form force regression ---------------------------------------------------------------------

def force_columns(model: Model, params: np.ndarray, names: Sequence[str], force: ForceResult,
                  base_states: Sequence[str]) -> np.ndarray:
    """Interval-averaged ∂(disturbed equations)/∂θ along x̂ for parameters ``names``; rows (experiment, interval, dof).

    States of ``model`` that are not in ``base_states`` (hidden states a candidate adds, e.g. a lag filter)
    are integrated along the smoothed trajectory (explicit Euler substeps, vectorised over the record).
    """
    xdot, _ = explicit_rhs(model)
    idx = [model.parameters.index(n) for n in names]
    pth = ca.vertcat(*[model.p[i] for i in idx])
    state_pos = {s: i for i, s in enumerate(model.state_names)}
    rates = [state_pos[base_states[d]] for _, _, d in force.dofs]
    jac = ca.jacobian(ca.vertcat(*[xdot[r] for r in rates]), pth)
    fj = ca.Function("cols", [model.x, model.u, model.p], [ca.vec(jac)])
    extra = [i for i, s in enumerate(model.state_names) if s not in base_states]
    base_idx = [state_pos[s] for s in base_states]
    hidden = _hidden_integrator(model, xdot, base_idx, extra) if extra else None
    rows = []
    for fit in force.fits:
        n = fit.x.shape[0]
        X = np.zeros((n, model.nx))
        X[:, base_idx] = fit.x
        if hidden is not None:
            dt = float(np.mean(np.diff(fit.t))) if n > 1 else 0.0
            e0 = np.array([model.states[i].initial for i in extra])
            (E,) = accumulate(hidden, n - 1, [e0], [fit.x[:-1].T, fit.u[:-1].T, np.asarray(params, dtype=float),
                                                   np.array([[dt]])])
            X[0, extra] = e0
            if n > 1:
                X[1:, extra] = E.T
        J = np.asarray(fj.map(n)(X.T, fit.u.T, ca.DM(params))).T  # (n, ndof*k) column-major
        J = J.reshape(n, len(idx), len(rates)).transpose(0, 2, 1)  # (n, ndof, k)
        M = fit.interval
        n_int = fit.w.shape[0]
        avg = J[: n_int * M].reshape(n_int, M, len(rates), len(idx)).mean(axis=1)  # weak form
        rows.append((avg / force.w_scale[None, :, None]).reshape(n_int * len(rates), len(idx)))
    return np.vstack(rows)


def _hidden_integrator(model: Model, xdot, base_idx: Sequence[int], extra: Sequence[int], sub: int = 4):
    """e_{k+1} = e_k + Σ (dt/sub)·ẋ_extra over ``sub`` Euler substeps with the base states held at x̂_k."""
    fx = ca.Function("fx", [model.x, model.u, model.p], [xdot])
    e = ca.SX.sym("e", len(extra))
    xb = ca.SX.sym("xb", len(base_idx))
    u = ca.SX.sym("u", model.nu)
    p = ca.SX.sym("p", model.np)
    dt = ca.SX.sym("dt")
    sel_b = np.zeros((model.nx, len(base_idx)))
    sel_e = np.zeros((model.nx, len(extra)))
    for j, i in enumerate(base_idx):
        sel_b[i, j] = 1.0
    for j, i in enumerate(extra):
        sel_e[i, j] = 1.0
    ek = e
    for _ in range(sub):
        x = ca.mtimes(ca.DM(sel_b), xb) + ca.mtimes(ca.DM(sel_e), ek)
        ek = ek + dt / sub * ca.mtimes(ca.DM(sel_e.T), fx(x, u, p))
    return ca.Function("hidden_step", [e, xb, u, p, dt], [ek])


def force_target(force: ForceResult) -> np.ndarray:
    """ŵ stacked (experiment, interval, dof), each DOF divided by its scale."""
    return np.concatenate([(f.w / force.w_scale[None, :]).ravel() for f in force.fits])


def weak_blocks(force: ForceResult, A: np.ndarray, window: int) -> np.ndarray:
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


# --- scoring ------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Ranking:
    """Every applicable candidate in combined-rank order, and what could not be scored."""

    candidates: tuple[Candidate, ...]
    columns_scored: int
    skipped: tuple[tuple[str, str], ...] = ()  # (effect, reason) of effects whose scoring failed

    def to_dict(self) -> dict:
        return {"columns_scored": self.columns_scored, "skipped": [{"effect": e, "reason": r} for e, r in self.skipped]}


class _NoForceEvidence(Exception):
    """The effect's force-space column is identically zero: it does not act in an extracted force equation."""


def rank_candidates(spec: ModelSpec, model: Model, params: ParameterSet, force: ForceResult | None,
                    library: EffectLibrary, options: DiscoveryOptions,
                    score_data: Mapping[str, Any] | None = None) -> Ranking:
    """Score every applicable effect (every grid point) by both pieces of evidence and rank them.

    ``force`` may be None (the residual-force step failed): the candidates are then ranked by the
    output-space score alone. ``score_data``: ``{"experiments", "x0s" (fitted, name -> value), "x0_free"
    (names), "sigma", "integrator"}``; without it, only the force-space evidence is used.
    """
    pvals = params.values
    free = [p.name for p in params if p.vary]
    win = options.weak_window
    proj = r = None
    rss0 = n = p0 = 0
    if force is not None:
        A0 = force_columns(model, pvals, free, force, model.state_names) if free else \
            np.zeros((force_target(force).size, 0))
        A0 = weak_blocks(force, A0, win)
        proj = projector(A0)
        r = proj(weak_blocks(force, force_target(force), win).ravel())
        rss0 = float(r @ r)
        n, p0 = r.size, A0.shape[1]
    existing = set(model.parameters.names)
    out: list[Candidate] = []
    skipped: list[tuple[str, str]] = []
    out_proj = None
    nominal = None
    columns = 0
    for eff in library:
        best = None
        grid_scores = []
        best_r2 = math.nan
        for shape in eff.shapes():
            try:
                aug = spec.with_added(eff.spec(shape)).build()
            except ModelError as exc:
                log.debug("effect %s does not apply to %s: %s", eff.name, model.name, exc)
                break
            new = [p.name for p in aug.parameters if p.name not in existing and p.vary]
            if not new:
                break
            # the nominal's values *and* bounds (a config may widen them), the candidate at its neutral value 0
            pa = start_parameters(aug.parameters, params, new, [0.0] * len(new))
            lo = np.array([aug.parameters[k].lower for k in new])
            hi = np.array([aug.parameters[k].upper for k in new])
            hi_phys = _physical_upper(eff, hi)
            k = len(new)
            cand = Candidate(eff, dict(shape), tuple(new), tuple(0.0 for _ in new), math.nan, math.nan, math.nan,
                             True, np.zeros(0))
            key = math.nan
            if force is not None:
                try:
                    C = weak_blocks(force, force_columns(aug, pa.values, new, force, model.state_names), win)
                    Cp = np.column_stack([proj(C[:, j]) for j in range(C.shape[1])])
                    if not np.all(np.isfinite(Cp)):
                        raise FloatingPointError("non-finite force-space column")
                    if not np.any(C):
                        # The effect acts in no equation whose force was extracted (an input feeding an
                        # unmeasured storage, an output offset): the force space has no evidence either way,
                        # and the output-space score alone ranks it.
                        raise _NoForceEvidence
                    if np.linalg.norm(Cp) <= 1e-6 * np.linalg.norm(C):
                        grid_scores.append((str(shape), 0.0))
                        continue  # already in the model (exactly collinear with a nominal column)
                    beta, admissible = bounded_estimate(np.linalg.lstsq(Cp, r, rcond=None)[0], lo, hi, hi_phys)
                    fitted = Cp @ beta
                    rss1 = float(np.sum((r - fitted) ** 2))
                    r2 = max(0.0, 1.0 - rss1 / rss0) if rss0 > 0 else 0.0
                    dof = max(n - p0 - k, 1)
                    fst = ((rss0 - rss1) / k) / (rss1 / dof) if rss1 > 0 else math.inf
                    pv = float(stats.f.sf(fst, k, dof)) if math.isfinite(fst) else 0.0
                    cand = Candidate(eff, dict(shape), tuple(new), tuple(float(b) for b in beta), r2, float(fst),
                                     pv, admissible, fitted if np.any(fitted) else Cp[:, 0])
                    key = r2
                    best_r2 = r2 if not math.isfinite(best_r2) else max(best_r2, r2)
                except _NoForceEvidence:
                    pass
                except (ArithmeticError, ValueError, np.linalg.LinAlgError, RuntimeError) as exc:
                    log.info("force-space score of %s %s failed: %s", eff.name, shape, exc)
            if score_data is not None:
                try:
                    if nominal is None:  # J₀ and the residual: the nominal model's, the same for every candidate
                        nominal = output_sensitivities(model, pvals, free, (), score_data["experiments"],
                                                       score_data["x0s"], score_data["x0_free"], score_data["sigma"],
                                                       score_data.get("integrator"))
                        out_proj = projector(nominal.J0)
                    Jc = candidate_columns(aug, pa.values, new, score_data["experiments"], score_data["x0s"],
                                           score_data["sigma"], score_data.get("integrator"))
                    st = score_test(Sensitivities(nominal.r, nominal.J0, Jc, tuple(new)), lo, hi, out_proj,
                                    physical_upper=hi_phys)
                    cand = replace(cand, estimate=st.beta, admissible_sign=st.admissible, column=st.column,
                                   score=st.lm, score_p=float(stats.chi2.sf(st.lm, k)), ranked_by="output score")
                    key = st.lm
                except (TrmsIdError, RuntimeError, ValueError, IndexError, ArithmeticError,
                        np.linalg.LinAlgError) as exc:
                    log.info("score test of %s %s failed (%s); force ranking kept", eff.name, shape, exc)
            if not math.isfinite(key):
                skipped.append((eff.name, f"{shape or 'no shape'}: neither score could be computed"))
                continue
            columns += k
            grid_scores.append((str(shape), float(key)))
            # The best grid point with the effect's physical sign; only without one, the best of all (then marked
            # inadmissible and not refitted). A 25 s heater lag scored best at the 20 s grid point with the wrong
            # sign (a blend beyond the grid point), so the lag was never refitted, though the 60 s point had the
            # right sign and the refit, which fits the lag itself, starts from any of them (stop 24).
            if best is None or (cand.admissible_sign, key) > (best[1].admissible_sign, best[0]):
                best = (key, cand)
        if best is not None:
            c = best[1]
            # force evidence of the effect: its best grid point (the shape is chosen by the output score)
            r2 = best_r2 if math.isfinite(best_r2) else c.partial_r2
            out.append(replace(c, grid_scores=tuple(grid_scores), partial_r2=r2))
    ranked = _combined_order(out)
    return Ranking(tuple(_confusability(ranked, options.confusable_rho)), columns, tuple(skipped))


def _physical_upper(eff: Effect, upper: np.ndarray) -> np.ndarray:
    """The upper bounds of an effect's scored parameters that are physical; +inf where they only limit the form.

    Some effects are scored in a form tied to their grid point and refitted in another that fits the shape
    itself (:attr:`Effect.refine`). A delay or lag is scored at τ on [0, τ] and refitted as the time wherever it
    lies (``extend``); an input saturation is scored as the share κ ∈ [0, 1] of the input beyond the grid level
    that it removes and refitted as a clip at a free level (``exact``). An estimate above such a bound means
    "longer than this grid point" or "a lower level", not the wrong sign: a heated block behind a 100 s delay,
    scored at the grid's longest point (60 s), was marked inadmissible and never refitted, and read
    ``unexplained`` (stop 25)."""
    if eff.refine.get("extend") or eff.refine.get("exact"):
        return np.full_like(np.asarray(upper, dtype=float), np.inf)
    return np.asarray(upper, dtype=float)


def _combined_order(cands: Sequence[Candidate]) -> list[Candidate]:
    """Order by the better of the two ranks (score, force), then the sum of ranks, then the score rank."""
    def ranks(key) -> dict[int, int]:
        vals = [(i, key(c)) for i, c in enumerate(cands) if math.isfinite(key(c))]
        vals.sort(key=lambda t: -t[1])
        return {i: r + 1 for r, (i, _) in enumerate(vals)}

    rs, rf = ranks(lambda c: c.score), ranks(lambda c: c.partial_r2)
    worst = len(cands) + 1
    out = [replace(c, rank_score=rs.get(i), rank_force=rf.get(i)) for i, c in enumerate(cands)]
    order = sorted(range(len(out)), key=lambda i: (min(rs.get(i, worst), rf.get(i, worst)),
                                                   rs.get(i, worst) + rf.get(i, worst), rs.get(i, worst)))
    return [out[i] for i in order]


def _confusability(cands: Sequence[Candidate], rho_max: float) -> list[Candidate]:
    """Confusable partners: |ρ| of the projected (fitted) signatures — output space when available."""
    final = []
    for c in cands:
        conf = []
        for d in cands:
            if d is c or d.column.shape != c.column.shape or c.column.size == 0:
                continue
            a, b = c.column, d.column
            den = np.linalg.norm(a) * np.linalg.norm(b)
            rho = float(a @ b / den) if den > 0 else 0.0
            if abs(rho) > rho_max:
                conf.append((d.effect.name, rho))
        final.append(replace(c, confusable=tuple(conf)))
    return final


def refit_order(ranking: Sequence[Candidate], options: DiscoveryOptions, at_bounds: bool) -> tuple[list, list]:
    """(first refits, further candidates in combined order) for one iteration.

    First refits: the union of the top ``top_k`` by the output-space score and by the force-space partial R²
    (eligible candidates only: admissible sign, partial R² ≥ ``min_partial_r2``), ``top_k`` more in
    combined order when the nominal has parameters at bounds, and the best physical effect whenever a decoy
    is among them (a decoy must be compared with physics). Capped at ``max_refits``.
    """
    eligible = [c for c in ranking if c.admissible_sign
                and not (math.isfinite(c.partial_r2) and c.partial_r2 < options.min_partial_r2)]
    k = options.top_k
    by_score = sorted([c for c in eligible if c.rank_score is not None], key=lambda c: c.rank_score)[:k]
    by_force = sorted([c for c in eligible if c.rank_force is not None], key=lambda c: c.rank_force)[:k]
    picked = {id(c) for c in by_score + by_force}
    first = [c for c in eligible if id(c) in picked]
    rest = [c for c in eligible if id(c) not in picked]
    if at_bounds:
        first += rest[:k]
        rest = rest[k:]
    if any(c.effect.decoy for c in first):
        real = [c for c in eligible if not c.effect.decoy]
        if real and all(c is not real[0] for c in first):
            first.append(real[0])
            rest.remove(real[0])
    first = first[: options.max_refits]
    return first, rest
