"""YAML fit configurations → validated, frozen config objects; errors name the YAML path."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from .differentiate import DerivativeSpec, parse_derivative
from .errors import ConfigError
from .data.units import to_si

INITIAL_STATE_MODES = ("estimate", "data", "fixed")
ESTIMATION_METHODS = ("multiple_shooting", "single_shooting")
HESSIANS = ("gauss-newton", "exact")


# --- small validation helpers --------------------------------------------------------------

def _mapping(v: Any, path: str) -> Mapping:
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise ConfigError(f"{path}: expected a mapping, got {type(v).__name__} {v!r}")
    for k in v:
        if not isinstance(k, str):
            raise ConfigError(f"{path}: keys must be strings, got {k!r}")
    return v


def _keys(d: Mapping, allowed: tuple[str, ...], path: str) -> None:
    unknown = [k for k in d if k not in allowed]
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown key (allowed: {', '.join(allowed)})")


_FLOAT_TEXT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _number(v: Any, path: str, *, positive: bool = False, allow_inf: bool = False) -> float:
    if isinstance(v, str) and v.strip().lower() in ("inf", "+inf", "-inf", ".inf", "-.inf", "+.inf"):
        v = float(v.strip().lower().replace(".", "")) if allow_inf else v
    elif isinstance(v, str) and _FLOAT_TEXT.match(v.strip()):
        # YAML 1.1 (PyYAML) reads 1.0e4 — no sign in the exponent — as a string; it is a number.
        v = float(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{path}: expected a number, got {v!r}")
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(f"{path}: expected a finite number, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{path}: must be positive, got {v!r}")
    return v


def _int(v: Any, path: str, *, minimum: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{path}: expected an integer, got {v!r}")
    if v < minimum:
        raise ConfigError(f"{path}: must be >= {minimum}, got {v}")
    return v


def _bool(v: Any, path: str) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{path}: expected true or false, got {v!r}")
    return v


def _str(v: Any, path: str, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(v, str) or not v:
        raise ConfigError(f"{path}: expected a non-empty string, got {v!r}")
    if choices is not None and v not in choices:
        raise ConfigError(f"{path}: {v!r} is not one of {', '.join(choices)}")
    return v


def _str_list(v: Any, path: str) -> tuple[str, ...]:
    if isinstance(v, str):
        return (v,)
    if not isinstance(v, (list, tuple)):
        raise ConfigError(f"{path}: expected a list of names, got {v!r}")
    return tuple(_str(x, f"{path}[{i}]") for i, x in enumerate(v))


# --- config objects ------------------------------------------------------------------------

@dataclass(frozen=True)
class ModelConfig:
    """Which model: a registry name or a user file, its term choices, extra terms and options."""

    name: str | None = None
    file: Path | None = None
    terms: Mapping[str, Any] = field(default_factory=dict)
    add: tuple[Mapping[str, Any], ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {}
        if self.name:
            d["name"] = self.name
        if self.file:
            d["file"] = str(self.file)
        if self.terms:
            d["terms"] = dict(self.terms)
        if self.add:
            d["add"] = [dict(a) for a in self.add]
        if self.options:
            d["options"] = dict(self.options)
        return d


@dataclass(frozen=True)
class ParameterConfig:
    """Overrides of one model parameter; ``None`` keeps the model's default."""

    value: float | None = None
    lower: float | None = None
    upper: float | None = None
    vary: bool | None = None
    scale: float | None = None
    unit: str | None = None
    # True: a separate decision variable per training experiment (the rest are shared); None = False
    per_experiment: bool | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class ColumnMap:
    """Where a model signal comes from in a file: column name and the unit it is recorded in."""

    column: str
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    derivative: DerivativeSpec | None = None  # use d/dt of the column (trms_id.differentiate)


@dataclass(frozen=True)
class ConstantInput:
    """A model input held at one value for a whole experiment (no column needed), in ``unit``."""

    value: float
    unit: str | None = None

    def to_config(self):
        return self.value if self.unit is None else {"value": self.value, "unit": self.unit}


