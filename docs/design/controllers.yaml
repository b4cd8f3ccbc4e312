# interarea controller file, written by `interarea design`: one decentralized
# damping controller per FACTS device (continuous-time state space, u = K (y - bias),
# positive feedback on the supplementary input). Regenerate, do not edit.
format: interarea-controllers
version: 1
created: '2026-12-13T13:05:18Z'
provenance:
  method: interarea sequential decentralized LMI mixed-sensitivity H-infinity design (Chaudhuri et al. 2003, with an input-disturbance
    channel)
  input_hash: 51c5d45755e0fe71abdc9b5bb71ca5aca0f996ffcf30dfa22cd7cc826fad0663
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
  weights:
    W1:
      num: [83.9025, 9661.5]
      den: [1.0, 156.0, 12504.0]
    W2:
      num: [0.08941125, 0.031357499999999996, 0.007966500000000001]
      den: [1.0, 0.004, 4.0e-06, 0.0]
  gamma: {csc: 1.2864102468633383, svc: 3.583138111117674, cps: 13.538651740233226}
  orders:
    csc: {plant: 10, lmi_controller: 14, controller: 3}
    svc: {plant: 10, lmi_controller: 14, controller: 2}
    cps: {plant: 10, lmi_controller: 14, controller: 2}
  gains: {csc: 2.233417960754816, svc: 0.2505936168136361, cps: 0.19905358527674863}
  project_version: 0.1.0
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A:
    - [-1.7228480257510506, 1.5810686545605124, 0.019465411631581803]
    - [0.0, -0.6230232022082789, 3.15079357007238]
    - [0.0, -2.6662619615961023, -0.6230232022082789]
    B:
    - [-1.2909662132069148]
    - [0.6657892073247187]
    - [-1.4725905477835415]
    C:
    - [-0.8535543217466719, -0.06638480255598221, 0.350062672618073]
    D:
    - [-0.9437667313305088]
    input_bias: first
    limits: {min: -0.3, max: 0.30000000000000004}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 1.286; plant 128 -> 10
      states; controller 14 -> 3 (matchdc); gain x2.233; target mode 1'
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A:
    - [-0.27163053722412905, -2.8292214218731124]
    - [2.4990724847306622, -0.27163053722412905]
    B:
    - [0.037672765067733115]
    - [0.10722195822149677]
    C:
    - [0.42439996599376867, 0.15754381660788894]
    D:
    - [0.014695089242972453]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 3.583; plant 131 -> 10
      states; controller 14 -> 2 (matchdc); gain x0.2506; target mode 2'
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A:
    - [-0.15472541812594598, -0.3431219068086459]
    - [0.5406939103141476, -0.15472541812594598]
    B:
    - [0.039479356707143386]
    - [-0.009801422501296356]
    C:
    - [0.049492707996436514, -0.19809003686121535]
    D:
    - [0.010503666129801898]
    input_bias: first
    limits: {min: -0.6981317007977318, max: 0.3490658503988659}
    sample_time: 0.01
    made_by: 'interarea design: LMI S/KS H-infinity (paper''s weights, input disturbance 1), gamma 13.54; plant 133 -> 10
      states; controller 14 -> 2 (truncate); gain x0.1991; target mode 3'
