# Two-rotor helicopter (heli2dof_* recordings, 50 Hz open-loop runs): the user model configs/models/heli2dof.py
# with its default structure — Coulomb + viscous yaw and pitch friction, centrifugal lift, yaw Coriolis term,
# pitch rotor → yaw reaction torque, motor lags, a lower pitch stop, and a monotone thrust map (c_1·|s| + c_2·s²) for the
# pitch rotor. Split by run: train on the May17 and May19_1 runs of both kinds, validate on the May19_2 runs.
# Angles are in rad (experiments/measured_data_units.md §1). Start values come from an exploratory multistart
# fit (experiments/real_data_fits.md §1). Multiple shooting with the default strategy: Gauss-Newton from
# data-initialised nodes closes the gaps to ~1e-2 and then cycles (the stop contact and the yaw stick-slip make
# the gap constraints very nonlinear); the estimator detects the stall and finishes by single shooting
# (benchmarks/hard.md). Before that strategy this config had to use single shooting.
name: heli2dof
description: user.heli2dof (Coulomb yaw friction, centrifugal lift, stop) on the 2-DOF helicopter runs

model:
  file: models/heli2dof.py
  terms:
    # c_1·|s| + c_2·s² (s = ω/150 rad/s ≈ 1.2 at 18.7 V): the signed form keeps both coefficients >= 0, so the
    # map is monotone by its bounds; a degree-4 map fitted no better and its top coefficients were confounded
    thrust_main: {kind: polynomial, degree: 2, form: signed, omega_ref: 150.0}

parameters:
  # gravity and stop geometry (the stop angle is a manifest inference, so it is estimated, near -0.583 rad)
  G: 0.184
  alpha_0: -1.14
  alpha_stop: {value: -0.576, lower: -0.8, upper: -0.3, vary: true}
  H: 0.053
  # pitch rotor: lag and thrust map (the speed gain is fixed: only K_w^2 times the thrust scale is identifiable)
  # lower bounds on the lag time constants: T >= 20 ms keeps h/T <= 0.67 at the 13.3 ms RK4 step (free, the lags ran
  # to the RK4 stability edge h/T = 2.8 — a numerical artefact, not physics)
  T_m: {value: 0.137, lower: 0.02}
  K_w_m: {vary: false}
  thrust_p1_m: 0.43
  thrust_p2_m: 0.30
  thrust_n2_m: 0.50
  thrust_n1_m: {vary: false}
  # yaw rotor: one voltage level (6 V) -> one thrust coefficient; no reverse rotation in the records
  T_t: {value: 0.24, lower: 0.02}
  K_w_t: {vary: false}
  k_p_t: 8.37e-6
  k_n_t: {vary: false}
  # friction
  fc_v: 0.0108
  b_v: 0.0052
  fc_h: 0.0043
  b_h: 0.00089
  # pitch rotor -> yaw reaction torque K_c·(T_0·s + 1)/(T_p·s + 1)·l_m·F_v; T_p >= 50 ms keeps the filter state
  # inside RK4's stability region at the 13 ms step (a free T_p ran to the edge, T_p ≈ h/2.8)
  K_c_m: 0.05
  T_p_m: {value: 0.05, lower: 0.05, upper: 20.0}
  T_0_m: {value: 0.95, upper: 20.0}

data:
  outputs: [alpha_v, alpha_h]
  train:
    - {measured: heli2dof_pitch_may17, window: [-0.4, 40.0], resample: 0.04}
    - {measured: heli2dof_pitch_may19_1, window: [-0.4, 40.0], resample: 0.04}
    - {measured: heli2dof_yaw_may17, window: [-0.4, 50.0], resample: 0.04}
    - {measured: heli2dof_yaw_may19_1, window: [-0.4, 50.0], resample: 0.04}
  validation:
    - {measured: heli2dof_pitch_may19_2, window: [-0.4, 40.0], resample: 0.04}
    - {measured: heli2dof_yaw_may19_2, window: [-0.4, 50.0], resample: 0.04}

estimation:
  method: multiple_shooting
  shooting_interval: 10
  # 3 RK4 steps per 40 ms sample: the stop contact (ω ≈ 70 rad/s) stays well inside RK4's stability region
  integrator: {method: rk4, substeps: 3}
  # every run starts at rest on the stop with the encoders at zero (0.4 s pre-trigger at rest)
  initial_states: {default: fixed}
  # pitch: ~10 mrad model error floor (quantisation is 1.7 mrad); yaw: the free-run yaw error accumulates over
  # tens of rad in the yaw-motor runs, so a larger sigma keeps it from swamping the pitch
  noise_sigma: {alpha_v: 0.01, alpha_h: 0.1}
  hessian: gauss-newton
  tol: 1.0e-3
  max_iter: 150
  seed: 0

report:
  folder: ../runs/heli2dof
  title: 2-DOF helicopter — user.heli2dof (Coulomb yaw friction, centrifugal lift)
  plots: true
