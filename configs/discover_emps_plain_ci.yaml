# CI drift check (tests/test_discovery_measured.py): configs/discover_emps_plain.yaml on a reduced window —
# train 0–6 s, validate 6–12 s, resampled to 4 ms — so that it reruns in well under a minute. Its committed
# result is experiments/results/discovery_measured/emps_plain_ci/ (python benchmarks/discovery/regenerate.py).
#
# Discovery from a plain model on the EMPS record (issue 13 item 8): the user model configs/models/emps.py with
# viscous friction only,
#   M·q̈ = gtau·u − Fv·q̇ − offset,
# i.e. without the Coulomb friction Fc·sign(q̇) that Janot, Gautier & Brunot (2019) identify (Fc ≈ 20.4 N,
# Fv ≈ 203.5 N·s/m, M ≈ 95.1 kg, offset ≈ −3.16 N). Train on the first half of the record, validate on the second
# (the only held-out data of this benchmark's training file; no test split). `trms-id discover` should name the
# missing friction — a role effect on the velocity v (coulomb@v; its parameter is per unit mass, Fc = M·fc) —
# and report the held-out error before and after. Write-up: experiments/discovery_measured.md §2.
name: discover_emps_plain_ci
description: user.emps with viscous friction only, reduced window (CI drift check)

model:
  file: models/emps.py
  terms:
    friction: {kind: viscous, b: 200.0, upper: 10000.0}

parameters:
  # the data file's own constant (meta constants.gtau = 35.150652 N/V), fixed as in the benchmark
  gtau: 35.15065188
  # start away from the published values (the fit must find them, not be handed them)
  M: 80.0
  Fv: 150.0
  offset: 0.0

data:
  outputs: [q]
  train:
    - {measured: emps_training, name: emps_0_6, window: [0.0, 6.0], resample: 0.004}
  validation:
    - {measured: emps_training, name: emps_6_12, window: [6.0, 12.0], resample: 0.004}

estimation:
  method: multiple_shooting
  shooting_interval: 10
  integrator: {method: rk4, substeps: 1}
  # position from the first sample; the initial velocity is estimated (held-out record too, as `fit` does)
  initial_states: {default: estimate, q: data}
  # 2 mm: the rms free-run error of the Coulomb model on this record (configs/emps.yaml); it sets the cost scale
  noise_sigma: {q: 2.0e-3}
  tol: 1.0e-6
  max_iter: 400
  seed: 0

report:
  folder: ../runs/discover_emps_plain_ci
  title: EMPS — discovery from M·q̈ = gtau·u − Fv·q̇ − offset
  plots: false
