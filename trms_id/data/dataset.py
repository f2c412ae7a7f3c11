"""Datasets: a time base, named signals in SI units, and their provenance."""

from __future__ import annotations

import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import yaml

from ..errors import DataError
from ..names import FILE_STEM
from .units import known_units, to_si

FORMAT = "trms-id-dataset-1"
"""Value of the sidecar's ``format`` key; bump it when the layout changes."""

SIDECAR_KEYS = ("format", "sample_time", "rows", "units", "meta")
"""The keys a sidecar may have; any other key is a DataError (a typo must not pass silently)."""

UNIFORM_RTOL = 1e-6
"""Default tolerance of the uniform-time check, relative to the sample time."""


@dataclass(frozen=True)
class Dataset:
    """A recorded or synthetic experiment.

    Parameters
    ----------
    name : str
        Identifier (file stem for files on disk).
    t : (N,) array
        Sample times in s, strictly increasing and uniform.
    signals : mapping name → (N,) array
        One array per signal, named as the model names it, SI units.
    units : mapping name → str
        Unit of each signal (``t`` is always s).
    meta : mapping
        Provenance: source file, sample time, generating model, true parameters, seed, noise.
    """

    name: str
    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    units: Mapping[str, str] = field(default_factory=dict)
    meta: Mapping = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).ravel()
        object.__setattr__(self, "t", t)
        sig = {}
        for k, v in self.signals.items():
            arr = np.asarray(v, dtype=float).ravel()
            if arr.shape != t.shape:
                raise DataError(f"dataset {self.name}: column {k!r} has {arr.size} samples, time has {t.size}")
            sig[k] = arr
        object.__setattr__(self, "signals", sig)
        object.__setattr__(self, "units", dict(self.units))
        object.__setattr__(self, "meta", dict(self.meta))

    @property
    def n(self) -> int:
        return self.t.size

    @property
    def dt(self) -> float:
        return float(np.mean(np.diff(self.t))) if self.t.size > 1 else float("nan")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.signals)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise DataError(f"dataset {self.name}: missing column {name!r} (has: {', '.join(self.signals)})") from None

    def columns(self, names) -> np.ndarray:
        """(N, len(names)) array of the named signals; a missing one is a DataError naming it."""
        names = tuple(names)
        if not names:
            return np.zeros((self.n, 0))
        return np.column_stack([self[n] for n in names])

    def window(self, start: float | None = None, stop: float | None = None) -> "Dataset":
        """The samples with start <= t <= stop (time kept as recorded)."""
        lo = -np.inf if start is None else start
        hi = np.inf if stop is None else stop
        keep = (self.t >= lo) & (self.t <= hi)
        if keep.sum() < 2:
            raise DataError(f"dataset {self.name}: time window [{start}, {stop}] keeps fewer than 2 samples")
        return Dataset(self.name, self.t[keep], {k: v[keep] for k, v in self.signals.items()}, self.units,
                       {**self.meta, "window": [start, stop]})

    def with_signals(self, signals: Mapping[str, np.ndarray], units: Mapping[str, str] | None = None) -> "Dataset":
        return Dataset(self.name, self.t, {**self.signals, **signals}, {**self.units, **(units or {})}, self.meta)


# --- validation ----------------------------------------------------------------------------
def si_unit_names() -> frozenset[str]:
    """The unit names a canonical dataset may use: the SI base names of :mod:`trms_id.data.units`."""
    return frozenset(u for u in known_units() if to_si(u) == (u, 1.0))


def _row(k: int, lines: bool) -> str:
    """Human row label: data rows count from 1; in a file the header is line 1, so row k is line k+1."""
    return f"row {k + 1} (line {k + 2})" if lines else f"row {k + 1}"


def validate_dataset(ds: Dataset, required: Iterable[str] = (), source: str = "",
                     rtol: float = UNIFORM_RTOL, sample_time: float | None = None) -> Dataset:
    """Check a dataset and return it unchanged; every failure is a DataError naming source and column.

    Parameters
    ----------
    ds : Dataset
    required : iterable of str
        Columns that must be present.
    source : str
        What to call the data in messages (a file path); default ``dataset <name>``.
    rtol : float
        Uniform-time tolerance relative to the sample time.
    sample_time : float, optional
        Nominal sample time in s; default the median time step.

    Checks: at least two samples; every value finite (the first bad row is named); time strictly
    increasing and uniform; required columns present; every column has a known SI unit.
    """
    return _validate(ds, tuple(required), source, rtol, sample_time, lines=False)


