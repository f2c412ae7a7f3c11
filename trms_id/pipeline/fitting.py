"""One fit from a config: solve, held-out evaluation, verdict, run folder (``run_fit``)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..config import ColumnMap, DataSource, FitConfig, ParameterConfig, load_config
from ..integrators import IntegratorOptions
from ..models.base import Model
from ..params import ParameterSet
from .model_setup import model_from_config, apply_parameter_config, per_experiment_names, estimation_options
from .loading import SPLITS, LoadedData, check_data_support, continued_initial_state, load_data

log = logging.getLogger(__name__)


@dataclass
class FitOutcome:
    """What a fit produced: the run folder, the estimation result and the held-out evaluation."""

    folder: Path
    model: Model
    result: object
    evaluation: dict
    success: bool  # the solver's success (see ``status`` for the judgement of the fit)
    #: ``converged``, ``unreliable`` or ``failed`` (what status.json says)
    status: str = "converged"
    #: the judgement (training findings of the estimator plus the held-out checks)
    diagnostics: object = None


def evaluate(model: Model, params: ParameterSet, loaded: LoadedData, result=None,
             integrator: IntegratorOptions | None = None, options=None,
             per_experiment: Sequence[str] = (), estimate_x0: bool = True) -> dict:
    """Free-run MSE/NRMSE per split, experiment and output, with what each held-out record needed.

    Training experiments start from their fitted initial states (and use their own values of
    per-experiment parameters). Held-out experiments: with ``estimate_x0`` their estimated initial
    states (``x0_free``) and per-experiment parameters are fitted to their own data with every
    other parameter fixed at ``params`` (an initial-state-only problem, like MATLAB ``compare``
    with estimated initial conditions), so one noisy first sample does not offset the whole free
    run; states not estimated start from the measured first sample or the defaults. If that fit
    fails, the experiment starts from the first measured sample and per-experiment parameters take
    ``params`` (the mean of the training values); the record's ``note`` says so. ``options``
    (EstimationOptions; output weights should be the training ones) configure that fit.

    Each record also holds ``diverged`` (the free run is not finite or leaves the measured range by
    far, :func:`trms_id.estimation.diagnostics.diverged`), ``mse_constant`` (MSE of the training
    mean of each output on this record) and, for held-out records, ``parameter_estimates`` of the
    per-experiment parameters fitted on them (value, standard error, interval).
    """
    from ..estimation import free_run, metrics
    from ..estimation.diagnostics import diverged

    fits = {e.name: e for e in result.experiments} if result is not None else {}
    means = _training_means(loaded)
    out: dict = {}
    runs: dict = {}  # free runs so far, for experiments that continue one (continue_from)
    for split in SPLITS:
        out[split] = {}
        for exp in loaded.experiments.get(split, []):
            p_exp, x0, source, sim, note, estimates = params, exp.x0, "data", None, None, {}
            if split == "train" and exp.name in fits:
                fit = fits[exp.name]
                x0, source, sim = dict(fit.x0), "fitted", fit.free_run  # the estimator's own free run
                if fit.parameters:
                    p_exp = params.with_values({k: e.value for k, e in fit.parameters.items()})
            elif exp.name in getattr(loaded, "continuations", {}):
                x0 = continued_initial_state(model, params, loaded, exp.name, runs, integrator)
                source = f"continued from {loaded.continuations[exp.name].previous}"
            elif estimate_x0 and (per_experiment or exp.free_states(model)):
                held, note = _fit_held_out(model, params, exp, integrator, options, per_experiment)
                if held is not None:
                    x0, p_exp, sim, estimates = held
                    source = "estimated"
            y_sim = None
            if sim is None:
                try:
                    sim = free_run(model, exp, p_exp, x0, integrator)
                except Exception as exc:  # a free run that cannot be simulated is a diverged record, not a crash
                    log.warning("free run of %s failed: %s", exp.name, exc)
                    note = ((note + "; ") if note else "") + f"free run failed ({type(exc).__name__}: {exc})"
            if sim is not None:
                runs[exp.name] = sim
                y_sim = np.column_stack([sim[o] for o in exp.outputs])
            else:
                y_sim = np.full(exp.y.shape, np.nan)
            out[split][exp.name] = {"metrics": metrics(exp.y, y_sim, exp.outputs), "t": exp.t,
                                    "y": exp.y, "y_sim": y_sim, "outputs": exp.outputs,
                                    "x0": {k: float(v) for k, v in x0.items()}, "x0_source": source,
                                    "parameters": {n: float(p_exp[n].value) for n in per_experiment},
                                    "parameter_estimates": estimates,
                                    "diverged": diverged(exp.y, y_sim), "note": note,
                                    "mse_constant": {o: float(np.mean((exp.y[:, j] - means[o]) ** 2))
                                                     for j, o in enumerate(exp.outputs) if o in means}}
    return out


def _training_means(loaded: LoadedData) -> dict[str, float]:
    """Mean of each output over the training records (the constant trivial predictor)."""
    cols: dict[str, list[np.ndarray]] = {}
    for exp in loaded.experiments.get("train", []):
        for j, o in enumerate(exp.outputs):
            cols.setdefault(o, []).append(exp.y[:, j])
    return {o: float(np.mean(np.concatenate(v))) for o, v in cols.items() if v}


def _fit_held_out(model: Model, params: ParameterSet, exp, integrator, options, per_experiment):
    """((x0, parameters, free run, per-experiment estimates) or None, note) of a held-out experiment.

    The initial-state (+ per-experiment parameter) fit; None with a note saying why when it cannot
    be set up or fails (the record then starts from its first sample).
    """
    from ..errors import EstimationError
    from ..estimation import EstimationOptions, EstimationProblem, UncertaintyOptions

    fixed = params
    for p in params:
        fixed = fixed.updated(p.name, vary=p.name in per_experiment)
    opts = EstimationOptions() if options is None else options
    # One start: the parameters are known, only a few states (and offsets) are fitted; Gauss–Newton
    # intervals are enough for the per-experiment values of a held-out record.
    opts = replace(opts, multistart=1, uncertainty=UncertaintyOptions(method="gauss_newton"),
                   **({"integrator": integrator} if integrator is not None else {}))
    try:
        res = EstimationProblem(model, exp, fixed, opts, per_experiment, judge_step=False).solve()
    except EstimationError as exc:
        log.warning("held-out initial-state fit of %s could not be set up: %s", exp.name, exc)
        return None, f"held-out initial-state fit could not be set up ({exc}); starting from the first sample"
    if not res.success:
        log.warning("held-out initial-state fit of %s failed (%s); starting from the first sample",
                    exp.name, res.status)
        return None, f"held-out initial-state fit failed ({res.status}); starting from the first sample"
    fit = res.experiments[0]
    p_exp = params.with_values({k: e.value for k, e in fit.parameters.items()}) if fit.parameters else params
    estimates = {k: {"value": e.value, "stderr": e.stderr, "interval95": e.interval95, "unit": e.unit,
                     "at_bound": e.at_bound} for k, e in fit.parameters.items()}
    return (dict(fit.x0), p_exp, fit.free_run, estimates), None


def held_out_findings(evaluation: dict) -> list:
    """Warnings for held-out records: diverged free runs, fallbacks, no better than the training mean."""
    from ..estimation.diagnostics import DIVERGED_RANGE_MULTIPLE, Finding

    out = []
    for split in ("validation", "test"):
        for name, rec in evaluation.get(split, {}).items():
            if rec.get("diverged"):
                worst = float(np.nanmax(np.abs(rec["y_sim"]))) if np.any(np.isfinite(rec["y_sim"])) else math.nan
                out.append(Finding("held_out_diverged", "warning", name,
                                   f"{split} record {name}: the free run diverges (largest |output| {worst:.4g}, "
                                   f"not finite or beyond {DIVERGED_RANGE_MULTIPLE:g}× the measured range); its MSE "
                                   f"is shown apart and the split MSE is given with and without it"))
            if rec.get("note"):
                out.append(Finding("held_out_fallback", "warning", name, f"{split} record {name}: {rec['note']}"))
            for o, m in rec["metrics"].items():
                mc = rec.get("mse_constant", {}).get(o)
                if not rec.get("diverged") and mc is not None and math.isfinite(m["mse"]) and m["mse"] >= mc:
                    out.append(Finding("held_out_not_explained", "warning", f"{name}.{o}",
                                       f"{split} record {name}, output {o}: free-run MSE {m['mse']:.4g} is no better "
                                       f"than the training mean (MSE {mc:.4g})"))
    return out


def fit_verdict(result, evaluation: dict):
    """The judgement of a finished fit: the estimator's diagnostics plus the held-out checks.

    Returns ``(status, message, diagnostics)`` with status ``converged``, ``unreliable`` or ``failed``.
    """
    from ..estimation.diagnostics import FitDiagnostics

    diag = result.diagnostics if result.diagnostics is not None else FitDiagnostics(bool(result.success))
    diag = diag.with_findings(held_out_findings(evaluation))
    status = diag.status
    message = str(result.message)
    if status == "unreliable":
        message = f"the solver reported success ({result.message}) but the fit is unreliable: " + \
                  "; ".join(diag.problems)
    return status, message, diag


def run_fit(config: FitConfig | str | Path, out: Path | None = None,
            progress: Callable | None = None) -> FitOutcome:
    """Run a whole fit; the run folder is written even when the solver fails.

    Everything the config and the data can be checked for is checked before the run folder is
    created (a ConfigError / DataError then leaves nothing behind). From the moment the folder
    exists, every way out — converged, failed, an error, an interrupt — leaves ``status.json`` with a
    final status (:func:`trms_id.reporting.run_folder.run_status`).
    """
    from ..estimation import EstimationProblem
    from ..reporting.fit_report import write_fit_outputs
    from ..reporting.run_folder import create_run_folder, run_status, write_yaml

    cfg = config if isinstance(config, FitConfig) else load_config(config)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    per_experiment = per_experiment_names(params, cfg.parameters)
    loaded = load_data(cfg, model)
    data_notes = check_data_support(cfg, model, params, loaded, per_experiment)
    options = estimation_options(cfg)
    problem = EstimationProblem(model, loaded.experiments["train"], params, options,
                                per_experiment)  # validates inputs
    folder = create_run_folder(*default_run_folder(cfg, out))
    with run_status(folder) as status:
        for note in data_notes:  # logged before the folder existed
            status.warn(note)
        write_yaml(folder / "config.resolved.yaml", resolved_config(cfg, model, params))
        result = problem.solve(progress=progress)
        fitted = result.parameters
        # Held-out initial-state fits weight the outputs as training did.
        evaluation = evaluate(model, fitted, loaded, result, options.integrator,
                              replace(options, output_weights=problem.output_weights()), per_experiment)
        final, message, diagnostics = fit_verdict(result, evaluation)
        write_fit_outputs(folder, cfg, model, result, evaluation, loaded, diagnostics)
        for w in diagnostics.warnings:
            status.warn(w)
        status.finish(final, message, problems=diagnostics.problems, starts_at_best=diagnostics.starts_at_best,
                      n_starts=diagnostics.n_starts, uncertainty=result.uncertainty_method)
    return FitOutcome(folder, model, result, evaluation, bool(result.success), final, diagnostics)


def default_run_folder(cfg: FitConfig, out: Path | None, suffix: str = "") -> tuple[Path, str]:
    """(folder, what named it): ``out`` (--out), else ``report.folder``, else ``./runs/<name><suffix>``."""
    if out is not None:
        return Path(out), "--out"
    if cfg.report.folder is not None:
        return cfg.report.folder, "report.folder"
    return Path.cwd() / "runs" / f"{cfg.name}{suffix}", f"name (the default run folder ./runs/{cfg.name}{suffix})"


def _column_dict(c: ColumnMap) -> dict:
    """A column mapping as the config writes it (only non-default fields)."""
    return {"column": c.column, **({"unit": c.unit} if c.unit else {}),
            **({"scale": c.scale} if c.scale != 1.0 else {}),
            **({"offset": c.offset} if c.offset != 0.0 else {}),
            **({"derivative": c.derivative.to_config()} if c.derivative is not None else {})}


def resolved_config(cfg: FitConfig, model: Model, params: ParameterSet) -> dict:
    """The config as run: model structure, every parameter with bounds, data paths made absolute."""
    def src(s: DataSource) -> dict:
        d: dict = {"file": str(s.path)} if s.path is not None else {"measured": s.measured}
        if s.name:
            d["name"] = s.name
        if s.columns:
            d["columns"] = {k: _column_dict(c) for k, c in s.columns.items()}
        if s.window != (None, None):
            d["window"] = list(s.window)
        if s.resample is not None:
            d["resample"] = s.resample
        if s.x0:
            d["x0"] = dict(s.x0)
        if s.max_gap is not None or s.gaps != "refuse":
            d["resample"] = {"dt": s.resample, **({"max_gap": s.max_gap} if s.max_gap is not None else {}),
                             "gaps": s.gaps}
        if s.import_raw:
            d["import"] = dict(s.import_raw)
        if s.inputs:
            d["inputs"] = {k: c.to_config() for k, c in s.inputs.items()}
        if s.continue_from:
            d["continue_from"] = s.continue_from
        return d

    def bound(v: float):
        return v if math.isfinite(v) else (".inf" if v > 0 else "-.inf")

    data: dict = {k: [src(s) for s in v] for k, v in cfg.data.splits().items() if v}
    if cfg.data.outputs:
        data["outputs"] = list(cfg.data.outputs)
    if cfg.data.columns:
        data["columns"] = {k: _column_dict(c) for k, c in cfg.data.columns.items()}
    if cfg.data.inputs:
        data["inputs"] = {k: c.to_config() for k, c in cfg.data.inputs.items()}
    e = cfg.estimation
    return {
        "name": cfg.name,
        "model": {**cfg.model.to_dict(), "terms": model.structure.get("terms", {})},
        "parameters": {p.name: {"value": p.value, "lower": bound(p.lower), "upper": bound(p.upper),
                                "vary": p.vary, "unit": p.unit,
                                **({"per_experiment": True} if cfg.parameters.get(p.name, ParameterConfig()).per_experiment
                                   else {})} for p in params},
        "data": data,
        "estimation": {"method": e.method, "shooting_interval": e.shooting_interval,
                       "integrator": dict(e.integrator), "initial_states": dict(e.initial_states),
                       **({"output_weights": dict(e.output_weights)} if e.output_weights else {}),
                       **({"noise_sigma": dict(e.noise_sigma)} if e.noise_sigma else {}),
                       "hessian": e.hessian, "tol": e.tol, "max_iter": e.max_iter,
                       "linear_solver": e.linear_solver, "multistart": e.multistart, "seed": e.seed,
                       "init_nodes": e.init_nodes, "fallback": e.fallback, "on_stall": e.on_stall,
                       "exact_max_gap": e.exact_max_gap, "compile": e.compile,
                       "uncertainty": estimation_options(cfg).uncertainty.to_dict(),
                       **({"state_bounds": {k: dict(v) for k, v in e.state_bounds.items()}} if e.state_bounds else {})},
        **({"discovery": dict(cfg.discovery)} if cfg.discovery else {}),
    }
