name: discover_emps_plain-augmented
model:
  file: configs/models/emps.py
  terms:
    friction:
      kind: viscous
      b: 200.0
      upper: 10000.0
  add: []
  effects:
  - kind: friction.coulomb
    viscous: false
    fc: 0.0
    upper: 34.5
    width: 0.000883
    role: velocity
    state: v
parameters:
  M:
    value: 90.46836954739946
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
    value: -3.2559186122608623
    lower: -100.0
    upper: 100.0
    vary: true
    unit: N
  Fv:
    value: 191.4625743692924
    lower: 0.0
    upper: 10000.0
    vary: true
    unit: N/(m/s)
  fc_v:
    value: 0.2421253609918783
    lower: 0.0
    upper: 34.5
    vary: true
    unit: m/s²
data:
  train:
  - measured: emps_training
    name: emps_first_half
    window:
    - 0.0
    - 12.4
  validation:
  - measured: emps_training
    name: emps_second_half
    window:
    - 12.4
    - 24.8
  outputs:
  - q
estimation:
  method: multiple_shooting
  shooting_interval: 20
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
description: 'discover_emps_plain with the effects accepted by trms-id discover: coulomb@v'
