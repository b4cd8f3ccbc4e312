# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-17T21:14:54Z'
provenance:
  method: interarea sequential decentralized Riccati central-controller mixed-sensitivity H-infinity design (Chaudhuri et
    al. 2003, with an input-disturbance channel)
  input_hash: f8be0a064e918179e6831f257d697896319b0c8bf0033dfceaec11a50317ecec
  case_sha256: ca49ca0af181987476c1e3626eb0028fc9c46da88db82c4fb22c68a04a981ca3
  plant_source_hash: d9bbd89eb6cc377e2ce2f8ce6172102fa7b644f7cc9316fc8fd7aeb321ae69f7
  operating_point:
    nets_to_nyps_mw: 700.0
    dispatch_scale: 1.1194842899626642
    notes: []
  options:
    sequence: [csc, svc, cps]
    signals: {csc: line_50_51.P, svc: line_52_68.P, cps: line_37_65.P}
    plant_order: 10
    plant_order_max: 12
    controller_order: 5
    weight_scale: 0.8475
    min_damping: null
    backoff: 0.1
    settling_time: 12.0
    step_size: 0.01
    gain_range: [0.05, 5.0]
    input_disturbance: 1.0
    effort_scales: [1.0, 10.0, 100.0]
    retune: true
    synthesis: riccati
  weights:
    W1:
      num: [83.9025, 9661.5]
      den: [1.0, 156.0, 12504.0]
    W2:
      num: [0.08941125, 0.031357499999999996, 0.007966500000000001]
      den: [1.0, 0.004, 4.0e-06, 0.0]
  gamma: {csc: 3.010274473209151, svc: 4.676556180426177, cps: 10.50195275714097}
  orders:
    csc: {plant: 10, lmi_controller: 14, controller: 3}
    svc: {plant: 10, lmi_controller: 14, controller: 2}
    cps: {plant: 10, lmi_controller: 14, controller: 3}
  gains: {csc: 2.811706625951745, svc: 0.3154786722400966, cps: 0.0706268772311377}
  retune:
    options:
      zeta_target: 0.15
      zeta_floor: 0.125
      floor_weight: 300.0
      band_hz: [0.02, 1.0]
      floor_band_hz: [0.02, 0.75]
      sigma_min: 0.05
      sigma_osc: 0.1
      stability_weight: 100.0
      sampled_fast_max: 0.9
      washout: 10.0
      lead_lag_range: [0.02, 30.0]
      gain_range: [0.001, 10000.0]
      pole_damping_range: [0.5, 10.0]
      max_evaluations: 2500
      starts:
      - [1.0, 1.0, 1.0]
      - [10.0, 0.1, 10.0]
      probe_evaluations: 300
      xtol: 0.001
      ftol: 0.003
      j_met: 1.0e-06
      step_size: 0.01
      model_order: 50
      effort_weight: 100.0
      limit_margin: 0.04
      transient_horizon: 8.0
      settle_by: 13.0
    parameters:
      csc: {gain: 1.371989892494247, t_lead: 1.7286474085439034, t_lag: 11.362838942808652, pole_damping: 1.1619867798089358,
        washout: 10.0}
      svc: {gain: 43.37154589118382, t_lead: 0.020000899146308312, t_lag: 7.75642929772607, pole_damping: 2.4386869690917066,
        washout: 10.0}
      cps: {gain: 162.8926999383979, t_lead: 0.06150372422639036, t_lag: 8.383670981005242, pole_damping: 1.5815446619330764,
        washout: 10.0}
    objective: [470.08227334778275, 1.158142394431273]
    objective_full_models: 1.1582014529645022
    evaluations: 2722
    converged: true
    model_set: [100 MW, 500 MW, 700 MW, 900 MW, CC, CP, motor at 41, outage 8-9, 'outage 1-2:1', outage 1-27]
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-1.0746504125676384, -8.625730753312057, -1.9395910761259019, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [-0.6291820439849181, -0.43037319514873973, 1.4359447451144456, -0.1880061756602546, -0.008800617566025461]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [-0.21783767470765247]
    - [0.0]
    C:
    - [-0.13132481579126912, -0.08982881999690849, 0.2997148137671833, 0.08150235493511107, -0.0018368920279222157]
    D:
    - [-0.0454677509901516]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      3.01; plant 128 -> 10 states; controller 14 -> 3 (truncate); gain x2.812; target mode 1; then retuned over the model
      set: gain x1.372, lead-lag (1 + 1.73 s)/(1 + 11.4 s), washout 10 s, damping of its complex poles x1.16'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-1.305367516329802, -6.830162065397014, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.030881256170752252, -0.10414894077305925, -0.22892530333425035, -0.012892530333425033]
    - [0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.015248446938946114]
    - [0.0]
    C:
    - [0.003453723310444835, -0.011647894843303943, 5.566086973856994, -0.0014418854044330961]
    D:
    - [0.0017053683422048604]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      4.677; plant 131 -> 10 states; controller 14 -> 2 (matchdc); gain x0.3155; target mode 2; then retuned over the model
      set: gain x43.37, lead-lag (1 + 0.02 s)/(1 + 7.76 s), washout 10 s, damping of its complex poles x2.44'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-2.6998595961454064, -0.9463789542476658, -0.27967180726252006, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [0.028561735742123465, -0.0032619492070473438, -0.0003288811366591106, -0.2192794901261852, -0.01192794901261852]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [0.0011759876684407367]
    - [0.0]
    C:
    - [0.0341313453232736, -0.0038980374238429963, -0.0003930137771377717, 19.167718657278993, -0.01425392876762942]
    D:
    - [0.0014053081916959869]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      10.5; plant 133 -> 10 states; controller 14 -> 3 (matchdc); gain x0.07063; target mode 3; then retuned over the model
      set: gain x162.9, lead-lag (1 + 0.0615 s)/(1 + 8.38 s), washout 10 s, damping of its complex poles x1.58'
