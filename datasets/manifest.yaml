# Manifest of the measured recordings used by trms-id.
#
# The recordings themselves are NOT in this repository (several have no licence; none may be redistributed
# here). They live in a data directory: $TRMS_ID_DATA if set, else `default_data_dir` below, resolved relative
# to this file (datasets/ -> ../../shared/data, i.e. ../shared/data next to the repository root).
# Each file is found at <data dir>/<dataset folder>/<file name> and is verified against its sha256.
# Loader: trms_id.data.measured (load_manifest, data_dir, dataset_status, load_measured, fetch).
#
# Signal mapping: value_SI = factor(raw_unit -> unit) * raw + offset, with factor from a fixed table
# (deg->rad = pi/180, deg/s->rad/s = pi/180, g->m/s^2 = 9.80665, same unit -> 1); counts or counts/s are
# converted to rad or rad/s (unit: rad, rad/s) only with `counts_per_rev`; otherwise they stay raw, explicitly.
# `column` = CSV header name (surrounding blanks ignored); `row` = 1-based row of a row-per-signal MAT array
# (row 1 = time, as in the QUARC "To Host File" logs); `variable` = MAT variable (variable-per-signal files).
#
# Time base: `policy: uniform` requires strictly increasing samples with |dt - sample_time| <= rel_tol*sample_time
# and keeps the recorded times (with `snap: true` it replaces them by the exact grid t0 + k*sample_time if they
# lie within rel_tol*sample_time of it: for times stored with rounding). `policy: regularize` (host time stamps
# with jitter) requires non-decreasing stamps within `max_jitter` of a least-squares uniform grid t0 + k*Ts_fit
# with |Ts_fit - sample_time| <= rate_tol*sample_time, replaces t by that grid and keeps the stamps as the signal
# `t_recorded`. `start` drops samples
# recorded before it (used where the pre-trigger samples are invalid). Details: experiments/measured_data_units.md.

schema: 1
default_data_dir: ../../shared/data

description: >-
  Hardware recordings made by others on the closest public relatives of the Feedback TRMS 33-220 (no public
  measured TRMS recording was found): a 2-DOF propeller helicopter (most likely a Quanser 2-DOF Helicopter),
  the Quanser AERO pitch axis, the EMPS positioning benchmark and an MPU6050 MEMS gyro on an encoder shaft.
  HELICOPTER ANGLE UNITS (decided from the data, experiments/measured_data_units.md): PITCH and YAW are in rad.
  (1) 98 % of the 916 distinct PITCH and 10029 distinct YAW values lie on the grid k*2*pi/3600 rad (a 0.1 deg =
  3600 counts/rev quantiser printed in rad to 3 decimals), against 57 % expected by chance; read as degrees the
  values fit no encoder grid (1024..8192 counts/rev) better than chance. (2) In the yaw-motor runs (pitch motor
  off) the beam lifts off its stop when |dYAW/dt| reaches 2.23-2.24 /s, stays up after the yaw motor is switched off
  and lands when |dYAW/dt| falls to 2.05-2.11 /s; the pitch tracks (dYAW/dt)^2 (correlation 0.945-0.950): centrifugal
  lift, which needs rates of rad/s (read as deg/s the centrifugal torque would be (180/pi)^2 = 3283 times smaller).
  (3) Read as rad, the yaw motor at 6 V spins the beam up to 4.1 rad/s (0.65 rev/s), 17.3 revolutions in 47 s,
  coasting down at a nearly constant 0.12-0.13 rad/s^2 (Coulomb-like) and holding; read as deg, 19 s at 6 V would
  turn the beam by only 0.3 rev in the whole run, peaking at 4 deg/s. (4) The closed-loop runs start the beam
  at PITCH = -0.583 (its rest on the lower stop): -33.4 deg below horizontal as rad, a plausible rest; -0.58 deg
  would be level.

