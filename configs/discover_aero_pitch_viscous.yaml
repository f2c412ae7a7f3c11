# Discovery from a plain model on the Quanser AERO pitch step (issue 13 item 8): configs/aero_pitch.yaml with
# viscous pitch friction only (the hand fit, experiments/real_data_fits.md §3, has viscous + Coulomb friction: the
# peaks of the decay fall by a nearly constant step). Train on the spin-up and 2.5 pitch periods, validate on the
# rest of the decay (one record: no test split). Write-up: experiments/discovery_measured.md §3.
name: discover_aero_pitch_viscous
description: user.aero_pitch with viscous pitch friction only (no Coulomb term)

model:
  file: models/aero_pitch.py
  terms:
    friction: {kind: viscous, b: 1.0e-3}

parameters:
  # start values from the step's features: tach 63 % rise at 50 ms, steady 1.23e5 counts/s; pitch period 3.1 s,
  # settling at 0.20 rad with a nearly constant peak-to-peak decrement (Coulomb-like friction)
  T_r: 0.045
  K_w: 22.8
  G: 0.09
  thrust_p1_r: {value: 0.0, vary: false}
  thrust_p2_r: 0.13
  # never reversed in this record
  thrust_n1_r: {vary: false}
  thrust_n2_r: {vary: false}
  b_v: 0.0005

data:
  outputs: [alpha_v, omega_m]
  # A single recording, split in time at a turning point of the pitch (t = 7.788 s, third maximum, rate ≈ 0):
  # train on the rotor spin-up and the first 2.5 oscillation periods, predict the rest of the decay, the stick at
  # ~14 s and the rest up to 20 s. 2 ms keeps ~25 samples per rotor time constant.
  train:
    - {measured: aero_pitch_step, window: [0.0, 7.788], resample: 0.002}
  validation:
    # held-out start: measured angle, zero rate (a turning point), rotor lag at the steady 16.51 V
    - {measured: aero_pitch_step, name: aero_pitch_step_decay, window: [7.788, 20.0], resample: 0.002,
       x0: {omega_v: 0.0, u_v_lag: 16.51}}

estimation:
  method: multiple_shooting
  shooting_interval: 20
  integrator: {method: rk4, substeps: 1}
  initial_states: {default: fixed}
  # encoder step 3.1 mrad (σ ≈ 0.9 mrad); tach noise σ ≈ 620 counts/s in steady state
  noise_sigma: {alpha_v: 0.002, omega_m: 1000.0}
  tol: 1.0e-8
  max_iter: 200
  seed: 0

report:
  folder: ../runs/discover_aero_pitch_viscous
  title: Quanser AERO pitch — discovery from viscous friction only
  plots: true
