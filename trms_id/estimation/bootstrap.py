"""Circular block bootstrap of the free-run residuals, refitted from the optimum.

Each resample keeps the fitted free run ``ŷ`` of every training experiment and adds residuals
``r = y − ŷ`` of the same experiment re-drawn in circular blocks (Politis & Romano 1992): blocks of
``L`` consecutive samples starting at uniform random positions, wrapping at the end, concatenated
to the record length, all outputs of a sample moving together. Blocks keep the serial correlation
of the residuals up to lag ``L``, which the Gauss–Newton covariance ignores. Every resample is
refitted (one start, from the estimate and the fitted initial states, Gauss–Newton covariance
switched off); the covariance of the refitted values is the bootstrap covariance.

Unlike ``trms-id fit-many --bootstrap`` (which cuts a record into blocks that become separate
experiments with their own initial states, a pairs bootstrap of whole segments), the residual
bootstrap keeps every experiment whole, so it applies to a single short record and to models
whose initial state cannot be re-estimated block by block.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from .uncertainty import UncertaintyOptions, ar1_bandwidth

log = logging.getLogger(__name__)


def circular_block_indices(n: int, length: int, rng: np.random.Generator) -> np.ndarray:
    """Sample indices of one circular block resample of a record of ``n`` samples (blocks of ``length``)."""
    length = max(1, min(int(length), n))
    starts = rng.integers(0, n, size=math.ceil(n / length))
    return ((starts[:, None] + np.arange(length)[None, :]) % n).ravel()[:n]


def block_length(residuals: np.ndarray) -> int:
    """Data-driven block length: the AR(1) rate-optimal length (see :func:`ar1_bandwidth`), in [1, N/4]."""
    r = np.asarray(residuals, dtype=float)
    n = r.shape[0]
    return int(max(1, min(math.ceil(ar1_bandwidth(r)), max(1, n // 4))))


def refit_draws(problem, fitted, x0s: Sequence[dict], y_fit: Sequence[np.ndarray], labels: Sequence[str],
                options: UncertaintyOptions) -> tuple[np.ndarray, dict]:
    """Refitted values of every estimated quantity for ``options.resamples`` residual-block resamples.

    Parameters
    ----------
    problem : EstimationProblem
        The solved problem (model, experiments, options, per-experiment parameters).
    fitted : ParameterSet
        Parameters at the estimate (start of every refit; per-experiment ones at their mean).
    x0s : sequence of dict
        Fitted initial state of each experiment (physical units).
    y_fit : sequence of (N_e, ny_e) arrays
        Fitted free-run outputs.
    labels : sequence of str
        Names of the quantities, in the covariance order: NLP parameter labels then
        ``<experiment>.x0[<state>]`` entries.
    options : UncertaintyOptions

    Returns
    -------
    (B_ok, len(labels)) array of converged refits (physical units), and details (resamples,
    converged, block lengths, seed).
    """
    from .problem import EstimationProblem  # the bootstrap refits the estimator itself

    rng = np.random.default_rng(options.seed)
    exps = problem.experiments
    resid = [exp.y - yf for exp, yf in zip(exps, y_fit)]
    lengths = [options.block_length or block_length(r) for r in resid]
    refit_opts = replace(problem.options, multistart=1, uncertainty=UncertaintyOptions(method="gauss_newton"))
    draws, failed = [], 0
    for b in range(options.resamples):
        boot = []
        for exp, yf, r, L, x0 in zip(exps, y_fit, resid, lengths, x0s):
            idx = circular_block_indices(exp.n, L, rng)
            boot.append(replace(exp, y=yf + r[idx], x0={**dict(exp.x0), **x0}))
        try:
            res = EstimationProblem(problem.model, boot, fitted, refit_opts, problem.per_experiment,
                                    judge_step=False).solve()
        except Exception as exc:  # a resample that cannot be set up or solved is a failed draw, not a crash
            log.info("bootstrap resample %d failed: %s", b, exc)
            failed += 1
            continue
        if not res.success:
            failed += 1
            continue
        values = {e.name: e.value for e in res.estimates}
        for ex in res.experiments:
            for k, pe in ex.parameters.items():
                values[pe.name] = pe.value
            for st, v in ex.x0.items():
                values[f"{ex.name}.x0[{st}]"] = v
        draws.append([values.get(n, math.nan) for n in labels])
    details = {"resamples": options.resamples, "converged": len(draws), "failed": failed,
               "block_length": lengths, "seed": options.seed, "scheme": "circular blocks of free-run residuals"}
    return np.array(draws, dtype=float).reshape(len(draws), len(labels)), details
