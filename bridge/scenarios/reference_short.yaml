# The scenario of the committed reference recording (recordings/reference_short.mcap),
# used by the replay tests: the paper's disturbance, shortened to 2 s, with only the
# controller inputs recorded besides the commands. Regenerate with
#   interarea run bridge/scenarios/reference_short.yaml -o recordings/reference_short.mcap
format: interarea-scenario
version: 1
name: reference_short
description: 700 MW base case, 80 ms fault at bus 1 at t = 0.5 s, line_1_2_1 opened, 2 s, three placeholder controllers
operating_point: {tie_flow_mw: 700}
step_size: 0.01
duration: 2.0
mode: lockstep
devices: [csc, svc, cps]
controllers: placeholder
command_timeout: 2.0
on_timeout: hold
events:
  - {time: 0.5, action: fault_on, bus: 1}
  - {time: 0.58, action: fault_off}
  - {time: 0.58, action: open, line: line_1_2_1}
record: []
