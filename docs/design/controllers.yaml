# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-13T17:12:30Z'
provenance:
  method: interarea sequential decentralized LMI mixed-sensitivity H-infinity design (Chaudhuri et al. 2003, with an input-disturbance
    channel)
  input_hash: 40fde3b65652fb0f847d39770dcad1ca1a6f16e623c5e3430113d68cb711d07f
  case_sha256: 21aaeef269cc21e935ddc1366c820e48d84bade921571aa479c81d3f992e9b2a
  plant_source_hash: d8695fe6ab5cfa2dfc877f384a8c5b64d30a06d0da6d31c656e9128fe8b2238d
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
      zeta_floor: 0.11
      floor_weight: 10.0
      band_hz: [0.02, 1.0]
      sigma_min: 0.05
      sigma_osc: 0.1
      stability_weight: 100.0
      sampled_fast_max: 0.9
      washout: 10.0
      lead_lag_range: [0.02, 30.0]
      gain_range: [0.001, 10000.0]
      max_evaluations: 2500
      starts:
      - [1.0, 1.0, 1.0]
      - [10.0, 0.1, 10.0]
      - [1.0, 1.0, 0.1]
      probe_evaluations: 300
      xtol: 0.001
      ftol: 0.003
      j_met: 1.0e-06
      step_size: 0.01
      model_order: 50
      effort_weight: 100.0
      limit_margin: 0.02
      transient_horizon: 8.0
    parameters:
      csc: {gain: 2.842578144595758, t_lead: 0.09950223491807263, t_lag: 9.231323440921225, washout: 10.0}
      svc: {gain: 28.508008038221302, t_lead: 0.1066609414100505, t_lag: 10.777871206818176, washout: 10.0}
      cps: {gain: 9.274707558953912, t_lead: 0.020000899258610656, t_lag: 10.109361259801348, washout: 10.0}
    objective: [216.67205283065687, 1.779095873642335]
    objective_full_models: 1.7790989775700976
    evaluations: 1067
    converged: true
    model_set: [100 MW, 500 MW, 700 MW, 900 MW, CC, CP, motor at 41, outage 8-9, 'outage 1-2:1', outage 1-27]
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-1.7225860736711838, 1.5798967827733896, 0.0199403375200432, 0.0, 0.0]
    - [0.0, -0.622649868072163, 3.149900988477144, 0.0, 0.0]
    - [0.0, -2.665748132229359, -0.622649868072163, 0.0, 0.0]
    - [-0.8533162218196798, -0.06681242211919099, 0.3498353878852234, -0.1, 0.0]
    - [-2.4256180425736478, -0.1899195309035185, 0.9944344278087156, -0.2842578144595758, -0.10832682945189999]
    B:
    - [-1.291001866051504]
    - [0.6653900826122429]
    - [-1.4718918420959013]
    - [-0.9436784949337839]
    - [-2.682479865223793]
    C:
    - [-0.02614515869130819, -0.002047097352880338, 0.010718771656057105, -0.0030639472241080993, 0.10715920037888191]
    D:
    - [-0.02891381105002876]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 1.286; plant 128 -> 10
      states; controller 14 -> 3 (matchdc); gain x2.233; target mode 1; then retuned over the model set: gain x2.843, lead-lag
      (1 + 0.0995 s)/(1 + 9.23 s), washout 10 s'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-0.27163955765242753, -2.82925996958815, 0.0, 0.0]
    - [2.4990674258158334, -0.27163955765242753, 0.0, 0.0]
    - [0.42440391650366893, 0.1575503811921693, -0.1, 0.0]
    - [1.2098910263139195, 0.4491447533451193, -0.28508008038221305, -0.09278270085166646]
    B:
    - [0.037678155913973076]
    - [0.10722183028590829]
    - [0.01469476265361021]
    - [0.0418918411848874]
    C:
    - [0.11973432730257333, 0.04444866829626751, -0.028212352112339245, 0.9186449631669803]
    D:
    - [0.0041457381819090386]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 3.583; plant 131 -> 10
      states; controller 14 -> 2 (matchdc); gain x0.2506; target mode 2; then retuned over the model set: gain x28.51, lead-lag
      (1 + 0.107 s)/(1 + 10.8 s), washout 10 s'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-0.2130516998093856, -0.5828922615777797, 0.0, 0.0]
    - [0.21866142376890552, -0.2130516998093856, 0.0, 0.0]
    - [-0.36249126291395634, -0.16809671659674838, -0.1, 0.0]
    - [-3.3620004562028205, -1.5590478880551957, -0.9274707558953912, -0.09891821790723604]
    B:
    - [-0.1955528653668353]
    - [-0.4066301354401091]
    - [0.07732906611315243]
    - [0.7172044740065017]
    C:
    - [-0.006651560934843575, -0.0030845034564482873, -0.0018349575880460434, 0.09872251283147908]
    D:
    - [0.001418955566408432]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 4.35; plant 133 -> 10 states;
      controller 14 -> 2 (truncate); gain x1.119; target mode 3; then retuned over the model set: gain x9.275, lead-lag (1
      + 0.02 s)/(1 + 10.1 s), washout 10 s'
