"""Re-testing earlier additions after a later acceptance (discovery.md §1.8)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..analysis.statistics import format_p
from ..estimation import EstimationOptions, Experiment
from .acceptance import Baseline, lr_test
from .evaluation import SplitEvaluation
from .options import DiscoveryOptions
from .refit import FitJob, FitRunner, start_parameters
from .spec import ModelSpec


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

    ``lr_stat``: the LR test of the model with the addition against the model without it, as in acceptance
    (:func:`trms_id.analysis.statistics.lr_test`), Bonferroni over the additions re-tested in that round; ``val_drop`` =
    1 − val_with/val_without, the relative validation error the addition still saves. The addition is kept
    only if both the LR test and the validation rule of acceptance (``min_improvement`` on most validation
    experiments) still pass; a refit without it that fails keeps it.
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
        f = lambda v: float(v) if math.isfinite(v) else None  # noqa: E731
        return {"name": self.name, "iteration": self.iteration, "lr_stat": f(self.lr_stat), "lr_p": self.lr_p,
                "lr_p_adjusted": self.lr_p_adjusted, "val_score_with": f(self.val_with),
                "val_score_without": f(self.val_without), "val_drop": f(self.val_drop),
                "val_improved": self.val_improved, "val_count": self.val_count, "kept": self.kept,
                "reasons": list(self.reasons)}


def retest_additions(additions: Sequence[Addition], current: Baseline, splits: Mapping[str, Sequence[Experiment]],
                     est: EstimationOptions, options: DiscoveryOptions, iteration: int, runner: FitRunner):
    """Re-test every addition in ``additions`` against the ``current`` model (refit without it, in parallel).

    Returns ``(retests, fits)``, both in the order of ``additions``; ``fits[i]`` is the :class:`Baseline` of
    the model without addition i (None when that refit failed).
    """
    sigma = current.sigma
    val_with = current.val
    per_with = current.per_val
    m = max(len(additions), 1)
    jobs = []
    specs = []
    for a in additions:
        spec0 = current.spec.without(a.entry)
        model0 = spec0.build()
        specs.append((spec0, model0))
        jobs.append(FitJob(f"refit without {a.name}", spec0, start_parameters(model0.parameters,
                                                                              current.result.parameters),
                           splits, est, sigma, options.lags))
    outcomes = runner.run(jobs)
    out, fits = [], []
    for a, (spec0, model0), oc in zip(additions, specs, outcomes):
        if not oc.usable:
            why = oc.error or (oc.result.status if oc.result is not None else "no result")
            out.append(Retest(a.name, iteration, math.nan, 1.0, 1.0, val_with, math.nan, 0, len(per_with), True,
                              (f"refit without {a.name} failed ({why}); kept",)))
            fits.append(None)
            continue
        ev0: SplitEvaluation = oc.evaluation
        test, lr_adj = lr_test(ev0, current.evaluation, sigma, max(len(a.parameters), 1), m, options)
        lr, lr_p = test.stat, test.p
        val_without = ev0.score("validation", sigma)
        per_without = ev0.per_experiment("validation", sigma)
        improved = sum(per_with[n] < per_without.get(n, math.inf) for n in per_with)
        drop = 1.0 - val_with / val_without if val_without > 0 else 0.0
        reasons = []
        if not lr_adj < options.alpha:
            reasons.append(f"likelihood-ratio test no longer significant (p = {format_p(lr_adj)} after Bonferroni)")
        if not (drop >= options.min_improvement and improved * 2 > len(per_with)):
            reasons.append(f"validation error with it only {100 * drop:.1f} % lower on {improved}/{len(per_with)} "
                           f"experiments (needs ≥ {100 * options.min_improvement:.0f} % on most)")
        out.append(Retest(a.name, iteration, lr, lr_p, lr_adj, val_with, val_without, improved, len(per_with),
                          not reasons, tuple(reasons)))
        fits.append(Baseline(spec0, model0, oc.result, ev0, oc.tests, f"refit without {a.name}", sigma))
    return out, fits
