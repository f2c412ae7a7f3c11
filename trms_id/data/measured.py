"""Measured recordings: the dataset manifest, the data directory, checksums, file readers and fetching."""

from __future__ import annotations

import hashlib
import http.client
import logging
import math
import os
import re
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from .dataset import Dataset
from ..errors import ConfigError, DataError
from .units import conversion_factor

_log = logging.getLogger(__name__)

#: Environment variable naming the data directory (it overrides the manifest's ``default_data_dir``).
DATA_ENV = "TRMS_ID_DATA"

_MANIFEST_RELPATH = Path("datasets") / "manifest.yaml"
_SCHEMA = 1
_MAX_DOWNLOAD_BYTES = 200 * 1024 * 1024  # the largest recording is ~4 MB; anything far bigger is not ours

# Unit conversions come from the fixed table of trms_id.data.units (not a free "scale" field in the manifest), so
# that a typo in a factor cannot slip through review. Counts need the encoder resolution, given per signal.
_COUNT_UNITS = {("counts", "rad"), ("counts/s", "rad/s")}

_FORMATS = {"csv": "column", "mat_rows": "row", "mat_vars": "variable"}
_TOP_KEYS = {"schema", "default_data_dir", "description", "notes", "signals", "datasets"}
_DATASET_KEYS = {"rig", "folder", "source", "licence", "description", "sample_time", "time_base", "files"}
_DATASET_OPTIONAL = {"other_files", "rotation_axis", "notes"}
_SOURCE_KEYS = {"repository", "commit"}
_SOURCE_OPTIONAL = {"file_commit", "original"}
_FILE_KEYS = {"name", "repo_path", "sha256", "format", "time", "signals"}
_FILE_OPTIONAL = {"encoding", "variable", "constants"}
_OTHER_FILE_KEYS = {"name", "repo_path", "sha256", "why_unused"}
_SIGNAL_KEYS = {"raw_unit", "unit", "description"}
_SIGNAL_OPTIONAL = {"offset", "counts_per_rev"}
_TIME_POLICIES = {
    "uniform": ({"policy"}, {"rel_tol", "snap", "pretrigger", "start"}),
    "regularize": ({"policy", "max_jitter"}, {"rate_tol", "pretrigger", "start"}),
}
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_HEX40 = re.compile(r"^[0-9a-f]{40}$")
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class Manifest:
    """A validated dataset manifest.

    Parameters
    ----------
    path : Path
        The manifest file; relative paths inside it resolve from its folder.
    datasets : mapping name → entry
        One validated entry per dataset (plain dicts as in the YAML, anchors expanded).
    signals : mapping name → {unit, description}
        Every canonical signal name the manifest uses, once, with its SI unit.
    default_data_dir : Path
        Where the recordings are when ``$TRMS_ID_DATA`` is not set (absolute).
    description : str
        Free text, including the helicopter angle-unit decision.
    """

    path: Path
    datasets: Mapping[str, Mapping[str, Any]]
    signals: Mapping[str, Mapping[str, Any]]
    default_data_dir: Path
    description: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.datasets)

    def entry(self, name: str) -> Mapping[str, Any]:
        """The manifest entry of ``name``; an unknown name is a DataError listing the known ones."""
        try:
            return self.datasets[name]
        except KeyError:
            raise DataError(f"unknown measured dataset {name!r} in {self.path} "
                            f"(known: {', '.join(self.datasets)})") from None


# ----------------------------------------------------------------------------------------------- manifest


def _repo_root() -> Path:
    """The repository root: the nearest folder above this package that holds datasets/manifest.yaml."""
    here = Path(__file__).resolve().parent
    for folder in here.parents:
        if (folder / _MANIFEST_RELPATH).is_file():
            return folder
    raise DataError(f"cannot find {_MANIFEST_RELPATH.as_posix()} in any folder above {here}; "
                    "pass the manifest path explicitly")


def load_manifest(path: str | os.PathLike | None = None) -> Manifest:
    """Read and validate a dataset manifest.

    Parameters
    ----------
    path : path, optional
        The YAML file; default ``datasets/manifest.yaml`` of the repository this package sits in.

    Returns
    -------
    Manifest

    Raises
    ------
    DataError
        The file is missing or unreadable, or an entry is invalid; the message names the YAML path of the entry.
    """
    mpath = Path(path).expanduser().resolve() if path is not None else _repo_root() / _MANIFEST_RELPATH
    try:
        text = mpath.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"cannot read manifest {mpath}: {exc.strerror or exc}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DataError(f"manifest {mpath} is not valid YAML: {exc}") from None
    return _validate_manifest(raw, mpath)


