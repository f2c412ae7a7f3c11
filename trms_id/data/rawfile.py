"""Raw recordings as logged: delimited text of any common layout and MATLAB files (v4, v5, v7.3).

Reading is separate from meaning: this module returns named numeric arrays (and the units a header
states); :mod:`trms_id.data.importer` decides which array is time, which is which signal, and in what unit.
"""

from __future__ import annotations

import csv
import io
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import DataError
from .units import known_units, split_unit_suffix

log = logging.getLogger(__name__)

DELIMITERS = (",", ";", "\t", "|", " ")
"""Delimiters tried when none is given, in order of preference on a tie (" " means any run of blanks)."""

_SNIFF_LINES = 200
_NAMED = {",": "comma", ";": "semicolon", "\t": "tab", "|": "bar", " ": "blanks"}


@dataclass(frozen=True)
class CsvLayout:
    """How a delimited text file is laid out; ``None`` fields are detected from the file.

    Line numbers are 1-based as an editor shows them. ``header_row = 0`` means the file has no
    header (columns are then called ``col_1``, ``col_2``, ...).
    """

    delimiter: str | None = None
    quotechar: str = '"'
    header_row: int | None = None
    units_row: int | None = None
    data_row: int | None = None
    decimal: str | None = None
    encoding: str | None = None
    comment: str | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class RawTable:
    """Named numeric arrays read from one file, with what was found about its layout.

    ``arrays`` maps a column (CSV) or variable (MAT; struct fields as ``a.b``) name to its values;
    ``units`` holds the unit a header stated for a column (``Angle [deg]`` → ``deg``); ``first_row_only``
    names columns whose only value is on the first data row (a sample-time column); ``lines`` maps
    data row k (0-based) to its line number in the file (CSV only).
    """

    path: Path
    kind: str
    arrays: Mapping[str, np.ndarray]
    units: Mapping[str, str] = field(default_factory=dict)
    layout: Mapping[str, Any] = field(default_factory=dict)
    first_row_only: tuple[str, ...] = ()
    dropped: tuple[str, ...] = ()
    first_line: int = 0

    def line(self, k: int) -> int:
        """File line of data row ``k`` (0-based), for messages."""
        return self.first_line + k

    def names(self) -> tuple[str, ...]:
        return tuple(self.arrays)


# ------------------------------------------------------------------------------------------ text files


def _decode(path: Path, data: bytes, encoding: str | None) -> tuple[str, str]:
    if encoding is not None:
        try:
            return data.decode(encoding), encoding
        except LookupError:
            raise DataError(f"{path}: unknown text encoding {encoding!r}") from None
        except UnicodeDecodeError as exc:
            raise DataError(f"{path}: not {encoding} text ({exc.reason} at byte {exc.start}); "
                            "give the file's encoding") from None
    try:
        return data.decode("utf-8-sig"), "utf-8"
    except UnicodeDecodeError:
        # instrument software on Windows writes Latin-1 headers (°, µ); every byte sequence decodes
        return data.decode("latin-1"), "latin-1"


def _split(line: str, delimiter: str, quotechar: str) -> list[str]:
    if delimiter == " ":
        return line.split()
    return next(csv.reader([line], delimiter=delimiter, quotechar=quotechar or None, skipinitialspace=True), [])


def _is_number(tok: str, decimal: str) -> bool:
    tok = tok.strip()
    if decimal == ",":
        tok = tok.replace(",", ".")
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _numeric_row(fields: list[str], decimal: str) -> bool:
    """A data row: every non-empty field a number, at least one field non-empty."""
    filled = [f for f in fields if f.strip()]
    return bool(filled) and all(_is_number(f, decimal) for f in filled)


def _is_units_row(fields: list[str]) -> bool:
    units = set(known_units())
    filled = [f.strip().strip("[]()") for f in fields if f.strip()]
    return bool(filled) and all(f in units for f in filled)


