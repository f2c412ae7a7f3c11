name: discover_emps_plain_ci-augmented
model:
  file: configs/models/emps.py
  terms:
    friction:
      kind: viscous
      b: 200.0
      upper: 10000.0
  add: []
parameters:
  M:
    value: 117.92676633069199
    lower: 1.0
    upper: 1000.0
    vary: true
    unit: kg
  gtau:
    value: 35.15065188
    lower: 0.0
    upper: '.inf'
    vary: false
    unit: N/V
  offset:
    value: -2.653879264787911
    lower: -100.0
    upper: 100.0
    vary: true
    unit: N
  Fv:
    value: 416.523950158583
    lower: 0.0
    upper: 10000.0
    vary: true
    unit: N/(m/s)
data:
  train:
  - measured: emps_training
    name: emps_0_6
    window:
    - 0.0
    - 6.0
    resample: 0.004
  validation:
  - measured: emps_training
    name: emps_6_12
    window:
    - 6.0
    - 12.0
    resample: 0.004
  outputs:
  - q
estimation:
  method: multiple_shooting
  shooting_interval: 10
  integrator:
    method: rk4
    substeps: 1
  initial_states:
    default: estimate
    q: data
  noise_sigma:
    q: 0.002
  hessian: gauss-newton
  tol: 1.0e-06
  max_iter: 400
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
description: 'discover_emps_plain_ci with the effects accepted by trms-id discover:
  none'
