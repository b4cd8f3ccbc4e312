# The paper's run over impaired links (issue 15): every measurement and command link
# delayed 20 ms +- 5 ms (uniform) and losing 5 % of its messages, seed 1 (bridge/impair.py).
# Otherwise the paper's nonlinear test (Sec. VI, Figs. 10-11): 700 MW NETS->NYPS base case,
# an 80 ms three-phase bolted fault at bus 1 (the paper's bus 53) on the double
# tie 1-2, cleared by opening circuit line_1_2_1; 30 s with the CSC, SVC and CPS
# damping controllers in the loop.
format: interarea-scenario
version: 1
name: paper_fault_impaired
description: the paper's run with impaired links (issue 15) - 20 ms delay, 5 ms jitter and 5 % loss on every measurement and command link, seed 1
operating_point: {tie_flow_mw: 700}
step_size: 0.01
duration: 30.0
mode: lockstep
devices: [csc, svc, cps]
controllers: null
command_timeout: 2.0
on_timeout: hold
events:
  - {time: 1.0, action: fault_on, bus: 1}
  - {time: 1.08, action: fault_off}
  - {time: 1.08, action: open, line: line_1_2_1}
record: [G1.delta, G14.delta, G15.delta, G16.delta, line_1_2_2.P, line_1_27.P, line_8_9.P,
         csc.kc, svc.B, cps.phi]
links:
  seed: 1
  measurement: {delay: 0.02, jitter: 0.005, loss: 0.05}
  command: {delay: 0.02, jitter: 0.005, loss: 0.05}
