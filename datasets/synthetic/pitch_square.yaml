format: trms-id-dataset-1
sample_time: 0.02
rows: 1001
units:
  t: s
  u_v: V
  alpha_v: rad
meta:
  generator: trms_id.data.synthetic.make_synthetic
  model: trms.vertical
  structure:
    system: trms.vertical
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
      friction_pitch:
        kind: coulomb
        b: 0.01
        fc: 0.002
        width: 0.01
        viscous: true
        upper: 10.0
    add: []
    options:
      geometry: null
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
    k_fvp: 1.62e-05
    k_fvn: 1.08e-05
    fc_v: 0.002
    b_v: 0.01
  x0:
    alpha_v: -0.6194261783681099
    omega_v: 0.0
    omega_m: 0.0
  inputs:
    experiment:
      name: pitch_square
      inputs:
        u_v:
          type: square
          frequency: 0.1
          amplitude: 1.0
        u_h:
          type: constant
          value: 0.0
      duration: 20.0
      model: trms.vertical
      source: Rahideh Fig. 14
      description: '1-DOF vertical: main square 0.1 Hz, 1 V (tail rotor off)'
      notes: 'offset 0 V and zero phase assumed: the seed gives only type, frequency and amplitude; square
        waves start with the +amplitude half-period'
    dropped_zero_inputs:
    - u_h
  integrator:
    method: rk4
    substeps: 20
    rtol: 1.0e-08
    atol: 1.0e-10
    degree: 3
  simulation_dt: 0.02
  decimate: 1
  seed: 9
  noise:
    seed: 9
    signals:
      alpha_v:
        sigma: 0.0005
        counts_per_rev: 16384
  script: datasets/make_synthetic.py
