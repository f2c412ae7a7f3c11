"""YAML fit configurations → validated, frozen config objects; errors name the YAML path."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from .differentiate import DerivativeSpec, parse_derivative
from .data.units import to_si
from .errors import ConfigError
from .names import name_problem, safe_name

INITIAL_STATE_MODES = ("estimate", "data", "fixed")
C_INT_MAX = 2 ** 31 - 1  # IPOPT and CasADi take iteration counts and interval lengths as C ints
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
        near = difflib.get_close_matches(unknown[0], allowed, n=1, cutoff=0.75)
        hint = f"did you mean {near[0]}? " if near else ""
        raise ConfigError(f"{path}.{unknown[0]}: unknown key ({hint}allowed: {', '.join(allowed)})")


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


def _int(v: Any, path: str, *, minimum: int = 0, maximum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{path}: expected an integer, got {v!r}")
    if v < minimum:
        raise ConfigError(f"{path}: must be >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ConfigError(f"{path}: must be <= {maximum}, got {v}")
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


def _str_list(v: Any, path: str, *, unique: bool = False) -> tuple[str, ...]:
    if isinstance(v, str):
        return (v,)
    if not isinstance(v, (list, tuple)):
        raise ConfigError(f"{path}: expected a list of names, got {v!r}")
    out = tuple(_str(x, f"{path}[{i}]") for i, x in enumerate(v))
    if unique:
        for i, x in enumerate(out):
            if x in out[:i]:
                raise ConfigError(f"{path}[{i}]: {x!r} is listed twice (first at {path}[{out.index(x)}])")
    return out


def _name(v: Any, path: str) -> str:
    """A name that becomes a file or folder name (run folder, figure, dataset): see trms_id.names."""
    problem = name_problem(v)
    if problem is not None:
        raise ConfigError(f"{path}: {problem}")
    return v


# --- config objects ------------------------------------------------------------------------

@dataclass(frozen=True)
class ModelConfig:
    """Which model: a registry name or a user file, its term choices, extra terms and options.

    ``add`` holds site-bound terms (``at: <site>``), ``effects`` role-based additions that need no
    site (``role: velocity|position|storage|equation|input|output``, :mod:`trms_id.models.augment`),
    ``candidates`` extra candidate effects for ``trms-id discover`` (:func:`trms_id.effects.effect_from_entry`).
    """

    name: str | None = None
    file: Path | None = None
    terms: Mapping[str, Any] = field(default_factory=dict)
    add: tuple[Mapping[str, Any], ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)
    effects: tuple[Mapping[str, Any], ...] = ()
    candidates: tuple[Mapping[str, Any], ...] = ()

    def to_spec(self):
        """The :class:`~trms_id.models.registry.ModelSpec` that builds this model (loads a user file)."""
        from .models.registry import ModelSpec, load_system_file

        system = load_system_file(self.file) if self.file is not None else self.name
        return ModelSpec(system, dict(self.terms), tuple(dict(a) for a in self.add), dict(self.options),
                         tuple(dict(e) for e in self.effects))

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
        if self.effects:
            d["effects"] = [dict(e) for e in self.effects]
        if self.candidates:
            d["candidates"] = [dict(c) for c in self.candidates]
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
    input_hold: str | None = None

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
    max_nodes: int = 20_000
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
    #: ``estimation.uncertainty``: covariance method and its options (validated by ``_parse_uncertainty``)
    uncertainty: Mapping[str, Any] = field(default_factory=dict)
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
    #: ``discovery:`` options of ``trms-id discover`` (:class:`~trms_id.discovery.DiscoveryOptions` fields),
    #: validated at load time; ``trms-id fit`` ignores them
    discovery: Mapping[str, Any] = field(default_factory=dict)

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path is not None else Path.cwd()


# --- parsing -------------------------------------------------------------------------------

TOP_KEYS = ("name", "description", "model", "parameters", "data", "estimation", "report", "discovery")


MAX_YAML_NODES = 100_000
"""Most values (scalars, lists, mappings, counted once per use) a config may expand to. Real configs hold
a few hundred; YAML aliases (``&a`` ... ``*a``) can make a few lines expand exponentially (an
"alias bomb"), which every later walk over the config (hashing, writing) would then pay for."""


def read_yaml(path: str | Path) -> Any:
    """The YAML content of a config file; a missing, non-UTF-8 or malformed file is a ConfigError.

    Stricter than ``yaml.safe_load``: a key given twice in one mapping (YAML keeps the last one
    silently), a recursive alias, or a document expanding to more than :data:`MAX_YAML_NODES`
    values is an error naming the YAML path and line.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text: {exc}") from None
    depth = _flow_depth(text)
    if depth > MAX_FLOW_DEPTH:
        raise ConfigError(f"{path}: [ ] / {{ }} nested {depth} levels deep (at most {MAX_FLOW_DEPTH}); not a config")
    try:
        loader = yaml.SafeLoader(text)  # the reader already refuses control characters here
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_yaml_tree(node, path)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a config") from None
    finally:
        loader.dispose()


