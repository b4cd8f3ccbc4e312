# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-13T16:25:23Z'
provenance:
  method: interarea sequential decentralized LMI mixed-sensitivity H-infinity design (Chaudhuri et al. 2003, with an input-disturbance
    channel)
  input_hash: dc38d1a2e0224c6f1763dfa52992158a650cefbacd8155feea0bba09cfd0ff9d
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
    parameters:
      csc: {gain: 4.271933847498436, t_lead: 0.10548316791714177, t_lag: 9.323887780563869, washout: 10.0}
      svc: {gain: 192.14585701472626, t_lead: 0.02000089918889569, t_lag: 8.816929301483766, washout: 10.0}
      cps: {gain: 9.151958654968753, t_lead: 0.020549078140529413, t_lag: 10.008813034775683, washout: 10.0}
    objective: [4.0767453541286605, 0.9982585978711271]
    objective_full_models: 0.9982514823909622
    evaluations: 1239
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
    - [-3.6453104506109733, -0.28541824748432515, 1.49447363455963, -0.4271933847498436, -0.10725139807930252]
    B:
    - [-1.291001866051504]
    - [0.6653900826122429]
    - [-1.4718918420959013]
    - [-0.9436784949337839]
    - [-4.031332103664012]
    C:
    - [-0.041240189009294895, -0.0032289986360372804, 0.016907304876685368, -0.00483293156215301, 0.10603803971429407]
    D:
    - [-0.045607335826905335]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 1.286; plant 128 -> 10
      states; controller 14 -> 3 (matchdc); gain x2.233; target mode 1; then retuned over the model set: gain x4.272, lead-lag
      (1 + 0.105 s)/(1 + 9.32 s), washout 10 s'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-0.27163955765242753, -2.82925996958815, 0.0, 0.0]
    - [2.4990674258158334, -0.27163955765242753, 0.0, 0.0]
    - [0.42440391650366893, 0.1575503811921693, -0.1, 0.0]
    - [81.54745425700379, 30.272653017166178, -19.21458570147263, -0.11341817154320541]
    B:
    - [0.037678155913973076]
    - [0.10722183028590829]
    - [0.01469476265361021]
    - [2.823537763705927]
    C:
    - [0.1849875796816174, 0.06867246639653397, -0.0435876231316584, 0.11316088634360165]
    D:
    - [0.006405097765547303]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 3.583; plant 131 -> 10
      states; controller 14 -> 2 (matchdc); gain x0.2506; target mode 2; then retuned over the model set: gain x192.1, lead-lag
      (1 + 0.02 s)/(1 + 8.82 s), washout 10 s'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-0.2130516998093856, -0.5828922615777797, 0.0, 0.0]
    - [0.21866142376890552, -0.2130516998093856, 0.0, 0.0]
    - [-0.36249126291395634, -0.16809671659674838, -0.1, 0.0]
    - [-3.3175050509759365, -1.538414200329441, -0.9151958654968754, -0.09991194725343493]
    B:
    - [-0.1955528653668353]
    - [-0.4066301354401091]
    - [0.07732906611315243]
    - [0.7077124158949164]
    C:
    - [-0.006811164349582977, -0.0031585157505920245, -0.0018789871774646681, 0.09970681819326067]
    D:
    - [0.00145300323671931]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 4.35; plant 133 -> 10 states;
      controller 14 -> 2 (truncate); gain x1.119; target mode 3; then retuned over the model set: gain x9.152, lead-lag (1
      + 0.0205 s)/(1 + 10 s), washout 10 s'
