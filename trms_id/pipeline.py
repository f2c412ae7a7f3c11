"""Config → data → model → estimation problem → solve → evaluation → run folder."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from .config import ColumnMap, DataSource, FitConfig, ModelConfig, ParameterConfig, load_config
from .data import Dataset, read_dataset
from .differentiate import derivative_unit, differentiate
from .errors import ConfigError, DataError, ModelError
from .integrators import IntegratorOptions
from .models.base import Model
from .models.registry import build_model, load_system_file
from .params import ParameterSet
from .data.units import known_units, to_si

log = logging.getLogger(__name__)

SPLITS = ("train", "validation", "test")


# --- model and parameters ----------------------------------------------------------------

def model_from_config(mc: ModelConfig) -> Model:
    """Build the configured model (registry name or user file) with its terms and options."""
    system = load_system_file(mc.file) if mc.file is not None else mc.name
    return build_model(system, terms=mc.terms, add=mc.add, options=mc.options)


def apply_parameter_config(params: ParameterSet, overrides: Mapping[str, ParameterConfig],
                           model_name: str = "model") -> ParameterSet:
    """Model parameters with the config's overrides; every inconsistency names ``parameters.<name>``."""
    out = params
    for name, pc in overrides.items():
        path = f"parameters.{name}"
        if name not in out:
            raise ConfigError(f"{path}: model {model_name} has no parameter {name!r} "
                              f"(parameters: {', '.join(out.names)})")
        cur = out[name]
        if pc.unit is not None:
            # Parameter units are compound (N·m·s/rad, ...): the config may restate the model's unit as a
            # check, but values are always in the model's SI units, so any other unit is an error.
            if pc.unit != cur.unit:
                raise ConfigError(f"{path}.unit: the model's unit is {cur.unit!r}, the config says {pc.unit!r}; "
                                  "parameters are given in the model's SI units")
        value = cur.value if pc.value is None else pc.value
        lower = cur.lower if pc.lower is None else pc.lower
        upper = cur.upper if pc.upper is None else pc.upper
        if not lower < upper and not (lower == upper == value):
            raise ConfigError(f"{path}: lower ({lower:g}) must be < upper ({upper:g})")
        if not lower <= value <= upper:
            raise ConfigError(f"{path}: value {value:g} outside its bounds [{lower:g}, {upper:g}]")
        try:
            out = out.updated(name, value=value, lower=lower, upper=upper,
                              vary=cur.vary if pc.vary is None else pc.vary,
                              scale=cur.scale if pc.scale is None else pc.scale)
        except ModelError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    if not out.free():
        raise ConfigError("parameters: no parameter is free (vary: true) — nothing to estimate")
    return out


def per_experiment_names(params: ParameterSet, overrides: Mapping[str, ParameterConfig]) -> tuple[str, ...]:
    """Parameters marked ``per_experiment: true``; each must be free after the overrides."""
    names = tuple(n for n, pc in overrides.items() if pc.per_experiment)
    for n in names:
        if n not in params:
            raise ConfigError(f"parameters.{n}.per_experiment: the model has no parameter {n!r}")
        if not params[n].vary:
            raise ConfigError(f"parameters.{n}.per_experiment: the parameter is fixed (vary: false); only a free "
                              "parameter can be estimated per experiment")
    return names


# --- data ----------------------------------------------------------------------------------

