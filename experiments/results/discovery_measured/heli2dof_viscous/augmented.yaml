name: discover_heli2dof_viscous-augmented
model:
  file: configs/models/heli2dof.py
  terms:
    actuator_main:
      kind: lag
      u_ref: 20.0
    actuator_tail:
      kind: lag
      u_ref: 10.0
    thrust_main:
      kind: polynomial
      degree: 2
      form: signed
      omega_ref: 150.0
      upper: 10.0
    thrust_tail:
      kind: quadratic
      upper: 0.001
    friction_pitch:
      kind: viscous
      b: 0.02
      upper: 10.0
    friction_yaw:
      kind: viscous
      b: 0.005
      upper: 10.0
    centrifugal:
      kind: 'on'
    coriolis_yaw:
      kind: 'on'
    coupling_main_yaw: 'off'
    coupling_tail_pitch: 'off'
    gyroscopic: 'off'
  add: []
parameters:
  alpha_stop:
    value: -0.30046483443048727
    lower: -0.8
    upper: -0.3
    vary: true
    unit: rad
  J_v:
    value: 0.04
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: kg·m²
  J_h0:
    value: 0.045
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: kg·m²
  l_m:
    value: 0.18
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: m
  l_t:
    value: 0.18
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: m
  G:
    value: 0.4147923720550867
    lower: 0.0
    upper: 5.0
    vary: true
    unit: N·m
  alpha_0:
    value: 0.011485060244595518
    lower: -3.141592653589793
    upper: 0.5
    vary: true
    unit: rad
  H:
    value: 0.04499409059750459
    lower: 0.0
    upper: 0.1
    vary: true
    unit: kg·m²
  T_m:
    value: 0.023383052251884598
    lower: 0.02
    upper: 10.0
    vary: true
    unit: s
  K_w_m:
    value: 9.599
    lower: 0.0
    upper: 1000.0
    vary: false
    unit: rad/(s·V)
  T_t:
    value: 1.0017409909810142
    lower: 0.02
    upper: 10.0
    vary: true
    unit: s
  K_w_t:
    value: 18.13
    lower: 0.0
    upper: 1000.0
    vary: false
    unit: rad/(s·V)
  thrust_p1_m:
    value: 0.0017616530634316319
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_n1_m:
    value: 0.0
    lower: 0.0
    upper: 10.0
    vary: false
    unit: N
  thrust_p2_m:
    value: 1.6173751859743482
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_n2_m:
    value: 1.6486111662454472
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  k_p_t:
    value: 8.243584732625428e-06
    lower: 0.0
    upper: 0.001
    vary: true
    unit: N·s²/rad²
  k_n_t:
    value: 2.2e-07
    lower: 0.0
    upper: 0.001
    vary: false
    unit: N·s²/rad²
  k_stop:
    value: 200.0
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: N·m/rad
  c_stop:
    value: 3.0
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: N·m·s/rad
  b_v:
    value: 0.20355388501106356
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m/(rad/s)
  b_h:
    value: 0.002487841194453777
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m/(rad/s)
data:
  train:
  - measured: heli2dof_pitch_may17
    window:
    - -0.4
    - 40.0
    resample: 0.04
  - measured: heli2dof_pitch_may19_1
    window:
    - -0.4
    - 40.0
    resample: 0.04
  - measured: heli2dof_yaw_may17
    window:
    - -0.4
    - 50.0
    resample: 0.04
  - measured: heli2dof_yaw_may19_1
    window:
    - -0.4
    - 50.0
    resample: 0.04
  validation:
  - measured: heli2dof_pitch_may19_2
    window:
    - -0.4
    - 40.0
    resample: 0.04
  - measured: heli2dof_yaw_may19_2
    window:
    - -0.4
    - 50.0
    resample: 0.04
  outputs:
  - alpha_v
  - alpha_h
estimation:
  method: single_shooting
  shooting_interval: 10
  integrator:
    method: rk4
    substeps: 3
  initial_states:
    default: fixed
  noise_sigma:
    alpha_v: 0.01
    alpha_h: 0.1
  hessian: gauss-newton
  tol: 0.001
  max_iter: 150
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
description: 'discover_heli2dof_viscous with the effects accepted by trms-id discover:
  none'
