format: trms-id-dataset-1
sample_time: 0.02
rows: 1001
units:
  t: s
  u_h: V
  alpha_h: rad
meta:
  generator: trms_id.data.synthetic.make_synthetic
  model: trms.horizontal
  structure:
    system: trms.horizontal
    terms:
      actuator_tail:
        kind: dc_motor
        current: algebraic
        interface: identity
        interface_degree: 3
        u_ref: 10.0
      thrust_tail:
        kind: quadratic
        upper: 0.001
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
    add: []
    options:
      geometry: null
      alpha_v: 0.0
      mechanics: newton
      shield_inertia: constant
      h: 0.0
      m_h: 0.02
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
    alpha_v: 0.0
    R_a_t: 8.0
    k_aphi_t: 0.0202
    J_tr: 2.48e-05
    B_tr: 2.3e-05
    k_th: 3.6e-07
    k_fhp: 1.84e-06
    k_fhn: 2.2e-07
    fc_h: 0.002
    b_h: 0.01
    k_cable: 0.002
  x0:
    alpha_h: 0.0
    omega_h: 0.0
    omega_t: 0.0
  inputs:
    experiment:
      name: yaw_square
      inputs:
        u_v:
          type: constant
          value: 0.0
        u_h:
          type: square
          frequency: 0.1
          amplitude: 0.3
      duration: 20.0
      model: trms.horizontal
      source: Rahideh Fig. 12
      description: '1-DOF horizontal: tail square 0.1 Hz, 0.3 V (main rotor off)'
      notes: 'offset 0 V and zero phase assumed: the seed gives only type, frequency and amplitude; square
        waves start with the +amplitude half-period'
    dropped_zero_inputs:
    - u_v
  integrator:
    method: rk4
    substeps: 20
    rtol: 1.0e-08
    atol: 1.0e-10
    degree: 3
  simulation_dt: 0.02
  decimate: 1
  seed: 7
  noise:
    seed: 7
    signals:
      alpha_h:
        sigma: 0.0005
        counts_per_rev: 16384
  script: datasets/make_synthetic.py
