# Rahideh Table 4 reproduction, extra column: Chalupa et al.'s enhanced grey-box model (trms.chalupa) fitted to
# the same synthetic-rig data as table4_newton.yaml / table4_lagrange.yaml (datasets/make_table4.py), same split:
# train on Table 3 modes 1–3, select on mode 4, report on mode 5.
name: table4_chalupa
description: Rahideh Table 4 reproduction — trms.chalupa on the synthetic rig, Table 3 modes

model:
  name: trms.chalupa
  terms:
    # first-order lag + static speed map ω = Σ c_k·(u_lag/u_ref)^k (Chalupa eqs. 18–20, 22), degree 5; u_ref =
    # 2.5 V (the largest Table 3 amplitude) keeps every coefficient O(1). The map includes the rig's interface.
    actuator_main: {kind: lag_polynomial, degree: 5, u_ref: 2.5}
    actuator_tail: {kind: lag_polynomial, degree: 5, u_ref: 2.5}
    # everything else: Chalupa's model (polynomial thrust, viscous friction, cubic cable, linear tail → pitch
    # coupling, filtered main → yaw coupling, centrifugal torque, no gyroscopic or Coriolis torque)
  # the rig's geometry (Rahideh Table 2) is known, as for the other columns; Chalupa's own rig differs
  options: {geometry: rahideh}

parameters:
  # speed maps: treated as measured, like Chalupa's static characteristics (identified from steady states,
  # Chalupa §4) and like the interface curve the Newton/Lagrange columns get. Values: least-squares fit of odd
  # c1, c3, c5 to the rig's steady-state speed ω_ss(V(U)) on |U| ≤ 2.5 V (Rahideh chain, Table 2, behind the
  # interface V = 4·U − 0.5·2.5·(U/2.5)³; trms_id.models.terms.actuator.rahideh_static_speed); max error
  # 3.5 rad/s main, 3.9 rad/s tail. Freeing them with degree 6 made the fit wander (confounded c3/c5).
  speed_c1_m: {value: 186.24, vary: false}
  speed_c2_m: {value: 0.0, vary: false}
  speed_c3_m: {value: -143.98, vary: false}
  speed_c4_m: {value: 0.0, vary: false}
  speed_c5_m: {value: 74.37, vary: false}
  speed_c1_t: {value: 260.89, vary: false}
  speed_c2_t: {value: 0.0, vary: false}
  speed_c3_t: {value: -183.03, vary: false}
  speed_c4_t: {value: 0.0, vary: false}
  speed_c5_t: {value: 91.33, vary: false}
  # thrust polynomials F(ω): fixed at their defaults (least-squares fits to the Rahideh Table 2 quadratic thrust
  # on |ω| ≤ 125 / 180 rad/s, trms.chalupa docstring). With a static speed map only the composition F(P(u)) is
  # identifiable, so the thrust law stays at the Table 2 values the other columns start from.
  thrust_c1_m: {vary: false}
  thrust_c2_m: {vary: false}
  thrust_c3_m: {vary: false}
  thrust_c4_m: {vary: false}
  thrust_c5_m: {vary: false}
  thrust_c1_t: {vary: false}
  thrust_c2_t: {vary: false}
  thrust_c3_t: {vary: false}
  thrust_c4_t: {vary: false}
  thrust_c5_t: {vary: false}
  # lead of the coupling filter: a pure lag (Chalupa Fig. 3 values unreadable)
  T_0_m: {vary: false}
  # free, from the model defaults: motor lags, viscous friction, cable, couplings. The time constants are kept
  # ≥ 20 ms: RK4 with the estimator's 10 ms step is unstable for a lag faster than ≈ 3.6 ms (|h·λ| > 2.78), and
  # an unbounded fit drove the coupling lag T_p_m there (the rig's coupling has no lag) — exploiting the
  # integrator's instability inside 10-sample shooting intervals and diverging in the free run.
  T_mr: {vary: true, lower: 0.02}
  T_tr: {vary: true, lower: 0.02}
  b_v: {vary: true}
  b_h: {vary: true}
  c1_cable: {vary: true}
  c2_cable: {vary: true}
  c3_cable: {vary: true}
  k_t_lin: {vary: true}
  K_c_m: {vary: true}
  T_p_m: {vary: true, lower: 0.02}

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
  # the records start from rest: angles from the first sample (offsets estimated), rates, lags and filter at 0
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
  title: Table 4 reproduction — trms.chalupa on the synthetic rig
  plots: true
