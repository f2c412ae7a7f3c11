# Discovery from a plain model on the helicopter runs (issue 13 item 8): configs/heli2dof_viscous.yaml with the
# pitch-rotor → yaw reaction torque switched off (coupling_main_yaw: null) — viscous friction on both axes and no
# reaction, the structure before the yaw Coulomb friction and the reaction torque were added by hand
# (experiments/real_data_fits.md §1). `trms-id discover` should find what the hand analysis found (yaw Coulomb
# friction, the pitch-rotor reaction on yaw) or say with evidence why not. Train on the May17 and May19_1 runs of
# both kinds, validate on the May19_2 runs (three runs per kind: no test split). Write-up:
# experiments/discovery_measured.md §1. Start values: those of configs/heli2dof_viscous.yaml.
name: discover_heli2dof_viscous
description: user.heli2dof, viscous friction, no pitch-rotor reaction on yaw (plain structure)

model:
  file: models/heli2dof.py
  terms:
    # c_1·|s| + c_2·s² (s = ω/150 rad/s ≈ 1.2 at 18.7 V): the signed form keeps both coefficients >= 0, so the
    # map is monotone by its bounds; a degree-4 map fitted no better and its top coefficients were confounded
    thrust_main: {kind: polynomial, degree: 2, form: signed, omega_ref: 150.0}
    friction_pitch: {kind: viscous, b: 0.02}
    friction_yaw: {kind: viscous, b: 0.005}
    # no pitch-rotor reaction torque on yaw (the hand analysis added it)
    coupling_main_yaw: null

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
  b_v: 0.02
  b_h: 0.0025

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
  method: single_shooting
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
  folder: ../runs/discover_heli2dof_viscous
  title: 2-DOF helicopter — discovery from viscous friction and no reaction torque
  plots: true
