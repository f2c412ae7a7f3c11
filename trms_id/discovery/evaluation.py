"""Free-run errors of a fitted model on every split, computed exactly as ``trms-id fit`` computes them.

Training experiments are simulated from their fitted initial states (the estimator's own free run);
held-out experiments from initial states fitted to their own data with the parameters fixed — both by
:func:`trms_id.pipeline.evaluate`, the one implementation ``fit`` uses too, so discover's "before" numbers
equal ``fit``'s for the same model and parameters. A free run that diverges or raises is an (infinitely)
bad fit of that experiment, never an exception of the loop.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import numpy as np

from ..analysis.residuals import ResidualTests, noise_sigma_estimate, residual_tests
from ..errors import TrmsIdError
from ..estimation import EstimationOptions, EstimationProblem, Experiment, metrics
from ..models.base import Model
from ..params import ParameterSet

log = logging.getLogger(__name__)

SPLITS = ("train", "validation", "test")


@dataclass(frozen=True, eq=False)
class SplitEvaluation:
    """Free-run errors of one fitted model on every split.

    ``records[split][experiment]`` = ``{"metrics", "t", "y", "y_sim", "u", "outputs", "x0_source"}``.
    """

    records: Mapping[str, Mapping[str, dict]]

    def mse(self, split: str) -> dict[str, float]:
        """MSE per output averaged over the split's experiments (output unit²)."""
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

    def finite(self, split: str) -> bool:
        """True when every free run of ``split`` is finite."""
        return all(math.isfinite(m["mse"]) for rec in self.records.get(split, {}).values()
                   for m in rec["metrics"].values())

    def to_dict(self) -> dict:
        return {split: {"mse": self.mse(split), "nrmse": self.nrmse(split),
                        "experiments": {n: {o: {k: float(v) for k, v in m.items()} for o, m in r["metrics"].items()}
                                        for n, r in recs.items()}}
                for split, recs in self.records.items() if recs}


def output_weights(model: Model, experiments: Sequence[Experiment], params: ParameterSet,
                   options: EstimationOptions) -> dict[str, float]:
    """The output weights the training fit uses (held-out initial-state fits weight outputs the same way)."""
    return EstimationProblem(model, experiments, params, options).output_weights()


def evaluate_splits(model: Model, params: ParameterSet, splits: Mapping[str, Sequence[Experiment]],
                    fit=None, options: EstimationOptions | None = None,
                    weights: Mapping[str, float] | None = None) -> SplitEvaluation:
    """Free-run errors on every split by :func:`trms_id.pipeline.evaluate` (held-out initial states fitted).

    Parameters
    ----------
    model, params
        The fitted model and its parameter values.
    splits : mapping split -> experiments
    fit : EstimationResult, optional
        The training fit (its fitted initial states and free runs are used for the training experiments).
    options : EstimationOptions
        Options of the training fit (integrator; the held-out initial-state fits use them too).
    weights : mapping output -> 1/unit², optional
        Output weights of the training fit (default: those ``options`` give on the training experiments).
    """
    from ..pipeline import LoadedData, evaluate  # the one held-out evaluation (pipeline sits above this package)

    options = options or EstimationOptions()
    if weights is None and splits.get("train"):
        try:
            weights = output_weights(model, splits["train"], params, options)
        except TrmsIdError as exc:
            log.info("output weights of %s: %s (options' weights used)", model.name, exc)
    opts = replace(options, output_weights=dict(weights)) if weights else options
    out: dict[str, dict] = {}
    for split, exps in splits.items():
        out[split] = {}
        for exp in exps:
            try:
                ev = evaluate(model, params, LoadedData({}, {split: [exp]}), fit if split == "train" else None,
                              options.integrator, opts)
                rec = dict(ev[split][exp.name])
                y_sim = np.asarray(rec["y_sim"], dtype=float)
            except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError, TrmsIdError) as exc:
                # a diverging free run (or an unevaluable held-out fit) is an infinitely bad fit of it
                log.info("free run of %s failed: %s", exp.name, exc)
                y_sim = np.full_like(np.asarray(exp.y, dtype=float), np.nan)
                rec = {"x0_source": "failed", "error": f"{type(exc).__name__}: {exc}"}
            met = metrics(exp.y, y_sim, exp.outputs)
            for o in met:
                if not math.isfinite(met[o]["mse"]):
                    met[o]["mse"] = math.inf
            out[split][exp.name] = {**rec, "metrics": met, "t": exp.t, "y": exp.y, "y_sim": y_sim,
                                    "u": {n: exp.u[:, i] for i, n in enumerate(model.input_names)},
                                    "outputs": exp.outputs}
    return SplitEvaluation(out)


def run_residual_tests(ev: SplitEvaluation, split: str, sigma: Mapping[str, float], lags: int,
                       level: float = 0.99) -> dict[str, ResidualTests]:
    """Residual tests of every finite free-run residual of ``split`` (keys ``experiment/output``)."""
    out = {}
    for name, rec in ev.records.get(split, {}).items():
        for j, o in enumerate(rec["outputs"]):
            e = rec["y"][:, j] - rec["y_sim"][:, j]
            if not np.all(np.isfinite(e)):
                continue
            out[f"{name}/{o}"] = residual_tests(e, rec["u"], lags=lags, level=level, sigma=sigma.get(o))
    return out


def noise_levels(experiments: Sequence[Experiment], options: EstimationOptions) -> tuple[dict[str, float], str]:
    """Noise σ per output: from ``options.noise_sigma``, else estimated from third differences of the data."""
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


def normalised_residuals(ev: SplitEvaluation, split: str, sigma: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Per experiment of ``split``: the (N, outputs) free-run residual divided by σ."""
    return {name: (rec["y"] - rec["y_sim"]) / np.array([sigma[o] for o in rec["outputs"]])[None, :]
            for name, rec in ev.records.get(split, {}).items()}


def total_q(tests: Mapping[str, ResidualTests]) -> float:
    """Σ Ljung–Box Q over the residuals (a reported whiteness summary)."""
    return float(sum(t.ljung_box_q for t in tests.values()))