notes:
  helicopter_pitch_zero: >-
    Open-loop runs (Exp_*) measure PITCH from the rest position (encoder zeroed with the beam on its lower stop,
    PITCH = 0 before the step); the closed-loop runs (EquipoE_Heli_UP, HELI_LQR_EquipoE) measure it from the
    horizontal, the beam resting at -0.583 rad. If the open-loop runs come from the same rig, their absolute
    (horizontal-referenced) pitch is PITCH - 0.583 rad; this is an inference, so alpha_v is left as recorded and
    the offset is a parameter to estimate (or to set from this note).
  helicopter_signs: >-
    Positive E_YAW drives YAW negative and the pitch motor's reaction torque drives YAW positive; signs are kept
    as recorded.

# Every canonical signal name used below, once, with its SI unit and meaning.
signals:
  u_v: {unit: V, description: "pitch (main) motor input voltage"}
  u_h: {unit: V, description: "yaw (tail) motor input voltage"}
  alpha_v: {unit: rad, description: "pitch angle (elevation), positive = main rotor up (encoder)"}
  alpha_h: {unit: rad, description: "yaw angle (azimuth) (encoder)"}
  omega_v_est: {unit: rad/s, description: "pitch rate as logged by the lab controller (W_PITCH), not a sensor"}
  omega_h_est: {unit: rad/s, description: "yaw rate as logged by the lab controller (W_YAW), not a sensor"}
  omega_m: {unit: counts/s, description: "main rotor speed, tachometer (raw: counts per revolution unknown)"}
  i_m: {unit: A, description: "main motor current"}
  omega_v_gyro: {unit: rad/s, description: "pitch rate from the onboard IMU gyro"}
  omega_v_gyro_f: {unit: rad/s, description: "filtered onboard gyro pitch rate"}
  alpha_v_gyro: {unit: rad, description: "pitch angle from integrating the onboard gyro"}
  alpha_v_acc: {unit: rad, description: "pitch angle from the onboard accelerometer"}
  alpha_v_acc_f: {unit: rad, description: "filtered accelerometer pitch angle"}
  alpha_v_fusion: {unit: rad, description: "pitch angle from the gyro/accelerometer fusion filter"}
  u: {unit: V, description: "EMPS motor voltage vir (controller output, closed loop)"}
  q: {unit: m, description: "EMPS motor (carriage) position qm, encoder"}
  q_ref: {unit: m, description: "EMPS reference position qg"}
  gyro_x: {unit: rad/s, description: "MPU6050 gyro rate about x, IMU 2 (on the rotating shaft)"}
  gyro_y: {unit: rad/s, description: "MPU6050 gyro rate about y, IMU 2 (on the rotating shaft)"}
  gyro_z: {unit: rad/s, description: "MPU6050 gyro rate about z, IMU 2 (on the rotating shaft)"}
  gyro_ref_x: {unit: rad/s, description: "MPU6050 gyro rate about x, IMU 1 (static reference)"}
  gyro_ref_y: {unit: rad/s, description: "MPU6050 gyro rate about y, IMU 1 (static reference)"}
  gyro_ref_z: {unit: rad/s, description: "MPU6050 gyro rate about z, IMU 1 (static reference)"}
  acc_x: {unit: m/s^2, description: "MPU6050 specific force along x, IMU 2"}
  acc_y: {unit: m/s^2, description: "MPU6050 specific force along y, IMU 2"}
  acc_z: {unit: m/s^2, description: "MPU6050 specific force along z, IMU 2"}
  acc_ref_x: {unit: m/s^2, description: "MPU6050 specific force along x, IMU 1"}
  acc_ref_y: {unit: m/s^2, description: "MPU6050 specific force along y, IMU 1"}
  acc_ref_z: {unit: m/s^2, description: "MPU6050 specific force along z, IMU 1"}
  theta_enc: {unit: rad, description: "shaft angle from the encoder (reference for the gyro)"}
  t_recorded: {unit: s, description: "host time stamps as recorded, before regularisation"}

# Column mappings shared by the helicopter runs (YAML anchors; the runs differ in column order only).
_heli_open_loop_signals: &heli_open_loop_signals
  u_v:
    column: E_PITCH
    raw_unit: V
    unit: V
    description: "open-loop pitch motor voltage (SOURCE.txt: E_* = open-loop motor input voltages)"
  u_h: {column: E_YAW, raw_unit: V, unit: V, description: "open-loop yaw motor voltage"}
  alpha_v:
    column: PITCH
    raw_unit: rad
    unit: rad
    description: "pitch from the rest position (0 = beam on its lower stop), see notes.helicopter_pitch_zero"
  alpha_h: {column: YAW, raw_unit: rad, unit: rad, description: "yaw from the start position"}