MAX_FLOW_DEPTH = 64
"""Deepest nesting of flow collections (``[...]``, ``{...}``) read: PyYAML's scanner takes time quadratic in
it (seconds at 1000 levels) before its composer gives up; real configs nest a few levels."""


def _flow_depth(text: str) -> int:
    """Deepest ``[``/``{`` nesting outside quoted scalars and comments (a cheap pass before YAML parsing).

    A quote opens only where a token may start; a quote missed inside a plain scalar can only hide
    brackets (count too few), never add some.
    """
    depth = deepest = 0
    quote = ""
    prev = "\n"
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if quote:
            if c == quote:
                if quote == "'" and i + 1 < n and text[i + 1] == "'":
                    i += 1  # '' inside a single-quoted scalar
                else:
                    quote = ""
            elif c == "\\" and quote == '"':
                i += 1
        elif c in "'\"" and prev in " \t\n[{,:-?":
            quote = c
        elif c == "#" and prev in " \t\n":
            j = text.find("\n", i)
            i = n if j < 0 else j
            prev = "\n"
            continue
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth = max(depth - 1, 0)
        prev = c
        i += 1
    return deepest


def _yaml_key(node: yaml.Node) -> str:
    return str(node.value) if isinstance(node, yaml.ScalarNode) else f"<{node.id}>"


def _check_yaml_tree(root: yaml.Node, path: Path) -> None:
    """Refuse duplicate keys, recursive aliases and alias expansion beyond MAX_YAML_NODES.

    One iterative depth-first walk over the composed node graph (aliases are shared nodes, so each
    node is visited once and its expanded size computed from its children's).
    """
    size: dict[int, int] = {}
    on_stack: set[int] = set()
    stack: list[tuple[yaml.Node, str, bool]] = [(root, "", False)]
    while stack:
        node, where, done = stack.pop()
        key = id(node)
        if done:
            on_stack.discard(key)
            children = _yaml_children(node)
            total = 1 + sum(size[id(c)] for _, c in children)
            size[key] = total
            if total > MAX_YAML_NODES:
                raise ConfigError(f"{path}: {where or 'config'}: expands to more than {MAX_YAML_NODES} values "
                                  f"through YAML aliases (&anchor ... *anchor); a fit config needs far fewer "
                                  f"(line {node.start_mark.line + 1})")
            continue
        if key in size:
            continue
        if key in on_stack:
            raise ConfigError(f"{path}: {where or 'config'}: a YAML alias refers to a mapping or list that "
                              f"contains it (line {node.start_mark.line + 1})")
        on_stack.add(key)
        if isinstance(node, yaml.MappingNode):
            first: dict[str, int] = {}
            for k, _ in node.value:
                if k.tag == "tag:yaml.org,2002:merge":
                    continue  # merged keys may be overridden: that is what a merge is for
                name = _yaml_key(k)
                line = k.start_mark.line + 1
                if name in first:
                    raise ConfigError(f"{path}: {where + '.' if where else ''}{name}: key given twice in one "
                                      f"mapping (lines {first[name]} and {line}); YAML would silently keep "
                                      "the second")
                first[name] = line
        stack.append((node, where, True))
        for label, child in reversed(_yaml_children(node)):
            stack.append((child, f"{where}.{label}" if where and not label.startswith("[") else
                          f"{where}{label}", False))