def _as_manifest(manifest: Manifest | str | os.PathLike | None) -> Manifest:
    return manifest if isinstance(manifest, Manifest) else load_manifest(manifest)


def _fail(mpath: Path, where: str, msg: str) -> DataError:
    return DataError(f"manifest {mpath}: {where}: {msg}")


def _check_keys(mpath: Path, where: str, node: Any, required: set, optional: set = frozenset()) -> None:
    if not isinstance(node, Mapping):
        raise _fail(mpath, where, f"must be a mapping, got {type(node).__name__}")
    missing = sorted(required - set(node))
    if missing:
        raise _fail(mpath, where, f"missing key(s) {', '.join(missing)}")
    unknown = sorted(set(node) - required - set(optional))
    if unknown:
        raise _fail(mpath, where, f"unknown key(s) {', '.join(map(str, unknown))} "
                                  f"(allowed: {', '.join(sorted(required | set(optional)))})")


def _positive(mpath: Path, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise _fail(mpath, where, f"must be a positive number, got {value!r}")
    return float(value)


def _conversion(raw_unit: str, unit: str, counts_per_rev: float | None) -> float | None:
    """Factor with value[unit] = factor·value[raw_unit], or None when the pair is not convertible."""
    if (raw_unit, unit) in _COUNT_UNITS:
        return None if counts_per_rev is None else 2.0 * math.pi / counts_per_rev
    if raw_unit == unit:
        return 1.0
    try:
        return conversion_factor(raw_unit, unit)
    except ConfigError:
        return None


def _validate_manifest(raw: Any, mpath: Path) -> Manifest:
    if not isinstance(raw, Mapping):
        raise _fail(mpath, "top level", "must be a mapping")
    # keys starting with "_" only hold YAML anchors shared by several entries
    _check_keys(mpath, "top level", {k: v for k, v in raw.items() if not str(k).startswith("_")},
                {"schema", "default_data_dir", "datasets", "signals"}, _TOP_KEYS)
    if raw["schema"] != _SCHEMA:
        raise _fail(mpath, "schema", f"unsupported schema {raw['schema']!r} (this loader reads {_SCHEMA})")
    glossary = raw["signals"]
    if not isinstance(glossary, Mapping) or not glossary:
        raise _fail(mpath, "signals", "must be a non-empty mapping name → {unit, description}")
    for sig, info in glossary.items():
        _check_keys(mpath, f"signals.{sig}", info, {"unit", "description"})
    datasets = raw["datasets"]
    if not isinstance(datasets, Mapping) or not datasets:
        raise _fail(mpath, "datasets", "must be a non-empty mapping")
    for name, entry in datasets.items():
        _validate_entry(mpath, str(name), entry, glossary)
    default_dir = (mpath.parent / str(raw["default_data_dir"])).resolve()
    return Manifest(mpath, dict(datasets), dict(glossary), default_dir, str(raw.get("description", "")))


def _validate_entry(mpath: Path, name: str, entry: Any, glossary: Mapping) -> None:
    where = f"datasets.{name}"
    if not _NAME_RE.match(name):
        raise _fail(mpath, where, "dataset names are snake_case (a-z, 0-9, _)")
    _check_keys(mpath, where, entry, _DATASET_KEYS, _DATASET_OPTIONAL)
    src = entry["source"]
    _check_keys(mpath, f"{where}.source", src, _SOURCE_KEYS, _SOURCE_OPTIONAL)
    if not str(src["repository"]).startswith("https://github.com/") or str(src["repository"]).count("/") != 4:
        raise _fail(mpath, f"{where}.source.repository", f"must be https://github.com/<owner>/<name>, "
                                                         f"got {src['repository']!r}")
    for key in ("commit", "file_commit"):
        if key in src and not _HEX40.match(str(src[key])):
            raise _fail(mpath, f"{where}.source.{key}", f"must be a 40-digit hex commit, got {src[key]!r}")
    _positive(mpath, f"{where}.sample_time", entry["sample_time"])
    tb = entry["time_base"]
    if not isinstance(tb, Mapping) or tb.get("policy") not in _TIME_POLICIES:
        raise _fail(mpath, f"{where}.time_base.policy", f"must be one of {', '.join(_TIME_POLICIES)}")
    _check_keys(mpath, f"{where}.time_base", tb, *_TIME_POLICIES[tb["policy"]])
    for key in ("rel_tol", "max_jitter", "rate_tol", "pretrigger"):
        if key in tb:
            _positive(mpath, f"{where}.time_base.{key}", tb[key])
    if "snap" in tb and not isinstance(tb["snap"], bool):
        raise _fail(mpath, f"{where}.time_base.snap", f"must be true or false, got {tb['snap']!r}")
    if "start" in tb and (isinstance(tb["start"], bool) or not isinstance(tb["start"], (int, float))):
        raise _fail(mpath, f"{where}.time_base.start", f"must be a number (s), got {tb['start']!r}")
    files = entry["files"]
    if not isinstance(files, list) or not files:
        raise _fail(mpath, f"{where}.files", "must be a non-empty list")
    seen: dict[str, str] = {}
    for i, spec in enumerate(files):
        fwhere = f"{where}.files[{i}]"
        _check_keys(mpath, fwhere, spec, _FILE_KEYS, _FILE_OPTIONAL)
        fmt = spec["format"]
        if fmt not in _FORMATS:
            raise _fail(mpath, f"{fwhere}.format", f"must be one of {', '.join(_FORMATS)}, got {fmt!r}")
        if not _HEX64.match(str(spec["sha256"])):
            raise _fail(mpath, f"{fwhere}.sha256", "must be 64 lower-case hex digits")
        if "encoding" in spec and fmt != "csv":
            raise _fail(mpath, f"{fwhere}.encoding", "only CSV files have an encoding")
        if "constants" in spec and fmt == "csv":
            raise _fail(mpath, f"{fwhere}.constants", "only MAT files carry constants")
        locator = _FORMATS[fmt]
        _check_keys(mpath, f"{fwhere}.time", spec["time"], {locator, "raw_unit"})
        _check_locator(mpath, f"{fwhere}.time.{locator}", locator, spec["time"][locator])
        if _conversion(spec["time"]["raw_unit"], "s", None) is None:
            raise _fail(mpath, f"{fwhere}.time.raw_unit", f"cannot convert {spec['time']['raw_unit']!r} to s")
        sigs = spec["signals"]
        if not isinstance(sigs, Mapping) or not sigs:
            raise _fail(mpath, f"{fwhere}.signals", "must be a non-empty mapping")
        for sig, sspec in sigs.items():
            swhere = f"{fwhere}.signals.{sig}"
            _check_keys(mpath, swhere, sspec, _SIGNAL_KEYS | {locator}, _SIGNAL_OPTIONAL)
            _check_locator(mpath, f"{swhere}.{locator}", locator, sspec[locator])
            if sig in seen:
                raise _fail(mpath, swhere, f"signal also mapped in {seen[sig]}")
            seen[sig] = fwhere
            if sig not in glossary:
                raise _fail(mpath, swhere, "signal name not declared in the top-level 'signals' list")
            cpr = sspec.get("counts_per_rev")
            if cpr is not None:
                _positive(mpath, f"{swhere}.counts_per_rev", cpr)
            unit = sspec["unit"]
            if unit != glossary[sig]["unit"]:
                raise _fail(mpath, f"{swhere}.unit", f"{unit!r} differs from signals.{sig}.unit "
                                                     f"{glossary[sig]['unit']!r}")
            if _conversion(sspec["raw_unit"], unit, cpr) is None:
                hint = " (set counts_per_rev)" if (sspec["raw_unit"], unit) in _COUNT_UNITS else ""
                raise _fail(mpath, f"{swhere}.raw_unit", f"no conversion from {sspec['raw_unit']!r} to "
                                                         f"{unit!r}{hint}")
            if "offset" in sspec and (isinstance(sspec["offset"], bool)
                                      or not isinstance(sspec["offset"], (int, float))):
                raise _fail(mpath, f"{swhere}.offset", f"must be a number in {unit}, got {sspec['offset']!r}")
        for const, cspec in (spec.get("constants") or {}).items():
            _check_keys(mpath, f"{fwhere}.constants.{const}", cspec, {"variable", "unit", "description"})
    for i, spec in enumerate(entry.get("other_files") or []):
        _check_keys(mpath, f"{where}.other_files[{i}]", spec, _OTHER_FILE_KEYS)
        if not _HEX64.match(str(spec["sha256"])):
            raise _fail(mpath, f"{where}.other_files[{i}].sha256", "must be 64 lower-case hex digits")


def _check_locator(mpath: Path, where: str, locator: str, value: Any) -> None:
    if locator == "row":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise _fail(mpath, where, f"must be a 1-based row number, got {value!r}")
    elif not isinstance(value, str) or not value.strip():
        raise _fail(mpath, where, f"must be a non-empty name, got {value!r}")


# ------------------------------------------------------------------------------------------ data directory


def data_dir(manifest: Manifest | str | os.PathLike | None = None) -> Path:
    """The folder holding the recordings, one sub-folder per dataset ``folder``.

    ``$TRMS_ID_DATA`` if set and non-empty (a relative value is taken from the working directory, like any
    shell path); otherwise the manifest's ``default_data_dir`` resolved from the manifest's own folder, which
    for this repository is ``../shared/data`` next to the repository root. The folder need not exist.
    """
    env = os.environ.get(DATA_ENV, "").strip()
    if env:
        return Path(env).expanduser().resolve()
    return _as_manifest(manifest).default_data_dir


def _resolve_dir(folder: str | os.PathLike | None, manifest: Manifest) -> Path:
    return Path(folder).expanduser().resolve() if folder is not None else data_dir(manifest)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def dataset_status(data_dir: str | os.PathLike | None = None, *,
                   manifest: Manifest | str | os.PathLike | None = None) -> dict[str, str]:
    """State of every manifest dataset in the data directory.

    Parameters
    ----------
    data_dir : path, optional
        Default :func:`data_dir`.
    manifest : Manifest or path, optional
        Default the repository manifest.

    Returns
    -------
    dict name → ``"present"`` (all files there with the recorded sha256), ``"missing"`` (at least one file
    absent) or ``"checksum mismatch"`` (all there, at least one with another sha256).
    """
    m = _as_manifest(manifest)
    root = _resolve_dir(data_dir, m)
    status = {}
    for name, entry in m.datasets.items():
        state = "present"
        for spec in entry["files"]:
            path = root / entry["folder"] / spec["name"]
            if not path.is_file():
                state = "missing"
                break
            if _sha256(path) != spec["sha256"]:
                state = "checksum mismatch"
        status[name] = state
    return status


# --------------------------------------------------------------------------------------------- readers


def _read_csv(path: Path, spec: Mapping, needed: Mapping[str, str]) -> dict[str, np.ndarray]:
    """Columns ``needed`` (key → header name) of a CSV file as float arrays; non-numbers are DataErrors."""
    import pandas as pd  # imported here: only the CSV reader needs it

    try:
        # read as text so a bad cell can be reported as it is written; annotation columns are simply unused
        frame = pd.read_csv(path, encoding=spec.get("encoding", "utf-8"), dtype=str, keep_default_na=False)
    except (UnicodeDecodeError, LookupError) as exc:
        raise DataError(f"{path}: cannot decode CSV with encoding {spec.get('encoding', 'utf-8')!r} ({exc})") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError, OSError) as exc:
        raise DataError(f"{path}: cannot parse CSV ({exc})") from None
    stripped: dict[str, str] = {}
    for col in frame.columns:
        key = str(col).strip()
        if key in stripped and not key.startswith("Unnamed"):
            raise DataError(f"{path}: header names column {key!r} twice")
        stripped[key] = col
    out = {}
    for key, header in needed.items():
        if header not in stripped:
            named = [c for c in stripped if c and not c.startswith("Unnamed")]
            raise DataError(f"{path}: missing column {header!r} (has: {', '.join(named)})")
        text = frame[stripped[header]].fillna("").str.strip()  # a short (truncated) row leaves NaN cells
        values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(np.isnan(values) & (text.str.lower() != "nan").to_numpy())
        if bad.size:
            i = int(bad[0])
            what = "is empty (truncated file?)" if text.iloc[i] == "" else f"holds {text.iloc[i]!r}, not a number"
            raise DataError(f"{path}: column {header!r}, data row {i + 1}: cell {what} "
                            f"({bad.size} bad cell(s) in this column)")
        out[key] = values
    return out


