"""Datasets: a time base, named signals in SI units, and their provenance."""

from __future__ import annotations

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


_CHECK_BLOCK = 1 << 16  # samples per block of the value and time checks


def _check_finite(ds: Dataset, src: str, lines: bool) -> None:
    """Every value finite; the first non-finite one is a DataError naming its column and row."""
    for name, values in (("t", ds.t), *ds.signals.items()):
        if np.isfinite(values).all():  # a one-byte mask per sample; the rare failure is located below
            continue
        bad = np.flatnonzero(~np.isfinite(values))
        k = int(bad[0])
        raise DataError(f"{src}: column {name!r}, {_row(k, lines)}: value {float(values[k])!r} is not finite "
                        f"({bad.size} non-finite value(s) in this column)")


def _validate(ds: Dataset, required: tuple[str, ...], source: str, rtol: float, sample_time: float | None,
              lines: bool) -> Dataset:
    src = source or f"dataset {ds.name}"
    if ds.n < 2:
        raise DataError(f"{src}: has {ds.n} sample(s); a dataset needs at least 2")
    _check_finite(ds, src, lines)
    t = ds.t
    nominal = float(np.median(np.diff(t))) if sample_time is None else float(sample_time)
    # in blocks: whole-record temporaries (steps, masks) would double the peak memory of a large read
    for i in range(0, t.size - 1, _CHECK_BLOCK):
        d = np.diff(t[i:i + _CHECK_BLOCK + 1])
        bad = np.flatnonzero(d <= 0)
        if bad.size:
            k = i + int(bad[0]) + 1
            raise DataError(f"{src}: column 't', {_row(k, lines)}: time {float(t[k])!r} s does not increase "
                            f"(previous sample {float(t[k - 1])!r} s)")
        bad = np.flatnonzero(np.abs(d - nominal) > rtol * nominal)
        if bad.size:
            k = i + int(bad[0]) + 1
            raise DataError(f"{src}: column 't', {_row(k, lines)}: time step {float(t[k] - t[k - 1])!r} s differs "
                            f"from the sample time {nominal!r} s (time must be uniform to {rtol:g}·dt)")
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

FILE_FORMATS = ("csv", "parquet")
"""Data-file formats of a canonical dataset; the sidecar is the same for both."""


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


def write_dataset(ds: Dataset, folder: str | Path, format: str = "csv") -> Path:
    """Write ``<folder>/<name>.csv`` (or ``.parquet``) and its sidecar ``<name>.yaml``; returns the data path.

    The CSV has the header ``t,<signal>,...`` and one row per sample; every value is written with
    ``repr`` (the shortest string that reads back to the same float), so a write/read round trip is
    exact and the same dataset always gives the same bytes. Parquet stores the same columns as
    float64 (exact by construction). The sidecar holds the format tag, the sample time (s), the row
    count, the unit of every column and ``meta`` (provenance). The dataset is validated first; nothing
    is written for an invalid one. ``meta["file"]`` (set by :func:`read_dataset`) is not stored: it is
    where the file is, not what it holds.
    """
    if format not in FILE_FORMATS:
        raise DataError(f"dataset {ds.name}: unknown file format {format!r} (formats: {', '.join(FILE_FORMATS)})")
    if not isinstance(ds.name, str) or not _STEM.fullmatch(ds.name):
        raise DataError(f"dataset name {ds.name!r} is not a valid file stem (letters, digits, _ . -)")
    validate_dataset(ds)
    for name in ds.names:
        if not name.isidentifier() or name == "t":
            raise DataError(f"dataset {ds.name}: column name {name!r} must be an identifier other than 't'")
    meta = _plain({k: v for k, v in ds.meta.items() if k != "file"}, "meta")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    # Rounded to 12 digits so the sidecar shows 0.01, not the mean of rounded steps.
    sample_time = float(f"{(ds.t[-1] - ds.t[0]) / (ds.n - 1):.12g}")
    doc = {"format": FORMAT, "sample_time": sample_time, "rows": ds.n,
           "units": {"t": "s", **{n: ds.units[n] for n in ds.names}}, "meta": meta}
    text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, default_flow_style=False, width=100)
    data_path = folder / f"{ds.name}.{format}"
    other = data_path.with_suffix(".parquet" if format == "csv" else ".csv")
    if format == "csv":
        # column by column: one repr per value, then rows joined (the bytes of the row-wise loop, faster)
        cols = [list(map(float.__repr__, ds.t.tolist()))] + [list(map(float.__repr__, ds[n].tolist()))
                                                             for n in ds.names]
        body = "\n".join(map(",".join, zip(*cols)))
        data_path.write_bytes((",".join(("t",) + ds.names) + "\n" + body + "\n").encode("utf-8"))
    else:
        pa, pq = _pyarrow("write Parquet")
        table = pa.table({"t": ds.t, **{n: ds[n] for n in ds.names}})
        pq.write_table(table, data_path, row_group_size=PARQUET_ROW_GROUP)
    # a stale file of the other format would make the sidecar ambiguous
    other.unlink(missing_ok=True)
    data_path.with_suffix(".yaml").write_bytes(text.encode("utf-8"))
    return data_path


