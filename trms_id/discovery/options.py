"""Settings of the discovery loop (all decisions are deterministic; every threshold is fixed before a run)."""

from __future__ import annotations

import difflib

from dataclasses import dataclass
from typing import Mapping

from ..errors import EstimationError


@dataclass(frozen=True)
class DiscoveryOptions:
    """Settings of the loop.

    Parameters
    ----------
    max_additions : int
        Upper bound on accepted effects.
    top_k : int
        Candidates refitted from each ranking (output-space score, force-space partial R²) per iteration:
        the refit set is the union of both top-k lists, in combined-rank order. Default 5: in the committed
        two-rotor mismatch records (821c144) the truth was in the top 5 of either list in 77 / 74 of 80 cases
        (s = 10 / 3) and in the top 3 in 72 / 57; a candidate never refitted can never be found.
    max_refits : int
        Upper bound on the refits of one iteration (the union above, the extra candidates refitted when the
        nominal has parameters at bounds, and those the time budget allows).
    refit_budget : float
        Wall-time budget of the refits of one iteration in units of the nominal fit's wall time: beyond the
        union of the top-k lists, further candidates (combined-rank order) are refitted while the measured
        refit time per candidate says they fit in it. 0 disables the extra refits.
    workers : int
        Processes refitting candidates in parallel (refits are independent); 1 refits in this process.
    nominal_starts : int
        Starts of the nominal fit (the configured start, then the estimator's multistart draws).
    suspect_starts : int
        Starts of the nominal fit when the first one is suspect (did not converge after the continuation, or
        parameters at bounds): the best nominal so far, then ``suspect_starts − 1`` estimator multistart draws
        around it. 2 by default: one more route at about one nominal fit's cost (discover's wall-time target is
        4× the nominal fit).
    whiteness_veto : bool
        Refuse a candidate whose refit does not lower the training residuals' Ljung–Box Q. Off by default:
        residual whiteness is a reported diagnostic (discovery.md §5); a real effect under coloured noise or
        another unmodelled effect can raise Q while it improves the held-out error.
    stationarity_veto : bool
        Refuse a candidate whose refit leaves a training residual that still wanders like a random walk: the
        KPSS test of level stationarity (Kwiatkowski et al. 1992; statsmodels ``kpss``, automatic lag) rejects
        at 1 % on some training record and output. A gain fitted over a wandering residual is a spurious
        regression (Granger & Newbold 1974): an offset, a drift or a bias force lines up with three records'
        wander by chance. Off by default: the KPSS statistic is reported for every refit, and the benchmark
        with the veto on (``benchmarks/discovery/results_generic_stationarity_veto.md``) shows what it costs and
        saves; a real rig's free-run residual can wander for reasons a true effect does not remove.
    whiteness_gate : bool
        Stop without testing any candidate when the training residuals pass the residual tests (the "detect"
        step of discovery.md as a gate). Off by default: the gate is a whiteness veto on the whole search, and
        the level benchmark shows the likelihood-ratio test keeps its level on white residuals without it
        (0 of 500 at 1 %), while a weak effect that the nominal partly absorbed can leave residuals that pass
        25-lag whiteness tests and still be found by the targeted test. White residuals with nothing accepted
        give ``nothing_missing`` either way.
    null_refit : bool
        Refit the nominal model from each passing candidate's optimum with the effect removed; a gain the
        null refit also reaches is the nominal improving, not a discovery (discovery.md §5).
    max_nominal_restarts : int
        How often an iteration is restarted from a better nominal found by a null refit.
    step_refinements : int
        How often the RK4 step is halved when the nominal's converged fits depend on the integration step
        (a ``step_dependent`` finding): the nominal is sought again with twice the substeps and, when that gives
        a usable nominal, the whole run uses the finer step. 0 ends such a run ``nominal_failed``.
    resolve_fast_modes : bool
        When refinement stops because the fit moved the same fast mode to each new step's limit (it chases the
        step with the parameter that sets that mode), fit the nominal once more at the configured step with that
        parameter bounded where the mode's time constant is one integration step (a fraction of a sample, which
        the data do not resolve), and use that nominal when it is usable; the report and ``augmented.yaml``
        carry the bound. False ends such a run ``nominal_failed`` with the bound named as the remedy.
    alpha : float
        Family-wise level of the residual tests and of the likelihood-ratio test.
    consistency_alpha : float
        Level of the record-consistency rule for effects on a measured output (sensor offset, gain, drift:
        one parameter shared by every record, :func:`~trms_id.discovery.acceptance.record_consistency`): the
        refit's change of the output must explain each training and validation record's residual in the same
        sense — the per-record gains are tested for a positive mean across records (one-sided t, K − 1 dof)
        and the candidate is refused when p ≥ this level. A sensor wander that differs per record (a random
        walk) fits a shared drift on average while the records disagree. 0.05: a veto, at the conventional level;
        0 turns the rule off.
    min_improvement : float
        Relative drop of the validation free-run error (Σ MSE/σ² over outputs) an effect must give.
    confusable_rho : float
        |ρ| of projected candidate columns above which two candidates are confusable.
    ambiguity_margin : float
        Relative validation-error difference under which two confusable passing candidates are a tie.
    decoy_margin : float
        Relative validation-error margin by which a decoy must beat the best passing physical effect for that
        effect to be refused as well (a decoy itself is never accepted).
    ambiguity_max : float
        Between ``ambiguity_margin`` and this relative difference, two confusable passing candidates are a tie
        unless their validation errors differ significantly at level ``ambiguity_alpha`` (Diebold–Mariano test
        with batch-means variance); above it they are never a tie.
    ambiguity_alpha : float
        Level of that test.
    lags : int
        Lags of the residual tests.
    library : tuple of str or None
        Effect names to consider (default: every effect that fits the model).
    min_partial_r2 : float
        Candidates explaining less of the projected residual force are not refitted.
    weak_window : int
        Shooting intervals averaged into one row of the weak-form regression (ŵ and the columns alike).
    """

    max_additions: int = 2
    top_k: int = 5
    max_refits: int = 8
    refit_budget: float = 2.0
    workers: int = 2
    nominal_starts: int = 1
    suspect_starts: int = 2
    whiteness_veto: bool = False
    stationarity_veto: bool = False
    whiteness_gate: bool = False
    null_refit: bool = True
    max_nominal_restarts: int = 2
    step_refinements: int = 2
    resolve_fast_modes: bool = True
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
    consistency_alpha: float = 0.05

    def __post_init__(self) -> None:
        for name in ("max_additions", "top_k", "max_refits", "lags", "weak_window", "workers", "nominal_starts",
                     "suspect_starts"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise EstimationError(f"discovery.{name}: must be a positive integer, got {v!r}")
        for name in ("max_nominal_restarts", "step_refinements"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise EstimationError(f"discovery.{name}: must be a non-negative integer, got {v!r}")
        for name in ("alpha", "min_improvement", "confusable_rho", "ambiguity_margin", "decoy_margin",
                     "ambiguity_max", "ambiguity_alpha", "min_partial_r2", "consistency_alpha"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0 <= v < 1:
                raise EstimationError(f"discovery.{name}: must be a number in [0, 1), got {v!r}")
        v = self.refit_budget
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0 <= v < 1e6:
            raise EstimationError(f"discovery.refit_budget: must be a non-negative number, got {v!r}")
        for name in ("null_refit", "whiteness_veto", "stationarity_veto", "whiteness_gate", "resolve_fast_modes"):
            if not isinstance(getattr(self, name), bool):
                raise EstimationError(f"discovery.{name}: must be true or false, got {getattr(self, name)!r}")
        if self.library is not None:
            if isinstance(self.library, str) or not all(isinstance(n, str) for n in self.library):
                raise EstimationError(f"discovery.library: must be a list of effect names, got {self.library!r}")
            object.__setattr__(self, "library", tuple(self.library))

    @classmethod
    def from_mapping(cls, spec: Mapping | None, where: str = "discovery") -> "DiscoveryOptions":
        spec = dict(spec or {})
        allowed = set(cls.__dataclass_fields__)
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            near = difflib.get_close_matches(unknown[0], sorted(allowed), n=1, cutoff=0.75)
            hint = f"did you mean {near[0]}? " if near else ""
            raise EstimationError(f"{where}.{unknown[0]}: unknown discovery option ({hint}allowed: "
                                  f"{', '.join(sorted(allowed))})")
        if "library" in spec and spec["library"] is not None:
            spec["library"] = tuple(spec["library"])
        try:
            return cls(**spec)
        except EstimationError as exc:
            raise EstimationError(str(exc).replace("discovery.", f"{where}.", 1)) from None

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in
                ((k, getattr(self, k)) for k in self.__dataclass_fields__)}