def _detect_delimiter(lines: list[str], quotechar: str) -> str:
    """The delimiter that splits the most sniffed lines into all-numeric rows of more than one field, then the
    most lines into one consistent number (>1) of fields.

    Numeric rows first: a semicolon file with decimal commas (``0,5;2,75;-0,07``) splits into a consistent
    number of fields at its commas too, but only the semicolon split gives numbers."""
    best, best_score = ",", (-1, -1)
    for d in DELIMITERS:
        splits = [_split(ln, d, quotechar) for ln in lines if ln.strip()]
        if not splits:
            continue
        widths, freq = np.unique([len(f) for f in splits], return_counts=True)
        k = int(np.argmax(freq))
        consistent = int(freq[k]) if widths[k] > 1 else 0
        decimals = (".",) if d == "," else (".", ",")
        numeric = sum(len(f) > 1 and any(_numeric_row(f, dec) for dec in decimals) for f in splits)
        if (numeric, consistent) > best_score:
            best, best_score = d, (numeric, consistent)
    return best


def _identifier(label: str) -> str:
    """A header label as a signal name: blanks and punctuation → '_', no leading digit."""
    out = "".join(c if (c.isalnum() and c.isascii()) or c == "_" else "_" for c in label.strip())
    out = "_".join(p for p in out.split("_") if p) or "col"
    return f"c_{out}" if out[0].isdigit() else out