def _pyarrow(what: str):
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - pyarrow is a dependency; this is for broken installs
        raise DataError(f"cannot {what}: the pyarrow package is not installed (pip install pyarrow)") from None
    return pa, pq


# --- reading -------------------------------------------------------------------------------
# ASCII digits only: float() would also take other scripts' digits, which no logger writes.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NONFINITE = {f"{s}{w}" for s in ("", "+", "-") for w in ("nan", "inf", "infinity")}
CSV_BLOCK_BYTES = 1 << 18
"""Bytes per block of the streaming CSV parse (peak memory beyond the arrays is a few blocks)."""
PARQUET_ROW_GROUP = 1 << 14
"""Rows per Parquet row group written, and per batch read: a reader holds one row group at a time."""


def dataset_files(path: str | Path) -> tuple[Path, Path]:
    """(data file, sidecar) of a canonical dataset named by either; DataError when one is missing.

    The data file is ``<name>.csv`` or ``<name>.parquet``; naming the sidecar finds whichever exists.
    """
    path = Path(path)
    if path.suffix not in (".csv", ".parquet", ".yaml"):
        raise DataError(f"{path}: a dataset is a .csv or .parquet file with a .yaml sidecar "
                        f"(got suffix {path.suffix!r})")
    yaml_path = path.with_suffix(".yaml")
    if path.suffix == ".yaml":
        found = [p for p in (path.with_suffix(".csv"), path.with_suffix(".parquet")) if p.is_file()]
        if len(found) > 1:
            raise DataError(f"{path}: both {found[0].name} and {found[1].name} exist; name the data file")
        data_path = found[0] if found else path.with_suffix(".csv")
    else:
        data_path = path
    if not data_path.is_file():
        raise DataError(f"{data_path}: dataset file does not exist")
    if not yaml_path.is_file():
        raise DataError(f"{yaml_path}: dataset sidecar does not exist ({data_path.name} is not a canonical "
                        "dataset: convert a raw recording with 'trms-id import', or give the config entry an "
                        "'import:' mapping)")
    return data_path, yaml_path


def is_canonical(path: str | Path) -> bool:
    """True when ``path`` is a .csv/.parquet file with a .yaml sidecar beside it (a canonical dataset)."""
    path = Path(path)
    return path.suffix in (".csv", ".parquet") and path.is_file() and path.with_suffix(".yaml").is_file()


