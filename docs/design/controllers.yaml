# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-13T14:24:24Z'
provenance:
  method: interarea sequential decentralized LMI mixed-sensitivity H-infinity design (Chaudhuri et al. 2003, with an input-disturbance
    channel)
  input_hash: 3a8dfbf2c64e33f02a45bfc3bfd76bfdaa9f7721152ebaf4351d480059df6413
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
    retune: false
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
  retune: null
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-1.7225860736711838, 1.5798967827733896, 0.0199403375200432]
    - [0.0, -0.622649868072163, 3.149900988477144]
    - [0.0, -2.665748132229359, -0.622649868072163]
    B:
    - [-1.291001866051504]
    - [0.6653900826122429]
    - [-1.4718918420959013]
    C:
    - [-0.8533162218196798, -0.06681242211919099, 0.3498353878852234]
    D:
    - [-0.9436784949337839]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 1.286; plant 128 -> 10
      states; controller 14 -> 3 (matchdc); gain x2.233; target mode 1'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-0.27163955765242753, -2.82925996958815]
    - [2.4990674258158334, -0.27163955765242753]
    B:
    - [0.037678155913973076]
    - [0.10722183028590829]
    C:
    - [0.42440391650366893, 0.1575503811921693]
    D:
    - [0.01469476265361021]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 3.583; plant 131 -> 10
      states; controller 14 -> 2 (matchdc); gain x0.2506; target mode 2'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-0.2130516998093856, -0.5828922615777797]
    - [0.21866142376890552, -0.2130516998093856]
    B:
    - [-0.1955528653668353]
    - [-0.4066301354401091]
    C:
    - [-0.36249126291395634, -0.16809671659674838]
    D:
    - [0.07732906611315243]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 4.35; plant 133 -> 10 states;
      controller 14 -> 2 (truncate); gain x1.119; target mode 3'