@dataclass(frozen=True)
class DataSource:
    """One experiment: a canonical dataset file, a raw recording with an import spec, or a manifest dataset.

    ``import_spec`` (config key ``import``) makes ``path`` a raw file read by :mod:`trms_id.data.importer`
    when the config is loaded. ``resample`` is the grid step (s); ``max_gap``/``gaps`` say what a gap in a
    jittered record does. ``inputs`` holds constant inputs; ``continue_from`` names the experiment whose
    final state is this one's initial state (``"previous"``: the entry before it).
    """

    path: Path | None = None
    measured: str | None = None
    name: str | None = None
    columns: Mapping[str, ColumnMap] = field(default_factory=dict)
    window: tuple[float | None, float | None] = (None, None)
    resample: float | None = None
    x0: Mapping[str, float] = field(default_factory=dict)
    import_spec: Any = None  # trms_id.data.importer.ImportSpec
    import_raw: Mapping[str, Any] = field(default_factory=dict)  # the spec as written (for the run folder)
    max_gap: float | None = None
    gaps: str = "refuse"
    inputs: Mapping[str, ConstantInput] = field(default_factory=dict)
    continue_from: str | None = None

    @property
    def label(self) -> str:
        if self.name:
            return self.name
        if self.path is not None:
            return self.path.stem
        return str(self.measured)


@dataclass(frozen=True)
class DataConfig:
    train: tuple[DataSource, ...]
    validation: tuple[DataSource, ...] = ()
    test: tuple[DataSource, ...] = ()
    outputs: tuple[str, ...] = ()  # measured model outputs; empty = every model output
    columns: Mapping[str, ColumnMap] = field(default_factory=dict)  # defaults for every source
    inputs: Mapping[str, ConstantInput] = field(default_factory=dict)  # constant inputs of every source

    def splits(self) -> dict[str, tuple[DataSource, ...]]:
        return {"train": self.train, "validation": self.validation, "test": self.test}


@dataclass(frozen=True)
class EstimationConfig:
    method: str = "multiple_shooting"
    shooting_interval: int = 10
    integrator: Mapping[str, Any] = field(default_factory=lambda: {"method": "rk4", "substeps": 1})
    initial_states: Mapping[str, Any] = field(default_factory=lambda: {"default": "estimate"})
    output_weights: Mapping[str, float] = field(default_factory=dict)
    noise_sigma: Mapping[str, float] = field(default_factory=dict)
    hessian: str = "gauss-newton"
    tol: float = 1e-8
    max_iter: int = 200
    linear_solver: str = "mumps"
    multistart: int = 1
    seed: int = 0
    init_nodes: str = "data"
    #: physical state ranges {state: {"lower": .., "upper": ..}} added to / overriding the model's
    state_bounds: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    #: solve strategy (EstimationOptions.fallback / on_stall / exact_max_gap) and compiled intervals
    fallback: bool = True
    on_stall: str = "single_shooting"
    exact_max_gap: float = 1e-2
    compile: bool = False


@dataclass(frozen=True)
class ReportConfig:
    folder: Path | None  # None: ./runs/<config name>, decided when the run starts
    plots: bool = True
    title: str = ""


@dataclass(frozen=True)
class FitConfig:
    """A validated fit configuration; ``raw`` is the YAML as read (for the run folder)."""

    path: Path | None
    name: str
    model: ModelConfig
    parameters: Mapping[str, ParameterConfig]
    data: DataConfig
    estimation: EstimationConfig
    report: ReportConfig
    raw: Mapping[str, Any] = field(default_factory=dict)

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path is not None else Path.cwd()


# --- parsing -------------------------------------------------------------------------------

TOP_KEYS = ("name", "description", "model", "parameters", "data", "estimation", "report")


def read_yaml(path: str | Path) -> Any:
    """The YAML content of a config file; a missing, non-UTF-8 or malformed file is a ConfigError."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text: {exc}") from None


def load_config(path: str | Path) -> FitConfig:
    """Read and validate a fit config; relative paths resolve from the config file's folder."""
    return parse_config(read_yaml(path), Path(path))


def parse_config(raw: Any, path: Path | None = None) -> FitConfig:
    """Validate a config mapping (``path`` anchors relative paths and names the file in errors)."""
    where = path.name if path is not None else "config"
    raw = _mapping(raw, where)
    if not raw:
        raise ConfigError(f"{where}: the config is empty")
    _keys(raw, TOP_KEYS, "config")
    base = path.parent if path is not None else Path.cwd()
    name = _str(raw.get("name", path.stem if path is not None else "fit"), "name")
    if "model" not in raw:
        raise ConfigError("model: missing (a registry name, or a mapping with name/file)")
    if "data" not in raw:
        raise ConfigError("data: missing (at least data.train)")
    model = _parse_model(raw["model"], base)
    params = _parse_parameters(raw.get("parameters"))
    data = _parse_data(raw["data"], base)
    est = _parse_estimation(raw.get("estimation"))
    report = _parse_report(raw.get("report"), base, name)
    return FitConfig(path, name, model, params, data, est, report, dict(raw))


