# PLACEHOLDER controllers: a washout and a lead-lag per device, NOT a design.
# They stand in until the H-infinity design (issue 7) writes a real controller
# file in this format; gains are small and signs arbitrary, so expect no
# damping improvement from them. Each entry:
#   K * Tw s/(1 + Tw s) * (1 + T1 s)/(1 + T2 s),  Tw = 10 s, T1 = 0.2 s, T2 = 0.05 s
# realized as x1' = (e - x1)/Tw, x2' = (e - x1 - x2)/T2,
#            u = K [(T1/T2)(e - x1) + (1 - T1/T2) x2],  e = y - input_bias.
# Poles -0.1 and -20 rad/s: |p| h = 0.2 at a 10 ms step.
format: interarea-controllers
version: 1
created: "2026-12-13T00:00:00Z"
provenance:
  method: PLACEHOLDER washout + lead-lag (not a designed controller)
  case_hash: null
  fmu_hash: null
  weights: null
  gamma: null
  orders: {csc: 2, svc: 2, cps: 2}
controllers:
  csc:
    input: line_50_51.P
    output: csc.u_ss
    A: [[-0.1, 0.0], [-20.0, -20.0]]
    B: [[0.1], [20.0]]
    C: [[-0.08, -0.06]]
    D: [[0.08]]
    input_bias: first
    limits: {min: -0.1, max: 0.1}
    sample_time: 0.01
    made_by: "PLACEHOLDER: washout Tw = 10 s, lead-lag 0.2/0.05 s, K = 0.02"
  svc:
    input: line_52_68.P
    output: svc.u_ss
    A: [[-0.1, 0.0], [-20.0, -20.0]]
    B: [[0.1], [20.0]]
    C: [[-0.04, -0.03]]
    D: [[0.04]]
    input_bias: first
    limits: {min: -0.05, max: 0.05}
    sample_time: 0.01
    made_by: "PLACEHOLDER: washout Tw = 10 s, lead-lag 0.2/0.05 s, K = 0.01"
  cps:
    input: line_37_65.P
    output: cps.u_ss
    A: [[-0.1, 0.0], [-20.0, -20.0]]
    B: [[0.1], [20.0]]
    C: [[-0.08, -0.06]]
    D: [[0.08]]
    input_bias: first
    limits: {min: -0.1745, max: 0.1745}
    sample_time: 0.01
    made_by: "PLACEHOLDER: washout Tw = 10 s, lead-lag 0.2/0.05 s, K = 0.02"
