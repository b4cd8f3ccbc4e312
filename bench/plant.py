"""Benchmark of the plant FMU: 30 s of the paper's fault scenario, co-simulation vs Model Exchange + CVode.

Both run the same FMU in one process: co-simulation (the FMU's own fixed-step
RK4 at its default 5 ms step, driven by fmpy's low-level API at a 10 ms
communication step, reading the three controller signals and a tie flow
every step, as the bridge does) and Model Exchange integrated by fmpy's
CVode (BDF, rtol 1e-6, the Python callbacks of fmpy included). Prints the
real-time factor (simulated s per wall-clock s) of each and their ratio;
also the CPU-time factor, which is what the machine's other load does not
change.

    python bench/plant.py               # the benchmark
    python bench/plant.py --step-study  # the step-halving study of docs/plant.md
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FAULT = {"sched.fault_bus": 1, "sched.fault_start": 1.0, "sched.fault_duration": 0.08,
         "sched.trip_line": "line_1_2_1", "sched.trip_time": 1.08}
T_END = 30.0


def build(tmp: Path) -> str:
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.plant_fmu.builder import build_fmu

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700))
    return str(build_fmu(op, tmp / "NetsNyps68.fmu"))


def run_cs(path: str, comm_step: float = 0.01, step_size: float | None = None) -> tuple[float, float, float]:
    """30 s in co-simulation; returns (wall s, cpu s, final G1 angle)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="NetsNyps68",
                    instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["sched.fault_bus"]], [1])
    fmu.setString([vr["sched.trip_line"]], ["line_1_2_1"])
    if step_size:
        fmu.setReal([vr["solver.step_size"]], [step_size])
    fmu.exitInitializationMode()
    signals = [vr[n] for n in ("line_50_51.P", "line_52_68.P", "line_37_65.P", "line_8_9.P")]
    n = int(round(T_END / comm_step))
    w0, c0 = time.perf_counter(), time.process_time()
    for i in range(n):
        fmu.doStep(i * comm_step, comm_step)
        fmu.getReal(signals)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    d = fmu.getReal([vr["G1.delta"]])[0]
    fmu.terminate()
    fmu.freeInstance()
    return wall, cpu, d


def run_me(path: str, rtol: float = 1e-6) -> tuple[float, float, float]:
    from fmpy import simulate_fmu

    w0, c0 = time.perf_counter(), time.process_time()
    r = simulate_fmu(path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol,
                     stop_time=T_END, output_interval=0.01, start_values=FAULT, output=["G1.delta"])
    return time.perf_counter() - w0, time.process_time() - c0, float(r["G1.delta"][-1])


def step_study(path: str) -> None:
    """Max deviations of the 20 s fault scenario at several steps from the finest and from CVode."""
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(path)
    angles = [v.name for v in md.modelVariables if v.name.startswith("G") and v.name.endswith(".delta")]
    ties = ["line_1_2_2.P", "line_1_27.P", "line_8_9.P"]
    outs = angles + ties + ["svc.B"]

    def post(r):
        t = np.round(r["time"], 9)
        return r[np.r_[t[1:] != t[:-1], True]]

    runs = {}
    # From the FMU's largest step (10 ms, solver.step_size's max) down; the FMU refuses a larger one.
    for h in (0.01, 0.005, 0.0025, 0.00125):
        try:
            runs[h] = post(simulate_fmu(path, fmi_type="CoSimulation", stop_time=20.0, output_interval=0.02,
                                        start_values=dict(FAULT, **{"solver.step_size": h}), output=outs))
        except Exception as exc:  # noqa: BLE001 - an unstable or refused step shows as a failed run
            print(f"h = {h * 1e3:g} ms: run failed ({exc})", file=sys.stderr)
    me = post(simulate_fmu(path, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8,
                           stop_time=20.0, output_interval=0.02, start_values=FAULT, output=outs))
    ref = runs[0.00125]
    print("| step | max angle diff vs 1.25 ms (deg) | tie P vs 1.25 ms (pu) | SVC B vs 1.25 ms (pu) "
          "| angle vs CVode 1e-8 (deg) | tie P vs CVode (pu) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for h, r in runs.items():
        if h == 0.00125:
            continue
        da = max(np.max(np.abs(r[n] - ref[n])) for n in angles) * 180 / math.pi
        dp = max(np.max(np.abs(r[n] - ref[n])) for n in ties)
        db = np.max(np.abs(r["svc.B"] - ref["svc.B"]))
        ma = max(np.max(np.abs(r[n] - me[n])) for n in angles) * 180 / math.pi
        mp = max(np.max(np.abs(r[n] - me[n])) for n in ties)
        print(f"| {h * 1e3:g} ms | {da:.2e} | {dp:.2e} | {db:.2e} | {ma:.2e} | {mp:.2e} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step-study", action="store_true", help="print the step-halving table instead")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = build(Path(tmp))
        if args.step_study:
            step_study(path)
            return 0
        run_cs(path)                       # warm-up (library load, page cache)
        cs = min((run_cs(path) for _ in range(3)), key=lambda r: r[0])
        cs1 = min((run_cs(path, comm_step=1.0) for _ in range(3)), key=lambda r: r[0])
        me = run_me(path)
    print("plant FMU, 30 s fault scenario (bolted fault at bus 1 for 80 ms, then line 1-2:1 opens)")
    print(f"  co-simulation, RK4 5 ms, 10 ms communication: wall {cs[0]:.3f} s  -> {T_END / cs[0]:7.0f}x real time"
          f"  (CPU {cs[1]:.3f} s -> {T_END / cs[1]:.0f}x)")
    print(f"  co-simulation, RK4 5 ms, 1 s communication:  wall {cs1[0]:.3f} s  -> {T_END / cs1[0]:7.0f}x real time"
          f"  (CPU {cs1[1]:.3f} s -> {T_END / cs1[1]:.0f}x)")
    print(f"  model exchange + fmpy CVode rtol 1e-6:       wall {me[0]:.3f} s  -> {T_END / me[0]:7.1f}x real time"
          f"  (CPU {me[1]:.3f} s -> {T_END / me[1]:.1f}x)")
    print(f"  ratio CS / ME+CVode speed: {me[0] / cs[0]:.1f} at 10 ms communication, "
          f"{me[0] / cs1[0]:.1f} at 1 s (wall)")
    print(f"  final G1 angle rel. G13: CS {math.degrees(cs[2]):.4f} deg, ME {math.degrees(me[2]):.4f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
