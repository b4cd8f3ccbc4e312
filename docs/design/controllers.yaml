# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-17T19:18:49Z'
provenance:
  method: interarea sequential decentralized LMI mixed-sensitivity H-infinity design (Chaudhuri et al. 2003, with an input-disturbance
    channel)
  input_hash: 0be2de2ba5880c856f8932c026a0c707184bd8e54bf9a62455ac6f9c2dca4c09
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
  weights:
    W1:
      num: [83.9025, 9661.5]
      den: [1.0, 156.0, 12504.0]
    W2:
      num: [0.08941125, 0.031357499999999996, 0.007966500000000001]
      den: [1.0, 0.004, 4.0e-06, 0.0]
  gamma: {csc: 1.286436150829674, svc: 3.5831207259904163, cps: 4.35017059671467}
  orders:
    csc: {plant: 10, lmi_controller: 14, controller: 3}
    svc: {plant: 10, lmi_controller: 14, controller: 2}
    cps: {plant: 10, lmi_controller: 14, controller: 2}
  gains: {csc: 2.233417960754816, svc: 0.2505936168136361, cps: 1.11936056928417}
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
      csc: {gain: 1.9611654580302822, t_lead: 0.4680125470543397, t_lag: 10.37548803498197, pole_damping: 0.7609825743600668,
        washout: 10.0}
      svc: {gain: 62.72696866306281, t_lead: 0.020000899138742593, t_lag: 12.338528001073932, pole_damping: 2.070706079536356,
        washout: 10.0}
      cps: {gain: 9.823955851342545, t_lead: 0.020002115972493743, t_lag: 5.970235172668112, pole_damping: 1.4086619076104636,
        washout: 10.0}
    objective: [274.20132207957346, 0.9598378493816533]
    objective_full_models: 0.959914887322506
    evaluations: 2758
    converged: true
    model_set: [100 MW, 500 MW, 700 MW, 900 MW, CC, CP, motor at 41, outage 8-9, 'outage 1-2:1', outage 1-27]
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-2.6702374727322056, -10.416946637668175, -15.132118576175628, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [0.26137232336478045, -1.6066168120477773, 14.279733174166585, -0.19638100845265327, -0.009638100845265327]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [-0.943678494933784]
    - [0.0]
    C:
    - [0.02312186154155631, -0.14212664524032365, 1.2632324993440323, 0.1716465900519629, -0.000852618327751417]
    D:
    - [-0.08348092567226788]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 1.286; plant 128 -> 10
      states; controller 14 -> 3 (matchdc); gain x2.233; target mode 1; then retuned over the model set: gain x1.961, lead-lag
      (1 + 0.468 s)/(1 + 10.4 s), washout 10 s, damping of its complex poles x0.761'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-1.1249713669468964, -7.144299478444052, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.024335767594868933, -0.10497903736762344, -0.18104694497698276, -0.008104694497698276]
    - [0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.01469476265361025]
    - [0.0]
    C:
    - [0.0024744889477060867, -0.01067438973084948, 5.065420115401777, -0.0008240946944002375]
    D:
    - [0.0014941804335438125]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 3.583; plant 131 -> 10
      states; controller 14 -> 2 (matchdc); gain x0.2506; target mode 2; then retuned over the model set: gain x62.73, lead-lag
      (1 + 0.02 s)/(1 + 12.3 s), washout 10 s, damping of its complex poles x2.07'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-0.600235627746282, -0.17284707861214318, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.12577391318873765, -0.049065261002510796, -0.2674975894715212, -0.01674975894715212]
    - [0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.07732906611315249]
    - [0.0]
    C:
    - [0.004139629542824042, -0.0016148977067094515, 1.6366847063845515, -0.000551289176069152]
    D:
    - [0.0025451516811807674]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 4.35; plant 133 -> 10 states;
      controller 14 -> 2 (truncate); gain x1.119; target mode 3; then retuned over the model set: gain x9.824, lead-lag (1
      + 0.02 s)/(1 + 5.97 s), washout 10 s, damping of its complex poles x1.41'