def _load_mat(path: Path) -> dict[str, Any]:
    import scipy.io  # imported here: only the MAT readers need it

    try:
        return scipy.io.loadmat(path)
    except NotImplementedError:
        raise DataError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; re-save with -v7 or -v4") from None
    except Exception as exc:  # noqa: BLE001 - scipy raises ValueError/OSError/IndexError/zlib.error/... on damage
        raise DataError(f"{path}: cannot read MATLAB file ({type(exc).__name__}: {exc}); "
                        "is it damaged or truncated?") from None


def _numeric(path: Path, what: str, value: Any) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiub":
        raise DataError(f"{path}: {what} is not numeric (MATLAB type {arr.dtype})")
    return arr.astype(float)


def _read_mat_rows(path: Path, spec: Mapping, needed: Mapping[str, int]) -> dict[str, np.ndarray]:
    """Rows (1-based) of the row-per-signal array of a MAT file, e.g. a QUARC "To Host File" log."""
    mat = _load_mat(path)
    names = [k for k in mat if not k.startswith("__")]
    var = spec.get("variable")
    if var is None:
        if len(names) != 1:
            raise DataError(f"{path}: holds {len(names)} variables ({', '.join(names)}); name one in the manifest")
        var = names[0]
    if var not in mat:
        raise DataError(f"{path}: missing variable {var!r} (has: {', '.join(names)})")
    arr = _numeric(path, f"variable {var!r}", mat[var])
    if arr.ndim != 2:
        raise DataError(f"{path}: variable {var!r} has shape {arr.shape}, expected (signals, samples)")
    out = {}
    for key, row in needed.items():
        if row > arr.shape[0]:
            raise DataError(f"{path}: variable {var!r} has {arr.shape[0]} rows, the manifest wants row {row}")
        out[key] = arr[row - 1, :]
    return out