def _parse_model(v: Any, base: Path) -> ModelConfig:
    if isinstance(v, str):
        return ModelConfig(name=v)
    m = _mapping(v, "model")
    _keys(m, ("name", "file", "terms", "add", "options"), "model")
    if ("name" in m) == ("file" in m):
        raise ConfigError("model: give exactly one of 'name' (registry model) or 'file' (user model file)")
    file = None
    if "file" in m:
        file = (base / _str(m["file"], "model.file")).resolve()
        if not file.is_file():
            raise ConfigError(f"model.file: {file} does not exist")
    add = m.get("add", [])
    if not isinstance(add, list):
        raise ConfigError("model.add: expected a list of extra terms")
    for i, a in enumerate(add):
        _mapping(a, f"model.add[{i}]")
    return ModelConfig(
        name=_str(m["name"], "model.name") if "name" in m else None,
        file=file,
        terms=dict(_mapping(m.get("terms"), "model.terms")),
        add=tuple(dict(a) for a in add),
        options=dict(_mapping(m.get("options"), "model.options")),
    )


def _parse_parameters(v: Any) -> dict[str, ParameterConfig]:
    out = {}
    for pname, spec in _mapping(v, "parameters").items():
        path = f"parameters.{pname}"
        if isinstance(spec, (int, float)) and not isinstance(spec, bool):
            out[pname] = ParameterConfig(value=_number(spec, path))
            continue
        s = _mapping(spec, path)
        _keys(s, ("value", "lower", "upper", "vary", "fixed", "scale", "unit", "per_experiment"), path)
        if "vary" in s and "fixed" in s:
            raise ConfigError(f"{path}: give either vary or fixed, not both")
        vary = _bool(s["vary"], f"{path}.vary") if "vary" in s else (
            not _bool(s["fixed"], f"{path}.fixed") if "fixed" in s else None)
        pc = ParameterConfig(
            value=_number(s["value"], f"{path}.value") if "value" in s else None,
            lower=_number(s["lower"], f"{path}.lower", allow_inf=True) if "lower" in s else None,
            upper=_number(s["upper"], f"{path}.upper", allow_inf=True) if "upper" in s else None,
            vary=vary,
            scale=_number(s["scale"], f"{path}.scale", positive=True) if "scale" in s else None,
            unit=_str(s["unit"], f"{path}.unit") if "unit" in s else None,
            per_experiment=_bool(s["per_experiment"], f"{path}.per_experiment") if "per_experiment" in s else None,
        )
        if pc.per_experiment and pc.vary is False:
            raise ConfigError(f"{path}.per_experiment: the parameter is fixed (vary: false); only a free parameter "
                              "can be estimated per experiment")
        if pc.lower is not None and pc.upper is not None and not pc.lower < pc.upper:
            raise ConfigError(f"{path}: lower ({pc.lower:g}) must be < upper ({pc.upper:g})")
        out[pname] = pc
    return out


def _parse_columns(v: Any, path: str) -> dict[str, ColumnMap]:
    out = {}
    for sig, spec in _mapping(v, path).items():
        p = f"{path}.{sig}"
        if isinstance(spec, str):
            out[sig] = ColumnMap(column=spec)
            continue
        s = _mapping(spec, p)
        _keys(s, ("column", "unit", "scale", "offset", "derivative"), p)
        unit = _str(s["unit"], f"{p}.unit") if "unit" in s else None
        if unit is not None:
            to_si(unit, f"{p}.unit")
        out[sig] = ColumnMap(
            column=_str(s.get("column", sig), f"{p}.column"),
            unit=unit,
            scale=_number(s.get("scale", 1.0), f"{p}.scale"),
            offset=_number(s.get("offset", 0.0), f"{p}.offset"),
            derivative=parse_derivative(s.get("derivative"), f"{p}.derivative"),
        )
    return out


SOURCE_KEYS = ("file", "measured", "name", "columns", "window", "resample", "x0", "import", "inputs",
               "continue_from")