def _yaml_children(node: yaml.Node) -> list[tuple[str, yaml.Node]]:
    if isinstance(node, yaml.MappingNode):
        out = []
        for k, v in node.value:
            out.append((_yaml_key(k), k))
            out.append((_yaml_key(k), v))
        return out
    if isinstance(node, yaml.SequenceNode):
        return [(f"[{i}]", v) for i, v in enumerate(node.value)]
    return []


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
    # The name is the default run folder (./runs/<name>) and names golden and fleet files: a single
    # path component. A given name must be one; the default (the file's stem) is made one.
    name = _name(raw["name"], "name") if "name" in raw else safe_name(path.stem if path is not None else "fit", "fit")
    if "description" in raw and not isinstance(raw["description"], str):
        raise ConfigError(f"description: expected text, got {type(raw['description']).__name__} "
                          f"{str(raw['description'])[:60]}")
    if "model" not in raw:
        raise ConfigError("model: missing (a registry name, or a mapping with name/file)")
    if "data" not in raw:
        raise ConfigError("data: missing (at least data.train)")
    model = _parse_model(raw["model"], base)
    params = _parse_parameters(raw.get("parameters"))
    data = _parse_data(raw["data"], base)
    est = _parse_estimation(raw.get("estimation"))
    report = _parse_report(raw.get("report"), base, name)
    discovery = _parse_discovery(raw.get("discovery"))
    return FitConfig(path, name, model, params, data, est, report, dict(raw), discovery)


def _parse_discovery(v: Any) -> dict:
    """The ``discovery:`` section: checked by :meth:`DiscoveryOptions.from_mapping
    <trms_id.discovery.DiscoveryOptions.from_mapping>` now, so that a misspelt option or an impossible value
    stops ``trms-id fit`` and ``trms-id discover`` before any run folder is made."""
    d = dict(_mapping(v, "discovery"))
    if d:
        from .discovery.options import DiscoveryOptions  # late: the discovery package imports CasADi
        from .errors import EstimationError

        try:
            DiscoveryOptions.from_mapping(d, "discovery")
        except (EstimationError, TypeError) as exc:
            raise ConfigError(str(exc)) from None
    return d


def _parse_model(v: Any, base: Path) -> ModelConfig:
    if isinstance(v, str):
        return ModelConfig(name=v)
    m = _mapping(v, "model")
    _keys(m, ("name", "file", "terms", "add", "options", "effects", "candidates"), "model")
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
    effects = _parse_effects(m.get("effects", []))
    candidates = _parse_candidates(m.get("candidates", []))
    return ModelConfig(
        name=_str(m["name"], "model.name") if "name" in m else None,
        file=file,
        terms=dict(_mapping(m.get("terms"), "model.terms")),
        add=tuple(dict(a) for a in add),
        options=dict(_mapping(m.get("options"), "model.options")),
        effects=effects,
        candidates=candidates,
    )


def _parse_effects(v: Any) -> tuple[dict, ...]:
    """``model.effects``: role-based additions; kind, role and options are checked here, names at build."""
    from .errors import ModelError
    from .models.augment import parse_effect
    from .models.terms import make_term

    if not isinstance(v, list):
        raise ConfigError("model.effects: expected a list of role-based effects "
                          "({kind: family.kind, role: ..., state|input|output: ...})")
    out = []
    for i, e in enumerate(v):
        where = f"model.effects[{i}]"
        try:
            _, family, spec = parse_effect(e, where)
            make_term(family, spec, where)
        except ModelError as exc:
            raise ConfigError(str(exc)) from None
        out.append(dict(e))
    return tuple(out)


def _parse_candidates(v: Any) -> tuple[dict, ...]:
    """``model.candidates``: user candidate effects for discover (checked against the model later)."""
    from .effects.library import effect_from_entry

    if not isinstance(v, list):
        raise ConfigError("model.candidates: expected a list of candidate effects")
    out = []
    for i, c in enumerate(v):
        effect_from_entry(c, f"model.candidates[{i}]", error=ConfigError)
        out.append(dict(c))
    return tuple(out)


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
               "continue_from", "input_hold")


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
        name=_name(s["name"], f"{path}.name") if "name" in s else None,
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
        input_hold=_str(s["input_hold"], f"{path}.input_hold", ("zoh", "foh")) if "input_hold" in s else None,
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
        outputs=_str_list(d["outputs"], "data.outputs", unique=True) if "outputs" in d else (),
        columns=_parse_columns(d.get("columns"), "data.columns"),
        inputs=_parse_constants(d.get("inputs"), "data.inputs"),
    )


