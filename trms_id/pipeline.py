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
from .models.registry import build_model, get_system, load_system_file
from .params import ParameterSet
from .data.units import known_units, to_si

log = logging.getLogger(__name__)

SPLITS = ("train", "validation", "test")


# --- model and parameters ----------------------------------------------------------------

def model_from_config(mc: ModelConfig) -> Model:
    """Build the configured model (registry name or user file) with its terms and options."""
    if mc.file is not None:
        system = load_system_file(mc.file)
    else:
        try:
            system = get_system(mc.name)
        except ModelError as exc:
            raise ConfigError(f"model.name: {exc}") from None
    return build_model(system, terms=mc.terms, add=mc.add, options=mc.options, effects=mc.effects)


def apply_parameter_config(params: ParameterSet, overrides: Mapping[str, ParameterConfig],
                           model_name: str = "model") -> ParameterSet:
    """Model parameters with the config's overrides; every inconsistency names ``parameters.<name>``."""
    out = params
    for name, pc in overrides.items():
        path = f"parameters.{name}"
        if name not in out:
            raise ConfigError(f"{path}: model {model_name} has no parameter {name!r}{_did_you_mean(name, out)} "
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


def _did_you_mean(name: str, params: ParameterSet) -> str:
    """A suggestion for a parameter name the model lacks: a longer name it starts (a gain renamed with its unit,
    e.g. ``k_t`` → ``k_t_lin``) or a close spelling, with unit and meaning."""
    import difflib

    candidates = [n for n in params.names if n.startswith(name + "_")] or difflib.get_close_matches(
        name, params.names, n=2, cutoff=0.75)
    if not candidates:
        return ""
    return "; did you mean " + " or ".join(f"{n} ({params[n].unit}, {params[n].description})"
                                           for n in candidates[:2]) + "?"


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

def _read_raw_source(src: DataSource, hold: set[str], where: str) -> list[Dataset]:
    """The recorded columns of one data entry in SI units, time as recorded (not yet checked uniform)."""
    if src.measured is not None:
        from .data.measured import load_measured  # only configs with measured data need the manifest

        try:
            return [load_measured(src.measured)]
        except DataError as exc:
            raise DataError(f"{where}.measured: {exc}") from None
    if src.import_spec is not None:
        from .data.importer import import_recording

        # the importer resamples only when the spec itself names a grid; the entry's resample runs below
        res = import_recording(src.path, src.import_spec, name=src.label, hold=hold, where=f"{where}.import",
                               validate=False)
        return list(res.datasets)
    # a jittered canonical record is read as it is when a grid to resample it to is given
    return [read_dataset(src.path, uniform=src.resample is None)]


def _constant_inputs(constants: Mapping, needed: Mapping[str, str], inputs: Sequence[str], where: str) -> dict:
    """Constant input values in the model's units; an unknown input or an incompatible unit names the field."""
    out = {}
    for name, c in constants.items():
        if name not in inputs:
            raise ConfigError(f"{where}.{name}: not an input of the model (inputs: {', '.join(inputs) or 'none'})")
        value = c.value
        if c.unit is not None:
            si, factor = to_si(c.unit, f"{where}.{name}.unit")
            model_unit = needed[name]
            if model_unit in known_units() and to_si(model_unit)[0] != si:
                raise ConfigError(f"{where}.{name}.unit: {c.unit!r} is not a unit of {name!r} ({model_unit})")
            value = value * factor / (to_si(model_unit)[1] if model_unit in known_units() else 1.0)
        out[name] = float(value)
    return out


def load_segments(src: DataSource, defaults: Mapping[str, ColumnMap], needed: Mapping[str, str], where: str,
                  inputs: Sequence[str] = (), constants: Mapping | None = None) -> list[Dataset]:
    """Read one configured data entry as model signals in SI units on a uniform grid.

    Parameters
    ----------
    src : DataSource
    defaults : mapping signal → ColumnMap
        ``data.columns`` (the entry's own ``columns`` win).
    needed : mapping signal → unit
        Each model signal to read with the model's unit for it.
    where : str
        The config path of the entry, for messages.
    inputs : sequence of str
        Which of ``needed`` are model inputs: resampled by zero-order hold (outputs are interpolated).
    constants : mapping input → ConstantInput, optional
        ``data.inputs``; the entry's ``inputs`` win. A constant input needs no column.

    Returns
    -------
    list of Dataset
        One per gap-free segment (one unless the record has gaps and ``gaps: split``); a record split
        in several is named ``<label>_seg<k>``.

    A column whose recorded unit converts to a different SI unit (metres where the model wants
    radians) is a DataError. Time is checked uniform only after resampling: a jittered record with a
    ``resample`` grid is accepted, one without is refused naming ``<where>.resample``.
    """
    from .data.timegrid import ResampleSpec, is_uniform, regularize

    const = _constant_inputs({**(constants or {}), **src.inputs}, needed, tuple(inputs),
                             f"{where}.inputs" if src.inputs else "data.inputs")
    mapping = {**defaults, **src.columns}
    unknown = [k for k in src.columns if k not in needed]
    if unknown:
        raise ConfigError(f"{where}.columns.{unknown[0]}: not an input or measured output of the model "
                          f"(signals: {', '.join(needed)})")
    clash = [k for k in src.columns if k in const]
    if clash:
        raise ConfigError(f"{where}.columns.{clash[0]}: the input is also set constant ({where}.inputs or "
                          "data.inputs); give one")
    hold_columns = {mapping.get(n, ColumnMap(column=n)).column for n in inputs} | set(inputs)
    raws = _read_raw_source(src, hold_columns, where)
    out: list[Dataset] = []
    for raw in raws:
        signals: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        derivatives = {}
        for name in needed:
            if name in const:
                continue
            cm = mapping.get(name, ColumnMap(column=name))
            if cm.scale == 0.0 and name not in inputs:
                key = f"{where}.columns.{name}.scale" if name in src.columns else f"data.columns.{name}.scale"
                raise ConfigError(f"{key}: 0 turns the measured output {name!r} into zeros; the fit would fit "
                                  "them (use a negative scale to flip a sign)")
            if cm.column not in raw.signals:
                hint = (f"; or set it constant ({where}.inputs: {{{name}: 0.0}})" if name in inputs else "")
                raise DataError(f"{where}: dataset {raw.name} has no column {cm.column!r} for signal {name!r} "
                                f"(columns: {', '.join(raw.names)}){hint}")
            values = raw[cm.column] * cm.scale + cm.offset
            recorded = cm.unit or raw.units.get(cm.column)
            if recorded is not None:
                si_unit, factor = to_si(recorded, f"{where}.columns.{name}.unit")
                if cm.derivative is not None:  # d/dt of the column: rad -> rad/s, m -> m/s
                    si_unit = derivative_unit(si_unit)
                model_unit = needed[name]
                if model_unit in known_units() and to_si(model_unit)[0] != si_unit:
                    raise DataError(f"{where}: column {cm.column!r} of {raw.name} is in {recorded!r} but model "
                                    f"signal {name!r} is in {model_unit!r}; set {where}.columns.{name}.unit")
                values = values * factor
                units[name] = si_unit
            if cm.derivative is not None:
                derivatives[name] = cm.derivative
            signals[name] = values
        meta = {**raw.meta, "source": str(src.path or src.measured)}
        if const:
            meta["constant_inputs"] = dict(const)
        label = raw.name if (src.import_spec is not None and raw.name.startswith(src.label)) else src.label
        pieces: list[tuple[np.ndarray, dict]]
        if is_uniform(raw.t):
            pieces = [(raw.t, signals)]
        else:
            # jittered or gapped time: onto the grid first (derivatives need it), window after
            if src.resample is None:
                from .data.timegrid import describe_time

                rep = describe_time(raw.t, f"{where}: dataset {raw.name}")
                raise DataError(f"{where}: dataset {raw.name}: time is not uniform ({rep.summary()}); set "
                                f"{where}.resample to the grid step (s) to resample it (inputs by zero-order hold, "
                                "outputs interpolated)")
            spec = ResampleSpec(src.resample, src.max_gap, src.gaps)
            try:
                pieces, rep = regularize(raw.t, signals, spec, hold=inputs, where=f"{where}: dataset {raw.name}")
            except DataError as exc:
                raise DataError(f"{where}.resample: {exc}") from None
            meta["time_base_resampled"] = rep.to_dict()
        for k, (t, sig) in enumerate(pieces):
            name = label if len(pieces) == 1 else f"{label}_seg{k + 1}"
            sig = dict(sig)
            for sname, dspec in derivatives.items():
                # on the full record (or segment), before window/resample, so window ends get central differences
                sig[sname] = differentiate(t, sig[sname], dspec, f"{where}.columns.{sname}.derivative")
            ds = Dataset(name, t, sig, units, {**meta, **({"segment": k + 1} if len(pieces) > 1 else {})})
            if src.window != (None, None):
                try:
                    ds = ds.window(*src.window)
                except DataError as exc:
                    raise DataError(f"{where}.window: {exc}") from None
            if src.resample is not None and is_uniform(raw.t):
                ds = _resample(ds, src.resample, where, hold=inputs)
            if const:
                ds = ds.with_signals({n: np.full(ds.n, v) for n, v in const.items()},
                                     {n: to_si(needed[n])[0] if needed[n] in known_units() else needed[n]
                                      for n in const})
            from .data import validate_dataset

            out.append(validate_dataset(ds, source=f"{where} ({ds.name})"))
    return out


def load_source(src: DataSource, defaults: Mapping[str, ColumnMap], needed: Mapping[str, str], where: str,
                inputs: Sequence[str] = (), constants: Mapping | None = None) -> Dataset:
    """Like :func:`load_segments` for an entry that gives one dataset (a DataError when it splits)."""
    segs = load_segments(src, defaults, needed, where, inputs, constants)
    if len(segs) != 1:
        raise DataError(f"{where}: the record splits into {len(segs)} segments at its gaps; "
                        "use load_segments")
    return segs[0]


def _resample(ds: Dataset, dt: float, where: str, hold: Sequence[str] = ()) -> Dataset:
    """Resample a uniform record to step ``dt``: decimation when dt is a multiple of the recorded step,
    else zero-order hold for the ``hold`` signals (inputs) and linear interpolation for the rest."""
    from .data.timegrid import ResampleSpec, regularize

    if dt / ds.dt < 1 - 1e-9:
        raise ConfigError(f"{where}.resample: {dt:g} s is finer than the recorded step {ds.dt:g} s")
    duration = float(ds.t[-1] - ds.t[0])
    if not dt * 2 <= duration * (1 + 1e-9):
        raise ConfigError(f"{where}.resample: a step of {dt:g} s leaves fewer than three samples of the "
                          f"{duration:g} s record {ds.name}")
    segments, _ = regularize(ds.t, ds.signals, ResampleSpec(dt), hold=hold, where=where)
    t, sig = segments[0]  # a uniform record has no gaps
    return Dataset(ds.name, t, sig, ds.units, {**ds.meta, "resampled": dt})


def measured_outputs(cfg: FitConfig, model: Model) -> tuple[str, ...]:
    outputs = cfg.data.outputs or model.output_names
    unknown = [o for o in outputs if o not in model.output_names]
    if unknown:
        raise ConfigError(f"data.outputs: model {model.name} has no output {unknown[0]!r} "
                          f"(outputs: {', '.join(model.output_names)})")
    return tuple(outputs)


def initial_state_spec(cfg: FitConfig, model: Model, ds: Dataset, src: DataSource,
                       outputs: Sequence[str], where: str = "data") -> tuple[dict[str, float], tuple[str, ...]]:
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
        raise ConfigError(f"{where}.x0.{bad[0]}: model {model.name} has no state {bad[0]!r} "
                          f"(states: {', '.join(model.state_names)})")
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


@dataclass(frozen=True)
class Continuation:
    """Experiment ``name`` starts in the state experiment ``previous`` ended in.

    ``step``: True when ``name``'s first sample is one sample time after ``previous``'s last on the same
    clock (the state is advanced over that step with ``previous``'s last input, as in the unsplit
    record); False when it is the same instant (``name``'s clock restarts, or the records overlap by one
    sample).
    """

    name: str
    previous: str
    step: bool

    def to_dict(self) -> dict:
        return {"name": self.name, "previous": self.previous, "step": self.step}


@dataclass
class LoadedData:
    """Datasets and estimation experiments for every split.

    ``continuations`` maps a held-out experiment to the experiment whose final state starts it;
    ``joined`` maps each training record that was fitted as part of a joined experiment (a chain of
    ``continue_from``) to (joined experiment name, index of the record's last sample in it).
    """

    datasets: dict[str, list[Dataset]] = field(default_factory=dict)
    experiments: dict[str, list] = field(default_factory=dict)
    continuations: dict[str, Continuation] = field(default_factory=dict)
    joined: dict[str, tuple[str, int]] = field(default_factory=dict)


def _continuation(name: str, prev, exp, where: str) -> Continuation:
    """How experiment ``exp`` continues ``prev`` in time; anything but the next sample or the same instant
    is a ConfigError (continuing across a gap would need the inputs applied in it)."""
    h = float(np.median(np.diff(exp.t)))
    gap = float(exp.t[0] - prev.t[-1])
    if abs(gap - h) <= 1e-6 * h:
        return Continuation(name, prev.name, True)
    if gap <= 1e-9 * h:
        return Continuation(name, prev.name, False)
    raise ConfigError(f"{where}.continue_from: {name} starts {gap:.6g} s after the end of {prev.name} (t = "
                      f"{prev.t[-1]:.9g} s); it must start one sample ({h:.6g} s) later on the same clock, or at "
                      "the same instant (its own clock restarting); the inputs in between are unknown")


def _join(chain: list, conts: list[Continuation]):
    """One experiment from a chain of training experiments that continue one another (exact: the joined
    multiple-shooting problem has the continuity of the state at each junction as a constraint).

    At a same-instant junction the two records share a sample: its input is the later record's
    (the earlier one's last input is never applied), its output the mean of the two measurements.
    """
    from .estimation import Experiment

    first = chain[0]
    h = float(np.median(np.diff(first.t)))
    t, u, y = [first.t], [first.u], [first.y]
    ends = [first.t.size - 1]
    for exp, c in zip(chain[1:], conts):
        if abs(float(np.median(np.diff(exp.t))) - h) > 1e-6 * h:
            raise ConfigError(f"continue_from: {exp.name} has sample time {np.median(np.diff(exp.t)):.6g} s, "
                              f"{chain[0].name} {h:.6g} s; training records joined by continue_from need one")
        end = t[-1][-1]
        if c.step:
            t.append(end + h * np.arange(1, exp.t.size + 1))
            u.append(exp.u)
            y.append(exp.y)
        else:
            t.append(end + h * np.arange(1, exp.t.size))
            u[-1] = np.vstack([u[-1][:-1], exp.u[:1]])
            y[-1] = np.vstack([y[-1][:-1], 0.5 * (y[-1][-1:] + exp.y[:1])])
            u.append(exp.u[1:])
            y.append(exp.y[1:])
        ends.append(ends[-1] + t[-1].size)
    joined = Experiment(name="+".join(e.name for e in chain), t=np.concatenate(t), u=np.vstack(u), y=np.vstack(y),
                        outputs=first.outputs, x0=first.x0, x0_free=first.x0_free)
    return joined, ends


def load_data(cfg: FitConfig, model: Model) -> LoadedData:
    """Every configured data entry as estimation experiments, split by split.

    Entries with ``continue_from`` start in the state their predecessor (the entry before, in the
    order train, validation, test, or the experiment named) ended in: training chains are joined into
    one experiment (so the fit constrains the state to be continuous across each junction); a held-out
    experiment is recorded in ``continuations`` and :func:`evaluate` starts its free run from the end of
    its predecessor's free run.
    """
    from .estimation import Experiment

    outputs = measured_outputs(cfg, model)
    inputs = tuple(model.input_names)
    needed = {n: model.signal(n).unit for n in inputs + outputs}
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
    order: list[tuple[str, object, DataSource, str]] = []  # (split, experiment, source, where) in config order
    for split, sources in cfg.data.splits().items():
        loaded.datasets[split] = []
        loaded.experiments[split] = []
        for i, src in enumerate(sources):
            where = f"data.{split}[{i}]"
            for ds in load_segments(src, cfg.data.columns, needed, where, inputs, cfg.data.inputs):
                x0, free = initial_state_spec(cfg, model, ds, src, outputs, where)
                if src.continue_from is not None:
                    free = ()  # carried from the predecessor, not estimated
                exp = Experiment(name=ds.name, t=ds.t, u=ds.columns(model.input_names), y=ds.columns(outputs),
                                 outputs=outputs, x0=x0, x0_free=free)
                for j, other in enumerate(loaded.experiments[split]):
                    if other.name == exp.name:
                        raise ConfigError(f"{where}: experiment name {exp.name!r} is already used in data.{split}; "
                                          f"give one of them its own name (e.g. name: {exp.name}_{i})")
                loaded.datasets[split].append(ds)
                loaded.experiments[split].append(exp)
                order.append((split, exp, src, where))
    names = [e.name for _, e, _, _ in order]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup and any(src.continue_from not in (None, "previous") for _, _, src, _ in order):
        raise ConfigError(f"data: two experiments are called {dup[0]!r}; give each a name to continue from")
    # resolve continue_from in config order
    prev_of: dict[str, Continuation] = {}
    for k, (split, exp, src, where) in enumerate(order):
        if src.continue_from is None:
            continue
        if src.continue_from == "previous":
            if k == 0:
                raise ConfigError(f"{where}.continue_from: the first experiment has no previous one")
            prev = order[k - 1][1]
        else:
            earlier = [e for _, e, _, _ in order[:k] if e.name == src.continue_from]
            if not earlier:
                later = src.continue_from in names
                raise ConfigError(f"{where}.continue_from: {src.continue_from!r} is "
                                  + ("not an earlier experiment (an experiment continues one listed before it, "
                                     "in the order train, validation, test)" if later else
                                     f"not an experiment of this config (experiments: {', '.join(names)})"))
            prev = earlier[-1]
        prev_of[exp.name] = _continuation(exp.name, prev, exp, where)
    split_of = {e.name: split for split, e, _, _ in order}
    succ: dict[str, str] = {}
    for name, c in prev_of.items():
        if split_of[name] != "train":
            loaded.continuations[name] = c  # held out: started from the predecessor's free run
        elif split_of[c.previous] != "train":  # pragma: no cover - config order puts train first
            raise ConfigError(f"continue_from: training experiment {name} cannot continue held-out "
                              f"experiment {c.previous}")
        elif c.previous in succ:
            raise ConfigError(f"continue_from: both {succ[c.previous]} and {name} continue {c.previous}")
        else:
            succ[c.previous] = name
    # join training chains: a training experiment continuing a training experiment is fitted with it
    train = loaded.experiments.get("train", [])
    if succ:
        heads = [e for e in train if not (e.name in prev_of and split_of[e.name] == "train")]
        by_name = {e.name: e for e in train}
        new_train = []
        for head in heads:
            chain, conts = [head], []
            while chain[-1].name in succ:
                nxt = succ[chain[-1].name]
                chain.append(by_name[nxt])
                conts.append(prev_of[nxt])
            if len(chain) == 1:
                new_train.append(head)
                continue
            joined, ends = _join(chain, conts)
            for e, end in zip(chain, ends):
                loaded.joined[e.name] = (joined.name, end)
            new_train.append(joined)
            log.info("training experiments %s joined by continue_from into %s", ", ".join(e.name for e in chain),
                     joined.name)
        loaded.experiments["train"] = new_train
    _check_shooting_grid(cfg, loaded)
    return loaded


def _check_shooting_grid(cfg: FitConfig, loaded: LoadedData) -> None:
    """Multiple shooting needs intervals shorter than each record (the held-out fits use the same grid).

    An interval spanning the whole record is single shooting unrolled into one graph of every
    sample, at many times the time and memory of the multiple-shooting problem.
    """
    e = cfg.estimation
    if e.method != "multiple_shooting":
        return
    for split, exps in loaded.experiments.items():
        for exp in exps:
            if e.shooting_interval >= exp.n:
                raise ConfigError(f"estimation.shooting_interval: {e.shooting_interval} samples is not shorter than "
                                  f"the {split} experiment {exp.name} ({exp.n} samples); one interval would span the "
                                  "whole record. Use fewer samples per interval, or estimation.method: "
                                  "single_shooting")


def check_data_support(cfg: FitConfig, model: Model, params: ParameterSet, loaded: LoadedData,
                       per_experiment: Sequence[str] = ()) -> None:
    """Refuse training data that cannot support the unknowns, before any work (DataError naming the datasets).

    * an output column that is exactly constant in a training record (a dead sensor, a wrong column
      or a scale of 0: it carries no information about the dynamics);
    * no more residuals (samples × measured outputs, over the training records) than unknowns
      (free parameters, per-experiment ones once per record, plus the estimated initial states):
      the fit would interpolate, with no degree of freedom left to judge it.
    """
    train = loaded.experiments.get("train", [])
    for i, exp in enumerate(train):
        for j, o in enumerate(exp.outputs):
            col = exp.y[:, j]
            if col.size and np.all(col == col[0]):
                raise DataError(f"data.train[{i}]: output {o!r} of dataset {exp.name} is exactly constant "
                                f"({col[0]:g} over {col.size} samples): it carries no information to fit; check the "
                                f"column mapping and scale (data.columns.{o}) or leave {o} out of data.outputs")
    n_res = sum(exp.n * len(exp.outputs) for exp in train)
    n_shared = sum(1 for p in params if p.vary and p.name not in per_experiment)
    n_own = len(per_experiment) * len(train)
    n_x0 = sum(len(exp.free_states(model)) for exp in train)
    unknowns = n_shared + n_own + n_x0
    if n_res <= unknowns:
        names = ", ".join(f"{exp.name} ({exp.n} samples)" for exp in train)
        raise DataError(f"data.train: datasets {names} give {n_res} residuals for {unknowns} unknowns "
                        f"({n_shared + n_own} free parameters + {n_x0} estimated initial states): the data cannot "
                        f"support the fit; use longer records, fewer free parameters (vary: false) or fixed "
                        f"initial states (estimation.initial_states)")


def continued_initial_state(model: Model, params: ParameterSet, loaded: LoadedData, name: str,
                            runs: Mapping[str, object], integrator: IntegratorOptions | None = None) -> dict[str, float]:
    """Initial state of held-out experiment ``name`` carried from its predecessor's free run.

    ``runs`` maps experiment names to their free runs (Simulation) as computed so far, in config order;
    a predecessor fitted as part of a joined training experiment is looked up there at its last sample.
    With ``Continuation.step`` the state is advanced one sample with the predecessor's last input.
    """
    from .simulation import simulate

    c = loaded.continuations[name]
    run_name, index = loaded.joined.get(c.previous, (c.previous, -1))
    if run_name not in runs:
        raise ConfigError(f"continue_from: the free run of {c.previous} (which {name} continues) is not available")
    sim = runs[run_name]
    x_end = np.asarray(sim.x[index], dtype=float)
    if not c.step:
        return dict(zip(model.state_names, map(float, x_end)))
    h = float(np.median(np.diff(sim.t)))
    u_last = np.asarray(sim.u[index], dtype=float).reshape(1, -1)
    step = simulate(model, np.array([0.0, h]), np.vstack([u_last, u_last]),
                    params.value_dict(), dict(zip(model.state_names, map(float, x_end))), integrator)
    return dict(zip(model.state_names, map(float, step.x[-1])))


# --- estimation ------------------------------------------------------------------------------

def estimation_options(cfg: FitConfig):
    from .estimation import EstimationOptions
    from .estimation.options import linear_solver_available

    e = cfg.estimation
    try:
        integ = IntegratorOptions.from_mapping(e.integrator, "estimation.integrator")
    except ModelError as exc:
        raise ConfigError(str(exc)) from None
    if not linear_solver_available(e.linear_solver):
        raise ConfigError(f"estimation.linear_solver: {e.linear_solver!r} is not available in this IPOPT build "
                          "(the HSL solvers ma27/ma57/ma86/ma97 need the separately licensed HSL library); "
                          "use mumps")
    from .errors import EstimationError
    from .estimation import UncertaintyOptions

    try:
        unc = UncertaintyOptions.from_mapping(e.uncertainty, "estimation.uncertainty")
    except EstimationError as exc:
        raise ConfigError(str(exc)) from None
    return EstimationOptions(method=e.method, shooting_interval=e.shooting_interval, integrator=integ,
                             hessian=e.hessian, output_weights=dict(e.output_weights),
                             noise_sigma=dict(e.noise_sigma), tol=e.tol, max_iter=e.max_iter,
                             linear_solver=e.linear_solver, multistart=e.multistart, seed=e.seed,
                             init_nodes=e.init_nodes, state_bounds=dict(e.state_bounds), fallback=e.fallback,
                             on_stall=e.on_stall, exact_max_gap=e.exact_max_gap, compile=e.compile,
                             uncertainty=unc)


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
    from .estimation import free_run, metrics
    from .estimation.diagnostics import diverged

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
    from .errors import EstimationError
    from .estimation import EstimationOptions, EstimationProblem, UncertaintyOptions

    fixed = params
    for p in params:
        fixed = fixed.updated(p.name, vary=p.name in per_experiment)
    opts = EstimationOptions() if options is None else options
    # One start: the parameters are known, only a few states (and offsets) are fitted; Gauss–Newton
    # intervals are enough for the per-experiment values of a held-out record.
    opts = replace(opts, multistart=1, uncertainty=UncertaintyOptions(method="gauss_newton"),
                   **({"integrator": integrator} if integrator is not None else {}))
    try:
        res = EstimationProblem(model, exp, fixed, opts, per_experiment).solve()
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
    from .estimation.diagnostics import DIVERGED_RANGE_MULTIPLE, Finding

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
    from .estimation.diagnostics import FitDiagnostics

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
    from .estimation import EstimationProblem
    from .reporting.fit_report import write_fit_outputs
    from .reporting.run_folder import create_run_folder, run_status, write_yaml

    cfg = config if isinstance(config, FitConfig) else load_config(config)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    per_experiment = per_experiment_names(params, cfg.parameters)
    loaded = load_data(cfg, model)
    check_data_support(cfg, model, params, loaded, per_experiment)
    options = estimation_options(cfg)
    problem = EstimationProblem(model, loaded.experiments["train"], params, options,
                                per_experiment)  # validates inputs
    folder = create_run_folder(*default_run_folder(cfg, out))
    with run_status(folder) as status:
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

    Each run is labelled with its config ``name`` (``labels`` overrides); runs whose config names
    coincide are told apart by their run folder names. Returns ``(table, details)`` where
    ``table[label][output]`` is the MSE averaged over the evaluation experiments and
    ``details[label][experiment][output]`` the per-experiment metrics.
    """
    runs = [load_run(f) for f in folders]
    if labels and len(labels) != len(runs):
        raise ConfigError(f"--labels: {len(labels)} labels for {len(runs)} runs")
    if labels and len(set(labels)) != len(labels):
        dup = next(x for x in labels if list(labels).count(x) > 1)
        raise ConfigError(f"--labels: label {dup!r} is given twice")
    names = list(labels) if labels else run_labels(runs)
    table: dict = {}
    details: dict = {}
    for label, run in zip(names, runs):
        # Same integrator and weights as the run's own fit, so the comparison re-simulates what was fitted.
        opts = estimation_options(run.config)
        per = per_experiment_names(run.parameters, run.config.parameters)
        if data_files:
            sources = tuple(DataSource(path=Path(f).resolve()) for f in data_files)
        else:
            splits = run.config.data
            sources = splits.validation + splits.test or splits.train
        if not data_files and any(s.continue_from for s in sources):
            # held-out records that continue a training record: simulate the training records from their
            # fitted initial states (result.json) to reach the states the held-out ones start from
            loaded = load_data(run.config, run.model)
            ev = evaluate(run.model, run.parameters, loaded, _FittedStates(run.folder, loaded), opts.integrator,
                          opts, per)
            recs = {**ev["validation"], **ev["test"]} or ev["train"]
        else:
            cfg = replace(run.config, data=replace(run.config.data, train=tuple(replace(s, continue_from=None)
                                                                                 for s in sources),
                                                   validation=(), test=()))
            loaded = load_data(cfg, run.model)
            ev = evaluate(run.model, run.parameters,
                          LoadedData(loaded.datasets, {"test": loaded.experiments["train"]}), None,
                          opts.integrator, opts, per)
            recs = ev["test"]
        mse: dict[str, list[float]] = {}
        details[label] = {}
        for name, rec in recs.items():
            details[label][name] = rec["metrics"]
            for o, m in rec["metrics"].items():
                mse.setdefault(o, []).append(m["mse"])
        table[label] = {o: float(np.mean(v)) for o, v in mse.items()}
    return table, details


class _FittedStates:
    """The training initial states of a finished run (result.json), shaped like an EstimationResult for
    :func:`evaluate`: each training experiment is re-simulated from its fitted initial state."""

    def __init__(self, folder: Path, loaded: LoadedData) -> None:
        import json
        from types import SimpleNamespace

        doc = json.loads((Path(folder) / "result.json").read_text(encoding="utf-8"))
        states = doc.get("initial_states") or {}
        self.experiments = [SimpleNamespace(name=e.name, x0=states[e.name], free_run=None, parameters={})
                            for e in loaded.experiments.get("train", []) if e.name in states]


def run_labels(runs: Sequence[FittedRun]) -> list[str]:
    """One label per run: its config name; runs sharing a name are told apart by their run folder."""
    names = [r.config.name for r in runs]
    out = []
    for r, n in zip(runs, names):
        out.append(f"{n} ({r.folder.name})" if names.count(n) > 1 and r.folder.name != n else n)
    return _unique_labels(out)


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
    # Every config and golden file is checked before the first (long) refit.
    loaded_configs = [(cfg_path, load_config(cfg_path)) for cfg_path in configs]
    if not update:
        for cfg_path, cfg in loaded_configs:
            if not (golden_dir / f"{cfg.name}.json").is_file():
                raise ConfigError(f"regress: no golden file {golden_dir / (cfg.name + '.json')} for {cfg_path}; "
                                  "create it with --update")
    outcomes = []
    for cfg_path, cfg in loaded_configs:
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
        golden = json.loads(golden_path.read_text(encoding="utf-8"))
        outcomes.append(RegressOutcome(cfg.name, compare_to_golden(golden, doc), "", golden_path))
    return outcomes