def read_dataset(path: str | Path, required: Iterable[str] = (), rtol: float = UNIFORM_RTOL,
                 uniform: bool = True) -> Dataset:
    """Read a canonical dataset (the ``.csv``/``.parquet`` data file or its ``.yaml`` sidecar may be named).

    Parameters
    ----------
    path : str or Path
        ``<name>.csv``, ``<name>.parquet`` or ``<name>.yaml``; the other file must sit next to it.
    required : iterable of str
        Columns that must be present.
    rtol : float
        Uniform-time tolerance relative to the sidecar's sample time.
    uniform : bool
        Check that time is strictly increasing and uniform (default). ``False`` leaves the time base
        to the caller, which resamples it (:mod:`trms_id.data.timegrid`) and validates the result:
        a jittered record must not be refused before resampling can fix it.

    Returns
    -------
    Dataset
        Named after the file stem; ``meta`` is the sidecar's meta plus ``file`` (the data path).

    Raises
    ------
    DataError
        For a missing file, malformed YAML, CSV or Parquet, unknown sidecar key, unknown unit,
        non-finite value, non-increasing or non-uniform time, or a missing required column; the
        message names the file and, where there is one, the column and row.
    """
    data_path, yaml_path = dataset_files(path)
    side = _read_sidecar(yaml_path)
    if data_path.suffix == ".csv":
        header, columns = _read_csv(data_path, side["rows"])
    else:
        header, columns = _read_parquet(data_path, side["rows"])
    if columns[0].size != side["rows"]:
        raise DataError(f"{data_path}: has {columns[0].size} data rows but the sidecar {yaml_path.name} says "
                        f"rows: {side['rows']} (truncated or appended file?)")
    units = side["units"]
    for name in header:
        if name not in units:
            raise DataError(f"{yaml_path}: column {name!r} has no unit (units lists: {', '.join(units)})")
    for name in units:
        if name not in header:
            raise DataError(f"{yaml_path}: unit given for column {name!r}, which {data_path.name} does not have")
    ds = Dataset(data_path.stem, columns[0], dict(zip(header[1:], columns[1:])),
                 {n: u for n, u in units.items() if n != "t"}, {**side["meta"], "file": str(data_path)})
    if not uniform:
        return _validate_values(ds, tuple(required), str(data_path), lines=True)
    return _validate(ds, tuple(required), str(data_path), rtol, side["sample_time"], lines=True)


def _validate_values(ds: Dataset, required: tuple[str, ...], src: str, lines: bool) -> Dataset:
    """The checks of :func:`_validate` that do not concern the time base (finite values, columns, units)."""
    _check_finite(ds, src, lines)
    missing = [c for c in required if c not in ds.signals]
    if missing:
        raise DataError(f"{src}: missing required column {missing[0]!r} (columns: {', '.join(ds.names) or 'none'})")
    return ds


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
            hint = ""
            if isinstance(unit, str) and unit in known_units():
                si, _ = to_si(unit)
                hint = (f"; a canonical dataset stores SI units ({unit!r} → {si!r}): convert the recording with "
                        f"'trms-id import', or keep the file raw and give the unit in the config")
            raise DataError(f"{path}: column {name!r}: unknown unit {unit!r} (SI names: "
                            f"{', '.join(sorted(allowed))}){hint}")
    if "t" not in units:
        raise DataError(f"{path}: column 't' has no unit (it must be 's')")
    if units["t"] != "s":
        raise DataError(f"{path}: column 't': time unit must be 's', got {units['t']!r}")
    meta = doc.get("meta")
    meta = {} if meta is None else meta
    if not isinstance(meta, dict):
        raise DataError(f"{path}: meta must be a mapping, got {type(meta).__name__}")
    return {"sample_time": float(st), "rows": rows, "units": dict(units), "meta": meta}


def _header(path: Path, first: bytes) -> list[str]:
    """Column names of a canonical CSV from its first line; every defect is a DataError naming line 1."""
    try:
        line = first.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    header = line[:-1].split(",") if line.endswith("\r") else line.split(",")
    if header[0] != "t":
        raise DataError(f"{path}: line 1: the first column must be 't' (time in s), got {header[0]!r}")
    _check_column_names(header, f"{path}: line 1")
    return header