def load_source(src: DataSource, defaults: Mapping[str, ColumnMap], needed: Mapping[str, str], where: str) -> Dataset:
    """Read one configured dataset and map its columns to model signals in SI units.

    ``needed`` maps each model signal to the model's unit for it; a column whose recorded unit
    converts to a different SI unit (metres where the model wants radians) is a DataError.
    """
    if src.path is not None:
        raw = read_dataset(src.path)
    else:
        from .data.measured import load_measured  # only configs with measured data need the manifest

        raw = load_measured(src.measured)
    mapping = {**defaults, **src.columns}
    unknown = [k for k in src.columns if k not in needed]
    if unknown:
        raise ConfigError(f"{where}.columns.{unknown[0]}: not an input or measured output of the model "
                          f"(signals: {', '.join(needed)})")
    signals: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for name in needed:
        cm = mapping.get(name, ColumnMap(column=name))
        if cm.column not in raw.signals:
            raise DataError(f"{where}: dataset {raw.name} has no column {cm.column!r} for signal {name!r} "
                            f"(columns: {', '.join(raw.names)})")
        values = raw[cm.column] * cm.scale + cm.offset
        recorded = cm.unit or raw.units.get(cm.column)
        if recorded is not None:
            si_unit, factor = to_si(recorded, f"{where}.columns.{name}.unit")
            if cm.derivative is not None:  # d/dt of the column: rad -> rad/s, m -> m/s
                si_unit = derivative_unit(si_unit)
            model_unit = needed[name]
            if model_unit in known_units() and to_si(model_unit)[0] != si_unit:
                raise DataError(f"{where}: column {cm.column!r} of {raw.name} is in {recorded!r} but model signal "
                                f"{name!r} is in {model_unit!r}; set {where}.columns.{name}.unit")
            values = values * factor
            units[name] = si_unit
        if cm.derivative is not None:
            # on the full record, before window/resample, so the ends of a window get central differences too
            values = differentiate(raw.t, values, cm.derivative, f"{where}.columns.{name}.derivative")
        signals[name] = values
    ds = Dataset(src.label, raw.t, signals, units, {**raw.meta, "source": str(src.path or src.measured)})
    if src.window != (None, None):
        try:
            ds = ds.window(*src.window)
        except DataError as exc:
            raise DataError(f"{where}.window: {exc}") from None
    if src.resample is not None:
        ds = _resample(ds, src.resample, where)
    return ds


def _resample(ds: Dataset, dt: float, where: str) -> Dataset:
    """Resample to step ``dt``: decimation when dt is a multiple of the recorded step, else linear interpolation."""
    ratio = dt / ds.dt
    if ratio < 1 - 1e-9:
        raise ConfigError(f"{where}.resample: {dt:g} s is finer than the recorded step {ds.dt:g} s")
    k = round(ratio)
    if abs(ratio - k) < 1e-6:
        idx = np.arange(0, ds.n, k)
        return Dataset(ds.name, ds.t[idx], {n: v[idx] for n, v in ds.signals.items()}, ds.units,
                       {**ds.meta, "resampled": dt})
    t = np.arange(ds.t[0], ds.t[-1] + 1e-12, dt)
    return Dataset(ds.name, t, {n: np.interp(t, ds.t, v) for n, v in ds.signals.items()}, ds.units,
                   {**ds.meta, "resampled": dt})


def measured_outputs(cfg: FitConfig, model: Model) -> tuple[str, ...]:
    outputs = cfg.data.outputs or model.output_names
    unknown = [o for o in outputs if o not in model.output_names]
    if unknown:
        raise ConfigError(f"data.outputs: model {model.name} has no output {unknown[0]!r} "
                          f"(outputs: {', '.join(model.output_names)})")
    return tuple(outputs)


def initial_state_spec(cfg: FitConfig, model: Model, ds: Dataset, src: DataSource,
                       outputs: Sequence[str]) -> tuple[dict[str, float], tuple[str, ...]]:
    """Initial values and the names of estimated initial states for one experiment.

    Modes per state (``estimation.initial_states``): ``estimate`` (free; guess from the data when
    the state is measured), ``data`` (fixed at the first measured sample), ``fixed`` (fixed at the
    model default or ``x0`` of the data entry), or a number (fixed at it). ``default`` sets the rest.
    """
    modes = dict(cfg.estimation.initial_states)
    default = modes.pop("default", "estimate")
    unknown = [k for k in modes if k not in model.state_names]
    if unknown:
        raise ConfigError(f"estimation.initial_states.{unknown[0]}: model {model.name} has no state "
                          f"{unknown[0]!r} (states: {', '.join(model.state_names)})")
    bad = [k for k in src.x0 if k not in model.state_names]
    if bad:
        raise ConfigError(f"data: x0.{bad[0]}: model {model.name} has no state {bad[0]!r}")
    x0: dict[str, float] = {}
    free: list[str] = []
    for s in model.states:
        mode = modes.get(s.name, default)
        measured = s.name in outputs and s.name in ds.signals
        if isinstance(mode, (int, float)) and not isinstance(mode, bool):
            x0[s.name] = float(mode)
            continue
        if s.name in src.x0:
            x0[s.name] = src.x0[s.name]
        elif measured:
            x0[s.name] = float(ds[s.name][0])
        else:
            x0[s.name] = s.initial
        if mode == "data" and not measured:
            raise ConfigError(f"estimation.initial_states.{s.name}: 'data' needs {s.name} among the measured "
                              "outputs")
        if mode == "estimate":
            free.append(s.name)
    return x0, tuple(free)


