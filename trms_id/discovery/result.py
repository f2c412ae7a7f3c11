"""What a discovery run produced: iterations, steps that failed or were skipped, the nominal's routes, the verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..analysis.force import ForceResult
from ..analysis.residuals import Detection
from ..models.base import Model
from .acceptance import Refit
from .diagnosis import NominalDiagnosis
from .evaluation import SplitEvaluation
from .options import DiscoveryOptions
from .ranking import Candidate, Ranking
from .retest import Retest
from .spec import ModelSpec
from .verdicts import accepted_labels, headline, verdict as verdict_of


@dataclass(frozen=True)
class StepRecord:
    """One step of the loop that failed or was skipped (``status``), with its reason; ``iteration`` −1: nominal."""

    step: str
    status: str  # "ok", "failed" or "skipped"
    reason: str = ""
    iteration: int = -1
    wall_time: float = 0.0

    def to_dict(self) -> dict:
        return {"step": self.step, "status": self.status, "reason": self.reason, "iteration": self.iteration,
                "wall_time": self.wall_time}


@dataclass(frozen=True)
class NominalRoute:
    """One way the nominal was fitted (configured start, continuation, multistart, a null refit)."""

    route: str
    cost: float | None
    success: bool
    status: str
    wall_time: float
    used: bool = False
    error: str | None = None

    def to_dict(self) -> dict:
        return {"route": self.route, "cost": self.cost, "success": self.success, "status": self.status,
                "wall_time": self.wall_time, "used": self.used, "error": self.error}


@dataclass(frozen=True, eq=False)
class Iteration:
    index: int
    detection: Detection
    tests: Mapping[str, Any] = field(repr=False)
    force: ForceResult | None = field(repr=False)
    candidates: tuple[Candidate, ...]
    refits: tuple[Refit, ...]
    accepted: Refit | None
    ambiguous: tuple[str, ...]
    separating: str
    wall_time: float
    retests: tuple[Retest, ...] = ()
    ranking: Ranking | None = field(default=None, repr=False)
    restarted: str = ""  # why the iteration was restarted from a better nominal ("" if it was not)
    rule_failures: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"index": self.index, "detection": self.detection.to_dict(),
                "retests": [r.to_dict() for r in self.retests],
                "residual_tests": {k: v.to_dict() for k, v in self.tests.items()},
                "force": None if self.force is None else self.force.to_dict(),
                "ranking": None if self.ranking is None else self.ranking.to_dict(),
                "candidates": [c.to_dict() for c in self.candidates],
                "refits": [r.to_dict() for r in self.refits],
                "accepted": None if self.accepted is None else self.accepted.candidate.effect.name,
                "ambiguous": list(self.ambiguous), "separating_experiment": self.separating,
                "restarted_from_better_nominal": self.restarted or None,
                "rule_failures": list(self.rule_failures), "wall_time": self.wall_time}


@dataclass(frozen=True, eq=False)
class DiscoveryResult:
    """Everything the loop found and how (see :func:`trms_id.reporting.discovery_report.write_discovery`).

    ``verdict`` is one of :data:`trms_id.discovery.verdicts.VERDICTS`; :attr:`headline` is the sentence every
    output states. ``nominal_result``/``before`` are the best nominal found by any route (the reference of every
    gain); ``nominal_routes`` lists how it was sought. ``steps`` lists the steps that failed or were skipped.
    """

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
    final_tests: Mapping[str, Any] = field(repr=False)
    unexplained: bool
    options: DiscoveryOptions
    wall_time: float
    dropped: tuple[Retest, ...] = ()
    initial: tuple[str, ...] = ()
    steps: tuple[StepRecord, ...] = ()
    nominal_routes: tuple[NominalRoute, ...] = ()
    at_bounds: tuple[dict, ...] = ()
    improvements: tuple[str, ...] = ()
    rule_failures: tuple[str, ...] = ()
    nominal_fit_time: float = math.nan
    peak_memory_mb: Mapping[str, float] = field(default_factory=dict)
    detail: str = ""
    diagnosis: NominalDiagnosis | None = None  # where a failed nominal's misfit sits (verdict nominal_failed only)
    substeps: int | None = None  # RK4 substeps per sample of every fit of the run (None: another method)
    step_note: str = ""  # why the step differs from the configured one (the nominal followed the integrator)

    @property
    def found(self) -> tuple[str, ...]:
        return tuple(r.candidate.effect.name for r in self.accepted)

    @property
    def top_candidate(self) -> str | None:
        first = self.first_ranking
        return first[0].effect.name if first else None

    @property
    def first_ranked_iteration(self) -> Iteration | None:
        """The first iteration that ranked candidates from the best nominal (not one superseded by a restart)."""
        for it in self.iterations:
            if it.candidates and not it.restarted:
                return it
        return self.iterations[0] if self.iterations else None

    @property
    def first_ranking(self) -> tuple[Candidate, ...]:
        """The candidates of the first ranked iteration (from the best nominal)."""
        it = self.first_ranked_iteration
        return it.candidates if it is not None else ()

    @property
    def headline(self) -> str:
        labels = accepted_labels(self.found, [r.candidate.shape for r in self.accepted])
        return headline(self.verdict, labels, self.ambiguous, self.separating, self.detail)

    @property
    def exit_code(self) -> int:
        return verdict_of(self.verdict).exit_code

    @property
    def speed_ratio(self) -> float:
        """Discover wall time over the nominal fit's (configured start, fit + held-out evaluation)."""
        t = self.nominal_fit_time
        return self.wall_time / t if t and math.isfinite(t) and t > 0 else math.nan
