# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-25T02:28:26Z'
provenance:
  method: interarea sequential decentralized Riccati central-controller mixed-sensitivity H-infinity design (Chaudhuri et
    al. 2003, with an input-disturbance channel)
  input_hash: ca6b274b65142142716d950611d3389841f6b882f64781e0b14dfc50c511b449
  case_sha256: ca49ca0af181987476c1e3626eb0028fc9c46da88db82c4fb22c68a04a981ca3
  plant_source_hash: 022e0bea82d62c760ab2cfb7ba6a6666383566aa902a6245dca387443e8c10db
  operating_point:
    nets_to_nyps_mw: 700.0
    dispatch_scale: 1.119484289962664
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
  gamma: {csc: 3.010279641278492, svc: 4.75664855542227, cps: 10.487943703516265}
  orders:
    csc: {plant: 10, lmi_controller: 14, controller: 3}
    svc: {plant: 10, lmi_controller: 14, controller: 2}
    cps: {plant: 10, lmi_controller: 14, controller: 3}
  gains: {csc: 2.811706625951745, svc: 0.3154786722400966, cps: 0.07062687723113768}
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
      csc: {gain: 1.3820147433857073, t_lead: 1.7446445709574614, t_lag: 11.58662119163794, pole_damping: 1.1657208363499936,
        washout: 10.0}
      svc: {gain: 44.20851260722387, t_lead: 0.020000899168810742, t_lag: 7.766302753114713, pole_damping: 2.4617182373713,
        washout: 10.0}
      cps: {gain: 157.54904283940132, t_lead: 0.05441215896014615, t_lag: 8.203075093792528, pole_damping: 1.7690196022956193,
        washout: 10.0}
    objective: [467.1311614205856, 1.171567884100748]
    objective_full_models: 1.1716273817732807
    evaluations: 2731
    converged: true
    model_set: [100 MW, 500 MW, 700 MW, 900 MW, CC, CP, motor at 41, outage 8-9, 'outage 1-2:1', outage 1-27]
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-1.0773680034711497, -8.626299548721963, -1.9395076163441813, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [-0.628611204465372, -0.4302066670496505, 1.4358750300396501, -0.18630643769744534, -0.008630643769744536]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [-0.21783326577329998]
    - [0.0]
    C:
    - [-0.13081120569626856, -0.08952410077259129, 0.29879923007162895, 0.08050722535688606, -0.0017959987181829862]
    D:
    - [-0.04533013718836883]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      3.01; plant 128 -> 10 states; controller 14 -> 3 (truncate); gain x2.812; target mode 1; then retuned over the model
      set: gain x1.382, lead-lag (1 + 1.74 s)/(1 + 11.6 s), washout 10 s, damping of its complex poles x1.17'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-1.3091160995953843, -6.8193594930423735, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0]
    - [0.029968830390354837, -0.10316481960009105, -0.22876139802803144, -0.012876139802803143]
    - [0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.015128289221666313]
    - [0.0]
    C:
    - [0.003412014758314477, -0.011745533023125549, 5.666304918788355, -0.0014659757643202638]
    D:
    - [0.0017223877415312144]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      4.757; plant 131 -> 10 states; controller 14 -> 2 (matchdc); gain x0.3155; target mode 2; then retuned over the model
      set: gain x44.21, lead-lag (1 + 0.02 s)/(1 + 7.77 s), washout 10 s, damping of its complex poles x2.46'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-2.7417584662769006, -1.0456420160602375, -0.2801034649038302, 0.0, 0.0]
    - [1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0]
    - [0.028583447039111344, -0.0033818095751661816, -0.00032965309589271804, -0.22190550355399344, -0.012190550355399343]
    - [0.0, 0.0, 0.0, 1.0, 0.0]
    B:
    - [1.0]
    - [0.0]
    - [0.0]
    - [0.001176931461445041]
    - [0.0]
    C:
    - [0.02987099172683264, -0.0035341435797889356, -0.0003445023578388638, 18.974194139083, -0.012739675110332378]
    D:
    - [0.0012299464756566627]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      10.49; plant 133 -> 10 states; controller 14 -> 3 (matchdc); gain x0.07063; target mode 3; then retuned over the model
      set: gain x157.5, lead-lag (1 + 0.0544 s)/(1 + 8.2 s), washout 10 s, damping of its complex poles x1.77'
