"""Quick versions of the real-data fits (experiments/real_data_fits.md) on the measured recordings.

Each test loads the committed config (``configs/<name>.yaml``), shortens it — shorter windows, coarser
resampling, fewer iterations — and runs it through the same pipeline as ``trms-id fit``. Thresholds come from
the full runs (``python experiments/run_real_fits.py``, numbers in experiments/results/real_fits_summary.json)
with the margins stated next to each. Tests skip, saying why, when the recordings are not in the data directory
(``$TRMS_ID_DATA`` or ``../shared/data``).
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from trms_id.cli import main as cli_main
from trms_id.config import DataSource, load_config
from trms_id.data.measured import DATA_ENV, data_dir, dataset_status, load_manifest
from trms_id.pipeline import run_fit
from trms_id.reporting.fit_report import split_mse

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
_DIR = data_dir()
_STATUS = dataset_status() if _DIR.is_dir() else {}


def _need(*names: str):
    missing = [f"{n} ({_STATUS.get(n, 'missing')})" for n in names if _STATUS.get(n) != "present"]
    return pytest.mark.skipif(bool(missing), reason=f"measured recordings not available in {_DIR}: "
                              f"{', '.join(missing)} (set {DATA_ENV} to the data directory)")


def _src(dataset: str, window=None, resample=None, **kw) -> DataSource:
    return DataSource(measured=dataset, window=window or (None, None), resample=resample, **kw)


def _quick(config: str, tmp_path: Path, train, validation=(), **estimation):
    """The committed config with other data and estimation settings, run into a temporary folder."""
    cfg = load_config(CONFIGS / f"{config}.yaml")
    cfg = replace(cfg, data=replace(cfg.data, train=tuple(train), validation=tuple(validation), test=()),
                  estimation=replace(cfg.estimation, **estimation), report=replace(cfg.report, plots=False))
    return run_fit(cfg, out=tmp_path / config)


def _value(outcome, name: str) -> float:
    return next(e.value for e in outcome.result.estimates if e.name == name)


# --- two-rotor helicopter --------------------------------------------------------------------------------

@_need("heli2dof_pitch_may17", "heli2dof_yaw_may17", "heli2dof_pitch_may19_2", "heli2dof_yaw_may19_2")
def test_heli2dof_quick_fit_predicts_the_held_out_runs(tmp_path):
    # one pitch-motor and one yaw-motor run, shortened; validated on the May19_2 runs (split by run)
    out = _quick("heli2dof", tmp_path,
                 train=[_src("heli2dof_pitch_may17", (-0.4, 30.0), 0.04), _src("heli2dof_yaw_may17", (-0.4, 40.0), 0.04)],
                 validation=[_src("heli2dof_pitch_may19_2", (-0.4, 30.0), 0.04),
                             _src("heli2dof_yaw_may19_2", (-0.4, 40.0), 0.04)],
                 max_iter=60)
    assert out.success, out.result.message
    val = split_mse(out.evaluation, "validation")
    # Full run (4 training runs, 40/50 s windows): held-out pitch MSE 0.0010 rad², yaw 9.9 rad² (the yaw of the
    # pitch-motor run drifts by ~8 rad after its stick-slip phase at 20-35 s). This quick run (the fit is
    # deterministic): pitch 0.00178, yaw 2.632 (shorter windows end before most of the drift). Thresholds:
    # 4x the full-run pitch MSE, and the quick yaw MSE + 14 % (3.0 rad²; a drift after stick-slip amplifies
    # last-digit differences between platforms). Fixing the yaw viscous friction b_h at 0.0027 (3x its fitted
    # value) gives 3.03, which fails here and passed the old 6.0 rad².
    assert val["alpha_v"] < 0.004
    assert val["alpha_h"] < 3.0
    # the centrifugal lift: the beam leaves its stop in the held-out yaw-motor run and the model follows it
    # (without the centrifugal term the held-out pitch MSE of that run is 0.027 rad², with it 0.0003)
    rec = out.evaluation["validation"]["heli2dof_yaw_may19_2"]
    assert rec["metrics"]["alpha_v"]["mse"] < 0.003
    assert np.max(rec["y_sim"][:, 0]) > 0.25  # the simulated beam lifts by more than 0.25 rad (measured: 0.42)


# --- EMPS --------------------------------------------------------------------------------------------------

EMPS_PUBLISHED = {"M": 95.1, "Fv": 203.5, "Fc": 20.4, "offset": -3.16}  # Janot, Gautier & Brunot (2019)
# Full run (configs/emps.yaml) relative differences: M 0.0 %, Fv +4.6 %, Fc -4.0 %, offset +4.3 %. The smoothing
# width of sign() alone moves the estimates by up to 1.5 / 3 / 4 / 0.5 %, the segmented formulation lands at
# -1.5 / -4.6 / +5.3 / +3.8 % from the published values (Fv and Fc are correlated at -0.996). Tolerances: about
# twice the full-run differences.
EMPS_TOLERANCE = {"M": 0.03, "Fv": 0.10, "Fc": 0.10, "offset": 0.10}


@_need("emps_training")
def test_emps_quick_fit_recovers_the_published_parameters(tmp_path):
    # the whole record at 2 ms (decimated from 1 ms), 20 ms shooting intervals as in the full config
    out = _quick("emps", tmp_path, train=[_src("emps_training", resample=0.002)], shooting_interval=10, max_iter=60)
    assert out.success, out.result.message
    for name, ref in EMPS_PUBLISHED.items():
        rel = (_value(out, name) - ref) / abs(ref)
        assert abs(rel) < EMPS_TOLERANCE[name], f"{name}: {_value(out, name):.4g} vs published {ref} ({rel:+.1%})"
    # free run of the integrating plant: full run 2.4 mm rms (MSE 5.8e-6 m²); threshold 2x in MSE
    assert split_mse(out.evaluation, "train")["q"] < 1.2e-5


# --- Quanser AERO pitch ------------------------------------------------------------------------------------

@_need("aero_pitch_step")
def test_aero_pitch_quick_fit_rotor_time_constant_and_held_out_pitch(tmp_path):
    # as configs/aero_pitch.yaml (train up to the third pitch maximum at 7.788 s, predict the rest of the decay),
    # resampled at 4 ms instead of 2 ms and the held-out part cut at 16 s
    out = _quick("aero_pitch", tmp_path, train=[_src("aero_pitch_step", (0.0, 7.788), 0.004)],
                 validation=[_src("aero_pitch_step", (7.788, 16.0), 0.004, name="aero_pitch_step_decay",
                                  x0={"omega_v": 0.0, "u_v_lag": 16.51})],
                 max_iter=60)
    assert out.success, out.result.message
    # full run: T_r = 47.7 ms (50.2 ms when fitted on 0-20 s: the window moves it by more than its formal
    # standard error of 0.1 ms, so ±10 % is the honest tolerance)
    assert _value(out, "T_r") == pytest.approx(0.0477, rel=0.10)
    # steady tachometer 1.23e5 counts/s = K_tach·K_w·16.51 V (full run K_w = 22.79 rad/(s·V))
    assert _value(out, "K_w") == pytest.approx(22.79, rel=0.02)
    # held-out decay: full-run pitch MSE 1.5e-5 rad² (rms 3.9 mrad against a 0.17 rad swing); threshold 4x
    assert split_mse(out.evaluation, "validation")["alpha_v"] < 6e-5


@_need("aero_pitch_step")
def test_aero_pitch_step_cannot_shape_the_thrust_map(tmp_path):
    # one step = one rotor speed: with two thrust coefficients free, they trade off against each other
    cfg = "aero_pitch_thrustmap"
    out = _quick(cfg, tmp_path, train=[_src("aero_pitch_step", (0.0, 7.788), 0.004)], max_iter=60)
    assert out.success, out.result.message
    res = out.result
    names = list(res.covariance_names)
    rho = float(np.asarray(res.correlation)[names.index("thrust_p1_r"), names.index("thrust_p2_r")])
    assert rho < -0.99  # full run: -0.9999
    # the sensitivity matrix still has full rank; the report must not call the pair identifiable
    report = (out.folder / "report.md").read_text()
    assert "thrust_p1_r and thrust_p2_r are nearly confounded" in report
    assert "All free parameters are locally identifiable" not in report
    # what IS determined: the thrust at the operating point, as in the one-coefficient fit (full run 0.107 N)
    s = _value(out, "K_w") * 16.51 / 400.0
    thrust = _value(out, "thrust_p1_r") * s + _value(out, "thrust_p2_r") * s ** 2
    assert thrust == pytest.approx(0.107, rel=0.03)


# --- MPU6050 gyro --------------------------------------------------------------------------------------------

# Full runs (300 s each): scale-factor error of the rotating axis per run — yaw_slow (z) +0.0234, yaw_fast (z)
# -0.0005, pitch_slow (y) +0.0020, roll_fast (x) -0.0031: mean +0.0055, sample std 0.0122.
GYRO_SF = {"yaw_slow": 0.0234, "spread_std": 0.0122, "min": -0.0031, "max": 0.0234}


@_need("mpu6050_yaw_slow", "mpu6050_yaw_fast")
def test_mpu6050_quick_fit_scale_factor_within_the_run_to_run_spread(tmp_path):
    out = _quick("mpu6050", tmp_path, train=[_src("mpu6050_yaw_slow", (210.0, 270.0))],
                 validation=[_src("mpu6050_yaw_fast", (50.0, 110.0))], max_iter=40)
    assert out.success, out.result.message
    sf = _value(out, "sf_z")
    # 60 s of the same run agree with its full 300 s fit far better than the runs agree with each other
    assert abs(sf - GYRO_SF["yaw_slow"]) < GYRO_SF["spread_std"]
    assert GYRO_SF["min"] - 2 * GYRO_SF["spread_std"] < sf < GYRO_SF["max"] + 2 * GYRO_SF["spread_std"]
    # bandwidth: full run tau_z = 5.3 ms (plus the half-sample hold of the reference rate)
    assert 0.002 < _value(out, "tau_z") < 0.012
    # held-out fast run, z channel: full-run MSE 3.18 (rad/s)², dominated by the stepper's shaft ripple that the
    # encoder and the gyro see differently (a floor no model of the gyro removes); this quick fit: 3.228.
    # Threshold 3.4 = the quick MSE + 5 % (4.0 let a 24 % worse prediction pass). On that floor the MSE only
    # sees gross errors (a 3 % scale-factor error adds 0.014); the scale factor is checked directly above.
    assert split_mse(out.evaluation, "validation")["rate_meas_z"] < 3.4


# --- a corrupted recording ends a fit with exit code 2 -------------------------------------------------------

@_need("emps_training")
def test_fit_on_a_truncated_recording_exits_2_naming_the_file(tmp_path, monkeypatch, capsys):
    entry = load_manifest().entry("emps_training")
    src = _DIR / entry["folder"] / entry["files"][0]["name"]
    dest = tmp_path / "data" / entry["folder"]
    dest.mkdir(parents=True)
    bad = dest / src.name
    bad.write_bytes(src.read_bytes()[: src.stat().st_size // 2])  # truncated to half
    monkeypatch.setenv(DATA_ENV, str(tmp_path / "data"))
    code = cli_main(["fit", str(CONFIGS / "emps.yaml"), "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "checksum mismatch" in err and src.name in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()  # refused before any run folder is written


# --- the helicopter user model itself (no data needed) ------------------------------------------------------

def test_heli2dof_unforced_frictionless_mechanics_conserve_energy():
    # With J_h(α_a) = J_h0 − H·sin²α_a, the centrifugal torque −½·H·Ω_h²·sin 2α_a and the Coriolis term
    # −J_h′·Ω_v·Ω_h are exactly the inertial terms of the Lagrangian, so without inputs, friction, stop and
    # reaction coupling the energy ½J_v·Ω_v² + ½J_h·Ω_h² − G·cos(α_a − α_0) is conserved (models.md §3a).
    from trms_id.integrators import IntegratorOptions
    from trms_id.models.registry import build_model, load_system_file
    from trms_id.simulation import simulate

    terms = {"friction_pitch": "off", "friction_yaw": "off", "coupling_main_yaw": "off"}
    model = build_model(load_system_file(CONFIGS / "models" / "heli2dof.py"), terms=terms, options={"stop": False})
    p = model.parameters.value_dict()
    t = np.arange(0.0, 5.0, 0.002)
    sim = simulate(model, t, np.zeros((t.size, 2)), None, {"alpha_v": 0.3, "omega_v": 0.0, "omega_h": 3.0},
                   IntegratorOptions("rk4", 2))
    a = sim["alpha_v"] + p["alpha_stop"]
    j_h = p["J_h0"] - p["H"] * np.sin(a) ** 2
    energy = 0.5 * p["J_v"] * sim["omega_v"] ** 2 + 0.5 * j_h * sim["omega_h"] ** 2 - p["G"] * np.cos(a - p["alpha_0"])
    swing = np.ptp(0.5 * p["J_v"] * sim["omega_v"] ** 2)
    assert swing > 0.01  # the beam really swings (energy moves between the terms)
    assert np.ptp(energy) < 1e-6 * swing
    # and without the Coriolis term it is not conserved (the seed's omission, models.md §3a)
    model2 = build_model(load_system_file(CONFIGS / "models" / "heli2dof.py"), terms={**terms, "coriolis_yaw": "off"},
                         options={"stop": False})
    sim2 = simulate(model2, t, np.zeros((t.size, 2)), None, {"alpha_v": 0.3, "omega_v": 0.0, "omega_h": 3.0},
                    IntegratorOptions("rk4", 2))
    a2 = sim2["alpha_v"] + p["alpha_stop"]
    e2 = (0.5 * p["J_v"] * sim2["omega_v"] ** 2 + 0.5 * (p["J_h0"] - p["H"] * np.sin(a2) ** 2) * sim2["omega_h"] ** 2
          - p["G"] * np.cos(a2 - p["alpha_0"]))
    assert np.ptp(e2) > 1e-3 * swing
