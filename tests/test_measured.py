"""Tests of the measured-data manifest and loaders (trms_id.data.measured)."""

from __future__ import annotations

import csv
import hashlib
import io
import math
import re
import shutil
import time
import urllib.error
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import yaml

import trms_id
from trms_id.data import measured as M
from trms_id.errors import DataError

MANIFEST = M.load_manifest()
REAL_DIR = M.data_dir(MANIFEST)  # honours $TRMS_ID_DATA, as CI would set it
STATUS = M.dataset_status(REAL_DIR, manifest=MANIFEST) if REAL_DIR.is_dir() else {n: "missing" for n in MANIFEST.names}
HELI_FOLDER = "quanser-2dof-heli-lab"


def _need(name: str) -> None:
    """Skip (with the reason) unless the recording ``name`` is in the data directory and intact."""
    if STATUS[name] != "present":
        pytest.skip(f"measured recording {name!r} is {STATUS[name]} in {REAL_DIR} (set {M.DATA_ENV} to a copy)")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _copy_folder(folder: str, dest: Path) -> Path:
    """Writable copy of a data folder in ``dest`` (contents only: the originals are read-only)."""
    out = dest / folder
    out.mkdir(parents=True)
    for f in (REAL_DIR / folder).iterdir():
        shutil.copyfile(f, out / f.name)
    return out


def _copy_heli(dest: Path) -> Path:
    """Copy the (small) helicopter folder into ``dest``; returns the copied folder."""
    _need("heli2dof_yaw_may17")
    return _copy_folder(HELI_FOLDER, dest)


# --------------------------------------------------------------------------- synthetic manifests and files

GLOSSARY = {
    "u_v": {"unit": "V", "description": "voltage"},
    "alpha_v": {"unit": "rad", "description": "pitch"},
    "omega_m": {"unit": "rad/s", "description": "rotor speed"},
    "gyro_z": {"unit": "rad/s", "description": "gyro"},
    "acc_z": {"unit": "m/s^2", "description": "accelerometer"},
    "t_recorded": {"unit": "s", "description": "stamps"},
}
SOURCE = {"repository": "https://github.com/example/rig", "commit": "0123456789abcdef0123456789abcdef01234567"}


def _entry(files, *, ts=0.01, time_base=None, folder="rig"):
    return {"rig": "test rig", "folder": folder, "source": dict(SOURCE), "licence": "test", "description": "test",
            "sample_time": ts, "time_base": time_base or {"policy": "uniform", "rel_tol": 1e-6}, "files": files}


def _write_manifest(tmp_path: Path, datasets: dict) -> Path:
    path = tmp_path / "manifest.yaml"
    path.write_text(yaml.safe_dump({"schema": 1, "default_data_dir": "data", "signals": GLOSSARY,
                                    "datasets": datasets}), encoding="utf-8")
    return path


def _csv_file(folder: Path, name: str, text: str, encoding="latin-1") -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(text.encode(encoding))
    return {"name": name, "repo_path": f"data/{name}", "sha256": _sha(folder / name), "format": "csv",
            "encoding": encoding, "time": {"column": "Tiempo", "raw_unit": "s"},
            "signals": {"u_v": {"column": "Tensión", "raw_unit": "V", "unit": "V", "description": "v"},
                        "alpha_v": {"column": "Ángulo", "raw_unit": "deg", "unit": "rad", "description": "a",
                                    "offset": -0.5}}}


def _csv_text(t, v, a) -> str:
    rows = ["Tiempo ,Tensión,Ángulo,,note"] + [f"{ti:.2f},{vi:.6f},{ai:.6f},," for ti, vi, ai in zip(t, v, a)]
    rows[2] += "Gráfico"  # a spreadsheet annotation in an unused, unnamed column, as in the real files
    return "\n".join(rows) + "\n"


# ------------------------------------------------------------------------------------------------ manifest


