# Rahideh Table 4 reproduction, Lagrangian column: trms.lagrange (Rahideh eqs. 14–41) fitted to data from a richer
# synthetic rig (datasets/make_table4.py: Lagrangian mechanics with a pivot offset h = 0.1 m, Stribeck friction,
# cubic cable). Train on Table 3 modes 1–3, select on mode 4, report on mode 5 (split by experiment).
# Shared with table4_newton.yaml: the interface curve (treated as measured, fixed at the rig's values), the
# rotor chain (Rahideh Table 2, fixed), the free parameter families and their starting values (model defaults),
# the data split and the estimator settings — the two columns differ in the model structure (and h, free here).
name: table4_lagrange
description: Rahideh Table 4 reproduction — trms.lagrange on the synthetic rig, Table 3 modes

model:
  name: trms.lagrange
  terms:
    # the rig's interface amplifier V = a1·U + a3·u_ref·(U/u_ref)³ (Rahideh §2.1), values fixed below
    actuator_main: {kind: dc_motor, interface: odd_polynomial, interface_degree: 3, u_ref: 2.5}
    actuator_tail: {kind: dc_motor, interface: odd_polynomial, interface_degree: 3, u_ref: 2.5}
    # everything else: the model's defaults (Coulomb + viscous friction, linear cable, linear couplings,
    # gyroscopic torque; centrifugal and Coriolis torques are part of the Lagrangian mechanics)
  options: {form: ode}   # explicit 2×2 mass-matrix inverse (Rahideh eqs. 38, 40): same solution as the DAE

parameters:
  # measured interface curve (datasets/table4/README.md): fixed
  iface_a1_m: {value: 4.0, vary: false}
  iface_a3_m: {value: -0.5, vary: false}
  iface_a1_t: {value: 4.0, vary: false}
  iface_a3_t: {value: -0.5, vary: false}
  # rotor chain: Rahideh Table 2, fixed
  J_mr: {vary: false}
  B_mr: {vary: false}
  k_tv: {vary: false}
  J_tr: {vary: false}
  B_tr: {vary: false}
  k_th: {vary: false}
  k_g: {vary: false}
  # free, starting from the model defaults: thrust, friction, cable, cross-couplings
  k_fvp: {vary: true}
  k_fvn: {vary: true}
  k_fhp: {vary: true}
  k_fhn: {vary: true}
  b_v: {vary: true}
  fc_v: {vary: true}
  b_h: {vary: true}
  fc_h: {vary: true}
  k_cable: {vary: true}
  k_t_lin: {vary: true}
  k_m_lin: {vary: true}
  # the pivot offset (not in Rahideh Table 2): estimated from 5 cm; its mass m_h stays at the 0.02 kg default
  h: {value: 0.05, vary: true}

data:
  outputs: [alpha_h, alpha_v]   # yaw first, as the rows of Rahideh Table 4
  train:
    - ../datasets/table4/table4_mode_1.csv
    - ../datasets/table4/table4_mode_2.csv
    - ../datasets/table4/table4_mode_3.csv
  validation:
    - ../datasets/table4/table4_mode_4.csv
  test:
    - ../datasets/table4/table4_mode_5.csv

estimation:
  method: multiple_shooting
  shooting_interval: 10
  integrator: {method: rk4, substeps: 2}
  # the records start from rest: angles from the first sample (offsets estimated), rates and rotor speeds 0
  initial_states: {default: fixed, alpha_v: estimate, alpha_h: estimate}
  noise_sigma: {alpha_v: 0.0005, alpha_h: 0.0005}
  # exact Hessian: the residuals are structural (the rig is richer than every fitted model), so Gauss–Newton's
  # neglected Σ r·∇²r term is not small and IPOPT cycled without converging (trms.newton, trms.chalupa: 200
  # iterations at the optimum that the exact Hessian reaches in ≈ 15)
  hessian: exact
  tol: 1.0e-8
  max_iter: 200
  seed: 0

report:
  title: Table 4 reproduction — trms.lagrange on the synthetic rig
  plots: true