@dataclass
class LoadedData:
    """Datasets and estimation experiments for every split."""

    datasets: dict[str, list[Dataset]] = field(default_factory=dict)
    experiments: dict[str, list] = field(default_factory=dict)


def load_data(cfg: FitConfig, model: Model) -> LoadedData:
    from .estimation import Experiment

    outputs = measured_outputs(cfg, model)
    needed = {n: model.signal(n).unit for n in tuple(model.input_names) + outputs}
    unknown = [k for k in cfg.data.columns if k not in needed]
    if unknown:
        raise ConfigError(f"data.columns.{unknown[0]}: not an input or measured output of the model "
                          f"(signals: {', '.join(needed)})")
    for key in ("output_weights", "noise_sigma"):
        bad = [k for k in getattr(cfg.estimation, key) if k not in outputs]
        if bad:
            raise ConfigError(f"estimation.{key}.{bad[0]}: not a measured output (outputs: {', '.join(outputs)})")
    from .errors import EstimationError
    from .estimation.options import resolve_state_bounds
    try:
        resolve_state_bounds(model, cfg.estimation.state_bounds, "estimation")
    except EstimationError as exc:
        raise ConfigError(str(exc)) from None
    loaded = LoadedData()
    for split, sources in cfg.data.splits().items():
        loaded.datasets[split] = []
        loaded.experiments[split] = []
        for i, src in enumerate(sources):
            where = f"data.{split}[{i}]"
            ds = load_source(src, cfg.data.columns, needed, where)
            x0, free = initial_state_spec(cfg, model, ds, src, outputs)
            exp = Experiment(name=ds.name, t=ds.t, u=ds.columns(model.input_names), y=ds.columns(outputs),
                             outputs=outputs, x0=x0, x0_free=free)
            loaded.datasets[split].append(ds)
            loaded.experiments[split].append(exp)
    return loaded


# --- estimation ------------------------------------------------------------------------------

def estimation_options(cfg: FitConfig):
    from .estimation import EstimationOptions

    e = cfg.estimation
    try:
        integ = IntegratorOptions.from_mapping(e.integrator, "estimation.integrator")
    except ModelError as exc:
        raise ConfigError(str(exc)) from None
    return EstimationOptions(method=e.method, shooting_interval=e.shooting_interval, integrator=integ,
                             hessian=e.hessian, output_weights=dict(e.output_weights),
                             noise_sigma=dict(e.noise_sigma), tol=e.tol, max_iter=e.max_iter,
                             linear_solver=e.linear_solver, multistart=e.multistart, seed=e.seed,
                             init_nodes=e.init_nodes, state_bounds=dict(e.state_bounds), fallback=e.fallback,
                             on_stall=e.on_stall, exact_max_gap=e.exact_max_gap, compile=e.compile)


@dataclass
class FitOutcome:
    """What a fit produced: the run folder, the estimation result and the held-out evaluation."""

    folder: Path
    model: Model
    result: object
    evaluation: dict
    success: bool


