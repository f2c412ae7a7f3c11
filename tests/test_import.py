"""Raw recordings in without code: the importer, jittered time, units, constant inputs, continue_from, labels.

Every raw file is written by the test from a declared truth (the project's models and make_synthetic), so what
comes out is compared with what went in.
"""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import yaml

from trms_id.cli.main import main
from trms_id.config import load_config, parse_config
from trms_id.data import Dataset, read_dataset, write_dataset
from trms_id.data.importer import import_recording, parse_import_spec
from trms_id.data.starter import map_signals
from trms_id.data.timegrid import ResampleSpec, regularize
from trms_id.data.units import count_conversion, to_si
from trms_id.errors import ConfigError, DataError
from trms_id.models.registry import build_model, load_system_file
from trms_id.pipeline import compare_runs, evaluate, load_data, model_from_config, run_fit

DEG = math.pi / 180


def _jittered(n=400, seed=0, gap_at=None, gap=0.125):
    """Millisecond stamps of a 10 ms loop with 7–14 ms jitter (and one gap)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.007, 0.014, n))
    t -= t[0]
    if gap_at is not None:
        t[gap_at:] += gap
    return np.round(t * 1e3)  # ms, as logged


def _write_rig_csv(path, t_ms, angle_deg, pwm_pct):
    """A serial-line log: quoted headers with units, a trailing comma on every line."""
    with open(path, "w", encoding="utf-8") as f:
        f.write('"Time [ms]","Angle [deg]","PWM (%)",\n')
        for a, b, c in zip(t_ms, angle_deg, pwm_pct):
            f.write(f"{a:.0f},{float(b)!r},{float(c)!r},\n")


# --- units -----------------------------------------------------------------------------------

def test_units_table_covers_rig_logs():
    assert to_si("deg") == ("rad", DEG) and to_si("%") == ("-", 0.01) and to_si("mV") == ("V", 1e-3)
    assert to_si("rpm")[1] == pytest.approx(2 * math.pi / 60) and to_si("g") == ("m/s^2", 9.80665)
    assert to_si("ms") == ("s", 1e-3) and to_si("l/min")[1] == pytest.approx(1e-3 / 60)
    assert count_conversion("counts", counts_per_rev=4096) == ("rad", 2 * math.pi / 4096)
    assert count_conversion("counts/s", resolution="0.01 mm") == ("m/s", pytest.approx(1e-5))
    with pytest.raises(ConfigError, match="only for 'counts'"):
        count_conversion("deg", counts_per_rev=10)
    with pytest.raises(ConfigError, match="unknown unit 'furlong'"):
        to_si("furlong", "x.unit")


def test_temperatures_are_units_of_their_own_and_never_converted_by_a_factor():
    """A thermal user model logs °C or K; the two differ by an offset, which a factor cannot convert, so a
    canonical dataset keeps either and a conversion between them is refused with both names."""
    from trms_id.data.dataset import si_unit_names
    from trms_id.data.units import conversion_factor

    assert to_si("°C") == ("degC", 1.0) and to_si("mK") == ("K", 1e-3)
    assert {"K", "degC", "kg", "kg/s"} <= si_unit_names()
    with pytest.raises(ConfigError, match="cannot convert 'degC' to 'K'"):
        conversion_factor("degC", "K", "columns.temp.unit")


def test_a_kelvin_column_for_a_celsius_model_names_the_offset_that_converts_it(tmp_path):
    """Data logged in K for a model in °C: the error gives the column entry that converts it (unit degC,
    offset −273.15; setting `unit: K` as the old hint said changed nothing), and that entry loads the values
    the model expects."""
    from dataclasses import replace

    from trms_id.data.synthetic import make_synthetic

    model = build_model(load_system_file(Path(__file__).parent / "models" / "heated_block.py"))
    ds = make_synthetic(model, inputs={"duty": {"type": "step", "amplitude": 0.6, "start": 10.0}},
                        duration=200.0, dt=1.0, seed=0, name="block_K")
    kelvin = replace(ds, signals={**ds.signals, "temp": ds["temp"] + 273.15}, units={**ds.units, "temp": "K"})
    write_dataset(kelvin, tmp_path)
    cfg = {"model": {"file": str(Path(__file__).parent / "models" / "heated_block.py")},
           "data": {"train": [str(tmp_path / "block_K.csv")]}}
    with pytest.raises(DataError) as err:
        load_data(parse_config(cfg), model)
    fix = "data.train[0].columns.temp: {column: temp, unit: degC, offset: -273.15}"
    assert fix in str(err.value)
    cfg["data"]["train"] = [{"file": str(tmp_path / "block_K.csv"),
                             "columns": {"temp": {"column": "temp", "unit": "degC", "offset": -273.15}}}]
    exp = load_data(parse_config(cfg), model).experiments["train"][0]
    np.testing.assert_allclose(exp.y[:, 0], ds["temp"], atol=1e-9)


# --- time grid -----------------------------------------------------------------------------------

def test_resampling_holds_inputs_and_interpolates_outputs():
    t = np.array([0.0, 0.012, 0.019, 0.031, 0.040, 0.052])
    u = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    y = 10 * t
    (seg,), rep = regularize(t, {"u": u, "y": y}, ResampleSpec(0.01), hold=["u"])
    grid, sig = seg
    np.testing.assert_allclose(grid, [0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    np.testing.assert_array_equal(sig["u"], [1.0, 1.0, 3.0, 3.0, 5.0, 5.0])  # last sample at or before
    np.testing.assert_allclose(sig["y"], 10 * grid)  # a linear signal is interpolated exactly
    assert rep.methods == {"u": "zero-order hold", "y": "linear interpolation"} and not rep.uniform


def test_gaps_are_refused_or_split_and_backwards_time_is_named():
    t = np.concatenate([np.arange(50) * 0.01, 0.6 + np.arange(50) * 0.01])
    sig = {"y": np.sin(t)}
    with pytest.raises(DataError, match=r"time gap of 0\.11 s between t = 0\.49 s and t = 0\.6 s .*gaps: split"):
        regularize(t, sig, ResampleSpec(0.01))
    segs, rep = regularize(t, sig, ResampleSpec(0.01, gaps="split"))
    assert [s[0].size for s in segs] == [50, 50] and rep.gaps == ((0.49, 0.6),)
    np.testing.assert_allclose(segs[1][1]["y"], np.sin(segs[1][0]))
    back = t.copy()
    back[10] = back[8]
    with pytest.raises(DataError, match=r"sample 11: time .* goes backwards"):
        regularize(back, sig, ResampleSpec(0.01))


# --- the importer on files the test writes ----------------------------------------------------------

def test_quoted_headers_trailing_commas_ms_jitter_gap_deg_and_percent(tmp_path):
    t_ms = _jittered(gap_at=200)
    t = t_ms * 1e-3
    angle = 30 * np.sin(2 * t)  # deg
    pwm = np.where((t % 1.0) < 0.5, 60.0, 20.0)  # %
    raw = tmp_path / "rig.csv"
    _write_rig_csv(raw, t_ms, angle, pwm)
    with pytest.raises(DataError, match=r"rig\.csv: time is not uniform .*1 gap\(s\).*resample"):
        import_recording(raw)
    res = import_recording(raw, {"resample": {"dt": 0.01, "gaps": "split"}, "hold": ["PWM"]})
    assert [d.name for d in res.datasets] == ["rig_seg1", "rig_seg2"]
    assert res.layout["delimiter"] == "," and any("trailing delimiter" in n for n in res.notes)
    for ds in res.datasets:
        assert ds.units == {"Angle": "rad", "PWM": "-"}
        np.testing.assert_allclose(np.diff(ds.t), 0.01, rtol=1e-9)
        # outputs interpolated: within the interpolation error of a 2 rad/s sine over ≤ 14 ms
        np.testing.assert_allclose(ds["Angle"], 30 * DEG * np.sin(2 * ds.t), atol=30 * DEG * 4 * 0.014 ** 2)
        # inputs held: exactly the duty cycle of the last sample at or before each grid time
        j = np.searchsorted(t, ds.t + 1e-12, side="right") - 1
        np.testing.assert_array_equal(ds["PWM"], pwm[j] / 100)
    assert res.datasets[1].t[0] >= t[200] - 1e-12  # nothing invented across the gap


def test_sample_time_on_first_row_only_and_semicolon_decimal_comma(tmp_path):
    raw = tmp_path / "tanks.csv"
    rows = ["uEst;yEst;Ts"] + [f"{3 + 0.1 * k:.1f};{5 + 0.01 * k:.2f};{'4' if k == 0 else ''}".replace(".", ",")
                              for k in range(20)]
    raw.write_text("\n".join(rows) + "\n", encoding="latin-1")
    res = import_recording(raw, {"units": {"uEst": "V", "yEst": "V"}})
    ds = res.datasets[0]
    assert res.layout["delimiter"] == ";" and res.layout["decimal"] == ","
    np.testing.assert_allclose(ds.t, 4.0 * np.arange(20))
    np.testing.assert_allclose(ds["yEst"], 5 + 0.01 * np.arange(20))
    assert ds.names == ("uEst", "yEst")


def test_mat_v5_row_map_counts_and_v4_variables(tmp_path):
    n = 500
    t = np.arange(n) * 1e-3
    log = np.vstack([t, 40 * np.sin(t * 9), 1000 * np.cos(t), np.full(n, 7.0)])  # QUARC-style rows
    scipy.io.savemat(tmp_path / "heli.mat", {"Log": log, "gain": 35.15})
    spec = {"variable": "Log", "time": {"row": 1},
            "signals": {"pitch": {"row": 2, "unit": "deg"}, "enc": {"row": 3, "counts_per_rev": 2048},
                        "u": {"row": 4, "unit": "mV"}}}
    ds = import_recording(tmp_path / "heli.mat", spec).datasets[0]
    np.testing.assert_array_equal(ds.t, t)
    np.testing.assert_allclose(ds["pitch"], 40 * DEG * np.sin(t * 9))
    np.testing.assert_allclose(ds["enc"], 1000 * np.cos(t) * 2 * np.pi / 2048)
    np.testing.assert_allclose(ds["u"], 7e-3)
    assert ds.units == {"pitch": "rad", "enc": "rad", "u": "V"} and ds.meta["constants"] == {"gain": 35.15}
    with pytest.raises(DataError, match=r"has 4 signal rows, row 9 asked for"):
        import_recording(tmp_path / "heli.mat", {**spec, "signals": {"x": {"row": 9}}})
    with pytest.raises(DataError, match=r"recorded in 'counts'; state the encoder resolution"):
        import_recording(tmp_path / "heli.mat", {**spec, "signals": {"x": {"row": 3, "unit": "counts"}}})
    scipy.io.savemat(tmp_path / "v4.mat", {"time": t, "q": np.sin(t)}, format="4")
    ds4 = import_recording(tmp_path / "v4.mat", {"units": {"q": "mm"}}).datasets[0]
    np.testing.assert_allclose(ds4["q"], 1e-3 * np.sin(t)) and ds4.names == ("q",)


def test_mat_v73_through_h5py(tmp_path):
    h5py = pytest.importorskip("h5py")
    t = np.arange(100) * 0.01
    with h5py.File(tmp_path / "v73.mat", "w") as fh:  # MATLAB stores column-major: a 1×N vector as (N, 1)
        fh["t"] = t.reshape(-1, 1)
        fh["theta"] = np.sin(t).reshape(-1, 1)
    ds = import_recording(tmp_path / "v73.mat", {"units": {"theta": "deg"}}).datasets[0]
    np.testing.assert_allclose(ds["theta"], DEG * np.sin(t))


@pytest.mark.parametrize("spec, match", [
    ({"delimiter": "::"}, r"import\.delimiter: expected one character"),
    ({"colour": 1}, r"import\.colour: unknown key"),
    ({"signals": {"x": {"column": "a", "row": 2}}}, r"import\.signals\.x: give column .* not both"),
    ({"signals": {"x": {"column": "a", "unit": "parsec"}}}, r"import\.signals\.x\.unit: unknown unit 'parsec'"),
    ({"time": {"column": "t", "unit": "deg"}}, r"import\.time\.unit: 'deg' is not a unit of time"),
    ({"time": {"column": "t", "sample_time": 0.1}}, r"import\.time: give one of"),
    ({"resample": {"dt": -1}}, r"import\.resample\.dt: must be positive"),
    ({"resample": {"dt": 0.1, "gaps": "bridge"}}, r"import\.resample\.gaps: 'bridge' is not one of"),
    ({"header_row": 3, "data_row": 2}, r"import\.data_row: line 2 is not after the header line 3"),
])
def test_bad_spec_fields_are_config_errors_naming_them(spec, match):
    with pytest.raises(ConfigError, match=match):
        parse_import_spec(spec)


def test_bad_cells_and_missing_columns_name_file_column_and_line(tmp_path):
    raw = tmp_path / "bad.csv"
    raw.write_text("time,a,b\n0,1,2\n0.1,1,x2\n0.2,1,2\n", encoding="utf-8")
    with pytest.raises(DataError, match=r"bad\.csv: column 'b', line 3: 'x2' is not a number"):
        import_recording(raw)
    raw.write_text("time,a,b\n0,1,2\n0.1,,2\n0.2,1,2\n", encoding="utf-8")
    with pytest.raises(DataError, match=r"column 'a' \(signal 'a'\), line 3: value is missing"):
        import_recording(raw)
    with pytest.raises(DataError, match=r"has no column 'c' \(columns: time, a, b\)"):
        import_recording(raw, {"signals": {"c": {"column": "c"}}})


# --- CLI ------------------------------------------------------------------------------------------

def test_cli_import_writes_dataset_spec_and_starter_config_mapped_to_a_model(tmp_path, capsys):
    t_ms = _jittered(n=300, seed=2)
    raw = tmp_path / "arm.csv"
    _write_rig_csv(raw, t_ms, 10 * np.sin(t_ms * 1e-3), np.full(t_ms.size, 50.0))
    out = tmp_path / "out"
    rc = main(["import", str(raw), "--out", str(out), "--resample", "0.01", "--rename", "Angle=alpha_v",
               "--rename", "PWM=u_v", "--unit", "PWM=V", "--model", "trms.vertical"])
    assert rc == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "alpha_v" in text and "zero-order hold" in text  # the model's input is held
    ds = read_dataset(out / "arm.csv")
    assert ds.units["alpha_v"] == "rad" and ds.units["u_v"] == "V"
    cfg_text = (out / "arm.fit.yaml").read_text()
    doc = yaml.safe_load(cfg_text)
    assert doc["model"] == "trms.vertical" and doc["data"]["train"] == [{"file": "arm.csv"}]
    assert doc["data"]["outputs"] == ["alpha_v"]
    cfg = load_config(out / "arm.fit.yaml")  # the starter config loads as written
    loaded = load_data(cfg, model_from_config(cfg.model))
    assert loaded.experiments["train"][0].u.shape == (ds.n, 1)
    spec = yaml.safe_load((out / "arm.import.yaml").read_text())
    assert spec["resample"]["dt"] == 0.01 and spec["rename"] == {"Angle": "alpha_v", "PWM": "u_v"}
    # bad input is exit 2 with the field named
    assert main(["import", str(raw), "--out", str(out), "--delimiter", "::"]) == 2
    assert "delimiter" in capsys.readouterr().err


def test_cli_import_semicolon_decimal_comma_and_an_input_matched_by_unit_is_held(tmp_path, capsys):
    """A logger's 'Time [ms];Voltage [V];Angle [deg]' file with decimal commas: every row also splits into a
    consistent number of fields at its commas, but only the semicolon gives numbers; the voltage column, matched
    to trms.vertical's input u_v by its unit, is resampled by zero-order hold (a held input interpolated between
    samples is biased), and the import spec written records that hold."""
    t_ms = np.round(np.arange(200) * 20.0 + np.random.default_rng(4).uniform(-2, 2, 200), 3)
    t_ms[0] = 0.0
    volts = np.repeat([2.0, 5.0, 3.0, 4.0], 50)
    rows = ["Time [ms];Voltage [V];Angle [deg]"] + [
        f"{a:.3f};{b:.6f};{c:.5f}".replace(".", ",") for a, b, c in zip(t_ms, volts, 10 * np.sin(t_ms / 500))]
    raw = tmp_path / "log.csv"
    raw.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    assert main(["import", str(raw), "--out", str(out), "--resample", "0.02", "--model", "trms.vertical"]) == 0, \
        capsys.readouterr().err
    text = capsys.readouterr().out
    assert "delimiter ';'" in text
    assert "Voltage          <- Voltage" in text and "[V], zero-order hold" in text
    ds = read_dataset(out / "log.csv")
    assert set(np.unique(ds["Voltage"])) <= {2.0, 5.0, 3.0, 4.0}  # held values only, never a blend
    doc = yaml.safe_load((out / "log.fit.yaml").read_text())
    assert doc["data"]["columns"] == {"u_v": "Voltage", "alpha_v": "Angle"}
    assert yaml.safe_load((out / "log.import.yaml").read_text())["hold"] == ["Voltage"]


def test_map_signals_by_name_then_unit():
    m = map_signals({"ALPHA_V": "rad", "volts": "V", "extra": "rad"}, [("u_v", "V")], [("alpha_v", "rad")])
    assert m.columns == {"alpha_v": "ALPHA_V", "u_v": "volts"} and m.how == {"alpha_v": "name", "u_v": "unit"}
    assert m.unused_columns == ("extra",)
    amb = map_signals({"a": "rad", "b": "rad"}, [], [("alpha_v", "rad")])
    assert amb.columns == {} and amb.unmapped_outputs == ("alpha_v",)  # two candidates: no guess


# --- config: raw files, jittered resample, constant inputs ------------------------------------------------

def _gyro_truth_dataset(tmp_path, name="gyro_run", n=301):
    """gyro.linear has inputs rate_x, rate_y, m_z; this platform has no x-rate (a constant 0)."""
    from trms_id.data.synthetic import make_synthetic

    model = build_model("gyro.linear")
    t = np.arange(n) * 1e-6
    inputs = {"rate_x": np.zeros(n), "rate_y": 0.5 * np.sin(2 * np.pi * 2000 * t),
              "m_z": 1e-9 * np.sin(2 * np.pi * 1e4 * t)}
    ds = make_synthetic(model, inputs=inputs, seed=0, dt=1e-6, duration=(n - 1) * 1e-6, name=name)
    return model, ds


def test_config_entry_points_at_raw_file_with_mapping_and_jittered_resample(tmp_path):
    t_ms = _jittered(n=300, seed=4)
    t = t_ms * 1e-3
    raw = tmp_path / "log.csv"
    _write_rig_csv(raw, t_ms, 20 * np.sin(3 * t), np.where(t < 1.5, 40.0, 10.0))
    base = {"name": "rawfit", "model": "trms.vertical",
            "data": {"train": [{"file": "log.csv", "resample": 0.01,
                                "import": {"units": {"PWM": "V"}}}],
                     "columns": {"alpha_v": "Angle", "u_v": "PWM"}}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(base))
    cfg = load_config(tmp_path / "c.yaml")
    model = model_from_config(cfg.model)
    ds = load_data(cfg, model).datasets["train"][0]
    np.testing.assert_allclose(np.diff(ds.t), 0.01, rtol=1e-9)
    j = np.searchsorted(t, ds.t + 1e-12, side="right") - 1
    np.testing.assert_array_equal(ds["u_v"], np.where(t < 1.5, 40.0, 10.0)[j])  # input held (model's input)
    np.testing.assert_allclose(ds["alpha_v"], 20 * DEG * np.sin(3 * ds.t), atol=20 * DEG * 9 * 0.014 ** 2)
    # without resample the jittered record is refused, naming the key that fixes it
    del base["data"]["train"][0]["resample"]
    with pytest.raises(DataError, match=r"data\.train\[0\]: dataset log: time is not uniform .*data\.train\[0\]\.resample"):
        load_data(parse_config(base, tmp_path / "c.yaml"), model)
    # a raw file without an import spec gets a message saying what to do
    plain = {**base, "data": {"train": [{"file": "log.csv"}]}}
    with pytest.raises(DataError, match=r"dataset sidecar does not exist .*trms-id import.*import:"):
        load_data(parse_config(plain, tmp_path / "c.yaml"), model)


def test_canonical_jittered_dataset_is_resampled_not_refused(tmp_path):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.007, 0.013, 300))
    ds = Dataset("jit", t - t[0], {"alpha_v": np.sin(t - t[0]), "u_v": np.ones(300)}, {"alpha_v": "rad", "u_v": "V"})
    (tmp_path / "jit.csv").write_text("t,alpha_v,u_v\n" + "\n".join(
        f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, b, c in zip(ds.t, ds["alpha_v"], ds["u_v"])) + "\n")
    (tmp_path / "jit.yaml").write_text(yaml.safe_dump({"format": "trms-id-dataset-1", "sample_time": 0.01,
                                                        "rows": 300, "units": {"t": "s", "alpha_v": "rad",
                                                                               "u_v": "V"}}))
    with pytest.raises(DataError, match="differs from the sample time"):
        read_dataset(tmp_path / "jit.csv")
    cfg = parse_config({"model": "trms.vertical", "data": {"train": [{"file": "jit.csv", "resample": 0.01}]}},
                       tmp_path / "c.yaml")
    out = load_data(cfg, model_from_config(cfg.model)).datasets["train"][0]
    np.testing.assert_allclose(np.diff(out.t), 0.01, rtol=1e-9)
    np.testing.assert_allclose(out["alpha_v"], np.sin(out.t), atol=2e-4)


def test_constant_input_instead_of_a_column(tmp_path):
    model, ds = _gyro_truth_dataset(tmp_path)
    write_dataset(Dataset(ds.name, ds.t, {k: v for k, v in ds.signals.items() if k != "rate_x"},
                          {k: v for k, v in ds.units.items() if k != "rate_x"}, {}), tmp_path)
    raw = {"model": "gyro.linear", "data": {"train": ["gyro_run.csv"]}}
    with pytest.raises(DataError, match=r"no column 'rate_x' .*or set it constant \(data\.train\[0\]\.inputs"):
        load_data(parse_config(raw, tmp_path / "c.yaml"), model)
    for data in ({"train": ["gyro_run.csv"], "inputs": {"rate_x": 0.0}},
                 {"train": [{"file": "gyro_run.csv", "inputs": {"rate_x": {"value": 0.0, "unit": "deg/s"}}}]}):
        loaded = load_data(parse_config({"model": "gyro.linear", "data": data}, tmp_path / "c.yaml"), model)
        exp = loaded.experiments["train"][0]
        assert np.all(exp.u[:, model.input_names.index("rate_x")] == 0.0)
        np.testing.assert_array_equal(exp.u[:, model.input_names.index("rate_y")], ds["rate_y"])
    c = parse_config({"model": "trms.vertical", "data": {"train": ["gyro_run.csv"], "inputs": {"u_v": 2.0}}},
                     tmp_path / "c.yaml")
    assert c.data.inputs["u_v"].value == 2.0
    with pytest.raises(ConfigError, match=r"data\.inputs\.Omega: not an input of the model"):
        load_data(parse_config({"model": "gyro.linear", "data": {"train": ["gyro_run.csv"],
                                                                  "inputs": {"Omega": 0.0}}}, tmp_path / "c.yaml"),
                  model)
    with pytest.raises(ConfigError, match=r"data\.inputs\.rate_x\.unit: 'm' is not a unit of 'rate_x'"):
        load_data(parse_config({"model": "gyro.linear", "data": {"train": ["gyro_run.csv"],
                                                                  "inputs": {"rate_x": {"value": 1, "unit": "m"}}}},
                               tmp_path / "c.yaml"), model)


# --- continue_from -------------------------------------------------------------------------------

def _split_record(tmp_path):
    """A synthetic 1-DOF pitch record from a declared truth, and its two halves (time stamps kept)."""
    from trms_id.data.synthetic import make_synthetic

    model = build_model("trms.vertical")
    ds = make_synthetic(model, inputs={"u_v": {"type": "square", "amplitude": 1.0, "frequency": 0.25}}, seed=3,
                        noise={"alpha_v": {"sigma": 1e-4}}, duration=8.0, dt=0.01, name="whole")
    k = ds.n // 2
    a = Dataset("first", ds.t[:k], {n: v[:k] for n, v in ds.signals.items()}, ds.units, {})
    b = Dataset("second", ds.t[k:], {n: v[k:] for n, v in ds.signals.items()}, ds.units, {})
    for d in (ds, a, b):
        write_dataset(d, tmp_path)
    return model, ds


def test_continuing_gives_the_free_run_of_the_unsplit_record(tmp_path):
    model, whole = _split_record(tmp_path)
    params = model.parameters
    one = parse_config({"model": "trms.vertical", "data": {"train": ["whole.csv"]}}, tmp_path / "c.yaml")
    two = parse_config({"model": "trms.vertical", "data": {"train": ["first.csv"],
                                                          "validation": [{"file": "second.csv",
                                                                          "continue_from": "previous"}]}},
                       tmp_path / "c.yaml")
    lw, l2 = load_data(one, model), load_data(two, model)
    assert l2.continuations["second"].previous == "first" and l2.continuations["second"].step
    x0 = {s: 0.0 for s in model.state_names}
    fits = type("R", (), {})()
    fits.experiments = [type("F", (), {"name": n, "x0": x0, "free_run": None, "parameters": {}})()
                        for n in ("whole", "first")]
    ew = evaluate(model, params, lw, fits)
    e2 = evaluate(model, params, l2, fits)
    y_whole = ew["train"]["whole"]["y_sim"]
    k = e2["train"]["first"]["y_sim"].shape[0]
    np.testing.assert_allclose(e2["train"]["first"]["y_sim"], y_whole[:k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(e2["validation"]["second"]["y_sim"], y_whole[k:], rtol=0, atol=1e-10)
    assert e2["validation"]["second"]["x0_source"] == "continued from first"
    # without continue_from the held-out half starts from its own (estimated) state instead
    assert e2["validation"]["second"]["x0"] != {}


def test_training_chain_is_joined_into_the_unsplit_experiment(tmp_path):
    model, whole = _split_record(tmp_path)
    cfg = parse_config({"model": "trms.vertical", "data": {"train": ["first.csv", {"file": "second.csv",
                                                                                  "continue_from": "first"}]}},
                       tmp_path / "c.yaml")
    loaded = load_data(cfg, model)
    (joined,) = loaded.experiments["train"]
    ref = load_data(parse_config({"model": "trms.vertical", "data": {"train": ["whole.csv"]}}, tmp_path / "c.yaml"),
                    model).experiments["train"][0]
    assert joined.name == "first+second" and loaded.joined["first"] == ("first+second", whole.n // 2 - 1)
    np.testing.assert_allclose(joined.t, ref.t, atol=1e-12)
    np.testing.assert_array_equal(joined.u, ref.u)
    np.testing.assert_array_equal(joined.y, ref.y)


def test_continue_from_errors_name_the_field(tmp_path):
    _split_record(tmp_path)
    model = build_model("trms.vertical")
    with pytest.raises(ConfigError, match=r"data\.train\[0\]\.continue_from: the first experiment has no previous"):
        parse_config({"model": "trms.vertical", "data": {"train": [{"file": "first.csv",
                                                                     "continue_from": "previous"}]}},
                     tmp_path / "c.yaml")
    with pytest.raises(ConfigError, match=r"data\.validation\[0\]\.continue_from: 'nope' is not an experiment"):
        load_data(parse_config({"model": "trms.vertical", "data": {
            "train": ["first.csv"], "validation": [{"file": "second.csv", "continue_from": "nope"}]}},
            tmp_path / "c.yaml"), model)
    second = read_dataset(tmp_path / "second.csv")
    write_dataset(Dataset("late", second.t + 1.0, second.signals, second.units, {}), tmp_path)
    with pytest.raises(ConfigError, match=r"data\.validation\[0\]\.continue_from: late starts 1\.01 s after the "
                                          r"end of first .*inputs in between are unknown"):
        load_data(parse_config({"model": "trms.vertical", "data": {
            "train": ["first.csv"], "validation": [{"file": "late.csv", "continue_from": "previous"}]}},
            tmp_path / "c.yaml"), model)
    with pytest.raises(ConfigError, match=r"remove data\.validation\[0\]\.x0"):
        parse_config({"model": "trms.vertical", "data": {
            "train": ["first.csv"], "validation": [{"file": "second.csv", "continue_from": "previous",
                                                    "x0": {"alpha_v": 0.0}}]}}, tmp_path / "c.yaml")


# --- compare labels ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_compare_labels_runs_by_config_name_and_folder(tmp_path):
    model, _ = _split_record(tmp_path)
    folders = []
    for name, sub in (("arm_a", "r1"), ("arm_a", "r2"), ("arm_b", "r3")):
        cfg = parse_config({"name": name, "model": "trms.vertical",
                            "parameters": {p.name: {"vary": False} for p in model.parameters
                                           if p.name != model.parameters.free()[0].name},
                            "data": {"train": ["first.csv"],
                                     "validation": [{"file": "second.csv", "continue_from": "previous"}]},
                            "estimation": {"max_iter": 30}, "report": {"plots": False}}, tmp_path / "c.yaml")
        folders.append(run_fit(cfg, out=tmp_path / sub).folder)
    table, details = compare_runs(folders)
    assert list(table) == ["arm_a (r1)", "arm_a (r2)", "arm_b"]
    assert list(details["arm_b"]) == ["second"]  # the held-out record, continued from the training one
    table, _ = compare_runs(folders, labels=["x", "y", "z"])
    assert list(table) == ["x", "y", "z"]
    with pytest.raises(ConfigError, match="--labels: 2 labels for 3 runs"):
        compare_runs(folders, labels=["x", "y"])


@pytest.mark.slow
def test_compare_takes_raw_recordings_with_an_import_spec(tmp_path, capsys):
    """compare --data on a raw logger file (ms time, degrees, quoted header) gives the MSE of the canonical file."""
    from trms_id.cli.main import main

    model, _ = _split_record(tmp_path)
    cfg = parse_config({"name": "arm", "model": "trms.vertical",
                        "parameters": {p.name: {"vary": False} for p in model.parameters
                                       if p.name != model.parameters.free()[0].name},
                        "data": {"train": ["first.csv"]}, "estimation": {"max_iter": 30},
                        "report": {"plots": False}}, tmp_path / "c.yaml")
    folder = run_fit(cfg, out=tmp_path / "run").folder
    second = read_dataset(tmp_path / "second.csv")
    raw = tmp_path / "logger.txt"
    rows = ['"time_ms";"pitch_deg";"u"'] + [f"{t * 1000:.6f};{float(np.degrees(a))!r};{float(u)!r}" for t, a, u in
                                           zip(second.t, second["alpha_v"], second["u_v"])]
    raw.write_text("\n".join(rows) + "\n")
    spec = {"delimiter": ";", "time": {"column": "time_ms", "unit": "ms"},
            "signals": {"alpha_v": {"column": "pitch_deg", "unit": "deg"}, "u_v": {"column": "u", "unit": "V"}}}
    canonical, _ = compare_runs([folder], [tmp_path / "second.csv"])
    imported, details = compare_runs([folder], [raw], import_spec=spec)
    assert imported["arm"]["alpha_v"] == pytest.approx(canonical["arm"]["alpha_v"], rel=1e-6)
    assert list(details["arm"]) == ["logger"]
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    assert main(["compare", str(folder), "--data", str(raw), "--import-spec", str(tmp_path / "spec.yaml"),
                 "--out", str(tmp_path / "cmp")]) == 0
    assert (tmp_path / "cmp" / "comparison.md").is_file()
    # a raw file without the spec it needs, or a spec for a canonical file: exit 2 naming the field
    assert main(["compare", str(folder), "--data", str(tmp_path / "second.csv"), "--import-spec",
                 str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "cmp2")]) == 2
    assert "--import-spec" in capsys.readouterr().err
