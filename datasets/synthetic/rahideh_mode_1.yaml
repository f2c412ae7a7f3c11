format: trms-id-dataset-1
sample_time: 0.02
rows: 1001
units:
  t: s
  u_v: V
  u_h: V
  alpha_v: rad
  alpha_h: rad
meta:
  generator: trms_id.data.synthetic.make_synthetic
  model: trms.newton
  structure:
    system: trms.newton
    terms:
      actuator_main:
        kind: dc_motor
        current: algebraic
        interface: identity
        interface_degree: 3
        u_ref: 10.0
      thrust_main:
        kind: quadratic
        upper: 0.001
      actuator_tail:
        kind: dc_motor
        current: algebraic
        interface: identity
        interface_degree: 3
        u_ref: 10.0
      thrust_tail:
        kind: quadratic
        upper: 0.001
      friction_pitch:
        kind: coulomb
        b: 0.01
        fc: 0.002
        width: 0.01
        viscous: true
        upper: 10.0
      friction_yaw:
        kind: coulomb
        b: 0.01
        fc: 0.002
        width: 0.01
        viscous: true
        upper: 10.0
      cable:
        kind: linear
        k: 0.002
        offset: false
      gyroscopic:
        kind: 'on'
      centrifugal:
        kind: 'on'
      coupling_tail_pitch:
        kind: momentum
      coupling_main_yaw:
        kind: momentum
      coriolis_yaw: 'off'
    add: []
    options:
      geometry: null
      shield_inertia: constant
  true_parameters:
    l_t: 0.282
    l_m: 0.246
    l_b: 0.29
    l_cb: 0.276
    r_ms: 0.155
    r_ts: 0.1
    m_tr: 0.221
    m_mr: 0.236
    m_cb: 0.068
    m_t: 0.015
    m_m: 0.014
    m_b: 0.022
    m_ts: 0.119
    m_ms: 0.219
    g: 9.81
    R_a_m: 8.0
    k_aphi_m: 0.0202
    J_mr: 0.0001272
    B_mr: 4.5e-05
    k_tv: 8.7e-07
    R_a_t: 8.0
    k_aphi_t: 0.0202
    J_tr: 2.48e-05
    B_tr: 2.3e-05
    k_th: 3.6e-07
    k_fvp: 1.62e-05
    k_fvn: 1.08e-05
    k_fhp: 1.84e-06
    k_fhn: 2.2e-07
    fc_v: 0.002
    b_v: 0.01
    k_g: 0.2
    k_t: 2.6e-05
    fc_h: 0.002
    b_h: 0.01
    k_cable: 0.002
    k_m: 0.0002
  x0:
    alpha_v: -0.6194261783681099
    omega_v: 0.0
    alpha_h: 0.0
    omega_h: 0.0
    omega_m: 0.0
    omega_t: 0.0
  inputs:
    experiment:
      name: rahideh_mode_1
      inputs:
        u_v:
          type: sine
          frequency: 0.5
          amplitude: 1.0
        u_h:
          type: sine
          frequency: 0.5
          amplitude: 0.5
      duration: 20.0
      model: trms.newton
      source: Rahideh Table 3, mode 1
      description: '2-DOF validation input, mode 1: main sine 0.5 Hz 1 V, tail sine 0.5 Hz 0.5 V'
      notes: 'offset 0 V and zero phase assumed: the seed gives only type, frequency and amplitude; square
        waves start with the +amplitude half-period'
  integrator:
    method: rk4
    substeps: 20
    rtol: 1.0e-08
    atol: 1.0e-10
    degree: 3
  simulation_dt: 0.02
  decimate: 1
  seed: 1
  noise:
    seed: 1
    signals:
      alpha_v:
        sigma: 0.0005
        counts_per_rev: 16384
      alpha_h:
        sigma: 0.0005
        counts_per_rev: 16384
  script: datasets/make_synthetic.py