def evaluate(model: Model, params: ParameterSet, loaded: LoadedData, result=None,
             integrator: IntegratorOptions | None = None, options=None,
             per_experiment: Sequence[str] = (), estimate_x0: bool = True) -> dict:
    """Free-run MSE/NRMSE per split, experiment and output.

    Training experiments start from their fitted initial states (and use their own values of
    per-experiment parameters). Held-out experiments: with ``estimate_x0`` their estimated initial
    states (``x0_free``) and per-experiment parameters are fitted to their own data with every
    other parameter fixed at ``params`` (an initial-state-only problem, like MATLAB ``compare``
    with estimated initial conditions), so one noisy first sample does not offset the whole free
    run; states not estimated start from the measured first sample or the defaults. If that fit
    fails, the experiment starts from the first measured sample and per-experiment parameters take
    ``params`` (the mean of the training values). ``options`` (EstimationOptions; output weights
    should be the training ones) configure that fit.
    """
    from .estimation import free_run, metrics

    fits = {e.name: e for e in result.experiments} if result is not None else {}
    out: dict = {}
    for split in SPLITS:
        out[split] = {}
        for exp in loaded.experiments.get(split, []):
            p_exp, x0, source, sim = params, exp.x0, "data", None
            if split == "train" and exp.name in fits:
                fit = fits[exp.name]
                x0, source, sim = dict(fit.x0), "fitted", fit.free_run  # the estimator's own free run
                if fit.parameters:
                    p_exp = params.with_values({k: e.value for k, e in fit.parameters.items()})
            elif estimate_x0 and (per_experiment or exp.free_states(model)):
                held = _fit_held_out(model, params, exp, integrator, options, per_experiment)
                if held is not None:
                    x0, p_exp, sim = held
                    source = "estimated"
            if sim is None:
                sim = free_run(model, exp, p_exp, x0, integrator)
            y_sim = np.column_stack([sim[o] for o in exp.outputs])
            out[split][exp.name] = {"metrics": metrics(exp.y, y_sim, exp.outputs), "t": exp.t,
                                    "y": exp.y, "y_sim": y_sim, "outputs": exp.outputs,
                                    "x0": {k: float(v) for k, v in x0.items()}, "x0_source": source,
                                    "parameters": {n: float(p_exp[n].value) for n in per_experiment}}
    return out


def _fit_held_out(model: Model, params: ParameterSet, exp, integrator, options, per_experiment):
    """(x0, parameters, free run) of a held-out experiment from an initial-state (+ per-experiment parameter)
    fit, or None when that fit cannot be set up or fails."""
    from .errors import EstimationError
    from .estimation import EstimationOptions, EstimationProblem

    fixed = params
    for p in params:
        fixed = fixed.updated(p.name, vary=p.name in per_experiment)
    opts = EstimationOptions() if options is None else options
    # One start: the parameters are known, only a few states (and offsets) are fitted.
    opts = replace(opts, multistart=1, **({"integrator": integrator} if integrator is not None else {}))
    try:
        res = EstimationProblem(model, exp, fixed, opts, per_experiment).solve()
    except EstimationError as exc:
        log.warning("held-out initial-state fit of %s could not be set up: %s", exp.name, exc)
        return None
    if not res.success:
        log.warning("held-out initial-state fit of %s failed (%s); starting from the first sample",
                    exp.name, res.status)
        return None
    fit = res.experiments[0]
    p_exp = params.with_values({k: e.value for k, e in fit.parameters.items()}) if fit.parameters else params
    return dict(fit.x0), p_exp, fit.free_run


