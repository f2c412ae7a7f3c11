"""Config data entries → model signals in SI units → estimation experiments (``load_data``)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..config import ColumnMap, DataSource, FitConfig
from ..data import Dataset, read_dataset
from ..differentiate import derivative_unit, differentiate
from ..errors import ConfigError, DataError
from ..integrators import IntegratorOptions
from ..models.base import Model
from ..params import ParameterSet
from ..data.units import known_units, to_si

log = logging.getLogger(__name__)

SPLITS = ("train", "validation", "test")


# --- data ----------------------------------------------------------------------------------

def _read_raw_source(src: DataSource, hold: set[str], where: str) -> list[Dataset]:
    """The recorded columns of one data entry in SI units, time as recorded (not yet checked uniform)."""
    if src.measured is not None:
        from ..data.measured import load_measured  # only configs with measured data need the manifest

        try:
            return [load_measured(src.measured)]
        except DataError as exc:
            raise DataError(f"{where}.measured: {exc}") from None
    if src.import_spec is not None:
        from ..data.importer import import_recording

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


def _unit_fix(key: str, column: str, recorded: str, si_unit: str, factor: float, model_unit: str,
              derivative: bool) -> str:
    """How to reconcile a column's unit with the model's: kelvin and degrees Celsius differ by an offset (the
    tool converts by factors only), so the fix is the column's offset with the unit it then has; otherwise the
    column's declared unit (when the file's is wrong) or a model written in the data's unit."""
    temps = {"K", "degC"}
    if not derivative and {si_unit, to_si(model_unit)[0]} == temps:
        if si_unit == "K":  # data in K (or mK), model in °C: value·factor − 273.15
            scale = "" if factor == 1.0 else f"scale: {factor:g}, "
            return (f"{recorded} and °C differ by an offset, which the tool does not apply by itself: set {key}: "
                    f"{{column: {column}, unit: degC, {scale}offset: -273.15}} "
                    "(or write the model in K)")
        return (f"°C and K differ by an offset, which the tool does not apply by itself: set {key}: "
                f"{{column: {column}, unit: K, offset: 273.15}} (or write the model in degC)")
    return (f"set {key}.unit if the file's unit is wrong, or convert the column (scale, offset) to a unit of "
            f"{model_unit!r}")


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
    from ..data.timegrid import ResampleSpec, is_uniform, regularize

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
                                    f"signal {name!r} is in {model_unit!r}; "
                                    + _unit_fix(f"{where}.columns.{name}", cm.column, recorded, si_unit, factor,
                                                model_unit, cm.derivative is not None))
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
                from ..data.timegrid import describe_time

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
            from ..data import validate_dataset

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
    from ..data.timegrid import ResampleSpec, regularize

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
    #: experiment name -> the config path of its data entry (``data.train[0]``), for messages
    sources: dict[str, str] = field(default_factory=dict)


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
    from ..estimation import Experiment

    first = chain[0]
    h = float(np.median(np.diff(first.t)))
    t, u, y = [first.t], [first.u], [first.y]
    ends = [first.t.size - 1]
    for exp, c in zip(chain[1:], conts):
        if abs(float(np.median(np.diff(exp.t))) - h) > 1e-6 * h:
            raise ConfigError(f"continue_from: {exp.name} has sample time {np.median(np.diff(exp.t)):.6g} s, "
                              f"{chain[0].name} {h:.6g} s; training records joined by continue_from need one")
        if exp.input_hold != first.input_hold:
            raise ConfigError(f"continue_from: {exp.name} has input_hold {exp.input_hold or 'default'}, "
                              f"{first.name} {first.input_hold or 'default'}; training records joined by "
                              "continue_from need one")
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
                        outputs=first.outputs, x0=first.x0, x0_free=first.x0_free, input_hold=first.input_hold)
    return joined, ends