def test_manifest_covers_the_canonical_signals():
    for name, entry in MANIFEST.datasets.items():
        mapped = {s for f in entry["files"] for s in f["signals"]}
        if name.startswith("heli2dof"):
            assert {"u_v", "u_h", "alpha_v", "alpha_h"} <= mapped, name
        elif name.startswith("aero"):
            assert {"u_v", "alpha_v", "omega_m", "i_m", "omega_v_gyro"} <= mapped
        elif name.startswith("emps"):
            (spec,) = entry["files"]
            assert spec["signals"]["u"]["variable"] == "vir" and spec["signals"]["q"]["variable"] == "qm"
            # the *_s variables are simulated by the reference model: they must never be mapped
            assert not [s["variable"] for s in spec["signals"].values() if s["variable"].endswith("_s")]
        elif name.startswith("mpu6050"):
            assert {"gyro_x", "gyro_y", "gyro_z", "theta_enc", "acc_x", "acc_y", "acc_z"} <= mapped
        else:
            pytest.fail(f"dataset {name} belongs to no known rig")
        for spec in entry["files"]:
            url = M._raw_url(entry["source"], spec["repo_path"])
            assert url.startswith("https://raw.githubusercontent.com/") and entry["source"]["commit"] in url
            assert " " not in url


def test_manifest_matches_source_txt():
    """Each folder's SOURCE.txt names the commits the manifest pins (independent provenance check)."""
    checked = 0
    for entry in MANIFEST.datasets.values():
        src = REAL_DIR / entry["folder"] / "SOURCE.txt"
        if not src.is_file():
            continue
        text = src.read_text(encoding="utf-8", errors="replace")
        assert entry["source"]["commit"] in text and entry["source"]["file_commit"] in text, entry["folder"]
        assert entry["source"]["repository"].removeprefix("https://") in text
        for spec in entry["files"]:
            assert Path(spec["repo_path"]).name == spec["name"]
        checked += 1
    if not checked:
        pytest.skip(f"no SOURCE.txt in {REAL_DIR}")


@pytest.mark.parametrize("mutate, message", [
    (lambda e: e["files"][0]["signals"]["u_v"].update(scale=2.0), r"signals\.u_v: unknown key\(s\) scale"),
    (lambda e: e["files"][0].update(sha256="abc"), r"files\[0\]\.sha256: must be 64"),
    (lambda e: e["files"][0]["signals"]["u_v"].update(unit="mV"), r"signals\.u_v\.unit: 'mV' differs"),
    (lambda e: e["files"][0]["signals"].update(
        omega_m={"column": "x", "raw_unit": "counts/s", "unit": "rad/s", "description": "d"}),
     r"no conversion from 'counts/s' to 'rad/s' \(set counts_per_rev\)"),
    (lambda e: e["files"][0]["signals"].update(
        theta={"column": "x", "raw_unit": "rad", "unit": "rad", "description": "d"}),
     r"signals\.theta: signal name not declared"),
    (lambda e: e["time_base"].update(policy="resample"), r"time_base\.policy: must be one of"),
    (lambda e: e["source"].update(commit="main"), r"source\.commit: must be a 40-digit hex commit"),
])
def test_manifest_errors_name_the_entry(tmp_path, mutate, message):
    spec = _csv_file(tmp_path / "data" / "rig", "a.csv", _csv_text([0, 0.01], [0, 1], [0, 1]))
    entry = _entry([spec])
    mutate(entry)
    path = _write_manifest(tmp_path, {"run": entry})
    with pytest.raises(DataError, match=message) as info:
        M.load_manifest(path)
    assert str(info.value).startswith(f"manifest {path}: datasets.run.")


def test_unknown_dataset_lists_the_known_ones():
    with pytest.raises(DataError, match=r"unknown measured dataset 'heli' .*known: heli2dof_pitch_may17"):
        M.load_measured("heli")


# ---------------------------------------------------------------------------------------- real recordings