def run_fit(config: FitConfig | str | Path, out: Path | None = None,
            progress: Callable | None = None) -> FitOutcome:
    """Run a whole fit; the run folder is written even when the solver fails."""
    from .estimation import EstimationProblem
    from .reporting.fit_report import write_fit_outputs
    from .reporting.run_folder import create_run_folder, write_status, write_yaml

    cfg = config if isinstance(config, FitConfig) else load_config(config)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    per_experiment = per_experiment_names(params, cfg.parameters)
    loaded = load_data(cfg, model)
    options = estimation_options(cfg)
    problem = EstimationProblem(model, loaded.experiments["train"], params, options,
                                per_experiment)  # validates inputs
    folder = create_run_folder(out or cfg.report.folder or Path.cwd() / "runs" / cfg.name)
    write_yaml(folder / "config.resolved.yaml", resolved_config(cfg, model, params))
    write_status(folder, "running")
    try:
        result = problem.solve(progress=progress)
    except Exception as exc:
        write_status(folder, "error", f"{type(exc).__name__}: {exc}")
        raise
    fitted = result.parameters
    # Held-out initial-state fits weight the outputs as training did.
    evaluation = evaluate(model, fitted, loaded, result, options.integrator,
                          replace(options, output_weights=problem.output_weights()), per_experiment)
    write_fit_outputs(folder, cfg, model, result, evaluation, loaded)
    write_status(folder, "converged" if result.success else "failed", str(result.message))
    return FitOutcome(folder, model, result, evaluation, bool(result.success))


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
        return d

    def bound(v: float):
        return v if math.isfinite(v) else (".inf" if v > 0 else "-.inf")

    data: dict = {k: [src(s) for s in v] for k, v in cfg.data.splits().items() if v}
    if cfg.data.outputs:
        data["outputs"] = list(cfg.data.outputs)
    if cfg.data.columns:
        data["columns"] = {k: _column_dict(c) for k, c in cfg.data.columns.items()}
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
                       **({"state_bounds": {k: dict(v) for k, v in e.state_bounds.items()}} if e.state_bounds else {})},
    }


# --- comparing fitted runs --------------------------------------------------------------------

@dataclass
class FittedRun:
    folder: Path
    config: FitConfig
    model: Model
    parameters: ParameterSet