def _parse_constants(v: Any, path: str) -> dict[str, ConstantInput]:
    """``{Omega_x: 0.0}`` or ``{Omega_x: {value: 5, unit: deg/s}}`` → constant inputs."""
    out = {}
    for name, spec in _mapping(v, path).items():
        p = f"{path}.{name}"
        if isinstance(spec, Mapping):
            _keys(spec, ("value", "unit"), p)
            if "value" not in spec:
                raise ConfigError(f"{p}.value: missing (the constant value of input {name!r})")
            unit = _str(spec["unit"], f"{p}.unit") if "unit" in spec else None
            if unit is not None:
                to_si(unit, f"{p}.unit")
            out[name] = ConstantInput(_number(spec["value"], f"{p}.value"), unit)
        else:
            out[name] = ConstantInput(_number(spec, p))
    return out


def _parse_resample(v: Any, path: str) -> tuple[float, float | None, str]:
    from .data.importer import parse_resample

    r = parse_resample(v, path)
    return r.dt, r.max_gap, r.gaps


def _parse_source(v: Any, path: str, base: Path, import_defaults: Mapping | None = None) -> DataSource:
    if isinstance(v, str):
        v = {"file": v}
    s = _mapping(v, path)
    _keys(s, SOURCE_KEYS, path)
    if ("file" in s) == ("measured" in s):
        raise ConfigError(f"{path}: give exactly one of 'file' (a dataset or raw recording) or 'measured' "
                          "(a manifest name)")
    file = None
    if "file" in s:
        file = (base / _str(s["file"], f"{path}.file")).resolve()
        if not file.is_file():
            raise ConfigError(f"{path}.file: {file} does not exist")
    window: tuple[float | None, float | None] = (None, None)
    if "window" in s:
        w = s["window"]
        if not isinstance(w, (list, tuple)) or len(w) != 2:
            raise ConfigError(f"{path}.window: expected [start, stop] in s")
        lo = None if w[0] is None else _number(w[0], f"{path}.window[0]")
        hi = None if w[1] is None else _number(w[1], f"{path}.window[1]")
        if lo is not None and hi is not None and not lo < hi:
            raise ConfigError(f"{path}.window: start ({lo:g}) must be < stop ({hi:g})")
        window = (lo, hi)
    x0 = {k: _number(x, f"{path}.x0.{k}") for k, x in _mapping(s.get("x0"), f"{path}.x0").items()}
    spec, spec_raw = None, {}
    own = s.get("import")
    if own is not None or import_defaults:
        from .data import is_canonical
        from .data.importer import parse_import_spec

        if own is not None and not isinstance(own, Mapping):
            raise ConfigError(f"{path}.import: expected a mapping (the import spec), got {type(own).__name__}")
        if "measured" in s and own is not None:
            raise ConfigError(f"{path}.import: a manifest dataset is read by its manifest entry, not imported")
        if file is not None and (own is not None or not is_canonical(file)):
            # data.import holds defaults for every raw file; the entry's own keys win
            spec_raw = {**(import_defaults or {}), **(own or {})}
            spec = parse_import_spec(spec_raw, f"{path}.import")
    resample, max_gap, gaps = (None, None, "refuse")
    if "resample" in s:
        resample, max_gap, gaps = _parse_resample(s["resample"], f"{path}.resample")
        if spec is not None and spec.resample is not None:
            raise ConfigError(f"{path}.resample: the grid is also given in {path}.import.resample; keep one")
    cont = None
    if "continue_from" in s:
        cont = _str(s["continue_from"], f"{path}.continue_from")
        if x0:
            raise ConfigError(f"{path}.continue_from: the initial state is carried from {cont!r}; remove {path}.x0")
    return DataSource(
        path=file,
        measured=_str(s["measured"], f"{path}.measured") if "measured" in s else None,
        name=_str(s["name"], f"{path}.name") if "name" in s else None,
        columns=_parse_columns(s.get("columns"), f"{path}.columns"),
        window=window,
        resample=resample,
        x0=x0,
        import_spec=spec,
        import_raw=dict(spec_raw),
        max_gap=max_gap,
        gaps=gaps,
        inputs=_parse_constants(s.get("inputs"), f"{path}.inputs"),
        continue_from=cont,
    )


