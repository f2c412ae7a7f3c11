"""Raw recording + import spec → canonical datasets: signal map, units to SI, time to a uniform grid.

One spec drives both ``trms-id import`` (which writes the datasets) and a config's ``data:`` entry that
points at a raw file (which imports it when the config is loaded), so a recording is never converted by
hand. The spec, as YAML::

    format: csv                 # or mat; default from the file suffix
    delimiter: ";"              # CSV layout, each detected when left out: delimiter, quotechar,
    header_row: 1               #   header_row, units_row, data_row (1-based lines), decimal,
    decimal: ","                #   encoding, comment
    time: {column: "Time", unit: ms}     # or {variable: t}, {row: 1}, {sample_time: 0.01},
                                         #   {sample_time_column: Ts}; start_at_zero: true
    signals:                    # default: every numeric column, as named (after rename)
      theta: {column: "Angle [deg]"}              # unit from the header's [deg]
      u: {column: PWM, unit: "%"}
      enc: {row: 3, variable: data, unit: counts, counts_per_rev: 4096}
    rename: {Tiempo: t}         # for columns imported as they are
    units: {YAW: deg}           # ditto
    hold: [u]                   # signals resampled by zero-order hold (inputs); the rest interpolated
    resample: {dt: 0.01, max_gap: 0.05, gaps: split}   # or a number (dt)
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import ConfigError, DataError
from .dataset import Dataset, validate_dataset
from .rawfile import CsvLayout, RawTable, auto_mat_signals, constants, mat_signal, read_raw
from .timegrid import GAP_POLICIES, ResampleSpec, TimeBaseReport, describe_time, is_uniform, regularize
from .units import count_conversion, to_si

SPEC_KEYS = ("format", "delimiter", "quotechar", "header_row", "units_row", "data_row", "decimal", "encoding",
             "comment", "variable", "time", "signals", "rename", "units", "hold", "resample")
SIGNAL_KEYS = ("column", "variable", "row", "unit", "counts_per_rev", "resolution", "scale", "offset")
TIME_KEYS = ("column", "variable", "row", "unit", "sample_time", "sample_time_column", "start_at_zero")
RESAMPLE_KEYS = ("dt", "max_gap", "gaps")

_TIME_NAMES = ("t", "time", "times", "timestamp", "time_s", "time_ms", "tiempo", "zeit", "temps", "tempo", "tid")


# --- the spec ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SignalSpec:
    """Where one signal is in the raw file and in what unit it was recorded.

    ``column`` (CSV header, unit suffix stripped, or its 1-based position), or ``variable`` (MAT) with
    an optional ``row`` (1-based signal index of a matrix). The SI value is
    ``factor(unit) · (scale · raw + offset)``.
    """

    name: str
    column: str | int | None = None
    variable: str | None = None
    row: int | None = None
    unit: str | None = None
    counts_per_rev: float | None = None
    resolution: str | None = None
    scale: float = 1.0
    offset: float = 0.0

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "name" and v is not None
                and not (k == "scale" and v == 1.0) and not (k == "offset" and v == 0.0)}


@dataclass(frozen=True)
class TimeSpec:
    """Where time is: a column/variable/row in ``unit``, a sample time, or a sample-time column."""

    column: str | int | None = None
    variable: str | None = None
    row: int | None = None
    unit: str | None = None
    sample_time: float | None = None
    sample_time_column: str | None = None
    start_at_zero: bool = False

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None and not (k == "start_at_zero" and not v)}


@dataclass(frozen=True)
class ImportSpec:
    """A validated import spec (see the module docstring for the YAML form)."""

    format: str | None = None
    layout: CsvLayout = field(default_factory=CsvLayout)
    variable: str | None = None
    time: TimeSpec = field(default_factory=TimeSpec)
    signals: tuple[SignalSpec, ...] = ()
    rename: Mapping[str, str] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    hold: tuple[str, ...] = ()
    resample: ResampleSpec | None = None

    def to_dict(self) -> dict:
        d: dict[str, Any] = {}
        if self.format:
            d["format"] = self.format
        d.update(self.layout.to_dict())
        if d.get("quotechar") == '"':
            del d["quotechar"]
        if self.variable:
            d["variable"] = self.variable
        if self.time.to_dict():
            d["time"] = self.time.to_dict()
        if self.signals:
            d["signals"] = {s.name: s.to_dict() for s in self.signals}
        for key in ("rename", "units"):
            if getattr(self, key):
                d[key] = dict(getattr(self, key))
        if self.hold:
            d["hold"] = list(self.hold)
        if self.resample is not None:
            d["resample"] = self.resample.to_dict()
        return d


def _fail(where: str, msg: str) -> ConfigError:
    return ConfigError(f"{where}: {msg}")


def _check_keys(d: Mapping, allowed: tuple[str, ...], where: str) -> None:
    for k in d:
        if k not in allowed:
            raise _fail(f"{where}.{k}", f"unknown key (allowed: {', '.join(allowed)})")


def _opt_str(d: Mapping, key: str, where: str, one_char: bool = False) -> str | None:
    if key not in d or d[key] is None:
        return None
    v = d[key]
    if not isinstance(v, str) or not v:
        raise _fail(f"{where}.{key}", f"expected a non-empty string, got {v!r}")
    if one_char and len(v) != 1:
        raise _fail(f"{where}.{key}", f"expected one character, got {v!r}")
    return v


def _opt_line(d: Mapping, key: str, where: str, minimum: int = 1) -> int | None:
    if key not in d or d[key] is None:
        return None
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise _fail(f"{where}.{key}", f"expected a line number >= {minimum}, got {v!r}")
    return v


def _opt_number(d: Mapping, key: str, where: str, positive: bool = False) -> float | None:
    if key not in d or d[key] is None:
        return None
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(f"{where}.{key}", f"expected a finite number, got {v!r}")
    if positive and not v > 0:
        raise _fail(f"{where}.{key}", f"must be positive, got {v!r}")
    return float(v)


def _locator(d: Mapping, where: str) -> tuple[str | int | None, str | None, int | None]:
    column = d.get("column")
    if column is not None and (isinstance(column, bool) or not isinstance(column, (str, int))
                               or (isinstance(column, int) and column < 1) or column == ""):
        raise _fail(f"{where}.column", f"expected a column name or 1-based position, got {column!r}")
    variable = _opt_str(d, "variable", where)
    row = _opt_line(d, "row", where)
    if column is not None and (variable is not None or row is not None):
        raise _fail(where, "give column (a text file) or variable/row (a MAT file), not both")
    return column, variable, row


def parse_resample(v: Any, where: str) -> ResampleSpec:
    """``0.01`` or ``{dt: 0.01, max_gap: 0.05, gaps: split}`` → ResampleSpec (ConfigError naming the field)."""
    if isinstance(v, Mapping):
        _check_keys(v, RESAMPLE_KEYS, where)
        if "dt" not in v:
            raise _fail(f"{where}.dt", "missing (the grid step in s)")
        dt = _opt_number(v, "dt", where, positive=True)
        max_gap = _opt_number(v, "max_gap", where, positive=True)
        gaps = v.get("gaps", "refuse")
        if gaps not in GAP_POLICIES:
            raise _fail(f"{where}.gaps", f"{gaps!r} is not one of {', '.join(GAP_POLICIES)}")
        return ResampleSpec(dt, max_gap, gaps)
    dt = _opt_number({"dt": v}, "dt", where, positive=True)
    if dt is None:
        raise _fail(where, "expected a grid step in s or a mapping with dt, max_gap, gaps")
    return ResampleSpec(dt)


def _check_unit(unit: str | None, where: str, counts_per_rev=None, resolution=None) -> None:
    if unit is not None:
        count_conversion(unit, counts_per_rev=counts_per_rev, resolution=resolution, where=where)


def parse_import_spec(raw: Any, where: str = "import") -> ImportSpec:
    """Validate an import spec mapping; every defect is a ConfigError naming ``where.<field>``."""
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise _fail(where, f"expected a mapping (the import spec), got {type(raw).__name__}")
    _check_keys(raw, SPEC_KEYS, where)
    fmt = raw.get("format")
    if fmt is not None and fmt not in ("csv", "mat"):
        raise _fail(f"{where}.format", f"{fmt!r} is not one of csv, mat")
    delimiter = raw.get("delimiter")
    if delimiter is not None:
        if delimiter in ("tab", "\\t"):
            delimiter = "\t"
        elif delimiter in ("space", "blank", "whitespace"):
            delimiter = " "
        if not isinstance(delimiter, str) or len(delimiter) != 1:
            raise _fail(f"{where}.delimiter", f"expected one character (or tab, space), got {delimiter!r}")
    decimal = _opt_str(raw, "decimal", where, one_char=True)
    if decimal is not None and decimal not in ".,":
        raise _fail(f"{where}.decimal", f"expected '.' or ',', got {decimal!r}")
    encoding = _opt_str(raw, "encoding", where)
    if encoding is not None:
        import codecs

        try:
            codecs.lookup(encoding)
        except LookupError:
            raise _fail(f"{where}.encoding", f"unknown text encoding {encoding!r}") from None
    layout = CsvLayout(delimiter=delimiter, quotechar=_opt_str(raw, "quotechar", where, one_char=True) or '"',
                       header_row=_opt_line(raw, "header_row", where, minimum=0),
                       units_row=_opt_line(raw, "units_row", where), data_row=_opt_line(raw, "data_row", where),
                       decimal=decimal, encoding=encoding, comment=_opt_str(raw, "comment", where, one_char=True))
    if layout.header_row and layout.data_row and layout.data_row <= layout.header_row:
        raise _fail(f"{where}.data_row", f"line {layout.data_row} is not after the header line {layout.header_row}")
    t = raw.get("time") or {}
    if isinstance(t, str):
        t = {"column": t}
    if not isinstance(t, Mapping):
        raise _fail(f"{where}.time", f"expected a mapping (column/variable/row, unit, sample_time), got {t!r}")
    _check_keys(t, TIME_KEYS, f"{where}.time")
    tcol, tvar, trow = _locator(t, f"{where}.time")
    tunit = _opt_str(t, "unit", f"{where}.time")
    if tunit is not None and to_si(tunit, f"{where}.time.unit")[0] != "s":
        raise _fail(f"{where}.time.unit", f"{tunit!r} is not a unit of time")
    ts = _opt_number(t, "sample_time", f"{where}.time", positive=True)
    tsc = _opt_str(t, "sample_time_column", f"{where}.time")
    located = tcol is not None or tvar is not None or trow is not None
    if sum([located, ts is not None, tsc is not None]) > 1:
        raise _fail(f"{where}.time", "give one of a time column/variable/row, sample_time, or sample_time_column")
    start0 = t.get("start_at_zero", False)
    if not isinstance(start0, bool):
        raise _fail(f"{where}.time.start_at_zero", f"expected true or false, got {start0!r}")
    time = TimeSpec(tcol, tvar, trow, tunit, ts, tsc, start0)
    sigs = raw.get("signals") or {}
    if not isinstance(sigs, Mapping):
        raise _fail(f"{where}.signals", "expected a mapping signal name → {column|variable|row, unit, ...}")
    signals = []
    for name, s in sigs.items():
        sw = f"{where}.signals.{name}"
        if not isinstance(name, str) or not name.isidentifier() or name == "t":
            raise _fail(sw, "a signal name must be an identifier other than 't'")
        if isinstance(s, (str, int)) and not isinstance(s, bool):
            s = {"column": s}
        if not isinstance(s, Mapping):
            raise _fail(sw, f"expected a column name or a mapping, got {s!r}")
        _check_keys(s, SIGNAL_KEYS, sw)
        col, var, row = _locator(s, sw)
        if col is None and var is None and row is None:
            col = name
        unit = _opt_str(s, "unit", sw)
        cpr = _opt_number(s, "counts_per_rev", sw, positive=True)
        res = _opt_str(s, "resolution", sw)
        if (cpr is not None or res is not None) and unit is None:
            unit = "counts"
        _check_unit(unit, f"{sw}.unit", cpr, res)
        signals.append(SignalSpec(name, col, var, row, unit, cpr, res,
                                  _opt_number(s, "scale", sw) if "scale" in s else 1.0,
                                  _opt_number(s, "offset", sw) if "offset" in s else 0.0))
    rename = raw.get("rename") or {}
    if not isinstance(rename, Mapping) or not all(isinstance(k, str) and isinstance(v, str) for k, v in
                                                  rename.items()):
        raise _fail(f"{where}.rename", "expected a mapping old column name → new signal name")
    for old, new in rename.items():
        if not new.isidentifier() or new == "t":
            raise _fail(f"{where}.rename.{old}", f"{new!r} is not an identifier other than 't'")
    units = raw.get("units") or {}
    if not isinstance(units, Mapping):
        raise _fail(f"{where}.units", "expected a mapping column → unit")
    for k, u in units.items():
        if not isinstance(u, str):
            raise _fail(f"{where}.units.{k}", f"expected a unit name, got {u!r}")
        to_si(u, f"{where}.units.{k}")
    if signals and (rename or units):
        raise _fail(where, "rename/units are for columns imported as they are; with signals, give each signal's "
                           "column and unit there")
    hold = raw.get("hold") or ()
    if isinstance(hold, str):
        hold = (hold,)
    if not isinstance(hold, (list, tuple)) or not all(isinstance(h, str) for h in hold):
        raise _fail(f"{where}.hold", "expected a list of signal names (resampled by zero-order hold)")
    resample = parse_resample(raw["resample"], f"{where}.resample") if raw.get("resample") is not None else None
    return ImportSpec(fmt, layout, _opt_str(raw, "variable", where), time, tuple(signals), dict(rename),
                      dict(units), tuple(hold), resample)


# --- the import -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SignalReport:
    """Where a signal came from and how it was converted."""

    name: str
    source: str
    recorded_unit: str | None
    unit: str
    factor: float
    method: str = ""

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ImportResult:
    """The datasets an import produced (one per gap-free segment) and what it found on the way."""

    datasets: tuple[Dataset, ...]
    source: Path
    sha256: str
    layout: Mapping[str, Any]
    signals: tuple[SignalReport, ...]
    time: TimeBaseReport
    spec: ImportSpec
    unstated_units: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"source": str(self.source), "sha256": self.sha256, "layout": dict(self.layout),
                "signals": [s.to_dict() for s in self.signals], "time": self.time.to_dict(),
                "spec": self.spec.to_dict(), "unstated_units": list(self.unstated_units), "notes": list(self.notes),
                "datasets": [{"name": d.name, "rows": d.n, "start": float(d.t[0]), "stop": float(d.t[-1])}
                             for d in self.datasets]}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _column(table: RawTable, col: str | int, where: str) -> tuple[str, np.ndarray]:
    names = table.names()
    if isinstance(col, int):
        if not 1 <= col <= len(names):
            raise DataError(f"{where}: {table.path} has {len(names)} columns, column {col} asked for")
        return names[col - 1], table.arrays[names[col - 1]]
    if col in table.arrays:
        return col, table.arrays[col]
    from .rawfile import _identifier  # the header label as the reader names it

    for cand in (_identifier(col), _identifier(col.split("[")[0].split("(")[0])):
        if cand in table.arrays:
            return cand, table.arrays[cand]
    raise DataError(f"{where}: {table.path} has no column {col!r} (columns: {', '.join(names)})")


def _locate(table: RawTable, col, var, row, where: str) -> tuple[str, np.ndarray]:
    if table.kind == "mat":
        if col is not None:
            if isinstance(col, int):
                raise DataError(f"{where}: {table.path} is a MAT file; give variable/row, not a column position")
            var = col
        return (f"{var}" + (f"[row {row}]" if row else "")), mat_signal(table, var, row, where)
    if var is not None or row is not None:
        raise DataError(f"{where}: {table.path} is a text file; give a column, not variable/row")
    return _column(table, col, where)


def _find_time(table: RawTable, spec: TimeSpec, default_var: str | None, where: str):
    """(label, values in file units, unit or None) of the time base, or (label, None, None) for a sample time."""
    if spec.column is not None or spec.variable is not None or spec.row is not None:
        var = spec.variable or (default_var if spec.row is not None else None)
        label, values = _locate(table, spec.column, var, spec.row, f"{where}.time")
        return label, values, spec.unit or table.units.get(label)
    if spec.sample_time is not None or spec.sample_time_column is not None:
        return None, None, None
    if table.kind == "mat":
        for name in table.arrays:
            if name.lower() in _TIME_NAMES and table.arrays[name].size > 1:
                return name, table.arrays[name].ravel(), spec.unit
        return None, None, None
    for name in table.names():
        if name.lower() in _TIME_NAMES or name.lower().startswith("time"):
            return name, table.arrays[name], spec.unit or table.units.get(name)
    return None, None, None


def import_recording(path: str | Path, spec: ImportSpec | Mapping | None = None, *, name: str | None = None,
                     hold: Iterable[str] | None = None, resample: ResampleSpec | None = None,
                     where: str | None = None, validate: bool = True) -> ImportResult:
    """Read a raw recording and return canonical datasets (SI units, uniform time).

    Parameters
    ----------
    path : path
        A delimited text file or a MAT file.
    spec : ImportSpec or mapping, optional
        What to read (see the module docstring); default: detect everything.
    name : str, optional
        Dataset name (default the file stem); segments are named ``<name>_seg<k>``.
    hold : iterable of str, optional
        Signals resampled by zero-order hold, overriding ``spec.hold`` (a config passes the model's inputs).
    resample : ResampleSpec, optional
        Grid to bring a non-uniform record to, when the spec has none.
    where : str, optional
        Names the spec in messages (a config path); default the file.
    validate : bool
        Validate each dataset (default). ``False`` leaves non-uniform time to the caller.

    Raises
    ------
    DataError
        Unreadable file, a column/variable/row that is not there, a non-numeric cell or missing value
        (naming column and line), time that goes backwards, a gap (unless split), non-uniform time
        without a grid to resample to.
    ConfigError
        An invalid spec (naming the field).
    """
    path = Path(path)
    spec = spec if isinstance(spec, ImportSpec) else parse_import_spec(spec, where or "import")
    where = where or str(path)
    if spec.resample is not None and resample is not None:
        raise ConfigError(f"{where}: the grid is given twice (import.resample and the entry's resample); keep one")
    grid = spec.resample or resample
    table = read_raw(path, spec.format, spec.layout)
    notes: list[str] = list(table.dropped)
    t_label, t_raw, t_unit = _find_time(table, spec.time, spec.variable, where)
    n_rows = None
    if t_raw is not None:
        n_rows = t_raw.size
    # --- signals
    picked: list[tuple[SignalSpec, str, np.ndarray]] = []
    used = {t_label} if t_label else set()
    if spec.time.sample_time_column:
        used.add(spec.time.sample_time_column)
    if spec.signals:
        for s in spec.signals:
            var = s.variable or (spec.variable if s.row is not None else None)
            label, values = _locate(table, s.column, var, s.row, f"{where}: signal {s.name!r}")
            unit = s.unit or table.units.get(label)
            picked.append((SignalSpec(s.name, s.column, s.variable, s.row, unit, s.counts_per_rev, s.resolution,
                                      s.scale, s.offset), label, values))
    else:
        cands = (auto_mat_signals(table) if table.kind == "mat"
                 else {n: (n, None) for n in table.names()})
        for key, (label, row) in cands.items():
            if label in used or key in used:
                continue
            if table.kind == "text" and key in table.first_row_only:
                notes.append(f"column {key!r} holds a value on the first row only (a sample time?); not imported")
                continue
            values = mat_signal(table, label, row, where) if table.kind == "mat" else table.arrays[label]
            if n_rows is not None and values.size != n_rows:
                continue
            new = spec.rename.get(key, spec.rename.get(label, key))
            unit = spec.units.get(new, spec.units.get(key, table.units.get(label)))
            picked.append((SignalSpec(new, unit=unit), label + (f"[row {row}]" if row else ""), values))
        unknown = [k for k in list(spec.rename) + list(spec.units)
                   if k not in cands and k not in [p[0].name for p in picked]]
        if unknown:
            raise DataError(f"{where}: rename/units name {unknown[0]!r}, which is not a column of {path} "
                            f"(columns: {', '.join(cands)})")
    if not picked:
        raise DataError(f"{where}: no signal columns found in {path} (besides time)")
    names = [p[0].name for p in picked]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise DataError(f"{where}: two signals are called {dup[0]!r}; rename one")
    sizes = {p[1]: p[2].size for p in picked}
    n = n_rows if n_rows is not None else next(iter(sizes.values()))
    wrong = [k for k, v in sizes.items() if v != n]
    if wrong:
        raise DataError(f"{where}: {wrong[0]!r} has {sizes[wrong[0]]} samples, time has {n}")
    # --- time in s
    if t_raw is not None:
        tu = t_unit or "s"
        si, f = to_si(tu, f"{where}.time.unit")
        if si != "s":
            raise DataError(f"{where}: time column {t_label!r} is in {tu!r}, not a unit of time; set time.unit")
        t = t_raw * f
        if t_unit is None:
            step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
            if step >= 1.0:
                notes.append(f"time column {t_label!r} has no stated unit and steps of {step:g}: taken as s "
                             "(set time.unit, e.g. ms, if it is not)")
        t_source = f"{t_label} [{tu}]"
    else:
        ts = spec.time.sample_time
        if spec.time.sample_time_column:
            lab, col = _column(table, spec.time.sample_time_column, f"{where}.time.sample_time_column")
            ts_unit = spec.time.unit or table.units.get(lab) or "s"
            ts = float(col[0]) * to_si(ts_unit, f"{where}.time.unit")[1] if col.size else float("nan")
            if not (math.isfinite(ts) and ts > 0):
                raise DataError(f"{where}: sample-time column {lab!r} holds {col[0]!r} on its first row, not a "
                                "positive number")
            t_source = f"k · {ts:g} s (sample time from column {lab!r}, first row)"
        elif ts is None:
            first = [c for c in table.first_row_only]
            if len(first) == 1:
                lab = first[0]
                ts_unit = spec.time.unit or table.units.get(lab) or "s"
                ts = float(table.arrays[lab][0]) * to_si(ts_unit, f"{where}.time.unit")[1]
                if not ts > 0:
                    raise DataError(f"{where}: column {lab!r} (first row only) holds {ts!r}, not a sample time")
                notes.append(f"time: k · {ts:g} s from the sample-time column {lab!r} (first row only)")
                t_source = f"k · {ts:g} s (sample time from column {lab!r}, first row)"
            else:
                raise DataError(f"{where}: no time column found in {path} (columns: {', '.join(table.names())}); "
                                "give time.column (or variable/row) or time.sample_time")
        else:
            t_source = f"k · {ts:g} s (stated sample time)"
        t = np.arange(n, dtype=float) * ts
    if spec.time.start_at_zero and t.size:
        t = t - t[0]
    # --- values in SI
    signals: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    reports: list[SignalReport] = []
    unstated: list[str] = []
    for s, label, values in picked:
        sw = f"{where}: signal {s.name!r}"
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            k = int(bad[0])
            line = f"line {table.line(k)}" if table.kind == "text" else f"sample {k + 1}"
            raise DataError(f"{where}: column {label!r} (signal {s.name!r}), {line}: value is missing or not "
                            f"finite ({bad.size} such value(s))")
        if s.unit is None:
            unstated.append(s.name)
            si, factor = "-", 1.0
        else:
            si, factor = count_conversion(s.unit, counts_per_rev=s.counts_per_rev, resolution=s.resolution,
                                          where=f"{sw} unit")
            if si in ("counts", "counts/s", "MU") and s.unit != "MU":
                raise DataError(f"{sw}: recorded in {s.unit!r}; state the encoder resolution (counts_per_rev or "
                                "resolution) so it can be converted")
        signals[s.name] = factor * (s.scale * values + s.offset)
        units[s.name] = si
        reports.append(SignalReport(s.name, label, s.unit, si, factor))
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        k = int(bad_t[0])
        line = f"line {table.line(k)}" if table.kind == "text" else f"sample {k + 1}"
        raise DataError(f"{where}: time column {t_label!r}, {line}: value is missing or not finite")
    hold_set = set(spec.hold if hold is None else hold)
    unknown_hold = [h for h in spec.hold if h not in signals]
    if unknown_hold:
        raise ConfigError(f"{where}.hold: {unknown_hold[0]!r} is not an imported signal ({', '.join(signals)})")
    base = name or path.stem
    meta_common = {"kind": "imported", "source_file": str(path), "sha256": _sha256(path), "time_source": t_source,
                   "import": spec.to_dict(), "layout": dict(table.layout),
                   "recorded_units": {r.name: r.recorded_unit for r in reports},
                   **({"units_not_stated": unstated} if unstated else {}),
                   **({"constants": constants(table)} if table.kind == "mat" and constants(table) else {})}
    if grid is not None:
        segments, trep = regularize(t, signals, grid, hold=hold_set, where=where)
        reports = [SignalReport(r.name, r.source, r.recorded_unit, r.unit, r.factor, trep.methods.get(r.name, ""))
                   for r in reports]
    else:
        trep = describe_time(t, where)
        if not is_uniform(t) and validate:
            hint = (f"; {len(trep.gaps)} gap(s) longer than {trep.max_gap:.3g} s, first at t = {trep.gaps[0][0]:.6g} s"
                    if trep.gaps else "")
            raise DataError(f"{where}: time is not uniform (steps {trep.min_step:.6g}–{trep.max_step:.6g} s, median "
                            f"{trep.median_step:.6g} s{hint}); give a grid to resample to (resample: "
                            f"{float(f'{trep.median_step:.2g}'):g}, or --resample)")
        segments = [(t, signals)]
    datasets = []
    for k, (tg, sig) in enumerate(segments):
        dname = base if len(segments) == 1 else f"{base}_seg{k + 1}"
        meta = {**meta_common, "time_base": trep.to_dict(),
                **({"segment": k + 1, "segments": len(segments)} if len(segments) > 1 else {})}
        ds = Dataset(dname, tg, sig, units, meta)
        if validate:
            validate_dataset(ds, source=f"{where} (imported{f', segment {k + 1}' if len(segments) > 1 else ''})")
        datasets.append(ds)
    if unstated:
        notes.append(f"no unit stated for {', '.join(unstated)}: stored as '-' (state them: units/signals.<name>.unit,"
                     " or --unit NAME=UNIT)")
    return ImportResult(tuple(datasets), path, meta_common["sha256"], dict(table.layout), tuple(reports), trep, spec,
                        tuple(unstated), tuple(notes))