def load_data(cfg: FitConfig, model: Model) -> LoadedData:
    """Every configured data entry as estimation experiments, split by split.

    Entries with ``continue_from`` start in the state their predecessor (the entry before, in the
    order train, validation, test, or the experiment named) ended in: training chains are joined into
    one experiment (so the fit constrains the state to be continuous across each junction); a held-out
    experiment is recorded in ``continuations`` and :func:`evaluate` starts its free run from the end of
    its predecessor's free run.
    """
    from ..estimation import Experiment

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
    from ..errors import EstimationError
    from ..estimation.options import resolve_state_bounds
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
                                 outputs=outputs, x0=x0, x0_free=free, input_hold=src.input_hold)
                if exp.name in loaded.sources and loaded.sources[exp.name].startswith(f"data.{split}["):
                    raise ConfigError(f"{where}: experiment name {exp.name!r} is already used by "
                                      f"{loaded.sources[exp.name]}; give one of them its own name "
                                      f"(e.g. name: {exp.name}_{i})")
                loaded.sources.setdefault(exp.name, where)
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
                where = loaded.sources.get(exp.name, f"the {split} experiment")
                raise ConfigError(f"estimation.shooting_interval: {e.shooting_interval} samples is not shorter than "
                                  f"{where} ({exp.name}, {exp.n} samples); one interval would span the "
                                  "whole record. Use fewer samples per interval, or estimation.method: "
                                  "single_shooting")


def check_data_support(cfg: FitConfig, model: Model, params: ParameterSet, loaded: LoadedData,
                       per_experiment: Sequence[str] = ()) -> list[str]:
    """Refuse training data that cannot support the unknowns, before any work (DataError naming the datasets).

    Returns the warnings about data that are accepted (also logged), for the run's status.

    * a measured output that is exactly constant in every training record (a dead sensor, a wrong
      column or a scale of 0: it carries no information about the dynamics). Constant in some records
      only is legitimate — an axis held still in those runs (the pitch of a yaw-only helicopter run) —
      and is logged;
    * no more residuals (samples × measured outputs, over the training records) than unknowns
      (free parameters, per-experiment ones once per record, plus the estimated initial states):
      the fit would interpolate, with no degree of freedom left to judge it;
    * multiple-shooting intervals at least as long as a record (:func:`_check_shooting_grid`).
    """
    train = loaded.experiments.get("train", [])
    constant: dict[str, list[tuple[str, float, int]]] = {}
    measured: dict[str, int] = {}
    for exp in train:
        for j, o in enumerate(exp.outputs):
            col = exp.y[:, j]
            measured[o] = measured.get(o, 0) + 1
            if col.size and np.all(col == col[0]):
                constant.setdefault(o, []).append((exp.name, float(col[0]), col.size))
    notes: list[str] = []
    for o, recs in constant.items():
        where = ", ".join(f"{loaded.sources.get(n, n)} ({n}: {v:g} over {k} samples)" for n, v, k in recs)
        if len(recs) == measured[o]:
            raise DataError(f"{where}: output {o!r} is exactly constant in every training record: it carries no "
                            f"information to fit; check the column mapping and scale (data.columns.{o}) or leave "
                            f"{o} out of data.outputs")
        notes.append(f"output {o} is exactly constant in {where}: a sensor dead there, a wrong column, or an axis "
                     "held still in that run")
        log.warning("%s", notes[-1])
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
    _check_shooting_grid(cfg, loaded)
    return notes


def continued_initial_state(model: Model, params: ParameterSet, loaded: LoadedData, name: str,
                            runs: Mapping[str, object], integrator: IntegratorOptions | None = None) -> dict[str, float]:
    """Initial state of held-out experiment ``name`` carried from its predecessor's free run.

    ``runs`` maps experiment names to their free runs (Simulation) as computed so far, in config order;
    a predecessor fitted as part of a joined training experiment is looked up there at its last sample.
    With ``Continuation.step`` the state is advanced one sample with the predecessor's last input.
    """
    from ..simulation import simulate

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
