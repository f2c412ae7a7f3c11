name: discover_heli2dof_pitch-augmented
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
      degree: 4
      form: signed
      omega_ref: 150.0
      upper: 10.0
    thrust_tail:
      kind: quadratic
      upper: 0.001
    friction_pitch:
      kind: coulomb
      b: 0.02
      fc: 0.005
      width: 0.02
      viscous: true
      upper: 10.0
    friction_yaw:
      kind: coulomb
      b: 0.005
      fc: 0.005
      width: 0.01
      viscous: true
      upper: 10.0
    centrifugal:
      kind: 'on'
    coriolis_yaw:
      kind: 'on'
    coupling_main_yaw:
      kind: filter
      source: moment
    coupling_tail_pitch: 'off'
    gyroscopic: 'off'
  add: []
parameters:
  alpha_stop:
    value: -0.5439103940838224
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
    value: 0.16226062499864252
    lower: 0.0
    upper: 5.0
    vary: true
    unit: N·m
  alpha_0:
    value: -1.1841074207057205
    lower: -3.141592653589793
    upper: 0.5
    vary: true
    unit: rad
  H:
    value: 0.09999998745808995
    lower: 0.0
    upper: 0.1
    vary: true
    unit: kg·m²
  T_m:
    value: 0.09432262794991443
    lower: 0.001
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
    value: 0.013333568085826752
    lower: 0.013333333333343491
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
    value: 0.333482582838864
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
    value: 0.32028759184636113
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_n2_m:
    value: 0.5002453949382417
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_p3_m:
    value: 2.846998620266619e-07
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_n3_m:
    value: 0.0
    lower: 0.0
    upper: 10.0
    vary: false
    unit: N
  thrust_p4_m:
    value: 8.71462852974044e-08
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N
  thrust_n4_m:
    value: 0.0
    lower: 0.0
    upper: 10.0
    vary: false
    unit: N
  k_p_t:
    value: 7.130531567378464e-06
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
  fc_v:
    value: 0.012401992510322802
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m
  b_v:
    value: 1.241043976150774e-08
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m/(rad/s)
  fc_h:
    value: 0.0034779482121313457
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m
  b_h:
    value: 0.002300400556460745
    lower: 0.0
    upper: 10.0
    vary: true
    unit: N·m/(rad/s)
  K_c_m:
    value: 0.05503466396611054
    lower: -5.0
    upper: 5.0
    vary: true
    unit: '-'
  T_p_m:
    value: 0.7739559850827447
    lower: 0.001
    upper: 20.0
    vary: true
    unit: s
  T_0_m:
    value: 1.5013667385128115
    lower: 0.0
    upper: 20.0
    vary: true
    unit: s
data:
  train:
  - measured: heli2dof_pitch_may17
    window:
    - -0.4
    - 40.0
    resample: 0.04
  validation:
  - measured: heli2dof_pitch_may19_1
    window:
    - -0.4
    - 40.0
    resample: 0.04
  test:
  - measured: heli2dof_pitch_may19_2
    window:
    - -0.4
    - 40.0
    resample: 0.04
  outputs:
  - alpha_v
  - alpha_h
estimation:
  method: multiple_shooting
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
  tol: 1.0e-06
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
description: 'discover_heli2dof_pitch with the effects accepted by trms-id discover:
  none'
