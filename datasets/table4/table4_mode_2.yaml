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
  model: trms.lagrange
  structure:
    system: trms.lagrange
    terms:
      actuator_main:
        kind: dc_motor
        current: algebraic
        interface: odd_polynomial
        interface_degree: 3
        u_ref: 2.5
      thrust_main:
        kind: quadratic
        upper: 0.001
      actuator_tail:
        kind: dc_motor
        current: algebraic
        interface: odd_polynomial
        interface_degree: 3
        u_ref: 2.5
      thrust_tail:
        kind: quadratic
        upper: 0.001
      friction_pitch:
        kind: stribeck
        b: 0.001
        fc: 0.001
        fs: 0.002
        omega_s: 0.1
        width: 0.01
        viscous: true
        upper: 10.0
      friction_yaw:
        kind: stribeck
        b: 0.001
        fc: 0.001
        fs: 0.002
        omega_s: 0.1
        width: 0.01
        viscous: true
        upper: 10.0
      cable:
        kind: polynomial
        degree: 3
        offset: false
      gyroscopic:
        kind: 'on'
      coupling_tail_pitch:
        kind: linear
      coupling_main_yaw:
        kind: linear
    add: []
    options:
      geometry: null
      form: dae
      h: 0.1
      m_h: 0.05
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
    h: 0.1
    m_h: 0.05
    iface_a1_m: 4.0
    iface_a3_m: -0.5
    R_a_m: 8.0
    k_aphi_m: 0.0202
    J_mr: 0.0001272
    B_mr: 4.5e-05
    k_tv: 8.7e-07
    iface_a1_t: 4.0
    iface_a3_t: -0.5
    R_a_t: 8.0
    k_aphi_t: 0.0202
    J_tr: 2.48e-05
    B_tr: 2.3e-05
    k_th: 3.6e-07
    k_fvp: 1.62e-05
    k_fvn: 1.08e-05
    k_fhp: 1.84e-06
    k_fhn: 2.2e-07
    fc_v: 0.001
    fs_v: 0.002
    omega_s_v: 0.05
    b_v: 0.01
    k_g: 0.2
    k_t_lin: 2.6e-05
    fc_h: 0.001
    fs_h: 0.0025
    omega_s_h: 0.05
    b_h: 0.01
    c1_cable: 0.002
    c2_cable: 0.0005
    c3_cable: 0.002
    k_m_lin: 0.0002
  x0:
    alpha_v: -0.6194261783681099
    omega_v: 0.0
    alpha_h: 0.0
    omega_h: 0.0
    omega_m: 0.0
    omega_t: 0.0
  inputs:
    experiment:
      name: rahideh_mode_2
      inputs:
        u_v:
          type: sine
          frequency: 1.0
          amplitude: 2.5
        u_h:
          type: sine
          frequency: 1.0
          amplitude: 2.5
      duration: 20.0
      model: trms.newton
      source: Rahideh Table 3, mode 2
      description: '2-DOF validation input, mode 2: main sine 1 Hz 2.5 V, tail sine 1 Hz 2.5 V'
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
  seed: 402
  noise:
    seed: 402
    signals:
      alpha_v:
        sigma: 0.0005
        counts_per_rev: 16384
      alpha_h:
        sigma: 0.0005
        counts_per_rev: 16384
  script: datasets/make_table4.py
  rig:
    system: trms.lagrange
    options:
      h: 0.1
      m_h: 0.05
    terms:
      actuator_main:
        kind: dc_motor
        interface: odd_polynomial
        interface_degree: 3
        u_ref: 2.5
      actuator_tail:
        kind: dc_motor
        interface: odd_polynomial
        interface_degree: 3
        u_ref: 2.5
      friction_pitch:
        kind: stribeck
      friction_yaw:
        kind: stribeck
      cable:
        kind: polynomial
        degree: 3
    parameters:
      iface_a1_m: 4.0
      iface_a3_m: -0.5
      iface_a1_t: 4.0
      iface_a3_t: -0.5
      b_v: 0.01
      fc_v: 0.001
      fs_v: 0.002
      omega_s_v: 0.05
      b_h: 0.01
      fc_h: 0.001
      fs_h: 0.0025
      omega_s_h: 0.05
      c1_cable: 0.002
      c2_cable: 0.0005
      c3_cable: 0.002
  fitted_models_lack:
    trms.newton: pivot offset h (and its inertial coupling), yaw Coriolis torque, Stribeck (static) friction,
      cubic cable (linear only), Lagrangian shield inertia; rotor couplings in momentum form instead of
      the rig's linear form
    trms.lagrange: Stribeck (static) friction (Coulomb + viscous only), cubic cable (linear only); h is
      estimated, m_h fixed at its 0.02 kg default
    trms.chalupa: pivot offset h, yaw Coriolis torque, gyroscopic torque, any Coulomb/static friction
      (viscous only), the DC-motor dynamics (replaced by a first-order lag + static speed map); it has
      the cubic cable
    trms.tf: 'every nonlinearity: quadratic thrust, gravity, friction, cable, interface saturation, and
      all pitch–yaw coupling (two independent linear transfer functions)'