def _check_column_names(header: list[str], where: str) -> None:
    """Column names must be identifiers (they become signal names) and appear once."""
    seen: set[str] = set()
    for name in header:
        if not name.isidentifier():
            raise DataError(f"{where}: column name {name!r} is not an identifier")
        if name in seen:
            raise DataError(f"{where}: column {name!r} appears twice")
        seen.add(name)


def _read_csv(path: Path, rows: int) -> tuple[list[str], list[np.ndarray]]:
    """Header and columns of a canonical CSV: plain comma-separated numbers, no quoting.

    The fast path streams the file through pyarrow's CSV reader (correctly rounded, so the round trip stays
    exact) in blocks, copying each parsed batch into arrays allocated once for the ``rows`` the sidecar
    states: neither the file's bytes nor a whole Arrow table are ever held, so the peak memory is the arrays
    plus a few blocks. Every block is scanned as it is read for bytes that pyarrow would tolerate but the
    format does not (blanks and tabs, which it trims; quotes; a carriage return outside CRLF, which it takes
    as a line end); a blank line it refuses itself (an empty field is not a number). Anything the fast path
    does not take goes to :func:`_diagnose_csv`, which names the file, row and column of the first defect.
    """
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    with fh:
        first = fh.readline()
        if not first.strip() and not fh.read(4096).strip():
            raise DataError(f"{path}: file is empty")
        header = _header(path, first[:-1] if first.endswith(b"\n") else first)
        body = fh.tell()
        peek = fh.read(4096)
        fh.seek(body)
        if peek.strip(b"\r\n"):  # there are data rows
            columns = _stream_columns(fh, header, rows)
            if columns is not None:
                return header, columns
    return header, _diagnose_csv(path, path.read_bytes(), header)


class _StrictBlocks:
    """A read-only binary stream over an open file that flags, block by block, what the strict format forbids.

    pyarrow pulls the blocks; a flagged block makes the fast path give way to the strict reader. A CR is
    allowed only before an LF; the byte before each block is kept so that a CRLF split between blocks passes.
    """

    closed = False

    def __init__(self, fh):
        self._fh = fh
        self._last = b""
        self.flagged = False

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def close(self) -> None:  # the caller owns the file
        pass

    def read(self, n: int = -1) -> bytes:
        block = self._fh.read(n)
        if block and not self.flagged:
            # single-byte finds are memchr scans; blank lines need none (pyarrow refuses an empty field)
            self.flagged = (block.find(b" ") >= 0 or block.find(b"\t") >= 0 or block.find(b'"') >= 0
                            or (self._last == b"\r" and block[:1] != b"\n")
                            or (block.find(b"\r") >= 0
                                and block.count(b"\r") != block.count(b"\r\n") + (block[-1:] == b"\r")))
            self._last = block[-1:]
        return block


def _stream_columns(fh, header: list[str], rows: int) -> list[np.ndarray] | None:
    """Columns parsed by pyarrow in blocks, or None when it or the scan refuses the text (strict path says why)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    stream = _StrictBlocks(fh)
    out = [np.empty(rows) for _ in header]
    k = 0
    try:
        reader = pacsv.open_csv(
            pa.PythonFile(stream, mode="r"),
            # small blocks and the system allocator keep the peak near the arrays (benchmarks/reading.md:
            # 1 MB blocks or Arrow's default pool hold 30-50 MB more for 10⁶ rows, for 10 % less time)
            read_options=pacsv.ReadOptions(column_names=header, use_threads=True, block_size=CSV_BLOCK_BYTES),
            parse_options=pacsv.ParseOptions(delimiter=",", quote_char=False, escape_char=False,
                                             newlines_in_values=False, ignore_empty_lines=False),
            convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in header}, null_values=[],
                                                 strings_can_be_null=False, quoted_strings_can_be_null=False,
                                                 check_utf8=False),
            memory_pool=pa.system_memory_pool())
        for batch in reader:
            if stream.flagged:
                return None
            m = batch.num_rows
            if k + m > rows:  # more rows than the sidecar says: count them, the caller reports the number
                k += m
                continue
            for j, arr in enumerate(out):
                col = batch.column(j)
                if col.null_count:
                    return None
                arr[k:k + m] = _arrow_values(col)
            k += m
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, pa.ArrowException):
        return None
    if stream.flagged or k == 0:
        return None
    if k > rows:  # placeholder columns: only the count matters, read_dataset refuses the file
        return [np.empty(k)] + [np.empty(0) for _ in out[1:]]
    return out if k == rows else [a[:k].copy() for a in out]


def _arrow_values(col) -> np.ndarray:
    """A float64 view of a null-free pyarrow array's data buffer (no pandas import, no copy)."""
    import pyarrow as pa

    if not pa.types.is_float64(col.type):
        col = col.cast(pa.float64())
    return np.frombuffer(col.buffers()[1], dtype=np.float64, count=len(col), offset=col.offset * 8)


