# The NPCC study's fault through the controller nodes; written by `interarea npcc design`.
format: interarea-scenario
version: 1
name: npcc_fault
description: NPCC 140-bus, 60 ms three-phase fault at bus 54, line_54_102 opened
fmu: plant.fmu
controllers: controllers.yaml
step_size: 0.01
duration: 20.0
mode: lockstep
devices: [csc, svc, cps]
events:
  - {time: 1.0, action: fault_on, bus: 54}
  - {time: 1.06, action: fault_off}
  - {time: 1.06, action: open, line: line_54_102}
record: [G16.delta, G3.delta, G31.delta, G44.delta, cps.phi, csc.kc, line_35_73.P, line_37_39.P, line_54_103.P, line_54_52.P, svc.B]