def _read_mat_vars(path: Path, needed: Mapping[str, str]) -> dict[str, np.ndarray]:
    """Variables of a variable-per-signal MAT file, each flattened to 1-D."""
    mat = _load_mat(path)
    out = {}
    for key, var in needed.items():
        if var not in mat:
            names = [k for k in mat if not k.startswith("__")]
            raise DataError(f"{path}: missing variable {var!r} (has: {', '.join(names)})")
        arr = _numeric(path, f"variable {var!r}", mat[var])
        if arr.ndim > 2 or (arr.ndim == 2 and min(arr.shape) > 1):
            raise DataError(f"{path}: variable {var!r} has shape {arr.shape}, expected a vector")
        out[key] = arr.ravel()
    return out


def _read_file(path: Path, spec: Mapping) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Raw arrays ``{"__time__": t, signal: values}`` (file units) and scalar constants of one manifest file."""
    fmt = spec["format"]
    locator = _FORMATS[fmt]
    needed = {"__time__": spec["time"][locator], **{s: v[locator] for s, v in spec["signals"].items()}}
    consts = {c: v["variable"] for c, v in (spec.get("constants") or {}).items()}
    if fmt == "csv":
        return _read_csv(path, spec, needed), {}
    if fmt == "mat_rows":
        arrays = _read_mat_rows(path, spec, needed)
        values = _read_mat_vars(path, consts) if consts else {}
    else:
        arrays = _read_mat_vars(path, {**needed, **{f"__const__{c}": v for c, v in consts.items()}})
        values = {k[len("__const__"):]: arrays.pop(k) for k in list(arrays) if k.startswith("__const__")}
    constants = {}
    for c, v in values.items():
        if v.size != 1:
            raise DataError(f"{path}: constant {c!r} (variable {consts[c]!r}) has {v.size} values, expected 1")
        constants[c] = float(v[0])
    return arrays, constants


# ------------------------------------------------------------------------------------------- time base


def _time_base(t: np.ndarray, entry: Mapping, where: str) -> tuple[np.ndarray, dict[str, Any]]:
    """Checked (and for ``regularize`` replaced) time vector and a JSON-safe summary of what was found."""
    ts = float(entry["sample_time"])
    tb = entry["time_base"]
    if t.size < 2:
        raise DataError(f"{where}: has {t.size} sample(s), need at least 2")
    dt = np.diff(t)
    info: dict[str, Any] = {"policy": tb["policy"], "recorded_start": float(t[0]), "recorded_stop": float(t[-1])}
    if tb["policy"] == "uniform":
        rel_tol = float(tb.get("rel_tol", 1e-6))
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            i = int(bad[0])
            raise DataError(f"{where}: time is not strictly increasing at sample {i + 1} "
                            f"(t = {t[i]:.9g} s, then {t[i + 1]:.9g} s)")
        dev = np.abs(dt - ts) / ts
        i = int(np.argmax(dev))
        if dev[i] > rel_tol:
            raise DataError(f"{where}: time step {dt[i]:.9g} s at sample {i + 1} (t = {t[i]:.9g} s) differs from the "
                            f"sample time {ts} s by {dev[i]:.3g} relative, more than rel_tol = {rel_tol:g} "
                            "(non-uniform time base: gap, dropped samples or jitter)")
        info.update(rel_tol=rel_tol, max_rel_step_deviation=float(dev[i]))
        if tb.get("snap", False):
            # the time was stored with rounding (e.g. single precision): use the exact grid it was rounded from
            grid = t[0] + ts * np.arange(t.size, dtype=float)
            worst = float(np.max(np.abs(t - grid)))
            if worst > rel_tol * ts:
                raise DataError(f"{where}: time drifts {worst:.3g} s from the grid t0 + k*{ts} s, more than "
                                f"rel_tol*sample_time = {rel_tol * ts:.3g} s; cannot snap it")
            info.update(snapped=True, max_snap_deviation=worst)
            return grid, info
        return t, info
    # regularize: host time stamps with jitter; the samples themselves are taken as equally spaced
    bad = np.flatnonzero(dt < 0)
    if bad.size:
        i = int(bad[0])
        raise DataError(f"{where}: time stamps go backwards at sample {i + 1} "
                        f"(t = {t[i]:.9g} s, then {t[i + 1]:.9g} s)")
    k = np.arange(t.size, dtype=float)
    ts_fit, t0 = np.polyfit(k, t, 1)
    rate_tol = float(tb.get("rate_tol", 0.01))
    if abs(ts_fit - ts) > rate_tol * ts:
        raise DataError(f"{where}: mean sample time {ts_fit:.6g} s differs from the documented {ts} s by more "
                        f"than rate_tol = {rate_tol:g} relative")
    grid = t0 + ts_fit * k
    resid = t - grid
    worst = int(np.argmax(np.abs(resid)))
    max_jitter = float(tb["max_jitter"])
    if abs(resid[worst]) > max_jitter:
        raise DataError(f"{where}: time stamp at sample {worst + 1} (t = {t[worst]:.9g} s) is {resid[worst]:+.4g} s "
                        f"off the uniform grid, more than max_jitter = {max_jitter:g} s")
    info.update(ts_fit=float(ts_fit), max_stamp_deviation=float(abs(resid[worst])),
                rms_stamp_deviation=float(np.sqrt(np.mean(resid ** 2))),
                repeated_stamps=int(np.sum(dt == 0)), max_recorded_step=float(dt.max()), max_jitter=max_jitter,
                rate_tol=rate_tol)
    return grid, info


def _check_finite(values: np.ndarray, t: np.ndarray | None, where: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        at = "" if t is None or not np.isfinite(t[i]) else f" (t = {t[i]:.9g} s)"
        raise DataError(f"{where}: {bad.size} non-finite value(s), first at sample {i + 1}{at}")


# ----------------------------------------------------------------------------------------------- loading


def load_measured(name: str, data_dir: str | os.PathLike | None = None, verify: bool = True, *,
                  manifest: Manifest | str | os.PathLike | None = None) -> Dataset:
    """Load a measured recording with canonical signal names in SI units.

    Parameters
    ----------
    name : str
        Dataset name in the manifest (e.g. ``"heli2dof_yaw_may17"``).
    data_dir : path, optional
        Folder holding one sub-folder per dataset; default :func:`data_dir`.
    verify : bool
        Refuse files whose sha256 differs from the manifest (default). ``False`` still records the hash.
    manifest : Manifest or path, optional
        Default the repository manifest.

    Returns
    -------
    Dataset
        ``t`` in s (as recorded for ``uniform`` time bases, a fitted uniform grid for ``regularize``, samples
        before ``time_base.start`` dropped), signals converted to the manifest units, and ``meta`` with
        provenance: source repository and commit, per-file path, download URL and sha256, licence, time-base
        findings, file constants, and where each signal came from.

    Raises
    ------
    DataError
        Unknown dataset, missing file, checksum mismatch (naming the file and both hashes), unreadable or
        damaged file, missing column/row/variable, non-numeric or non-finite values, bad time base.
    """
    m = _as_manifest(manifest)
    entry = m.entry(name)
    root = _resolve_dir(data_dir, m)
    folder = root / entry["folder"]
    t_ref: np.ndarray | None = None
    t_ref_file = ""
    raw_signals: dict[str, np.ndarray] = {}
    constants: dict[str, dict[str, Any]] = {}
    files_meta, sources = [], {}
    for spec in entry["files"]:
        path = folder / spec["name"]
        if not path.is_file():
            raise DataError(f"dataset {name}: file {path} is missing (data directory {root}; set {DATA_ENV} "
                            f"or run trms_id.data.measured.fetch({name!r}))")
        digest = _sha256(path)
        if verify and digest != spec["sha256"]:
            raise DataError(f"dataset {name}: checksum mismatch for {path}: expected sha256 {spec['sha256']}, "
                            f"got {digest} (damaged, truncated or a different version; refusing to load it)")
        arrays, consts = _read_file(path, spec)
        t_file = arrays.pop("__time__") * _conversion(spec["time"]["raw_unit"], "s", None)
        _check_finite(t_file, None, f"{path}: time")
        if t_ref is None:
            t_ref, t_ref_file = t_file, str(path)
        elif t_file.shape != t_ref.shape or np.max(np.abs(t_file - t_ref)) > 1e-3 * float(entry["sample_time"]):
            raise DataError(f"dataset {name}: time base of {path} ({t_file.size} samples) differs from that of "
                            f"{t_ref_file} ({t_ref.size} samples)")
        for sig, sspec in spec["signals"].items():
            values = arrays[sig]
            if values.shape != t_file.shape:
                raise DataError(f"{path}: signal {sig!r} has {values.size} samples, time has {t_file.size}")
            locator = _FORMATS[spec["format"]]
            _check_finite(values, t_file, f"{path}: signal {sig!r} ({locator} {sspec[locator]!r})")
            unit = sspec["unit"]
            factor = _conversion(sspec["raw_unit"], unit, sspec.get("counts_per_rev"))
            offset = float(sspec.get("offset", 0.0))
            raw_signals[sig] = values * factor + offset
            sources[sig] = {"file": spec["name"], locator: sspec[locator], "raw_unit": sspec["raw_unit"],
                            "unit": unit, "factor": factor, "offset": offset, "description": sspec["description"]}
        for c, value in consts.items():
            cspec = spec["constants"][c]
            constants[c] = {"value": value, "unit": cspec["unit"], "description": cspec["description"]}
        files_meta.append({"name": spec["name"], "path": str(path), "repo_path": spec["repo_path"],
                           "url": _raw_url(entry["source"], spec["repo_path"]), "sha256": digest,
                           "sha256_expected": spec["sha256"], "verified": bool(verify)})
    t, tinfo = _time_base(t_ref, entry, f"dataset {name} ({t_ref_file})")
    signals = dict(raw_signals)
    if entry["time_base"]["policy"] == "regularize":
        signals["t_recorded"] = t_ref
        sources["t_recorded"] = {"file": entry["files"][0]["name"], "raw_unit": "s", "unit": "s", "factor": 1.0,
                                 "offset": 0.0, "description": "host time stamps as recorded"}
    tb = entry["time_base"]
    if "start" in tb:
        keep = t_ref >= float(tb["start"]) - 1e-9 * float(entry["sample_time"])
        if keep.sum() < 2:
            raise DataError(f"dataset {name}: time_base.start = {tb['start']} s keeps fewer than 2 samples")
        tinfo["dropped_before_start"] = int((~keep).sum())
        t = t[keep]
        signals = {k: v[keep] for k, v in signals.items()}
    for key in ("pretrigger", "start"):
        if key in tb:
            tinfo[key] = float(tb[key])
    units = {s: info["unit"] for s, info in sources.items()}
    meta = {
        "kind": "measured",
        "dataset": name,
        "rig": entry["rig"],
        "description": entry["description"],
        "licence": entry["licence"],
        "source": dict(entry["source"]),
        "source_file": files_meta[0]["path"],
        "files": files_meta,
        "sample_time": float(entry["sample_time"]),
        "time_base": tinfo,
        "constants": constants,
        "signal_sources": sources,
        "manifest": str(m.path),
    }
    if "rotation_axis" in entry:
        meta["rotation_axis"] = entry["rotation_axis"]
    _log.debug("loaded measured dataset %s: %d samples, %d signals", name, t.size, len(signals))
    return Dataset(name, t, signals, units, meta)


# ------------------------------------------------------------------------------------------------ fetching


def _raw_url(source: Mapping, repo_path: str) -> str:
    """Download URL of a file pinned to the manifest commit (raw.githubusercontent.com)."""
    owner_repo = str(source["repository"]).removeprefix("https://github.com/").strip("/")
    return f"https://raw.githubusercontent.com/{owner_repo}/{source['commit']}/{urllib.parse.quote(repo_path)}"


# indirection so tests can replace the network deterministically
_urlopen = urllib.request.urlopen


def _download(url: str, timeout: float, name: str, dest: Path) -> bytes:
    try:
        with _urlopen(url, timeout=timeout) as resp:
            data = resp.read(_MAX_DOWNLOAD_BYTES + 1)
    except (urllib.error.URLError, http.client.HTTPException, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", None) or exc
        raise DataError(f"fetch {name}: cannot download {url} ({type(exc).__name__}: {reason}); no network? "
                        f"Copy the files by hand into {dest} or point {DATA_ENV} at a copy") from None
    if len(data) > _MAX_DOWNLOAD_BYTES:
        raise DataError(f"fetch {name}: {url} is larger than {_MAX_DOWNLOAD_BYTES} bytes; refusing it")
    return data


def fetch(name: str, dest: str | os.PathLike | None = None, *,
          manifest: Manifest | str | os.PathLike | None = None, timeout: float = 10.0) -> Path:
    """Download a dataset's files from their public source and verify their checksums.

    Parameters
    ----------
    name : str
        Dataset name in the manifest.
    dest : path, optional
        Folder to write the files into; default ``data_dir()/<dataset folder>``.
    manifest : Manifest or path, optional
        Default the repository manifest.
    timeout : float
        Seconds to wait for each connection / read.

    Returns
    -------
    Path
        The folder holding the verified files. Files already there with the right sha256 are not downloaded.

    Raises
    ------
    DataError
        No network or the server refuses (the message names the URL), or a download has another sha256 than the
        manifest (nothing is written then), or ``dest`` cannot be written.
    """
    m = _as_manifest(manifest)
    entry = m.entry(name)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
        raise DataError(f"fetch {name}: timeout must be a positive number of seconds, got {timeout!r}")
    target_dir = Path(dest).expanduser().resolve() if dest is not None else data_dir(m) / entry["folder"]
    for spec in entry["files"]:
        target = target_dir / spec["name"]
        if target.is_file() and _sha256(target) == spec["sha256"]:
            continue
        url = _raw_url(entry["source"], spec["repo_path"])
        data = _download(url, float(timeout), name, target_dir)
        digest = hashlib.sha256(data).hexdigest()
        if digest != spec["sha256"]:
            raise DataError(f"fetch {name}: checksum mismatch for {url}: expected sha256 {spec['sha256']}, "
                            f"got {digest}; nothing written")
        part = target.with_name(target.name + ".part")
        try:
            target_dir.mkdir(parents=True, exist_ok=True)
            part.write_bytes(data)
            os.replace(part, target)  # atomic: a reader never sees half a file
        except OSError as exc:
            if part.parent.is_dir():
                part.unlink(missing_ok=True)
            raise DataError(f"fetch {name}: cannot write {target} ({exc.strerror or exc})") from None
        _log.info("fetched %s (%d bytes) into %s", url, len(data), target)
    return target_dir