def _parse_data(v: Any, base: Path) -> DataConfig:
    d = _mapping(v, "data")
    _keys(d, ("train", "validation", "test", "outputs", "columns", "inputs", "import"), "data")
    defaults = d.get("import")
    if defaults is not None and not isinstance(defaults, Mapping):
        raise ConfigError(f"data.import: expected a mapping (import defaults for every raw file), got {defaults!r}")

    def split(key: str) -> tuple[DataSource, ...]:
        items = d.get(key, [])
        if isinstance(items, (str, Mapping)):
            items = [items]
        if not isinstance(items, list):
            raise ConfigError(f"data.{key}: expected a list of datasets")
        return tuple(_parse_source(x, f"data.{key}[{i}]", base, defaults) for i, x in enumerate(items))

    train = split("train")
    if not train:
        raise ConfigError("data.train: at least one training dataset is needed")
    if train[0].continue_from == "previous":
        raise ConfigError("data.train[0].continue_from: the first experiment has no previous one")
    return DataConfig(
        train=train,
        validation=split("validation"),
        test=split("test"),
        outputs=_str_list(d["outputs"], "data.outputs") if "outputs" in d else (),
        columns=_parse_columns(d.get("columns"), "data.columns"),
        inputs=_parse_constants(d.get("inputs"), "data.inputs"),
    )


def _parse_estimation(v: Any) -> EstimationConfig:
    e = _mapping(v, "estimation")
    allowed = ("method", "shooting_interval", "integrator", "initial_states", "output_weights", "noise_sigma",
               "hessian", "tol", "max_iter", "linear_solver", "multistart", "seed", "init_nodes", "state_bounds",
               "fallback", "on_stall", "exact_max_gap", "compile")
    _keys(e, allowed, "estimation")
    d = EstimationConfig()
    integ = dict(_mapping(e.get("integrator", d.integrator), "estimation.integrator"))
    _keys(integ, ("method", "substeps", "rtol", "atol", "degree"), "estimation.integrator")
    if "method" in integ:
        _str(integ["method"], "estimation.integrator.method", ("rk4", "cvodes", "idas", "collocation"))
    if "substeps" in integ:
        _int(integ["substeps"], "estimation.integrator.substeps", minimum=1)
    init = dict(_mapping(e.get("initial_states", d.initial_states), "estimation.initial_states"))
    for k, mode in init.items():
        if isinstance(mode, (int, float)) and not isinstance(mode, bool):
            _number(mode, f"estimation.initial_states.{k}")
        else:
            _str(mode, f"estimation.initial_states.{k}", INITIAL_STATE_MODES)
    weights = {k: _number(w, f"estimation.output_weights.{k}", positive=True)
               for k, w in _mapping(e.get("output_weights"), "estimation.output_weights").items()}
    sigma = {k: _number(w, f"estimation.noise_sigma.{k}", positive=True)
             for k, w in _mapping(e.get("noise_sigma"), "estimation.noise_sigma").items()}
    for k, s in sigma.items():
        if s * s == 0.0 or not math.isfinite(1.0 / (s * s)):
            raise ConfigError(f"estimation.noise_sigma.{k}: {s!r} is too small (its weight 1/σ² overflows)")
    for k, w in weights.items():
        if not math.isfinite(w):
            raise ConfigError(f"estimation.output_weights.{k}: must be finite")
    if weights and sigma:
        raise ConfigError("estimation: give output_weights or noise_sigma, not both")
    return EstimationConfig(
        method=_str(e.get("method", d.method), "estimation.method", ESTIMATION_METHODS),
        shooting_interval=_int(e.get("shooting_interval", d.shooting_interval), "estimation.shooting_interval",
                               minimum=1),
        integrator=integ,
        initial_states=init,
        output_weights=weights,
        noise_sigma=sigma,
        hessian=_str(e.get("hessian", d.hessian), "estimation.hessian", HESSIANS),
        tol=_number(e.get("tol", d.tol), "estimation.tol", positive=True),
        max_iter=_int(e.get("max_iter", d.max_iter), "estimation.max_iter", minimum=1),
        linear_solver=_str(e.get("linear_solver", d.linear_solver), "estimation.linear_solver",
                           ("mumps", "spral", "ma27", "ma57", "ma86", "ma97")),
        multistart=_int(e.get("multistart", d.multistart), "estimation.multistart", minimum=1),
        seed=_int(e.get("seed", d.seed), "estimation.seed"),
        init_nodes=_str(e.get("init_nodes", d.init_nodes), "estimation.init_nodes", ("data", "simulation")),
        state_bounds=_parse_state_bounds(e.get("state_bounds")),
        fallback=_bool(e.get("fallback", d.fallback), "estimation.fallback"),
        on_stall=_str(e.get("on_stall", d.on_stall), "estimation.on_stall", ("single_shooting", "exact")),
        exact_max_gap=_number(e.get("exact_max_gap", d.exact_max_gap), "estimation.exact_max_gap", positive=True,
                              allow_inf=True),
        compile=_bool(e.get("compile", d.compile), "estimation.compile"),
    )