def _parse_estimation(v: Any) -> EstimationConfig:
    e = _mapping(v, "estimation")
    allowed = ("method", "shooting_interval", "max_nodes", "integrator", "initial_states", "output_weights",
               "noise_sigma", "hessian", "tol", "max_iter", "linear_solver", "multistart", "seed", "init_nodes",
               "uncertainty", "state_bounds", "fallback", "on_stall", "exact_max_gap", "compile")
    _keys(e, allowed, "estimation")
    d = EstimationConfig()
    integ = dict(_mapping(e.get("integrator", d.integrator), "estimation.integrator"))
    _keys(integ, ("method", "substeps", "rtol", "atol", "degree", "hold"), "estimation.integrator")
    if "method" in integ:
        _str(integ["method"], "estimation.integrator.method", ("rk4", "cvodes", "idas", "collocation"))
    if "substeps" in integ:
        _int(integ["substeps"], "estimation.integrator.substeps", minimum=1)
    if "hold" in integ:
        _str(integ["hold"], "estimation.integrator.hold", ("zoh", "foh"))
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
        if not math.isfinite(s * s):
            raise ConfigError(f"estimation.noise_sigma.{k}: {s!r} is too large (σ² overflows)")
    for k, w in weights.items():
        if not math.isfinite(w):
            raise ConfigError(f"estimation.output_weights.{k}: must be finite")
    if weights and sigma:
        raise ConfigError("estimation: give output_weights or noise_sigma, not both")
    return EstimationConfig(
        method=_str(e.get("method", d.method), "estimation.method", ESTIMATION_METHODS),
        shooting_interval=_int(e.get("shooting_interval", d.shooting_interval), "estimation.shooting_interval",
                               minimum=1, maximum=C_INT_MAX),
        max_nodes=_int(e.get("max_nodes", d.max_nodes), "estimation.max_nodes", minimum=1, maximum=C_INT_MAX),
        integrator=integ,
        initial_states=init,
        output_weights=weights,
        noise_sigma=sigma,
        hessian=_str(e.get("hessian", d.hessian), "estimation.hessian", HESSIANS),
        tol=_number(e.get("tol", d.tol), "estimation.tol", positive=True),
        max_iter=_int(e.get("max_iter", d.max_iter), "estimation.max_iter", minimum=1, maximum=C_INT_MAX),
        linear_solver=_str(e.get("linear_solver", d.linear_solver), "estimation.linear_solver",
                           ("mumps", "spral", "ma27", "ma57", "ma86", "ma97")),
        multistart=_int(e.get("multistart", d.multistart), "estimation.multistart", minimum=1),
        seed=_int(e.get("seed", d.seed), "estimation.seed"),
        init_nodes=_str(e.get("init_nodes", d.init_nodes), "estimation.init_nodes", ("data", "simulation")),
        uncertainty=_parse_uncertainty(e.get("uncertainty")),
        state_bounds=_parse_state_bounds(e.get("state_bounds")),
        fallback=_bool(e.get("fallback", d.fallback), "estimation.fallback"),
        on_stall=_str(e.get("on_stall", d.on_stall), "estimation.on_stall", ("single_shooting", "exact")),
        exact_max_gap=_number(e.get("exact_max_gap", d.exact_max_gap), "estimation.exact_max_gap", positive=True,
                              allow_inf=True),
        compile=_bool(e.get("compile", d.compile), "estimation.compile"),
    )


def _parse_uncertainty(v: Any) -> dict:
    """``estimation.uncertainty``: a method name, or a mapping {method, <that method's options>}."""
    from .estimation.uncertainty import DEFAULT_UNCERTAINTY_METHOD, UncertaintyOptions

    path = "estimation.uncertainty"
    if v is None:
        return {}
    if isinstance(v, str):
        v = {"method": v}
    u = dict(_mapping(v, path))
    method = _str(u.get("method", DEFAULT_UNCERTAINTY_METHOD), f"{path}.method", tuple(UncertaintyOptions.KEYS))
    _keys(u, ("method",) + UncertaintyOptions.KEYS[method], path)
    out: dict = {"method": method}
    for key in ("bandwidth", "block_length"):
        if key in u:
            out[key] = None if u[key] in ("auto", None) else _int(u[key], f"{path}.{key}", minimum=0 if key == "bandwidth"
                                                          else 1)
    if "prewhiten" in u:
        out["prewhiten"] = _bool(u["prewhiten"], f"{path}.prewhiten")
    if "resamples" in u:
        out["resamples"] = _int(u["resamples"], f"{path}.resamples", minimum=2)
    if "seed" in u:
        out["seed"] = _int(u["seed"], f"{path}.seed")
    return out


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
    _keys(integ, ("method", "substeps", "rtol", "atol", "degree", "hold"), "integrator")
    return SimulationConfig(
        path=path,
        # the dataset's file stem: the same rule as a fit's name
        name=(_name(raw["name"], "name") if "name" in raw else
              safe_name(str(raw.get("experiment") or (path.stem if path else "simulation")), "simulation")),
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