def load_run(folder: str | Path) -> FittedRun:
    """A run folder's model with its fitted parameter values (from config.resolved.yaml and result.json)."""
    import json

    from .config import parse_config
    import yaml

    folder = Path(folder)
    cfg_path, res_path = folder / "config.resolved.yaml", folder / "result.json"
    for p in (cfg_path, res_path):
        if not p.is_file():
            raise ConfigError(f"{folder}: not a finished run folder ({p.name} missing)")
    try:
        raw = yaml.safe_load(cfg_path.read_text(encoding="utf-8"))
        result = json.loads(res_path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{folder}: unreadable run files: {exc}") from None
    cfg = parse_config(raw, cfg_path)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    values = {r["name"]: r["value"] for r in result.get("parameters", []) if r.get("value") is not None}
    try:
        params = params.with_values(values)
    except ModelError as exc:
        raise ConfigError(f"{res_path}: {exc}") from None
    return FittedRun(folder, cfg, model, params)


def compare_runs(folders: Sequence[str | Path], data_files: Sequence[str | Path] | None = None,
                 labels: Sequence[str] | None = None) -> tuple[dict, dict]:
    """Free-run MSE of each fitted run on the same data.

    Returns ``(table, details)`` where ``table[label][output]`` is the MSE averaged over the
    evaluation experiments and ``details[label][experiment][output]`` the per-experiment metrics.
    """
    runs = [load_run(f) for f in folders]
    if labels and len(labels) != len(runs):
        raise ConfigError(f"--labels: {len(labels)} labels for {len(runs)} runs")
    names = list(labels) if labels else _unique_labels([r.model.name for r in runs])
    table: dict = {}
    details: dict = {}
    for label, run in zip(names, runs):
        if data_files:
            sources = tuple(DataSource(path=Path(f).resolve()) for f in data_files)
        else:
            splits = run.config.data
            sources = splits.validation + splits.test or splits.train
        cfg = replace(run.config, data=replace(run.config.data, train=sources, validation=(), test=()))
        loaded = load_data(cfg, run.model)
        # Same integrator and weights as the run's own fit, so the comparison re-simulates what was fitted.
        opts = estimation_options(run.config)
        ev = evaluate(run.model, run.parameters, LoadedData(loaded.datasets, {"test": loaded.experiments["train"]}),
                      None, opts.integrator, opts, per_experiment_names(run.parameters, run.config.parameters))
        per: dict[str, list[float]] = {}
        details[label] = {}
        for name, rec in ev["test"].items():
            details[label][name] = rec["metrics"]
            for o, m in rec["metrics"].items():
                per.setdefault(o, []).append(m["mse"])
        table[label] = {o: float(np.mean(v)) for o, v in per.items()}
    return table, details


def _unique_labels(names: list[str]) -> list[str]:
    out = []
    for n in names:
        k, label = 1, n
        while label in out:
            k += 1
            label = f"{n} ({k})"
        out.append(label)
    return out


# --- simulation ---------------------------------------------------------------------------------

def run_simulate(config: str | Path, out: str | Path) -> Path:
    """Simulate as a simulation config says and write the canonical dataset; returns the CSV path."""
    from .config import load_simulation_config
    from .data import write_dataset
    from .data.synthetic import make_synthetic

    sc = load_simulation_config(config)
    model = model_from_config(sc.model)
    unknown = [k for k in sc.parameters if k not in model.parameters]
    if unknown:
        raise ConfigError(f"parameters.{unknown[0]}: model {model.name} has no parameter {unknown[0]!r}")
    try:
        integ = IntegratorOptions.from_mapping(sc.integrator, "integrator")
        model.parameters.with_values(dict(sc.parameters))
    except ModelError as exc:
        raise ConfigError(str(exc)) from None
    ds = make_synthetic(model, sc.experiment, inputs=sc.inputs, true_params=dict(sc.parameters),
                        x0=dict(sc.x0) or None, noise=sc.noise, seed=sc.seed, duration=sc.duration, dt=sc.dt,
                        decimate=sc.decimate, integrator=integ, name=sc.name)
    return write_dataset(ds, Path(out))


# --- regression on identified parameters ---------------------------------------------------------

@dataclass
class RegressOutcome:
    name: str
    report: object | None  # RegressionReport when compared
    diff: str = ""  # golden-file diff when updated
    golden_path: Path | None = None


def run_regress(configs: Sequence[str | Path], golden_dir: Path, work_dir: Path, update: bool = False,
                progress: Callable | None = None) -> list[RegressOutcome]:
    """Refit each config and compare with (or, with ``update``, rewrite) its golden file.

    With no configs, every golden file in ``golden_dir`` is checked with the config it records.
    """
    import json
    import os

    from .regression import compare_to_golden, golden_from_result, write_golden

    golden_dir = Path(golden_dir)
    if not configs:
        files = sorted(golden_dir.glob("*.json"))
        if not files:
            raise ConfigError(f"regress: no golden files in {golden_dir}; name configs to create them with --update")
        configs = []
        for f in files:
            try:
                configs.append((golden_dir / json.loads(f.read_text(encoding="utf-8"))["config"]).resolve())
            except (KeyError, json.JSONDecodeError) as exc:
                raise ConfigError(f"{f}: not a golden file ({exc})") from None
    outcomes = []
    for cfg_path in configs:
        cfg = load_config(cfg_path)
        golden_path = golden_dir / f"{cfg.name}.json"
        fit = run_fit(cfg, out=Path(work_dir) / cfg.name, progress=progress)
        doc = json.loads((fit.folder / "result.json").read_text(encoding="utf-8"))
        rel = Path(os.path.relpath(Path(cfg_path).resolve(), golden_dir.resolve())).as_posix()
        if update:
            old_tol = None
            if golden_path.is_file():
                old_tol = json.loads(golden_path.read_text(encoding="utf-8")).get("tolerance")
            diff = write_golden(golden_path, golden_from_result(cfg.name, rel, doc, old_tol))
            outcomes.append(RegressOutcome(cfg.name, None, diff, golden_path))
            continue
        if not golden_path.is_file():
            raise ConfigError(f"regress: no golden file {golden_path} for {cfg_path}; create it with --update")
        golden = json.loads(golden_path.read_text(encoding="utf-8"))
        outcomes.append(RegressOutcome(cfg.name, compare_to_golden(golden, doc), "", golden_path))
    return outcomes
