# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-24T21:23:02Z'
provenance:
  method: 'interarea NPCC study: sequential decentralized Riccati central-controller mixed-sensitivity H-infinity design (Chaudhuri
    et al. 2003, with an input-disturbance channel), no retuning'
  case: NPCC 140-bus, 48-machine system
  case_sha256: 45576a79a9e1d665eaba9921ec1d07ac2b6e1dd534de317ed735a982336a603b
  case_notes: [load model ci, 'NPCC study: KE = 0.2 for the exciters of machines 3 and 4 (bus 23)']
  post_fault_outage: 54-102:1
  reference_machine: G27
  options:
    sequence: [csc, svc, cps]
    signals: {csc: line_54_52.P, svc: line_35_73.P, cps: line_37_39.P}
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
    synthesis: riccati
  gamma: {csc: 0.8246900435145311, svc: 5.765518725980632, cps: 6.140431110026918}
  orders:
    csc: {plant: 10, lmi_controller: 15, controller: 4}
    svc: {plant: 10, lmi_controller: 15, controller: 7}
    cps: {plant: 10, lmi_controller: 15, controller: 4}
  gains: {csc: 0.2811706625951745, svc: 0.49999999999999994, cps: 1.11936056928417}
  project_version: 0.1.0
controllers:
  csc:
    input: line_54_52.P
    output: csc.u_ss
    A:
    - [-112.18733671774316, -40.57597232305805, -11.22090641883895, 12.609468783511096]
    - [264.77382670691367, -112.18733671774316, 11.404380989375985, -12.728091251561679]
    - [0.0, 0.0, -0.8483105637236867, -8.899812920817405]
    - [0.0, 0.0, 10.583210886365862, -0.8483105637236867]
    B:
    - [13.17152842201739]
    - [-12.66841171181245]
    - [0.3291015092890963]
    - [-0.4677103038687732]
    C:
    - [45.23782278999469, -46.67838749201308, 1.1746088143324451, -1.3954157047527833]
    D:
    - [0.2628979128761205]
    input_bias: first
    limits: {min: -0.3, max: 0.3}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      0.8247; plant 338 -> 10 states; controller 15 -> 4 (matchdc); gain x0.2812; target mode 7'
  svc:
    input: line_35_73.P
    output: svc.u_ss
    A:
    - [-7.991392463997819, -62.54865401862109, 116.66487893491333, 0.17838787576657283, 0.11634918804727898, -5.858103831834053,
      20.42488778620294]
    - [62.548654018612105, -7.438764655922649, 33.757739963883935, 0.8204118220834831, 0.31643586402417107, -2.8648120286690597,
      14.783562906984336]
    - [-116.6648789348704, 33.75773996389136, -158.05352278534502, -19.38970096990092, -2.704610099282598, 13.930606166926092,
      -75.30386109227197]
    - [0.17838787576712475, -0.8204118220834409, 19.389700969900694, -0.0044705232212143365, -0.003080246349087852, 0.4186868575568997,
      -0.8730032321451905]
    - [0.116349188047952, -0.3164358640242622, 2.7046100992831676, -0.003080246349148129, -0.0021859723222500843, 6.552748045873103,
      -0.946076114370233]
    - [5.858103831829826, -2.864812028670555, 13.930606166929616, -0.4186868575568747, -6.552748045873156, -1.290331089466849,
      7.460922722820172]
    - [-20.42488778617154, 14.783562907002466, -75.30386109233248, 0.8730032321449048, 0.9460761143704602, 7.460922722823165,
      -47.94214981664789]
    B:
    - [-1.8697125598942046]
    - [1.5951990693673426]
    - [-6.159303907625447]
    - [0.031368014834514825]
    - [0.018462660370416148]
    - [0.4449412215000851]
    - [-1.9542528611522516]
    C:
    - [3.7394251197894652, 3.190398138735635, -12.318607815254554, -0.06273602966899353, -0.03692532074075674, 0.8898824430004397,
      -3.908505722305678]
    D:
    - [-0.0034284437627230815]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      5.766; plant 342 -> 10 states; controller 15 -> 7 (matchdc); gain x0.5; target mode 6'
  cps:
    input: line_37_39.P
    output: cps.u_ss
    A:
    - [-1.296542531564856, 3.7788995313336717, 1.342417302394057, -1.4009545449334746]
    - [-1.220600332946458, -1.296542531564856, -1.3929924893000847, 1.3985665292439062]
    - [0.0, 0.0, -0.38177656712029095, -3.3850927486408318]
    - [0.0, 0.0, 4.125530162160447, -0.38177656712029095]
    B:
    - [-0.3493989728863498]
    - [0.27101906773451345]
    - [0.10205491595439144]
    - [-0.17633662974854716]
    C:
    - [0.21712437269417317, -0.292383415844768, -0.191545455468218, 0.13998047315467044]
    D:
    - [0.02092770563038861]
    input_bias: first
    limits: {min: -0.5235987755982988, max: 0.5235987755982988}
    sample_time: 0.01
    made_by: 'interarea design: Riccati central-controller S/KS H-infinity (paper''s weights, input disturbance 1), gamma
      6.14; plant 349 -> 10 states; controller 15 -> 4 (matchdc); gain x1.119; target mode 4'