@pytest.mark.realdata
@pytest.mark.parametrize("name", MANIFEST.names)
def test_every_recording_loads_finite_with_its_sample_time(name):
    _need(name)
    entry = MANIFEST.entry(name)
    ds = M.load_measured(name, REAL_DIR)
    ts, tb = entry["sample_time"], entry["time_base"]
    dt = np.diff(ds.t)
    assert np.all(dt > 0)
    if tb["policy"] == "uniform":
        assert np.max(np.abs(dt - ts)) <= tb.get("rel_tol", 1e-6) * ts
    else:
        assert np.ptp(dt) < 1e-9 and abs(ds.dt - ts) <= tb["rate_tol"] * ts
        assert abs(ds.meta["time_base"]["ts_fit"] - ds.dt) < 1e-9
    assert ds.n > 1000
    for sig, values in ds.signals.items():
        assert np.all(np.isfinite(values)), sig
        assert ds.units[sig] == MANIFEST.signals[sig]["unit"], sig
        assert np.ptp(values) > 0 or sig.startswith("u"), f"{name}: {sig} is constant"
    assert [f["sha256"] for f in ds.meta["files"]] == [f["sha256"] for f in entry["files"]]
    assert ds.meta["source"]["commit"] == entry["source"]["commit"] and ds.meta["licence"] == entry["licence"]


@pytest.mark.realdata
def test_helicopter_csv_matches_an_independent_reader():
    _need("heli2dof_pitch_may17")
    path = REAL_DIR / HELI_FOLDER / "Exp_PITCH_May17.csv"
    with open(path, encoding="latin-1", newline="") as fh:
        rows = list(csv.reader(fh))
    head = [h.strip() for h in rows[0]]
    table = np.array([[float(r[head.index(c)]) for c in ("Tiempo", "PITCH", "YAW", "E_PITCH")] for r in rows[1:]])
    ds = M.load_measured("heli2dof_pitch_may17", REAL_DIR)
    np.testing.assert_array_equal(ds.t, table[:, 0])
    np.testing.assert_array_equal(ds["alpha_v"], table[:, 1])  # rad as recorded: no conversion applied
    np.testing.assert_array_equal(ds["alpha_h"], table[:, 2])
    np.testing.assert_array_equal(ds["u_v"], table[:, 3])
    closed = M.load_measured("heli2dof_closed_loop_lqr", REAL_DIR)
    assert closed.t[0] == 0.0 and closed["alpha_v"][0] == pytest.approx(-0.583)  # invalid pre-trigger dropped


@pytest.mark.realdata
def test_mat_mappings_match_the_files():
    for name in ("aero_pitch_step", "emps_training", "mpu6050_yaw_slow"):
        _need(name)
    aero = M.load_measured("aero_pitch_step", REAL_DIR)
    # the authors logged the measured theta and gyro rate a second time in other files: the row mapping must agree
    theta = scipy.io.loadmat(REAL_DIR / "quanser-aero-pitch" / "Log_Theta_Response.mat")["Log_Theta_Response"]
    rate = scipy.io.loadmat(REAL_DIR / "quanser-aero-pitch" / "Log_Theta_dot_Response.mat")["Log_Theta_dot_Response"]
    np.testing.assert_array_equal(aero["alpha_v"], theta[3])
    np.testing.assert_array_equal(aero["omega_v_gyro"], rate[3])
    assert aero.units["omega_m"] == "counts/s" and 1.1e5 < aero["omega_m"][-1] < 1.4e5
    # encoder quantised in exact steps of 2*pi/2048 rad: the angle really is in rad
    steps = np.diff(np.unique(aero["alpha_v"]))
    assert steps.min() == pytest.approx(2 * math.pi / 2048, rel=1e-9)

    emps = M.load_measured("emps_training", REAL_DIR)
    raw = scipy.io.loadmat(REAL_DIR / "emps" / "nlid_emps_sim_data_training.mat")
    np.testing.assert_array_equal(emps["q"], raw["qm"].ravel())
    np.testing.assert_array_equal(emps["u"], raw["vir"].ravel())
    assert not np.array_equal(emps["q"], raw["q_s"].ravel())
    assert emps.meta["constants"]["gtau"]["value"] == pytest.approx(35.15, abs=0.01)

    mpu = M.load_measured("mpu6050_yaw_slow", REAL_DIR)
    raw = scipy.io.loadmat(REAL_DIR / "imu-encoder-mpu6050" / "raw_yaw_slow.mat")
    np.testing.assert_allclose(mpu["gyro_z"], raw["all_gyro_2_z"].ravel() * math.pi / 180, rtol=1e-15)
    np.testing.assert_allclose(mpu["acc_z"], raw["all_accel_2_z"].ravel() * 9.80665, rtol=1e-15)
    np.testing.assert_allclose(mpu["theta_enc"], np.deg2rad(raw["all_encoder"].ravel()), rtol=1e-15)
    np.testing.assert_array_equal(mpu["t_recorded"], raw["all_time"].ravel())
    # resting IMU 1 measures gravity: |a| close to 9.81 m/s^2 after the g -> m/s^2 conversion
    norm = np.sqrt(mpu["acc_ref_x"] ** 2 + mpu["acc_ref_y"] ** 2 + mpu["acc_ref_z"] ** 2)
    assert abs(np.median(norm) - 9.81) < 0.3
    # gyro against the encoder rate (both rad/s): a regression gain of magnitude ~1, where a deg/rad slip would
    # give 57 or 1/57 (the sign depends on how the IMU axis is mounted; measured -0.976)
    i0 = int(mpu.meta["constants"]["data_start_index"]["value"])
    th, tt = mpu["theta_enc"][i0:], mpu.t[i0:]
    enc_rate = (th[10:] - th[:-10]) / (tt[10:] - tt[:-10])
    gyro = mpu["gyro_z"][i0 + 5: i0 + 5 + enc_rate.size]
    gain = np.linalg.lstsq(np.c_[enc_rate, np.ones_like(enc_rate)], gyro, rcond=None)[0][0]
    assert 0.9 < abs(gain) < 1.1


