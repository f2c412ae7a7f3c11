"""The estimation result bundle: fitted parameters, uncertainty, identifiability and free-run fit."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
from scipy import stats

from ..params import ParameterSet
from ..simulation import Simulation
from .diagnostics import FitDiagnostics, identifiability_lines
from .progress import IterationInfo
from .uncertainty import IdentifiabilityReport


def _safe(v) -> float | None:
    """JSON-safe float: None for NaN/inf/None."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _safe_matrix(a: np.ndarray) -> list[list[float | None]]:
    return [[_safe(x) for x in row] for row in np.asarray(a, dtype=float)]


@dataclass(frozen=True)
class ParameterEstimate:
    """One free parameter after the fit (physical units).

    ``stderr``/``interval95`` are ``None`` when the parameter is not identifiable from the data.
    ``interval95`` is clipped to the bounds; ``interval95_symmetric`` is the unclipped
    ``value ± t·stderr`` and ``crosses_bound`` names the bounds it crosses (``"lower"``, ``"upper"``).
    ``stderr`` comes from the configured covariance method (``EstimationResult.uncertainty_method``);
    ``stderr_gauss_newton`` is the white-noise one, kept for comparison.
    """

    name: str
    value: float
    initial: float
    unit: str
    lower: float
    upper: float
    stderr: float | None
    interval95: tuple[float, float] | None
    at_bound: bool
    interval95_symmetric: tuple[float, float] | None = None
    crosses_bound: tuple[str, ...] = ()
    #: the Gauss–Newton standard error σ̂·√(JᵀJ)⁻¹ for comparison when another method set ``stderr``
    stderr_gauss_newton: float | None = None

    @property
    def rel_stderr(self) -> float | None:
        if self.stderr is None or self.value == 0.0:
            return None
        return abs(self.stderr / self.value)

    def to_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "initial": self.initial, "unit": self.unit,
                "lower": _safe(self.lower), "upper": _safe(self.upper), "stderr": _safe(self.stderr),
                "rel_stderr": _safe(self.rel_stderr),
                "interval95": None if self.interval95 is None else [_safe(x) for x in self.interval95],
                "interval95_symmetric": (None if self.interval95_symmetric is None
                                         else [_safe(x) for x in self.interval95_symmetric]),
                "crosses_bound": list(self.crosses_bound), "at_bound": self.at_bound,
                "stderr_gauss_newton": _safe(self.stderr_gauss_newton)}


@dataclass(frozen=True, eq=False)
class ExperimentFit:
    """Per experiment: fitted initial state, per-experiment parameters and the free-run output errors.

    ``parameters`` maps each per-experiment parameter (see ``EstimationProblem(per_experiment=...)``)
    to its estimate for this experiment (estimate name ``name[experiment]``); empty otherwise.
    """

    name: str
    x0: Mapping[str, float]
    x0_stderr: Mapping[str, float | None]
    free_run: Simulation | None = field(repr=False)
    outputs: tuple[str, ...]
    mse: Mapping[str, float]
    nrmse: Mapping[str, float]
    fit_percent: Mapping[str, float]
    max_gap: float | None = None  # largest continuity gap (scaled states) of the multiple-shooting solution
    parameters: Mapping[str, ParameterEstimate] = field(default_factory=dict)
    #: per output: MSE of the training mean (a constant) on this record, and of the starting model's free run
    mse_constant: Mapping[str, float] = field(default_factory=dict)
    mse_start: Mapping[str, float] = field(default_factory=dict)
    #: per output: Ljung–Box p-value of the free-run residual
    whiteness_p: Mapping[str, float] = field(default_factory=dict)
    #: the free run is not finite or leaves the measured range by far (see diagnostics.diverged)
    diverged: bool = False

    def to_dict(self, trajectories: bool = False) -> dict:
        out = {"name": self.name, "x0": {k: _safe(v) for k, v in self.x0.items()},
               "x0_stderr": {k: _safe(v) for k, v in self.x0_stderr.items()}, "outputs": list(self.outputs),
               "mse": {k: _safe(v) for k, v in self.mse.items()},
               "nrmse": {k: _safe(v) for k, v in self.nrmse.items()},
               "fit_percent": {k: _safe(v) for k, v in self.fit_percent.items()},
               "max_gap": _safe(self.max_gap),
               "mse_constant": {k: _safe(v) for k, v in self.mse_constant.items()},
               "mse_start": {k: _safe(v) for k, v in self.mse_start.items()},
               "whiteness_p": {k: _safe(v) for k, v in self.whiteness_p.items()},
               "diverged": self.diverged}
        if self.parameters:
            out["parameters"] = {k: e.to_dict() for k, e in self.parameters.items()}
        if trajectories and self.free_run is not None:
            sim = self.free_run
            out["free_run"] = {"t": sim.t.tolist(), **{n: [_safe(v) for v in sim[n]] for n in self.outputs}}
        return out


