# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-24T20:58:57Z'
provenance:
  method: interarea sequential decentralized Riccati central-controller mixed-sensitivity H-infinity design (Chaudhuri et
    al. 2003, with an input-disturbance channel)
  input_hash: 9c8a9cdb73ccbd16f18c56399beae288b3a23acba8415fe8d079639c288a99fe
  case_sha256: ca49ca0af181987476c1e3626eb0028fc9c46da88db82c4fb22c68a04a981ca3
  plant_source_hash: 1249c0d00b33bd3d1ae2e126508478fba2dbffe9014c6bd7495d95ddd68eff00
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
  gamma: {csc: 3.0102847770472687, svc: 4.756631127997955, cps: 10.488062172858893}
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
      csc: {gain: 1.3858286585593798, t_lead: 1.7473359265429422, t_lag: 11.773335218940652, pole_damping: 1.1685016622252176,
        washout: 10.0}
      svc: {gain: 44.54490729859382, t_lead: 0.020000898694249935, t_lag: 7.757945713202992, pole_damping: 2.4943060347695853,
        washout: 10.0}
      cps: {gain: 153.53633443632611, t_lead: 0.046591344579253076, t_lag: 8.189472854756435, pole_damping: 2.06256755618803,
        washout: 10.0}
    objective: [467.1194845257072, 1.191219137784159]
    objective_full_models: 1.191278783314518
    evaluations: 2285
    converged: true
    model_set: [100 MW, 500 MW, 700 MW, 900 MW, CC, CP, motor at 41, outage 8-9, 'outage 1-2:1', outage 1-27]
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-1.0793928366150547, -8.626709314399275, -1.9394251589166922, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [-0.6281911265313177, -0.4300749281448659, 1.4358062013717279, -0.18493769874072935, -0.008493769874072936]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [-0.21782892727669956]
    - [0.0]
    C:
    - [-0.12920467630821492, -0.08845666475116301, 0.2953127920063246, 0.07967160422655917, -0.0017469759454829706]
    D:
    - [-0.044802473086108685]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      3.01; plant 128 -> 10 states; controller 14 -> 3 (truncate); gain x2.812; target mode 1; then retuned over the model
      set: gain x1.386, lead-lag (1 + 1.75 s)/(1 + 11.8 s), washout 10 s, damping of its complex poles x1.17'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-1.3264486463238243, -6.819364791197674, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.029706965511374594, -0.10316482890608789, -0.22890010280661455, -0.012890010280661451]
    - [0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.015128278832530762]
    - [0.0]
    C:
    - [0.003411608009607718, -0.011847657630028114, 5.715555779481878, -0.001480314854123773]
    D:
    - [0.001737362142117109]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      4.757; plant 131 -> 10 states; controller 14 -> 2 (matchdc); gain x0.3155; target mode 2; then retuned over the model
      set: gain x44.54, lead-lag (1 + 0.02 s)/(1 + 7.76 s), washout 10 s, damping of its complex poles x2.49'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-2.80750179449155, -1.1994400871572173, -0.280137174603143, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [0.028510299229536105, -0.0035625344288530442, -0.00032960927143282264, -0.2221079815191281, -0.01221079815191281]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [0.0011766334022329517]
    - [0.0]
    C:
    - [0.024903606164587755, -0.003111856303213706, -0.0002879120775925045, 18.554001658326023, -0.010666072133521434]
    D:
    - [0.001027783490218569]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      10.49; plant 133 -> 10 states; controller 14 -> 3 (matchdc); gain x0.07063; target mode 3; then retuned over the model
      set: gain x153.5, lead-lag (1 + 0.0466 s)/(1 + 8.19 s), washout 10 s, damping of its complex poles x2.06'
