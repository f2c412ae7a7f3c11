"""Closing the loop (discovery.md): find the residual, trace it to an effect the model lacks, refit, report.

Public API (stable for the benchmarks and notebooks): :func:`discover`, :class:`DiscoveryOptions`,
:class:`DiscoveryResult`, :class:`ModelSpec`, :data:`VERDICTS`.

Modules, one concept each (imports point one way, top to bottom)::

    verdicts    the verdict vocabulary: headline, JSON code and exit code of every outcome
    spec        ModelSpec: a structure the loop can add effect terms to and remove them from
    options     DiscoveryOptions
    evaluation  free-run errors per split by pipeline.evaluate (held-out initial states fitted, as ``fit``)
    ranking     candidate scores (force-space partial R², output-space score) and the combined ranking
    refit       refits and null refits, in parallel worker processes
    acceptance  the acceptance rules against the best nominal, the choice among passing candidates
    retest      re-testing earlier additions (§1.8)
    result      DiscoveryResult, Iteration, StepRecord, NominalRoute
    loop        discover(): best nominal → tests → residual force → ranking → refits → acceptance

Changes for callers of the former ``trms_id.analysis.discovery`` (which still re-exports these names):

* verdicts ``unexplained`` (residuals not white, nothing passes; was ``nothing_missing`` with
  ``unexplained=True``), ``no_candidates``, ``nominal_failed`` and ``failed`` are new; see :mod:`.verdicts`.
* held-out "before/after" numbers now come from fitted held-out initial states (as ``trms-id fit``).
* ``select`` returns a :class:`~.acceptance.Selection` (still unpacks as ``chosen, ambiguous, separating``);
  a decoy is never chosen (it is a rule failure), and ``rank_candidates`` returns a :class:`~.ranking.Ranking`.
* the default library is :func:`trms_id.effects.library_for` the nominal model (site effects, generic role
  effects, the model file's and the config's candidates: ``discover(..., candidates=...)``), sized from the data
  and the nominal fit's state trajectory; force equations come from :func:`trms_id.models.roles.roles`.
* the LR test is :func:`trms_id.analysis.statistics.lr_test` with ``adjust`` over every column scored.
* the candidates of an iteration end in the order of the evidence: the chosen one, the refits that passed every
  rule by their validation error after the refit, then the rest (failed refits included) by the better of their
  two pre-refit ranks (``rank_score``, ``rank_force``).
* new options: ``max_refits``, ``refit_budget``, ``workers``, ``nominal_starts``, ``suspect_starts``,
  ``null_refit``, ``max_nominal_restarts``, ``whiteness_veto``; new result fields: ``steps``, ``nominal_routes``,
  ``at_bounds``, ``improvements``, ``rule_failures``, ``nominal_fit_time``, ``peak_memory_mb``, ``headline``,
  ``exit_code``, ``speed_ratio``.
"""

from .acceptance import Baseline, Refit, Selection, heldout_difference_p, select
from .evaluation import SPLITS, SplitEvaluation, evaluate_splits, run_residual_tests
from .loop import discover
from .options import DiscoveryOptions
from .ranking import Candidate, Ranking, rank_candidates
from .result import DiscoveryResult, Iteration, NominalRoute, StepRecord
from .retest import Addition, Retest
from .spec import ModelSpec
from .verdicts import VERDICTS, Verdict, headline

__all__ = ["Addition", "Baseline", "Candidate", "DiscoveryOptions", "DiscoveryResult", "Iteration", "ModelSpec",
           "NominalRoute", "Ranking", "Refit", "Retest", "SPLITS", "Selection", "SplitEvaluation", "StepRecord",
           "VERDICTS", "Verdict", "discover", "evaluate_splits", "headline", "heldout_difference_p",
           "rank_candidates", "run_residual_tests", "select"]