def _validate(ds: Dataset, required: tuple[str, ...], source: str, rtol: float, sample_time: float | None,
              lines: bool) -> Dataset:
    src = source or f"dataset {ds.name}"
    if ds.n < 2:
        raise DataError(f"{src}: has {ds.n} sample(s); a dataset needs at least 2")
    for name, values in (("t", ds.t), *ds.signals.items()):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            k = int(bad[0])
            raise DataError(f"{src}: column {name!r}, {_row(k, lines)}: value {float(values[k])!r} is not finite "
                            f"({bad.size} non-finite value(s) in this column)")
    d = np.diff(ds.t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(f"{src}: column 't', {_row(k, lines)}: time {float(ds.t[k])!r} s does not increase "
                        f"(previous sample {float(ds.t[k - 1])!r} s)")
    nominal = float(np.median(d)) if sample_time is None else float(sample_time)
    bad = np.flatnonzero(np.abs(d - nominal) > rtol * nominal)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(f"{src}: column 't', {_row(k, lines)}: time step {float(d[k - 1])!r} s differs from the sample "
                        f"time {nominal!r} s (time must be uniform to {rtol:g}·dt)")
    missing = [c for c in required if c not in ds.signals]
    if missing:
        raise DataError(f"{src}: missing required column {missing[0]!r} (columns: {', '.join(ds.names) or 'none'})")
    allowed = si_unit_names()
    for name in ds.names:
        if name not in ds.units:
            raise DataError(f"{src}: column {name!r} has no unit")
        unit = ds.units[name]
        if not isinstance(unit, str) or unit not in allowed:
            raise DataError(f"{src}: column {name!r}: unknown unit {unit!r} "
                            f"(SI names: {', '.join(sorted(allowed))})")
    for name, unit in ds.units.items():
        if name == "t":
            if unit != "s":
                raise DataError(f"{src}: column 't': time unit must be 's', got {unit!r}")
        elif name not in ds.signals:
            raise DataError(f"{src}: a unit is given for column {name!r}, which the data does not have")
    return ds


# --- writing -------------------------------------------------------------------------------
_STEM = FILE_STEM  # the one rule for names that become file names (trms_id.names)


def _plain(value: Any, where: str) -> Any:
    """A YAML-safe copy of meta: numpy scalars/arrays → Python numbers/lists, tuples → lists."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return _plain(value.tolist(), where)
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise DataError(f"{where}: cannot store a {type(value).__name__} in a dataset sidecar")


def write_dataset(ds: Dataset, folder: str | Path) -> Path:
    """Write ``<folder>/<name>.csv`` and its sidecar ``<name>.yaml``; returns the CSV path.

    The CSV has the header ``t,<signal>,...`` and one row per sample; every value is written with
    ``repr`` (the shortest string that reads back to the same float), so a write/read round trip is
    exact and the same dataset always gives the same bytes. The sidecar holds the format tag, the
    sample time (s), the row count, the unit of every column and ``meta`` (provenance). The dataset
    is validated first; nothing is written for an invalid one. ``meta["file"]`` (set by
    :func:`read_dataset`) is not stored: it is where the file is, not what it holds.
    """
    if not isinstance(ds.name, str) or not _STEM.fullmatch(ds.name):
        raise DataError(f"dataset name {ds.name!r} is not a valid file stem (letters, digits, _ . -)")
    validate_dataset(ds)
    for name in ds.names:
        if not name.isidentifier() or name == "t":
            raise DataError(f"dataset {ds.name}: column name {name!r} must be an identifier other than 't'")
    meta = _plain({k: v for k, v in ds.meta.items() if k != "file"}, "meta")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cols = [ds.t.tolist()] + [ds[n].tolist() for n in ds.names]
    out = io.StringIO()
    out.write(",".join(("t",) + ds.names) + "\n")
    for row in zip(*cols):
        out.write(",".join(map(float.__repr__, row)) + "\n")
    # Rounded to 12 digits so the sidecar shows 0.01, not the mean of rounded steps.
    sample_time = float(f"{(ds.t[-1] - ds.t[0]) / (ds.n - 1):.12g}")
    doc = {"format": FORMAT, "sample_time": sample_time, "rows": ds.n,
           "units": {"t": "s", **{n: ds.units[n] for n in ds.names}}, "meta": meta}
    text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, default_flow_style=False, width=100)
    csv_path = folder / f"{ds.name}.csv"
    csv_path.write_bytes(out.getvalue().encode("utf-8"))
    csv_path.with_suffix(".yaml").write_bytes(text.encode("utf-8"))
    return csv_path


# --- reading -------------------------------------------------------------------------------
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NONFINITE = {f"{s}{w}" for s in ("", "+", "-") for w in ("nan", "inf", "infinity")}


def read_dataset(path: str | Path, required: Iterable[str] = (), rtol: float = UNIFORM_RTOL) -> Dataset:
    """Read a canonical dataset (the ``.csv`` or its ``.yaml`` sidecar may be named).

    Parameters
    ----------
    path : str or Path
        ``<name>.csv`` or ``<name>.yaml``; the other file must sit next to it.
    required : iterable of str
        Columns that must be present.
    rtol : float
        Uniform-time tolerance relative to the sidecar's sample time.

    Returns
    -------
    Dataset
        Named after the file stem; ``meta`` is the sidecar's meta plus ``file`` (the CSV path).

    Raises
    ------
    DataError
        For a missing file, malformed YAML or CSV, unknown sidecar key, unknown unit, non-finite
        value, non-increasing or non-uniform time, or a missing required column; the message names
        the file and, where there is one, the column and row.
    """
    path = Path(path)
    if path.suffix not in (".csv", ".yaml"):
        raise DataError(f"{path}: a dataset is a .csv file with a .yaml sidecar (got suffix {path.suffix!r})")
    csv_path, yaml_path = path.with_suffix(".csv"), path.with_suffix(".yaml")
    for p, what in ((csv_path, "dataset file"), (yaml_path, "dataset sidecar")):
        if not p.is_file():
            raise DataError(f"{p}: {what} does not exist")
    side = _read_sidecar(yaml_path)
    header, columns = _read_csv(csv_path)
    if len(columns[0]) != side["rows"]:
        raise DataError(f"{csv_path}: has {len(columns[0])} data rows but the sidecar {yaml_path.name} says "
                        f"rows: {side['rows']} (truncated or appended file?)")
    units = side["units"]
    for name in header:
        if name not in units:
            raise DataError(f"{yaml_path}: column {name!r} has no unit (units lists: {', '.join(units)})")
    for name in units:
        if name not in header:
            raise DataError(f"{yaml_path}: unit given for column {name!r}, which {csv_path.name} does not have")
    ds = Dataset(csv_path.stem, np.array(columns[0]), {n: np.array(c) for n, c in zip(header[1:], columns[1:])},
                 {n: u for n, u in units.items() if n != "t"}, {**side["meta"], "file": str(csv_path)})
    return _validate(ds, tuple(required), str(csv_path), rtol, side["sample_time"], lines=True)


def _read_sidecar(path: Path) -> dict:
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        doc = yaml.safe_load(text)
    except Exception as exc:  # any failure of the YAML library means the file is malformed
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{path}: malformed YAML: {first}") from None
    if not isinstance(doc, dict):
        raise DataError(f"{path}: the sidecar must be a YAML mapping with keys {', '.join(SIDECAR_KEYS)}")
    for key in doc:
        if key not in SIDECAR_KEYS:
            raise DataError(f"{path}: unknown sidecar key {key!r} (allowed: {', '.join(SIDECAR_KEYS)})")
    for key in ("format", "sample_time", "rows", "units"):
        if key not in doc:
            raise DataError(f"{path}: sidecar key {key!r} is missing")
    if doc["format"] != FORMAT:
        raise DataError(f"{path}: format must be {FORMAT!r}, got {doc['format']!r}")
    st = doc["sample_time"]
    if isinstance(st, bool) or not isinstance(st, (int, float)) or not (math.isfinite(st) and st > 0):
        raise DataError(f"{path}: sample_time must be a positive number of seconds, got {st!r}")
    rows = doc["rows"]
    if isinstance(rows, bool) or not isinstance(rows, int) or rows < 2:
        raise DataError(f"{path}: rows must be an integer >= 2, got {rows!r}")
    units = doc["units"]
    if not isinstance(units, dict) or not all(isinstance(k, str) for k in units):
        raise DataError(f"{path}: units must map column names to unit names, got {units!r}")
    allowed = si_unit_names()
    for name, unit in units.items():
        if not isinstance(unit, str) or unit not in allowed:
            raise DataError(f"{path}: column {name!r}: unknown unit {unit!r} (SI names: {', '.join(sorted(allowed))})")
    if "t" not in units:
        raise DataError(f"{path}: column 't' has no unit (it must be 's')")
    if units["t"] != "s":
        raise DataError(f"{path}: column 't': time unit must be 's', got {units['t']!r}")
    meta = doc.get("meta")
    meta = {} if meta is None else meta
    if not isinstance(meta, dict):
        raise DataError(f"{path}: meta must be a mapping, got {type(meta).__name__}")
    return {"sample_time": float(st), "rows": rows, "units": dict(units), "meta": meta}


def _read_csv(path: Path) -> tuple[list[str], list[list[float]]]:
    """Header and columns of a canonical CSV: plain comma-separated numbers, no quoting."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    if not text.strip():
        raise DataError(f"{path}: file is empty")
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()  # the newline that ends the last row
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    header = lines[0].split(",")
    if header[0] != "t":
        raise DataError(f"{path}: line 1: the first column must be 't' (time in s), got {header[0]!r}")
    seen: set[str] = set()
    for name in header:
        if not name.isidentifier():
            raise DataError(f"{path}: line 1: column name {name!r} is not an identifier")
        if name in seen:
            raise DataError(f"{path}: line 1: column {name!r} appears twice")
        seen.add(name)
    columns: list[list[float]] = [[] for _ in header]
    for k, line in enumerate(lines[1:]):
        fields = line.split(",")
        if len(fields) != len(header):
            raise DataError(f"{path}: {_row(k, True)} has {len(fields)} field(s), the header has {len(header)}")
        for name, col, tok in zip(header, columns, fields):
            if _NUMBER.fullmatch(tok) or tok.lower() in _NONFINITE:
                col.append(float(tok))  # non-finite values are reported by the validation, by column
            else:
                raise DataError(f"{path}: column {name!r}, {_row(k, True)}: {tok[:40]!r} is not a number")
    if not columns[0]:
        raise DataError(f"{path}: has a header but no data rows")
    return header, columns