def read_text_table(path: Path, layout: CsvLayout) -> RawTable:
    """Columns of a delimited text file as float arrays, layout detected where ``layout`` leaves it open.

    Raises
    ------
    DataError
        Undecodable text, no numeric rows, a non-numeric cell (naming column and line), a header that
        names a column twice.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    text, encoding = _decode(path, data, layout.encoding)
    if not text.strip():
        raise DataError(f"{path}: file is empty")
    head = text.splitlines()[: max(_SNIFF_LINES, (layout.data_row or 0) + 50)]
    comment = layout.comment
    usable = [ln for ln in head if ln.strip() and not (comment and ln.lstrip().startswith(comment))]
    quotechar = layout.quotechar
    delimiter = layout.delimiter or _detect_delimiter(usable[-min(len(usable), 50):], quotechar)
    decimal = layout.decimal
    if decimal is None:
        # a semicolon-separated file with commas inside numbers uses the decimal comma
        decimal = "," if delimiter == ";" and any("," in ln for ln in usable[-20:]) else "."
    rows = [(i + 1, _split(ln, delimiter, quotechar)) for i, ln in enumerate(head)
            if ln.strip() and not (comment and ln.lstrip().startswith(comment))]
    if layout.data_row is not None:
        data_line = layout.data_row
    else:
        # header, units and title lines come first; the data start at the first numeric line (a bad cell
        # further down is then reported by the full parse, naming its line)
        data_line = next((n for n, f in rows if _numeric_row(f, decimal)), None)
        if data_line is None:
            raise DataError(f"{path}: no numeric data rows found (delimiter {_NAMED.get(delimiter, delimiter)!r}, "
                            f"decimal {decimal!r}); give the layout (delimiter, data_row)")
    header_lines = [(n, f) for n, f in rows if n < data_line]
    units_row = layout.units_row
    if units_row is None:
        cands = [n for n, f in header_lines if _is_units_row(f)]
        units_row = cands[-1] if cands else None
    header_row = layout.header_row
    if header_row is None:
        width = max((len(f) for n, f in rows if n >= data_line), default=0)
        named = [n for n, f in header_lines if n != units_row and len([x for x in f if x.strip()]) >= 2
                 and len(f) >= width - 1]
        header_row = named[-1] if named else (header_lines[-1][0] if header_lines and header_lines[-1][0]
                                               != units_row else 0)
    by_line = dict(rows)
    labels = by_line.get(header_row, []) if header_row else []
    unit_cells = by_line.get(units_row, []) if units_row else []
    import pandas as pd  # imported here: only raw-file import needs it

    sep = r"\s+" if delimiter == " " else delimiter
    try:
        frame = pd.read_csv(io.StringIO(text), sep=sep, header=None, skiprows=data_line - 1, quotechar=quotechar,
                            decimal=decimal, comment=comment, skip_blank_lines=False, dtype=str,
                            keep_default_na=False, engine="c", skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise DataError(f"{path}: cannot parse as delimited text ({str(exc).splitlines()[0][:200]}); "
                        "give the layout (delimiter, data_row)") from None
    frame = frame.fillna("")  # a short (truncated) row leaves missing cells: empty, reported per column later
    blank = frame.apply(lambda c: c.str.strip().eq("")).all(axis=1).to_numpy()
    if blank.any():
        frame = frame[~blank]
    lines = np.flatnonzero(~blank) + data_line
    names: list[str] = []
    units: dict[str, str] = {}
    dropped: list[str] = []
    arrays: dict[str, np.ndarray] = {}
    first_only: list[str] = []
    for j in range(frame.shape[1]):
        label = labels[j].strip() if j < len(labels) else ""
        cells = frame.iloc[:, j].str.strip()
        if not label and (cells == "").all():
            dropped.append(f"column {j + 1} (empty: a trailing delimiter)")
            continue
        base, unit = split_unit_suffix(label) if label else (f"col_{j + 1}", None)
        if j < len(unit_cells) and unit_cells[j].strip().strip("[]()") in known_units():
            unit = unit_cells[j].strip().strip("[]()")
        name = _identifier(base) if label else base
        if name in names:
            raise DataError(f"{path}: line {header_row}: two columns are called {name!r} (columns "
                            f"{names.index(name) + 1} and {j + 1}); rename one in the import spec")
        text_cells = cells.str.replace(",", ".", regex=False) if decimal == "," else cells
        values = pd.to_numeric(text_cells.where(text_cells != "", "nan"), errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(np.isnan(values) & ~cells.str.lower().isin(["", "nan"]).to_numpy())
        if bad.size:
            k = int(bad[0])
            raise DataError(f"{path}: column {label or name!r}, line {int(lines[k])}: {cells.iloc[k][:40]!r} is "
                            f"not a number ({bad.size} such cell(s) in this column)")
        empty = np.flatnonzero(cells.to_numpy() == "")
        if empty.size and empty.size == len(cells) - 1 and empty[0] == 1:
            first_only.append(name)
        names.append(name)
        arrays[name] = values
        if unit is not None:
            units[name] = unit
    found = {"delimiter": delimiter, "decimal": decimal, "encoding": encoding, "quotechar": quotechar,
             "header_row": header_row, "units_row": units_row, "data_row": data_line}
    log.debug("read %s: %s", path, found)
    return RawTable(path, "text", arrays, units, found, tuple(first_only), tuple(dropped),
                    first_line=int(lines[0]) if lines.size else data_line)


# ------------------------------------------------------------------------------------------- MAT files


def _mat_version(path: Path) -> str:
    with open(path, "rb") as fh:
        head = fh.read(128)
    if head.startswith(b"\x89HDF") or (len(head) >= 128 and b"MATLAB 7.3" in head[:116]):
        return "7.3"
    if head[:6] == b"MATLAB" or (len(head) >= 128 and head[124:128] in (b"\x00\x01IM", b"\x01\x00MI")):
        return "5"
    return "4"


def _flatten(prefix: str, value: Any, out: dict[str, np.ndarray]) -> None:
    """Numeric leaves of a loaded MAT structure, struct fields joined with '.'."""
    if isinstance(value, dict):
        for k, v in value.items():
            if not k.startswith("__"):
                _flatten(f"{prefix}.{k}" if prefix else k, v, out)
        return
    arr = np.asarray(value)
    if arr.dtype.kind in "fiub" and arr.size:
        out[prefix] = arr.astype(float)


def read_mat(path: Path) -> RawTable:
    """Numeric variables of a MATLAB file: v4/v5 (scipy) or v7.3 (HDF5, with h5py).

    v7.3 arrays are stored column-major and come back transposed, as MATLAB shows them.
    """
    try:
        version = _mat_version(path)
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror})") from None
    arrays: dict[str, np.ndarray] = {}
    if version == "7.3":
        try:
            import h5py
        except ImportError:
            raise DataError(f"{path}: a MATLAB v7.3 (HDF5) file needs the h5py package (pip install h5py), "
                            "or re-save it with -v7") from None
        try:
            with h5py.File(path, "r") as fh:
                def visit(name, obj):
                    if isinstance(obj, h5py.Dataset) and not name.startswith("#"):
                        arr = obj[()]
                        if getattr(arr, "dtype", None) is not None and arr.dtype.kind in "fiub" and arr.size \
                                and obj.attrs.get("MATLAB_class", b"double") not in (b"char", b"cell"):
                            arrays[name.replace("/", ".")] = np.asarray(arr, dtype=float).T
                fh.visititems(visit)
        except OSError as exc:
            raise DataError(f"{path}: cannot read MATLAB v7.3 file ({exc}); is it damaged?") from None
    else:
        import scipy.io

        try:
            mat = scipy.io.loadmat(path, simplify_cells=True)
        except NotImplementedError:
            raise DataError(f"{path}: unsupported MATLAB file version") from None
        except Exception as exc:  # noqa: BLE001 - scipy raises ValueError/OSError/zlib.error/... on damage
            raise DataError(f"{path}: cannot read MATLAB file ({type(exc).__name__}: {exc}); "
                            "is it damaged or truncated?") from None
        _flatten("", {k: v for k, v in mat.items() if not k.startswith("__")}, arrays)
    if not arrays:
        raise DataError(f"{path}: holds no numeric variables")
    return RawTable(path, "mat", arrays, layout={"mat_version": version})


def mat_signal(table: RawTable, variable: str | None, row: int | None, where: str) -> np.ndarray:
    """A vector from a MAT table: a variable, or row ``row`` (1-based) of a signals × samples matrix.

    A samples × signals matrix (more rows than columns) is read along its columns instead, so ``row``
    is always the signal index.
    """
    names = [n for n in table.arrays]
    if variable is None:
        mats = [n for n in names if table.arrays[n].ndim == 2 and min(table.arrays[n].shape) > 1]
        if row is None or len(mats) != 1:
            raise DataError(f"{where}: name the MAT variable ({table.path} has: {', '.join(names)})")
        variable = mats[0]
    if variable not in table.arrays:
        raise DataError(f"{where}: {table.path} has no variable {variable!r} (has: {', '.join(names)})")
    arr = table.arrays[variable]
    if row is None:
        if arr.ndim > 2 or (arr.ndim == 2 and min(arr.shape) > 1):
            raise DataError(f"{where}: variable {variable!r} has shape {arr.shape}; give the row of the signal")
        return arr.ravel()
    if arr.ndim != 2:
        raise DataError(f"{where}: variable {variable!r} has shape {arr.shape}; a row needs a 2-D matrix")
    m = arr if arr.shape[0] <= arr.shape[1] else arr.T
    if not 1 <= row <= m.shape[0]:
        raise DataError(f"{where}: variable {variable!r} has {m.shape[0]} signal rows, row {row} asked for")
    return m[row - 1]


def auto_mat_signals(table: RawTable) -> dict[str, tuple[str, int | None]]:
    """Every vector of the most common length, and each row of matrices along that length, by name.

    Returns name → (variable, row or None). Scalars and arrays of other lengths are left out.
    """
    lengths = []
    for arr in table.arrays.values():
        if arr.ndim <= 2 and arr.size > 1:
            lengths.append(max(arr.shape) if arr.ndim == 2 else arr.size)
    if not lengths:
        return {}
    vals, freq = np.unique(lengths, return_counts=True)
    n = int(vals[np.argmax(freq)])
    out: dict[str, tuple[str, int | None]] = {}
    for name, arr in table.arrays.items():
        if arr.ndim <= 1 or min(arr.shape) == 1:
            if arr.size == n:
                out[_identifier(name)] = (name, None)
        elif arr.ndim == 2 and n in arr.shape and min(arr.shape) <= 64:
            for r in range(min(arr.shape)):
                out[f"{_identifier(name)}_{r + 1}"] = (name, r + 1)
    return out


def constants(table: RawTable) -> dict[str, float]:
    """Scalar variables of a MAT file (e.g. a gain stored beside the signals)."""
    return {n: float(a.ravel()[0]) for n, a in table.arrays.items() if a.size == 1}


def read_raw(path: Path, kind: str | None, layout: CsvLayout) -> RawTable:
    """A raw file as a :class:`RawTable`; ``kind`` ``"csv"``/``"mat"`` or None (from the suffix)."""
    if not path.is_file():
        raise DataError(f"{path}: file does not exist")
    if kind is None:
        kind = "mat" if path.suffix.lower() == ".mat" else "csv"
    return read_mat(path) if kind == "mat" else read_text_table(path, layout)
