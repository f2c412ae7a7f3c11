name: discover_aero_pitch_viscous
model:
  file: configs/models/aero_pitch.py
  terms:
    actuator:
      kind: lag
      u_ref: 16.5
    thrust:
      kind: polynomial
      degree: 2
      form: signed
      omega_ref: 400.0
      upper: 10.0
    friction:
      kind: viscous
      b: 0.001
      upper: 10.0
parameters:
  J_p:
    value: 0.02
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: kg·m²
  l_r:
    value: 0.16
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: m
  G:
    value: 0.09
    lower: 0.0
    upper: 1.0
    vary: true
    unit: N·m
  alpha_0:
    value: 0.0
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: rad
  K_tach:
    value: 325.94932345220167
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: counts/rad
  T_r:
    value: 0.045
    lower: 0.001
    upper: 10.0
    vary: true
    unit: s
  K_w:
    value: 22.8
    lower: 0.0
    upper: 1000.0
    vary: true
    unit: rad/(s·V)
  thrust_p1_r:
    value: 0.0
    lower: 0.0
    upper: 10.0
    vary: false
    unit: N
  thrust_n1_r:
    value: 0.0
    lower: 0.0
    upper: 10.0
    vary: false
    unit: N
  thrust_p2_r:
    value: 0.13
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_n2_r:
    value: 1.728
    lower: 0.0
    upper: 10.0
    vary: false
    unit: N
  b_v:
    value: 0.0005
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m/(rad/s)
data:
  train:
  - measured: aero_pitch_step
    window:
    - 0.0
    - 7.788
    resample: 0.002
  validation:
  - measured: aero_pitch_step
    name: aero_pitch_step_decay
    window:
    - 7.788
    - 20.0
    resample: 0.002
    x0:
      omega_v: 0.0
      u_v_lag: 16.51
  outputs:
  - alpha_v
  - omega_m
estimation:
  method: multiple_shooting
  shooting_interval: 20
  integrator:
    method: rk4
    substeps: 1
  initial_states:
    default: fixed
  noise_sigma:
    alpha_v: 0.002
    omega_m: 1000.0
  hessian: gauss-newton
  tol: 1.0e-08
  max_iter: 200
  linear_solver: mumps
  multistart: 1
  seed: 0
  init_nodes: data
  fallback: true
  on_stall: single_shooting
  exact_max_gap: 0.01
  compile: false
  uncertainty:
    method: hac
    bandwidth: auto
    prewhiten: true