@pytest.mark.realdata
def test_helicopter_angle_unit_evidence():
    """The numbers behind the rad decision (experiments/measured_data_units.md)."""
    names = [n for n in MANIFEST.names if n.startswith("heli2dof")]
    for n in names:
        _need(n)
    runs = {n: M.load_measured(n, REAL_DIR) for n in names}
    q = 2 * math.pi / 3600
    for sig in ("alpha_v", "alpha_h"):
        values = np.unique(np.concatenate([d[sig] for d in runs.values()]))
        on_grid = np.mean(np.abs(values - np.round(values / q) * q) <= 0.5e-3 + 1e-12)
        chance = 1e-3 / q  # fraction of arbitrary 3-decimal numbers within 0.5e-3 of the grid: 0.57
        assert on_grid > 0.95 and chance < 0.6, sig
        for cpr in (1024, 2048, 4096, 8192):  # as degrees the values sit on no encoder grid
            qd = 360 / cpr
            assert np.mean(np.abs(values - np.round(values / qd) * qd) <= 0.5e-3 + 1e-12) < 1e-3 / qd + 0.02
    for n in ("heli2dof_yaw_may19_1", "heli2dof_yaw_may19_2"):
        d = runs[n]
        rate = np.convolve(np.gradient(d["alpha_h"], d.t), np.ones(51) / 51, mode="same")
        airborne = d["alpha_v"] > 0.02
        assert np.min(np.abs(rate[airborne])) > 1.8  # the beam lifts only while the yaw spins at ~2 rad/s or more
        assert np.corrcoef(d["alpha_v"][airborne], rate[airborne] ** 2)[0, 1] > 0.9  # centrifugal: ~ rate^2
        assert np.any(airborne & (d["u_h"] == 0))  # and stays up after the yaw motor is off


# ------------------------------------------------------------------------------- status, damage, override


def test_status_missing_mismatch_and_present(tmp_path):
    heli = _copy_heli(tmp_path)
    with open(heli / "Exp_YAW_May17.csv", "r+b") as fh:
        fh.seek(200)
        byte = fh.read(1)
        fh.seek(200)
        fh.write(bytes([byte[0] ^ 0x01]))
    status = M.dataset_status(tmp_path)
    assert status["heli2dof_yaw_may17"] == "checksum mismatch"
    assert status["heli2dof_yaw_may19_1"] == "present"
    assert status["emps_training"] == "missing" and status["aero_pitch_step"] == "missing"