_heli_closed_loop_signals: &heli_closed_loop_signals
  u_v: {column: U_PITCH, raw_unit: V, unit: V, description: "controller output to the pitch motor (saturates at 22 V)"}
  u_h: {column: U_YAW, raw_unit: V, unit: V, description: "controller output to the yaw motor (saturates at +-12 V)"}
  alpha_v:
    column: PITCH
    raw_unit: rad
    unit: rad
    description: "pitch from the horizontal (rest -0.583 rad), see notes.helicopter_pitch_zero"
  alpha_h: {column: YAW, raw_unit: rad, unit: rad, description: "yaw from the start position"}
  omega_v_est:
    column: W_PITCH
    raw_unit: rad/s
    unit: rad/s
    description: "probably a rate estimate (SOURCE.txt); W_PITCH = 0.92*dPITCH/dt, correlation 0.99 at one sample lag"
  omega_h_est:
    column: W_YAW
    raw_unit: rad/s
    unit: rad/s
    description: >-
      probably a rate estimate; W_YAW = 0.35*dYAW/dt only (correlation 0.9): unverified, do not fit it as a
      measurement of the yaw rate
_heli_source: &heli_source
  repository: https://github.com/Jdavidmn/Lab_Control
  commit: ac4975024e25044c00a8cc91c4a57ab92f0f2dd1
  file_commit: 732a593dab62fdbf052a30bb2367e6d1613aa288
_heli_licence: &heli_licence >-
  none stated in the repository (no LICENSE file): treat as all rights reserved; internal testing only, never
  redistribute
_heli_rig: &heli_rig >-
  student-lab 2-DOF propeller helicopter (pitch + yaw, two rotors on a pivoted beam), most likely a Quanser 2-DOF
  Helicopter (inferred from the papers in the repository, not stated)
_heli_open_loop_time: &heli_open_loop_time
  column: Tiempo
  raw_unit: s
_heli_time_base: &heli_time_base
  policy: uniform
  rel_tol: 1.0e-6
  pretrigger: 0.4

_aero_source: &aero_source
  repository: https://github.com/YangZhu-uestc/Quanser-AERO-2-DOF-helicopter-Model-Identification
  commit: 2e019700e8a0cfdcc62eb27eb3561b2fc1980839
  file_commit: 81b0f6ffa0e29e27f6c798f813efa1f0bb045f41

_mpu_source: &mpu_source
  repository: https://github.com/ssong47/compute_relative_angle_between_two_IMUs
  commit: f1c3019717fa6bcef439df5862d20bf6d3e6a07e
  file_commit: 49c7ab4c5bd345bc87009fdd5ba6946e3781f9c6
_mpu_licence: &mpu_licence >-
  MIT (LICENSE file, Copyright (c) 2020 ssong47); paper: S.Y. Song et al., "Estimating Relative Angles Using Two
  Inertial Measurement Units Without Magnetometers", IEEE Sensors J. 2022
_mpu_rig: &mpu_rig >-
  MPU6050 consumer MEMS IMU (IMU 2) on a stepper-motor shaft with an encoder (the gold standard); IMU 1 static