@dataclass(frozen=True)
class PhaseRecord:
    """One solver phase of a start: the configured shooting method, or the fallback that continued from it."""

    method: str
    status: str
    iterations: int
    cost: float
    success: bool
    wall_time: float
    accepted: bool = True  # False: the fallback did not improve on the phase before it and was discarded

    def to_dict(self) -> dict:
        return {"method": self.method, "status": self.status, "iterations": self.iterations,
                "cost": _safe(self.cost), "success": self.success, "wall_time": self.wall_time,
                "accepted": self.accepted}


@dataclass(frozen=True)
class StartRecord:
    """One multistart run (``phases``: what the solve strategy did from this start)."""

    index: int
    initial: Mapping[str, float]
    cost: float
    success: bool
    status: str
    iterations: int
    wall_time: float
    phases: tuple[PhaseRecord, ...] = ()

    def to_dict(self) -> dict:
        return {"index": self.index, "initial": dict(self.initial), "cost": _safe(self.cost),
                "success": self.success, "status": self.status, "iterations": self.iterations,
                "wall_time": self.wall_time, "phases": [ph.to_dict() for ph in self.phases]}


@dataclass(frozen=True, eq=False)
class EstimationResult:
    """Everything an estimation run produced (see :meth:`summary` for a readable report).

    ``cost`` is the weighted least-squares cost ``1/2 Σ w (ŷ − y)²`` of the solution (shooting
    predictions; equal to the free run when the continuity gaps are closed). Covariance,
    correlation and standard errors are in physical units over ``covariance_names`` (the free
    parameters); NaN rows/columns mark non-identifiable parameters.
    """

    success: bool
    status: str
    message: str
    iterations: int
    cost: float
    wall_time_build: float
    wall_time_solve: float
    parameters: ParameterSet
    estimates: tuple[ParameterEstimate, ...]
    covariance: np.ndarray = field(repr=False)
    correlation: np.ndarray = field(repr=False)
    covariance_names: tuple[str, ...]
    identifiability: IdentifiabilityReport
    experiments: tuple[ExperimentFit, ...]
    starts: tuple[StartRecord, ...] = ()
    method: str = "multiple_shooting"
    hessian: str = "gauss-newton"
    n_residuals: int = 0
    dof: int = 0
    sigma2: float = math.nan
    history: tuple[IterationInfo, ...] = field(default=(), repr=False)
    wall_time_analysis: float = 0.0
    #: initial simulation and node guesses before the graph is built (s); 0 when not measured
    wall_time_init: float = 0.0
    #: the judgement of the fit (trivial predictors, identifiability, starts, whiteness)
    diagnostics: FitDiagnostics | None = None
    #: how the covariance was computed (see estimation.uncertainty) and what that method chose
    uncertainty_method: str = "gauss_newton"
    uncertainty_details: Mapping[str, object] = field(default_factory=dict)
    #: a failed fit whose starting model cannot be integrated at the configured step: why, and what to check
    start_note: str = ""

    @property
    def fit_status(self) -> str:
        """``converged``, ``unreliable`` (the solver succeeded but the fit must not be trusted) or ``failed``."""
        if self.diagnostics is not None:
            return self.diagnostics.status
        return "converged" if self.success else "failed"
    #: starts whose cost is within 1e-6 relative of the best start's (converged starts; all starts if none
    #: converged); 1 for a single start that converged, 0 when no start has a finite cost
    n_starts_at_best: int = 0
    #: index of the start the result comes from
    best_start: int = 0

    # --- convenience views ------------------------------------------------------------------
    @property
    def stderr(self) -> dict[str, float | None]:
        return {e.name: e.stderr for e in self.estimates}

    @property
    def interval95(self) -> dict[str, tuple[float, float] | None]:
        return {e.name: e.interval95 for e in self.estimates}

    @property
    def at_bound(self) -> dict[str, bool]:
        return {e.name: e.at_bound for e in self.estimates}

    @property
    def values(self) -> dict[str, float]:
        """Fitted values of the free parameters."""
        return {e.name: e.value for e in self.estimates}

    def interval(self, level: float = 0.95) -> dict[str, tuple[float, float] | None]:
        """Symmetric confidence intervals at ``level`` (Student t with the residual dof)."""
        if not 0 < level < 1:
            raise ValueError(f"confidence level must be in (0, 1), got {level}")
        q = float(stats.t.ppf(0.5 + level / 2, self.dof)) if self.dof > 0 else math.nan
        return {e.name: (None if e.stderr is None or not math.isfinite(q) else
                         (e.value - q * e.stderr, e.value + q * e.stderr)) for e in self.estimates}

    def experiment(self, name: str) -> ExperimentFit:
        for e in self.experiments:
            if e.name == name:
                return e
        raise KeyError(name)

    # --- output -------------------------------------------------------------------------------
    def to_dict(self, trajectories: bool = False) -> dict:
        """JSON-safe dictionary (NaN/inf as None); free-run trajectories only if asked."""
        return {
            "success": self.success, "status": self.status, "message": self.message,
            "iterations": self.iterations, "cost": _safe(self.cost),
            "wall_time_init": self.wall_time_init, "wall_time_build": self.wall_time_build,
            "wall_time_solve": self.wall_time_solve, "wall_time_analysis": self.wall_time_analysis,
            "method": self.method, "hessian": self.hessian, "n_residuals": self.n_residuals, "dof": self.dof,
            "sigma2": _safe(self.sigma2),
            "parameters": self.parameters.to_dict(),
            "estimates": [e.to_dict() for e in self.estimates],
            "covariance": {"names": list(self.covariance_names), "matrix": _safe_matrix(self.covariance)},
            "correlation": {"names": list(self.covariance_names), "matrix": _safe_matrix(self.correlation)},
            "identifiability": self.identifiability.to_dict(),
            "experiments": [e.to_dict(trajectories) for e in self.experiments],
            "starts": [s.to_dict() for s in self.starts],
            "n_starts_at_best": self.n_starts_at_best, "best_start": self.best_start,
            "history": [h.to_dict() for h in self.history],
            "fit_status": self.fit_status,
            "diagnostics": None if self.diagnostics is None else self.diagnostics.to_dict(),
            "uncertainty": {"method": self.uncertainty_method, **dict(self.uncertainty_details)},
        }

    def summary(self) -> str:
        """A readable fit report: status and judgement, parameter table, identifiability, per-experiment errors."""
        verdict = {"converged": "converged", "unreliable": "UNRELIABLE", "failed": "FAILED"}[self.fit_status]
        lines = [f"Estimation ({self.method}, {self.hessian} Hessian): "
                 f"{verdict} — solver {self.status}, {self.iterations} iterations",
                 f"  cost = {self.cost:.6g} (½Σw·r², {self.n_residuals} residuals, dof {self.dof}, "
                 f"σ̂² = {self.sigma2:.4g}); initial simulation {self.wall_time_init:.2f} s, "
                 f"graph build {self.wall_time_build:.2f} s, solve {self.wall_time_solve:.2f} s"]
        diag = self.diagnostics
        if len(self.starts) > 1:
            costs = ", ".join(f"{s.cost:.4g}{'' if s.success else '!'}" for s in self.starts)
            lines.append(f"  multistart costs: {costs}")
            if diag is not None:
                lines.append(f"  {diag.tally()}")
        if diag is not None:
            for msg in diag.problems:
                lines.append(f"  UNRELIABLE: {msg}")
        lines.append(f"  standard errors: {self.uncertainty_method}"
                     + (f" ({_details_text(self.uncertainty_details)})" if self.uncertainty_details else ""))
        lines.append("")
        w = max([len(e.name) for e in self.estimates] + [9])
        lines.append(f"  {'parameter':<{w}}  {'value':>12}  {'stderr':>10}  {'95% interval':>27}  unit")
        for e in self.estimates:
            se = f"{e.stderr:10.3g}" if e.stderr is not None else f"{'n/a':>10}"
            iv = (f"[{e.interval95[0]:11.5g}, {e.interval95[1]:11.5g}]" if e.interval95 is not None
                  else f"{'not identifiable':>27}")
            flag = ("  AT BOUND" if e.at_bound else "") + (f"  CROSSES {'/'.join(e.crosses_bound).upper()} BOUND"
                                                            if e.crosses_bound else "")
            lines.append(f"  {e.name:<{w}}  {e.value:12.6g}  {se}  {iv:>27}  {e.unit}{flag}")
        rep = self.identifiability
        lines.append("")
        rank = f"rank {rep.rank}/{len(rep.names)}" if rep.assessed else f"not assessed ({len(rep.names)} quantities)"
        lines.append(f"  identifiability: {rank}, condition number {rep.condition_number:.3g}")
        own = [pe for ex in self.experiments for pe in ex.parameters.values()]
        for s in identifiability_lines(rep, list(self.estimates) + own, self.success):
            lines.append(f"    - {s}")
        if self.covariance_names:
            corr = np.asarray(self.correlation)
            strong = [(self.covariance_names[i], self.covariance_names[j], corr[i, j])
                      for i in range(corr.shape[0]) for j in range(i + 1, corr.shape[0])
                      if np.isfinite(corr[i, j]) and abs(corr[i, j]) > 0.95]
            for a, b, c in strong:
                lines.append(f"    - strong correlation {a} / {b}: {c:+.3f}")
        # warnings not already listed under identifiability
        shown = ("at_bound", "interval_crosses_bound", "poorly_identifiable", "rank_deficient", "not_assessed")
        rest = [] if diag is None else [f.message for f in diag.findings
                                        if f.severity == "warning" and f.kind not in shown]
        if rest:
            lines.append("")
            lines.append("  warnings:")
            for msg in rest:
                lines.append(f"    - {msg}")
        lines.append("")
        for ex in self.experiments:
            errs = ", ".join(f"{o}: MSE {ex.mse[o]:.4g}, NRMSE {ex.nrmse[o]:.4g}" for o in ex.outputs)
            lines.append(f"  experiment {ex.name}: free run {errs}" + ("  DIVERGED" if ex.diverged else ""))
            if ex.mse_constant:
                lines.append("    trivial predictors: " + ", ".join(
                    f"{o}: training mean MSE {ex.mse_constant.get(o, math.nan):.4g}, starting model MSE "
                    f"{ex.mse_start.get(o, math.nan):.4g}" for o in ex.outputs))
            lines.append("    x0: " + ", ".join(f"{k}={v:.5g}" for k, v in ex.x0.items()))
            for k, pe in ex.parameters.items():
                se = f" ± {pe.stderr:.3g}" if pe.stderr is not None else " (not identifiable)"
                lines.append(f"    {k} = {pe.value:.6g}{se} {pe.unit}")
        return "\n".join(lines)


def _details_text(details: Mapping[str, object]) -> str:
    return ", ".join(f"{k} {v}" for k, v in details.items() if not isinstance(v, (dict, list)) or len(str(v)) < 60)