def test_checksum_mismatch_is_refused_naming_file_and_hashes(tmp_path):
    heli = _copy_heli(tmp_path)
    path = heli / "Exp_YAW_May17.csv"
    path.write_bytes(path.read_bytes().replace(b"-108.471", b"-108.472", 1))
    expected = MANIFEST.entry("heli2dof_yaw_may17")["files"][0]["sha256"]
    with pytest.raises(DataError) as info:
        M.load_measured("heli2dof_yaw_may17", tmp_path)
    msg = str(info.value)
    assert "checksum mismatch" in msg and "Exp_YAW_May17.csv" in msg and expected in msg and _sha(path) in msg
    assert info.value.__cause__ is None and info.value.__suppress_context__ is False
    ds = M.load_measured("heli2dof_yaw_may17", tmp_path, verify=False)  # an explicit opt-out still records the hash
    assert ds.meta["files"][0]["sha256"] == _sha(path) and ds.meta["files"][0]["verified"] is False


def test_truncated_and_corrupted_csv(tmp_path):
    heli = _copy_heli(tmp_path)
    path = heli / "Exp_YAW_May17.csv"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2].rsplit(b",", 2)[0])  # cut in the middle of a row
    with pytest.raises(DataError, match="checksum mismatch"):
        M.load_measured("heli2dof_yaw_may17", tmp_path)
    with pytest.raises(DataError, match=r"Exp_YAW_May17\.csv: column '(E_YAW|E_PITCH)', data row \d+: "
                                        r"cell is empty \(truncated file\?\)"):
        M.load_measured("heli2dof_yaw_may17", tmp_path, verify=False)
    lines = data.decode("latin-1").splitlines()
    bad = list(lines)
    cells = bad[101].split(",")
    cells[2] = "x1.5"  # column YAW of data row 101
    bad[101] = ",".join(cells)
    path.write_text("\n".join(bad) + "\n", encoding="latin-1")
    with pytest.raises(DataError, match=r"Exp_YAW_May17\.csv: column 'YAW', data row 101: cell holds 'x1\.5', "
                                        r"not a number \(1 bad cell\(s\) in this column\)"):
        M.load_measured("heli2dof_yaw_may17", tmp_path, verify=False)
    bad = list(lines)
    bad[100] = bad[100] + ",5"  # e.g. a decimal comma: one field too many
    path.write_text("\n".join(bad) + "\n", encoding="latin-1")
    with pytest.raises(DataError, match=r"Exp_YAW_May17\.csv: cannot parse CSV \(.*line 101"):
        M.load_measured("heli2dof_yaw_may17", tmp_path, verify=False)