_mpu_signals: &mpu_signals
  gyro_x: {variable: all_gyro_2_x, raw_unit: deg/s, unit: rad/s, description: "raw gyro, IMU 2"}
  gyro_y: {variable: all_gyro_2_y, raw_unit: deg/s, unit: rad/s, description: "raw gyro, IMU 2"}
  gyro_z: {variable: all_gyro_2_z, raw_unit: deg/s, unit: rad/s, description: "raw gyro, IMU 2"}
  gyro_ref_x: {variable: all_gyro_1_x, raw_unit: deg/s, unit: rad/s, description: "raw gyro, IMU 1 (static)"}
  gyro_ref_y: {variable: all_gyro_1_y, raw_unit: deg/s, unit: rad/s, description: "raw gyro, IMU 1 (static)"}
  gyro_ref_z: {variable: all_gyro_1_z, raw_unit: deg/s, unit: rad/s, description: "raw gyro, IMU 1 (static)"}
  acc_x: {variable: all_accel_2_x, raw_unit: g, unit: m/s^2, description: "raw accelerometer, IMU 2"}
  acc_y: {variable: all_accel_2_y, raw_unit: g, unit: m/s^2, description: "raw accelerometer, IMU 2"}
  acc_z: {variable: all_accel_2_z, raw_unit: g, unit: m/s^2, description: "raw accelerometer, IMU 2"}
  acc_ref_x: {variable: all_accel_1_x, raw_unit: g, unit: m/s^2, description: "raw accelerometer, IMU 1 (static)"}
  acc_ref_y: {variable: all_accel_1_y, raw_unit: g, unit: m/s^2, description: "raw accelerometer, IMU 1 (static)"}
  acc_ref_z: {variable: all_accel_1_z, raw_unit: g, unit: m/s^2, description: "raw accelerometer, IMU 1 (static)"}
  theta_enc:
    variable: all_encoder
    raw_unit: deg
    unit: rad
    description: "encoder angle, sweeps 0..180 deg; steps of 0.088 deg = 360/4096"
_mpu_constants: &mpu_constants
  data_start_index:
    variable: data_line
    unit: "-"
    description: "1-based sample index where the data phase starts; before it the IMU lies static (calibration)"
_mpu_time: &mpu_time
  variable: all_time
  raw_unit: s