def _parse_state_bounds(v: Any) -> dict[str, dict[str, float]]:
    """``estimation.state_bounds``: {state: {lower: .., upper: ..}}; state names are checked against the model later."""
    out = {}
    for state, spec in _mapping(v, "estimation.state_bounds").items():
        path = f"estimation.state_bounds.{state}"
        s = _mapping(spec, path)
        if not s:
            raise ConfigError(f"{path}: give lower and/or upper")
        _keys(s, ("lower", "upper"), path)
        entry = {k: _number(s[k], f"{path}.{k}", allow_inf=True) for k in ("lower", "upper") if k in s}
        if entry.get("lower") == math.inf:
            raise ConfigError(f"{path}.lower: +inf leaves no admissible value")
        if entry.get("upper") == -math.inf:
            raise ConfigError(f"{path}.upper: -inf leaves no admissible value")
        if "lower" in entry and "upper" in entry and not entry["lower"] < entry["upper"]:
            raise ConfigError(f"{path}.lower: lower ({entry['lower']:g}) must be < upper ({entry['upper']:g})")
        out[state] = entry
    return out


def _parse_report(v: Any, base: Path, name: str) -> ReportConfig:
    r = _mapping(v, "report")
    _keys(r, ("folder", "plots", "title"), "report")
    folder = (base / _str(r["folder"], "report.folder")).resolve() if "folder" in r else None
    return ReportConfig(
        folder=folder,
        plots=_bool(r.get("plots", True), "report.plots"),
        title=_str(r["title"], "report.title") if "title" in r else "",
    )


# --- simulation configs (trms-id simulate) -------------------------------------------------------

@dataclass(frozen=True)
class SimulationConfig:
    """What ``trms-id simulate`` runs: a model, true parameters, inputs, noise and a seed."""

    path: Path | None
    name: str
    model: ModelConfig
    parameters: Mapping[str, float]
    experiment: str | None
    inputs: Mapping[str, Any] | None
    duration: float | None
    dt: float
    decimate: int
    x0: Mapping[str, float]
    noise: Mapping[str, Any] | None
    seed: int
    integrator: Mapping[str, Any]


SIM_KEYS = ("name", "description", "model", "parameters", "experiment", "inputs", "duration", "dt", "decimate",
            "x0", "noise", "seed", "integrator")


def load_simulation_config(path: str | Path) -> SimulationConfig:
    """Read and validate a simulation config (``trms-id simulate``)."""
    return parse_simulation_config(read_yaml(path), Path(path))


def parse_simulation_config(raw: Any, path: Path | None = None) -> SimulationConfig:
    raw = _mapping(raw, "config")
    if not raw:
        raise ConfigError("config: the simulation config is empty")
    _keys(raw, SIM_KEYS, "config")
    if "model" not in raw:
        raise ConfigError("model: missing")
    if ("experiment" in raw) == ("inputs" in raw):
        raise ConfigError("config: give exactly one of 'experiment' (a named experiment) or 'inputs'")
    base = path.parent if path is not None else Path.cwd()
    params = {k: _number(v, f"parameters.{k}") for k, v in _mapping(raw.get("parameters"), "parameters").items()}
    integ = dict(_mapping(raw.get("integrator"), "integrator"))
    _keys(integ, ("method", "substeps", "rtol", "atol", "degree"), "integrator")
    return SimulationConfig(
        path=path,
        name=_str(raw.get("name", raw.get("experiment", path.stem if path else "simulation")), "name"),
        model=_parse_model(raw["model"], base),
        parameters=params,
        experiment=_str(raw["experiment"], "experiment") if "experiment" in raw else None,
        inputs=dict(_mapping(raw["inputs"], "inputs")) if "inputs" in raw else None,
        duration=_number(raw["duration"], "duration", positive=True) if "duration" in raw else None,
        dt=_number(raw.get("dt", 0.001), "dt", positive=True),
        decimate=_int(raw.get("decimate", 1), "decimate", minimum=1),
        x0={k: _number(v, f"x0.{k}") for k, v in _mapping(raw.get("x0"), "x0").items()},
        noise=dict(_mapping(raw["noise"], "noise")) if "noise" in raw else None,
        seed=_int(raw.get("seed", 0), "seed"),
        integrator=integ,
    )