def _diagnose_csv(path: Path, data: bytes, header: list[str]) -> list[np.ndarray]:
    """The strict reader: every line split and every token checked; the first defect is a DataError."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()  # the newline that ends the last row
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    rows = lines[1:]
    if not rows:
        raise DataError(f"{path}: has a header but no data rows")
    width = len(header)
    for k, line in enumerate(rows):
        n = line.count(",") + 1
        if n != width:
            raise DataError(f"{path}: {_row(k, True)} has {n} field(s), the header has {width}")
    columns: list[list[float]] = [[] for _ in header]
    for k, line in enumerate(rows):
        for name, col, tok in zip(header, columns, line.split(",")):
            if _NUMBER.fullmatch(tok) or tok.lower() in _NONFINITE:
                col.append(float(tok))  # non-finite values are reported by the validation, by column
            else:
                raise DataError(f"{path}: column {name!r}, {_row(k, True)}: {tok[:40]!r} is not a number")
    return [np.array(c, dtype=float) for c in columns]


def _read_parquet(path: Path, rows: int) -> tuple[list[str], list[np.ndarray]]:
    """Header and float64 columns of a canonical Parquet file (``t`` first), read in row batches.

    ``ParquetFile`` rather than ``pq.read_table``: the latter goes through ``pyarrow.dataset``, whose import
    pulls in pandas (half a second). Batches are copied into arrays allocated once, as for CSV, one
    column at a time.
    """
    pa, pq = _pyarrow("read Parquet")
    try:
        # no pre-buffering and one thread: otherwise the reader fetches every column chunk ahead of the batches
        pf = pq.ParquetFile(path, pre_buffer=False, memory_map=False)
        header = list(pf.schema_arrow.names)
        if not header or header[0] != "t":
            raise DataError(f"{path}: the first column must be 't' (time in s), got {header[:1]}")
        _check_column_names(header, str(path))
        n = pf.metadata.num_rows
        if n == 0:
            raise DataError(f"{path}: has no data rows")
        for name, typ in zip(header, pf.schema_arrow.types):
            if not (pa.types.is_floating(typ) or pa.types.is_integer(typ)):
                raise DataError(f"{path}: column {name!r} has type {typ}, expected numbers")
        if n != rows:  # the caller reports the mismatch with the sidecar
            return header, [np.empty(n)] + [np.empty(0) for _ in header[1:]]
        out = [np.empty(n) for _ in header]
        # one column at a time: the reader then holds one column chunk's pages, not a row group's
        for name, arr in zip(header, out):
            k = 0
            for batch in pf.iter_batches(batch_size=PARQUET_ROW_GROUP, columns=[name], use_threads=False):
                col, m = batch.column(0), batch.num_rows
                if col.null_count:
                    i = int(np.flatnonzero(col.is_null().to_numpy(zero_copy_only=False))[0])
                    raise DataError(f"{path}: column {name!r}, {_row(k + i, False)}: value is missing (null)")
                arr[k:k + m] = _arrow_values(col)
                k += m
    except DataError:
        raise
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot read Parquet ({type(exc).__name__}: {str(exc).splitlines()[0][:200]})") \
            from None
    return header, out