@pytest.mark.parametrize("damage", ["truncate", "header", "middle"])
def test_damaged_mat_is_a_data_error(tmp_path, damage):
    _need("aero_pitch_step")
    path = _copy_folder("quanser-aero-pitch", tmp_path) / "Log_Tach_Current.mat"
    data = path.read_bytes()
    if damage == "truncate":
        data = data[: len(data) // 3]
    elif damage == "header":
        data = b"x" * 128 + data[128:]
    else:
        data = data[:300] + b"\xff" * 64 + data[364:]
    path.write_bytes(data)
    with pytest.raises(DataError, match=r"checksum mismatch for .*Log_Tach_Current\.mat"):
        M.load_measured("aero_pitch_step", tmp_path)
    with pytest.raises(DataError, match=r"Log_Tach_Current\.mat: (cannot read MATLAB file|time: \d+ non-finite)"):
        M.load_measured("aero_pitch_step", tmp_path, verify=False)


def test_env_override_and_default_data_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(M.DATA_ENV, str(tmp_path))
    assert M.data_dir() == tmp_path.resolve()
    assert set(M.dataset_status().values()) == {"missing"}
    with pytest.raises(DataError, match=re.escape(f"file {tmp_path.resolve()}") + r".* is missing .*set "
                                        rf"{M.DATA_ENV} or run trms_id\.data\.measured\.fetch\('emps_training'\)"):
        M.load_measured("emps_training")
    if STATUS["heli2dof_yaw_may17"] == "present":
        _copy_heli(tmp_path)
        ds = M.load_measured("heli2dof_yaw_may17")  # found through the variable alone
        assert ds.meta["files"][0]["path"].startswith(str(tmp_path.resolve()))
    monkeypatch.delenv(M.DATA_ENV)
    monkeypatch.chdir(tmp_path)  # the fallback must not depend on the working directory
    repo_root = Path(trms_id.__file__).resolve().parents[1]
    assert M.data_dir() == (repo_root.parent / "shared" / "data").resolve()
    assert M.load_manifest().path == repo_root / "datasets" / "manifest.yaml"


# ----------------------------------------------------------------------------- synthetic readers and checks


def test_csv_latin1_with_unit_conversion_and_offset(tmp_path):
    t = np.round(np.arange(-0.2, 1.0, 0.01), 2)
    v, a = np.sin(t), 30 * np.cos(t)
    spec = _csv_file(tmp_path / "data" / "rig", "run.csv", _csv_text(t, v, a))
    path = _write_manifest(tmp_path, {"run": _entry([spec])})
    ds = M.load_measured("run", manifest=path, data_dir=tmp_path / "data")
    np.testing.assert_allclose(ds["alpha_v"], np.round(a, 6) * math.pi / 180 - 0.5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ds["u_v"], v, atol=1e-6)
    assert ds.units == {"u_v": "V", "alpha_v": "rad"} and ds.t[0] == pytest.approx(-0.2)
    assert ds.meta["signal_sources"]["alpha_v"]["factor"] == pytest.approx(math.pi / 180)


@pytest.mark.parametrize("fmt", ["4", "5"])
def test_mat_row_and_variable_layouts(tmp_path, fmt):
    folder = tmp_path / "data" / "rig"
    folder.mkdir(parents=True)
    rng = np.random.default_rng(7)
    t = np.arange(500) * 1e-3
    rows = np.vstack([t, rng.normal(size=500), 2000 + rng.normal(size=500)])
    scipy.io.savemat(folder / "rows.mat", {"Log": rows}, format=fmt)
    scipy.io.savemat(folder / "vars.mat", {"time": t[:, None], "acc": rng.normal(size=(500, 1)),
                                           "gain": np.array([[3.5]])}, format=fmt)
    files = [
        {"name": "rows.mat", "repo_path": "rows.mat", "sha256": _sha(folder / "rows.mat"), "format": "mat_rows",
         "time": {"row": 1, "raw_unit": "s"},
         "signals": {"u_v": {"row": 2, "raw_unit": "V", "unit": "V", "description": "v"},
                     "omega_m": {"row": 3, "raw_unit": "counts/s", "unit": "rad/s", "counts_per_rev": 4096,
                                 "description": "tach"}}},
        {"name": "vars.mat", "repo_path": "vars.mat", "sha256": _sha(folder / "vars.mat"), "format": "mat_vars",
         "time": {"variable": "time", "raw_unit": "s"},
         "signals": {"acc_z": {"variable": "acc", "raw_unit": "g", "unit": "m/s^2", "description": "a"}},
         "constants": {"gain": {"variable": "gain", "unit": "-", "description": "k"}}},
    ]
    path = _write_manifest(tmp_path, {"run": _entry(files, ts=1e-3)})
    ds = M.load_measured("run", tmp_path / "data", manifest=path)
    np.testing.assert_allclose(ds["u_v"], rows[1])
    np.testing.assert_allclose(ds["omega_m"], rows[2] * 2 * math.pi / 4096)  # counts/s -> rad/s with a known cpr
    assert ds.units["omega_m"] == "rad/s"
    saved = scipy.io.loadmat(folder / "vars.mat")
    np.testing.assert_allclose(ds["acc_z"], saved["acc"].ravel() * 9.80665)
    assert ds.meta["constants"]["gain"]["value"] == 3.5


def _rows_manifest(tmp_path, t, signal, *, time_base=None, ts=1e-3):
    folder = tmp_path / "data" / "rig"
    folder.mkdir(parents=True, exist_ok=True)
    scipy.io.savemat(folder / "log.mat", {"Log": np.vstack([t, signal])})
    spec = {"name": "log.mat", "repo_path": "log.mat", "sha256": _sha(folder / "log.mat"), "format": "mat_rows",
            "time": {"row": 1, "raw_unit": "s"},
            "signals": {"u_v": {"row": 2, "raw_unit": "V", "unit": "V", "description": "v"}}}
    return _write_manifest(tmp_path, {"run": _entry([spec], ts=ts, time_base=time_base)})


@pytest.mark.parametrize("damage, message", [
    ("gap", r"time step 0\.002 s at sample 100 \(t = 0\.099 s\) .*\(non-uniform time base"),
    ("backwards", r"time is not strictly increasing at sample 200"),
    ("nan", r"signal 'u_v' \(row 2\): 1 non-finite value\(s\), first at sample 301"),
])
def test_time_base_and_finite_checks(tmp_path, damage, message):
    t = np.arange(1000) * 1e-3
    u = np.ones(1000)
    if damage == "gap":
        t[100:] += 1e-3
    elif damage == "backwards":
        t[200] = t[198]
    else:
        u[300] = np.nan
    path = _rows_manifest(tmp_path, t, u)
    with pytest.raises(DataError, match=message):
        M.load_measured("run", tmp_path / "data", manifest=path)


def test_snap_replaces_rounded_time_by_the_exact_grid(tmp_path):
    rng = np.random.default_rng(11)
    t = np.arange(3000) * 1e-3
    t[1:] += rng.uniform(-3.2e-8, 3.2e-8, 2999)  # rounded time without drift, as in the EMPS file
    tb = {"policy": "uniform", "rel_tol": 1e-4, "snap": True}
    path = _rows_manifest(tmp_path, t, np.zeros(3000), time_base=tb)
    ds = M.load_measured("run", tmp_path / "data", manifest=path)
    np.testing.assert_array_equal(ds.t, np.arange(3000) * 1e-3)
    assert 0 < ds.meta["time_base"]["max_snap_deviation"] <= 3.2e-8
    for k in (1000, 1500, 2000, 2500):  # real offsets, not rounding: each step stays within rel_tol (< 9e-5)
        t[k:] += 2.5e-8                  # but the times drift 1e-7 s = rel_tol*sample_time off the grid
    path = _rows_manifest(tmp_path, t, np.zeros(3000), time_base=tb)
    with pytest.raises(DataError, match=r"time drifts 1\.[0-3]\d*e-07 s from the grid .* cannot snap it"):
        M.load_measured("run", tmp_path / "data", manifest=path)


def test_regularize_keeps_stamps_and_bounds_jitter(tmp_path):
    rng = np.random.default_rng(3)
    n = 2000
    stamps = np.round(5.0 + np.arange(n) * 0.01001 + rng.uniform(0, 0.004, n), 3)  # 1 ms host stamps with jitter
    stamps[500] = stamps[499]  # a repeated stamp, as in the MPU6050 files
    tb = {"policy": "regularize", "max_jitter": 0.01, "rate_tol": 0.01}
    path = _rows_manifest(tmp_path, stamps, np.arange(n, dtype=float), time_base=tb, ts=0.01)
    ds = M.load_measured("run", tmp_path / "data", manifest=path)
    assert np.ptp(np.diff(ds.t)) < 1e-12 and ds.dt == pytest.approx(0.01001, rel=1e-4)
    np.testing.assert_array_equal(ds["t_recorded"], stamps)
    assert ds.meta["time_base"]["repeated_stamps"] >= 1
    assert ds.meta["time_base"]["max_stamp_deviation"] <= 0.01
    stamps[1500:] += 0.05  # a 50 ms jump: beyond max_jitter
    path = _rows_manifest(tmp_path, stamps, np.arange(n, dtype=float), time_base=tb, ts=0.01)
    with pytest.raises(DataError, match=r"off the uniform grid, more than max_jitter = 0\.01 s"):
        M.load_measured("run", tmp_path / "data", manifest=path)


def test_missing_column_and_mismatched_time_bases(tmp_path):
    t = np.round(np.arange(0, 1, 0.01), 2)
    spec = _csv_file(tmp_path / "data" / "rig", "run.csv", _csv_text(t, t, t))
    spec["signals"]["u_v"]["column"] = "Voltaje"
    path = _write_manifest(tmp_path, {"run": _entry([spec])})
    with pytest.raises(DataError, match=r"run\.csv: missing column 'Voltaje' \(has: Tiempo, Tensión, Ángulo, note\)"):
        M.load_measured("run", tmp_path / "data", manifest=path)
    a = _csv_file(tmp_path / "data" / "rig", "a.csv", _csv_text(t, t, t))
    b = _csv_file(tmp_path / "data" / "rig", "b.csv", _csv_text(t[:-1], t[:-1], t[:-1]))
    b["signals"] = {"omega_m": {"column": "Tensión", "raw_unit": "rad/s", "unit": "rad/s", "description": "w"}}
    path = _write_manifest(tmp_path, {"run": _entry([a, b])})
    with pytest.raises(DataError, match=r"time base of .*b\.csv \(99 samples\) differs from that of .*a\.csv"):
        M.load_measured("run", tmp_path / "data", manifest=path)


# ---------------------------------------------------------------------------------------------- fetching


class _FakeResponse(io.BytesIO):
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def test_fetch_offline_fails_cleanly_and_fast(tmp_path, monkeypatch):
    calls = []

    def offline(url, timeout):
        calls.append((url, timeout))
        raise urllib.error.URLError(OSError(101, "Network is unreachable"))

    monkeypatch.setattr(M, "_urlopen", offline)
    start = time.perf_counter()
    with pytest.raises(DataError) as info:
        M.fetch("aero_pitch_step", tmp_path, timeout=2.0)
    assert time.perf_counter() - start < 1.0
    msg = str(info.value)
    assert msg.startswith("fetch aero_pitch_step: cannot download https://raw.githubusercontent.com/YangZhu-uestc/")
    assert "Pitch-channel%20motion%20model" in msg and "Network is unreachable" in msg and M.DATA_ENV in msg
    assert info.value.__cause__ is None and info.value.__suppress_context__  # no chained traceback
    assert calls == [(calls[0][0], 2.0)] and list(tmp_path.iterdir()) == []


def test_fetch_verifies_what_it_downloads(tmp_path, monkeypatch):
    t = np.round(np.arange(0, 1, 0.01), 2)
    content = _csv_text(t, t, t).encode("latin-1")
    spec = _csv_file(tmp_path / "src", "run.csv", content.decode("latin-1"))
    path = _write_manifest(tmp_path, {"run": _entry([spec])})
    served = {"body": content}
    monkeypatch.setattr(M, "_urlopen", lambda url, timeout: _FakeResponse(served["body"]))
    served["body"] = content.replace(b"0.50", b"0.51")
    with pytest.raises(DataError, match=r"fetch run: checksum mismatch for https://raw\.githubusercontent\.com/"
                                        r"example/rig/0123456789abcdef0123456789abcdef01234567/data/run\.csv: "
                                        rf"expected sha256 {spec['sha256']}, got [0-9a-f]{{64}}; nothing written"):
        M.fetch("run", tmp_path / "dest", manifest=path)
    assert not (tmp_path / "dest" / "run.csv").exists()
    served["body"] = content
    out = M.fetch("run", tmp_path / "dest", manifest=path)
    assert _sha(out / "run.csv") == spec["sha256"]
    monkeypatch.setattr(M, "_urlopen", lambda url, timeout: pytest.fail("a verified file is downloaded again"))
    assert M.fetch("run", tmp_path / "dest", manifest=path) == out


def test_fetch_real_attempt_with_short_timeout(tmp_path):
    """One real network attempt: offline it must be a clean DataError; online the files must verify."""
    start = time.perf_counter()
    try:
        out = M.fetch("heli2dof_yaw_may17", tmp_path, timeout=3.0)
    except DataError as exc:
        assert str(exc).startswith("fetch heli2dof_yaw_may17: cannot download https://raw.githubusercontent.com/")
        assert exc.__suppress_context__
    else:
        assert _sha(out / "Exp_YAW_May17.csv") == MANIFEST.entry("heli2dof_yaw_may17")["files"][0]["sha256"]
    assert time.perf_counter() - start < 30.0