datasets:
  # ---------------------------------------------------------------- 2-DOF helicopter, open loop, pitch motor
  heli2dof_pitch_may17:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Open-loop pitch-motor run, 58 s: E_PITCH steps 0 -> 18.7 V at t = 0, ramps down from ~20 s, steps to -10 V
      at ~34 s and ramps back to 0 over 40..55 s; E_YAW 6 V pulse 12..20 s. Pitch rises 0.99 rad above rest; the
      pitch motor's reaction torque spins the yaw (up to 1.15 rad/s), which the yaw pulse stops. Scope export with
      a 0.4 s pre-trigger (t = -0.4..0 at rest, kept). Angles in rad: see the manifest description.
    sample_time: 0.02
    time_base: *heli_time_base
    files:
      - name: Exp_PITCH_May17.csv
        repo_path: Heli2DoF/Exp_PITCH_May17.csv
        sha256: e42e2c4a6512f791eec4bccd43569120897d6b1f03cd74c03b821b43e42e36ea
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_open_loop_signals

  heli2dof_pitch_may19_1:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Open-loop pitch-motor run, 65 s, same input pattern as heli2dof_pitch_may17; pitch peaks 1.08 rad above
      rest. 0.4 s pre-trigger kept. Angles in rad.
    sample_time: 0.02
    time_base: *heli_time_base
    files:
      - name: Exp_PITCH_May19_1.csv
        repo_path: Heli2DoF/Exp_PITCH_May19_1.csv
        sha256: 65724595fce812b5019cbc01d6a96383a7264af0145fff76608e5fff9137085f
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_open_loop_signals

  heli2dof_pitch_may19_2:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Open-loop pitch-motor run, 51 s, same input pattern (record ends during the -10 V ramp back); pitch peaks
      1.09 rad above rest. 0.4 s pre-trigger kept. Angles in rad.
    sample_time: 0.02
    time_base: *heli_time_base
    files:
      - name: Exp_PITCH_May19_2.csv
        repo_path: Heli2DoF/Exp_PITCH_May19_2.csv
        sha256: d5c39045e06fc8dc8d59f1fff29314a4e6af4a99c31a5f7d4eb01b712f35003f
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_open_loop_signals

  # ---------------------------------------------------------------- 2-DOF helicopter, open loop, yaw motor
  heli2dof_yaw_may17:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Open-loop yaw-motor run, 54 s: E_YAW 6 V pulse 0..19 s, E_PITCH = 0. Yaw spins up to 4.1 rad/s, coasts down
      at a nearly constant 0.12 rad/s^2 after the pulse and stops at t = 48 s, holding at -108.5 rad (Coulomb-like
      friction). The beam lifts off its stop by centrifugal effect (pitch up to 0.42 rad) while |yaw rate| > ~2
      rad/s. 0.4 s pre-trigger kept. Angles in rad.
    sample_time: 0.02
    time_base: *heli_time_base
    files:
      - name: Exp_YAW_May17.csv
        repo_path: Heli2DoF/Exp_YAW_May17.csv
        sha256: ec3de0b503934ef8d049f41aa7fc79e43039b300f516e2402e169b4d88cbee0c
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_open_loop_signals

  heli2dof_yaw_may19_1:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Open-loop yaw-motor run, 50 s, same input as heli2dof_yaw_may17; yaw stops at -108.2 rad. Angles in rad.
    sample_time: 0.02
    time_base: *heli_time_base
    files:
      - name: Exp_YAW_May19_1.csv
        repo_path: Heli2DoF/Exp_YAW_May19_1.csv
        sha256: daabb74debdaae1c1e69bd560fc1fbdc8f0e4c03e1d8059b49bbfbfdab8926db
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_open_loop_signals

  heli2dof_yaw_may19_2:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Open-loop yaw-motor run, 59 s, same input as heli2dof_yaw_may17; yaw stops at -110.2 rad. Angles in rad.
    sample_time: 0.02
    time_base: *heli_time_base
    files:
      - name: Exp_YAW_May19_2.csv
        repo_path: Heli2DoF/Exp_YAW_May19_2.csv
        sha256: 402fb4cf2d68c9d6c4be97598476e69397fb3dc4a721e1b737eeb4808a52046c
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_open_loop_signals

  # ---------------------------------------------------------------- 2-DOF helicopter, closed loop
  heli2dof_closed_loop_up:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Closed-loop run (PID according to SOURCE.txt), 39 s: the controller lifts the beam from rest (-0.583 rad)
      to horizontal, holds it, and lands it from ~26 s. Pre-trigger samples (t < 0) are dropped because PITCH
      reads 0 there instead of the rest angle it reads from t = 0 on (the offset is applied at the trigger).
      The CSV carries spreadsheet annotations (Ess_Yaw, Mp, Ts, ... with a latin-1 "Gráfico") in unnamed columns
      to the right; they are ignored. Angles in rad.
    sample_time: 0.02
    time_base:
      policy: uniform
      rel_tol: 1.0e-6
      pretrigger: 0.4
      start: 0.0
    files:
      - name: EquipoE_Heli_UP.csv
        repo_path: Heli2DoF/EquipoE_Heli_UP.csv
        sha256: 7e2f09223fe37c8397cb444dc709cd7cdd36eecef42bc688ad1b95cab7670659
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_closed_loop_signals

  heli2dof_closed_loop_lqr:
    rig: *heli_rig
    folder: quanser-2dof-heli-lab
    source: *heli_source
    licence: *heli_licence
    description: >-
      Closed-loop LQR run, 43 s, same shape as heli2dof_closed_loop_up (lift from -0.583 rad, hold, land). Pre-
      trigger samples dropped (PITCH invalid there); spreadsheet annotations in unnamed columns (one a quoted
      multi-line cell) ignored. Angles in rad.
    sample_time: 0.02
    time_base:
      policy: uniform
      rel_tol: 1.0e-6
      pretrigger: 0.4
      start: 0.0
    files:
      - name: HELI_LQR_EquipoE.csv
        repo_path: Heli2DoF/HELI_LQR_EquipoE.csv
        sha256: aca089fa088eb9d81ef49b90d03000edc5c8e2190c6abd7e9ef1b079215c6a52
        format: csv
        encoding: latin-1
        time: *heli_open_loop_time
        signals: *heli_closed_loop_signals

  # ---------------------------------------------------------------- Quanser AERO, pitch axis (yaw locked)
  aero_pitch_step:
    rig: >-
      Quanser AERO in half-quadrotor configuration, yaw axis locked and yaw motor disabled (pitch channel only);
      logs of QUARC "To Host File" blocks
    folder: quanser-aero-pitch
    source: *aero_source
    licence: >-
      none stated (no LICENSE file): treat as all rights reserved; internal testing only, never redistribute
    description: >-
      One constant-voltage step (Vp = 16.51 V from t = 0), 30 s at 1 ms: the pitch overshoots to 0.38 rad and
      settles at 0.20 rad; rotor speed and current from the motor. Weak excitation: a sub-model test (rotor lag,
      pitch dynamics). The encoder angle is quantised in steps of exactly 2*pi/2048 rad, confirming rad. Gyro vs
      encoder check: omega_v_gyro = 0.81*d(alpha_v)/dt - 0.0126 rad/s (correlation 0.992) - the onboard gyro
      under-reads by ~19 % and has a bias. omega_m stays in counts/s: the tachometer's counts per revolution is not
      documented in the source, set counts_per_rev to convert. All seven logs share one time row (checked).
    sample_time: 0.001
    time_base:
      policy: uniform
      rel_tol: 1.0e-6
    files:
      - name: Log_Input_Voltage.mat
        repo_path: Pitch-channel motion model identification source files/Log_Input_Voltage.mat
        sha256: 41e8ee71b77555ea4933530c1a1cac405a22da5c0f830416ba53947b0ca88347
        format: mat_rows
        variable: Log_Input_Voltage
        time: {row: 1, raw_unit: s}
        signals:
          u_v: {row: 2, raw_unit: V, unit: V, description: "pitch motor voltage Vp (constant 16.51 V step at t = 0)"}
      - name: Log_Sensor_Measurements.mat
        repo_path: Pitch-channel motion model identification source files/Log_Sensor_Measurements.mat
        sha256: 676ca23da8f50c0802c914da14dce086f8154cc4e86cb5f4be21fae683a2a141
        format: mat_rows
        variable: Log_Sensor_Measurements
        time: {row: 1, raw_unit: s}
        # row names from the Goto tags feeding Mux7 in Experiment_AERO_pitch_channel_identification.mdl (SOURCE.txt)
        signals:
          alpha_v: {row: 2, raw_unit: rad, unit: rad, description: "theta, pitch encoder (0 at the start)"}
          alpha_v_gyro: {row: 3, raw_unit: rad, unit: rad, description: "theta_gyro, integrated onboard gyro (drifts)"}
          alpha_v_acc: {row: 4, raw_unit: rad, unit: rad, description: "theta_acc, accelerometer pitch"}
          alpha_v_acc_f: {row: 5, raw_unit: rad, unit: rad, description: "theta_acc_f, filtered accelerometer pitch"}
          alpha_v_fusion: {row: 6, raw_unit: rad, unit: rad, description: "theta_fusion, complementary-filter pitch"}
          omega_v_gyro: {row: 7, raw_unit: rad/s, unit: rad/s, description: "theta_dot_gyro, onboard gyro rate"}
          omega_v_gyro_f: {row: 8, raw_unit: rad/s, unit: rad/s, description: "theta_dot_gyro_f, filtered gyro"}
      - name: Log_Tach_Current.mat
        repo_path: Pitch-channel motion model identification source files/Log_Tach_Current.mat
        sha256: 1cd920464a37e77b6ada49b0c277660eff94fe5146751b6e4ddcaa7647578d49
        format: mat_rows
        variable: Log_Tach_Current
        time: {row: 1, raw_unit: s}
        signals:
          omega_m:
            row: 2
            raw_unit: counts/s
            unit: counts/s
            counts_per_rev: null  # undocumented in the source; to convert, set it, unit: rad/s and signals.omega_m.unit
            description: "pitch-rotor tachometer, ~1.23e5 counts/s in steady state; counts per rev unknown, kept raw"
          i_m: {row: 3, raw_unit: A, unit: A, description: "pitch motor current (1.69 A start peak, 0.08 A steady)"}
    other_files:
      - name: Log_Input_Torque.mat
        repo_path: Pitch-channel motion model identification source files/Log_Input_Torque.mat
        sha256: 1edfbeae0b38989a15acc7ad23907c9ec50d839229133e77e0d5b927d76a9a72
        why_unused: >-
          computed, not measured: two rows of 0.018 N m = Kpp*Vp with Kpp = 0.0011 N m/V
          (Parameters_and_initial_conditions.m of the source repository)
      - name: Log_Theta_Response.mat
        repo_path: Pitch-channel motion model identification source files/Log_Theta_Response.mat
        sha256: 4ea4e7de1c6df75367774f5bea6935cdde36aa84426e86b1196f7e2076e1179a
        why_unused: "rows: reference 0.2 rad, the authors' simulated model theta, measured theta (identical to alpha_v)"
      - name: Log_Theta_dot_Response.mat
        repo_path: Pitch-channel motion model identification source files/Log_Theta_dot_Response.mat
        sha256: 56776ba5b79ddef8235618b07ee5c3c986e7f87a281ace5452119f97c16a1981
        why_unused: "rows: reference 0, simulated model rate, measured gyro rate (identical to omega_v_gyro)"
      - name: Log_Tracking_Err.mat
        repo_path: Pitch-channel motion model identification source files/Log_Tracking_Err.mat
        sha256: 33200d610a3a07e063d25f6a84a0819df2610623dc8ef8dfa2a3d561bc54e64c
        why_unused: "reference minus measured theta (derived)"

  # ---------------------------------------------------------------- EMPS benchmark
  emps_training:
    rig: >-
      EMPS electro-mechanical positioning system (nonlinear system identification benchmark, A. Janot, M. Gautier,
      M. Brunot, "Data Set and Reference Models of EMPS", Workshop on Nonlinear System Identification Benchmarks
      2019, nonlinearbenchmark.org)
    folder: emps
    source:
      repository: https://github.com/meco-group/nlgreyfast
      commit: 7a29c1a0eb6392855d908f07f06160d50cdf8599
      file_commit: 4ce55d0905c0360465e7278e47a7997e3b0efc7f
      original: https://www.nonlinearbenchmark.org/benchmarks/emps
    licence: >-
      repository AGPL-3.0; the measured signals are the EMPS benchmark data of Janot, Gautier & Brunot (2019) -
      cite that paper when using them
    description: >-
      Closed-loop training record, 24.84 s at 1 ms: u = motor voltage vir (controller output), q = encoder motor
      position qm, q_ref = reference qg. Reference values for M*q'' = gtau*u - Fv*q' - Fc*sign(q') - offset:
      M = 95.1 kg, Fv = 203.5 N s/m, Fc = 20.4 N, offset = -3.16 N (README of the data folder). The variables
      ending in _s (q_s, dq_s, ddq_s, Force1_s, ts_s) are SIMULATED by the reference model and are never mapped;
      q_f, dq_f, ddq_f are filtered/differentiated qm, Force1 = gtau*vir (derived). The time vector carries a
      rounding artefact without drift (t deviates from k*1 ms by up to 3.2e-8 s, its steps by up to 2.4e-5
      relative): checked with rel_tol = 1e-4 and snapped to the exact 1 ms grid.
    sample_time: 0.001
    time_base:
      policy: uniform
      rel_tol: 1.0e-4
      snap: true
    files:
      - name: nlid_emps_sim_data_training.mat
        repo_path: nlid_emps_sim_data_training.mat
        sha256: b08de6cafb508a6b705ca9a9d86295ba5e82720d02c25e481c9efd2f2f0a9aa4
        format: mat_vars
        time: {variable: t, raw_unit: s}
        signals:
          u: {variable: vir, raw_unit: V, unit: V, description: "motor voltage = controller output (measured input)"}
          q: {variable: qm, raw_unit: m, unit: m, description: "motor position, encoder (measured output)"}
          q_ref: {variable: qg, raw_unit: m, unit: m, description: "reference position of the position controller"}
        constants:
          gtau: {variable: gtau, unit: N/V, description: "motor force constant (35.15 N/V), Force1 = gtau*vir"}

  # ---------------------------------------------------------------- MPU6050 gyro on an encoder shaft
  mpu6050_pitch_slow:
    rig: *mpu_rig
    folder: imu-encoder-mpu6050
    source: *mpu_source
    licence: *mpu_licence
    description: >-
      Slow trial (nominal 50 deg/s) about the IMU y axis (gyro_y up to 86.7 deg/s = 1.51 rad/s), 25 min at ~100 Hz
      after a static calibration phase (data_start_index 510). Host time stamps with 1 ms resolution and jitter
      (dt 0 .. 0.021 s; 18 repeated stamps, each followed by a double step): regularised to a uniform grid,
      Ts_fit = 0.0100109 s, largest stamp deviation 11 ms; raw stamps kept as t_recorded.
    sample_time: 0.01
    time_base:
      policy: regularize
      max_jitter: 0.02
      rate_tol: 0.01
    rotation_axis: y
    files:
      - name: raw_pitch_slow.mat
        repo_path: MatlabCode/Data/raw_pitch_slow.mat
        sha256: 3bf5c6cd302fd2d63c5f5c0b0aaeaf786d111518ab2a24510fbb2945f6f06677
        format: mat_vars
        time: *mpu_time
        signals: *mpu_signals
        constants: *mpu_constants

  mpu6050_roll_fast:
    rig: *mpu_rig
    folder: imu-encoder-mpu6050
    source: *mpu_source
    licence: *mpu_licence
    description: >-
      Fast trial (nominal 300 deg/s) about the IMU x axis (gyro_x up to 449 deg/s = 7.8 rad/s), 23.5 min. No
      static phase is marked (data_start_index 2). Its time stamps are the worst: 240 repeated stamps, dt up to
      0.044 s and a slow wander of the stamps around the uniform grid Ts_fit = 0.0100201 s of -0.108 .. +0.065 s;
      whether the sensor clock or the host latency wanders cannot be told from the file, so the grid is used and
      the raw stamps are kept as t_recorded (max_jitter 0.15 s for this trial only).
    sample_time: 0.01
    time_base:
      policy: regularize
      max_jitter: 0.15
      rate_tol: 0.01
    rotation_axis: x
    files:
      - name: raw_roll_fast.mat
        repo_path: MatlabCode/Data/raw_roll_fast.mat
        sha256: 0ecb45191ef70b0c76bf4c9392ccc56d6206d92dcff86bd08477a6c9768030f8
        format: mat_vars
        time: *mpu_time
        signals: *mpu_signals
        constants: *mpu_constants

  mpu6050_yaw_fast:
    rig: *mpu_rig
    folder: imu-encoder-mpu6050
    source: *mpu_source
    licence: *mpu_licence
    description: >-
      Fast trial (nominal 300 deg/s) about the IMU z axis (gyro_z up to 453 deg/s = 7.9 rad/s), 25 min after a
      static phase (data_start_index 511). Stamp jitter as in mpu6050_pitch_slow (24 repeated stamps), Ts_fit =
      0.0100117 s, largest deviation 12 ms.
    sample_time: 0.01
    time_base:
      policy: regularize
      max_jitter: 0.02
      rate_tol: 0.01
    rotation_axis: z
    files:
      - name: raw_yaw_fast.mat
        repo_path: MatlabCode/Data/raw_yaw_fast.mat
        sha256: ea1cb4cf68f2c4626e7116a0d70d18cc93397ef598fdd1603b5f3c752b8332f3
        format: mat_vars
        time: *mpu_time
        signals: *mpu_signals
        constants: *mpu_constants

  mpu6050_yaw_slow:
    rig: *mpu_rig
    folder: imu-encoder-mpu6050
    source: *mpu_source
    licence: *mpu_licence
    description: >-
      Slow trial (nominal 50 deg/s) about the IMU z axis (gyro_z up to 88.8 deg/s = 1.55 rad/s), 25 min after a
      static phase (data_start_index 510). Stamp jitter as in mpu6050_pitch_slow (26 repeated stamps), Ts_fit =
      0.0100110 s, largest deviation 11 ms.
    sample_time: 0.01
    time_base:
      policy: regularize
      max_jitter: 0.02
      rate_tol: 0.01
    rotation_axis: z
    files:
      - name: raw_yaw_slow.mat
        repo_path: MatlabCode/Data/raw_yaw_slow.mat
        sha256: 72b5dc741a4b7f8a90dc545f02a1c9de8a9098ce19386872690b4920a98a8609
        format: mat_vars
        time: *mpu_time
        signals: *mpu_signals
        constants: *mpu_constants
