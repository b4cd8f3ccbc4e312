"""Co-simulation benchmark: ROS 2 lockstep and real time against the same run without ROS.

One run, three measurements on the paper's scenario (700 MW, fault at bus 1,
line_1_2_1 opened) with the three controller nodes:

1. the in-process reference (same FMU, same discretized controllers, same
   recorder; no ROS) -- the peer;
2. 30 s lockstep through ROS 2 at a 10 ms step: per-step round trip
   (measurements out -> all three commands in) median and p99, and the
   real-time factor of both runs (goal: lockstep >= 10x faster than real time);
3. 60 s in real-time mode at 100 Hz: p99 step jitter (start of a step minus
   its wall-clock deadline; goal < 2 ms) and missed deadlines (a step that
   finished after the next step's deadline; goal 0).

With ``--rt-priority N`` the real-time run is repeated with real-time
scheduling (``interarea run --rt-priority``: SCHED_FIFO, locked memory, the
garbage collector frozen); with ``--netns`` the ROS runs are repeated with the
bridge and each node in a network namespace of its own (``--netns``; needs
root), beside the loopback figures.

Usage: ``python bench/cosim.py [--lockstep-s 30] [--realtime-s 60] [--rt-priority 50] [--netns]``.
Prints a table; the numbers depend on the machine's load (2 shared cores here).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lockstep-s", type=float, default=30.0)
    ap.add_argument("--realtime-s", type=float, default=60.0, help="length of the real-time run, s (0: none)")
    ap.add_argument("--step", type=float, default=0.01)
    ap.add_argument("--rt-priority", type=int, default=None, metavar="N",
                    help="also the real-time run with SCHED_FIFO priority N, locked memory, no GC")
    ap.add_argument("--netns", action="store_true", help="also the ROS runs with every process on a host of its own")
    args = ap.parse_args(argv)
    if args.lockstep_s <= 0 or args.realtime_s < 0 or args.step <= 0:
        ap.error("--lockstep-s and --step must be positive, --realtime-s at least 0")
    if args.realtime_s == 0 and (args.netns or args.rt_priority is not None):
        ap.error("--netns and --rt-priority compare real-time runs: give --realtime-s > 0")

    from interarea.bridge.plant import FmuPlant, ensure_fmu
    from interarea.bridge.run import run_scenario
    from interarea.bridge.scenario import load_scenario
    from interarea.wire.rosenv import choose_domain_id

    base = load_scenario()
    step_ns = int(round(args.step * 1e9))
    lock = base.with_changes(duration_ns=int(args.lockstep_s * 1e9), step_ns=step_ns, mode="lockstep",
                             realtime_factor=None)
    rt = base.with_changes(duration_ns=int(args.realtime_s * 1e9), step_ns=step_ns, mode="realtime",
                           realtime_factor=1.0)
    domain = choose_domain_id(int(os.environ["ROS_DOMAIN_ID"]) if "ROS_DOMAIN_ID" in os.environ
                              else 1 + os.getpid() % 100)
    quiet = lambda line: None  # noqa: E731
    print(f"cosim benchmark: {base.name}, h = {args.step:g} s, devices csc,svc,cps, ROS_DOMAIN_ID {domain}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    fmu = ensure_fmu(lock, progress=quiet)

    # The FMU alone (no controllers, no recording): what any co-simulation pays.
    plant = FmuPlant(fmu)
    n = int(round(args.lockstep_s / args.step))
    t0 = time.perf_counter()
    for k in range(n):
        plant.do_step(k * args.step, args.step)
    fmu_only = time.perf_counter() - t0
    plant.close()

    with tempfile.TemporaryDirectory(prefix="interarea-bench-") as tmp:
        tmp = Path(tmp)
        ref, _ = run_scenario(lock, out_path=tmp / "ref.mcap", link="local", log=quiet)
        ros, _ = run_scenario(lock, out_path=tmp / "ros.mcap", link="ros", domain_id=domain, log=quiet)
        size = (tmp / "ros.mcap").stat().st_size
        real = (run_scenario(rt, out_path=tmp / "rt.mcap", link="ros", domain_id=domain, log=quiet)[0]
                if args.realtime_s > 0 else None)
        variants = []       # (label, lockstep run_result or None, real-time run_result)
        # Each variant in a process of its own (`interarea run`): a run in network namespaces must be its
        # process's first ROS 2 run, and real-time scheduling is then the run's alone.
        fifo = ["--rt-priority", str(args.rt_priority)] if args.rt_priority is not None else None
        if fifo:
            variants.append((f"loopback, SCHED_FIFO {args.rt_priority}", None,
                             _cli_run(tmp / "rt_fifo.mcap", domain, args.realtime_s, args.step, "realtime", fifo)))
        if args.netns:
            variants.append(("4 namespaces",
                             _cli_run(tmp / "ns.mcap", domain, args.lockstep_s, args.step, "lockstep", ["--netns"]),
                             _cli_run(tmp / "ns_rt.mcap", domain, args.realtime_s, args.step, "realtime", ["--netns"])))
            if fifo:
                variants.append((f"4 namespaces, SCHED_FIFO {args.rt_priority}", None,
                                 _cli_run(tmp / "ns_rt_fifo.mcap", domain, args.realtime_s, args.step, "realtime",
                                          ["--netns", *fifo])))

    def ms(x):
        return f"{x * 1e3:.3f}"

    rows = [
        ("FMU alone, 30 s (no controllers, no recording)", f"{args.lockstep_s / fmu_only:.1f}x", "", ""),
        ("in-process reference (no ROS), 30 s", f"{ref.realtime_factor:.1f}x",
         ms(np.median(ref.roundtrip_s)), ms(np.percentile(ref.roundtrip_s, 99))),
        ("ROS 2 lockstep, 3 nodes, 30 s", f"{ros.realtime_factor:.1f}x",
         ms(np.median(ros.roundtrip_s)), ms(np.percentile(ros.roundtrip_s, 99))),
    ]
    print(f"\n{'run':<50} {'real-time factor':>17} {'round trip median ms':>21} {'p99 ms':>8}")
    for r in rows:
        print(f"{r[0]:<50} {r[1]:>17} {r[2]:>21} {r[3]:>8}")
    print(f"\nROS lockstep / in-process reference wall time: {ros.wall_s / ref.wall_s:.2f}x "
          f"(lockstep {ros.wall_s:.2f} s, reference {ref.wall_s:.2f} s for {args.lockstep_s:g} s simulated)")
    goal = "met" if ros.realtime_factor >= 10 else "NOT met"
    print(f"goal lockstep >= 10x faster than real time: {goal} ({ros.realtime_factor:.1f}x); "
          f"faults {len(ros.faults)}; recording {size / 1e6:.2f} MB")
    if real is None:
        return 0
    lat = np.abs(real.lateness_s)
    jit99 = float(np.percentile(lat, 99))
    print(f"\nreal time, 100 Hz, {args.realtime_s:g} s: step jitter median {ms(np.median(lat))} ms, "
          f"p99 {ms(jit99)} ms, max {ms(lat.max())} ms; missed deadlines {real.missed_deadlines} of "
          f"{real.steps}; command age max {real.max_age_steps} steps; faults {len(real.faults)}")
    print(f"goal p99 jitter < 2 ms: {'met' if jit99 < 2e-3 else 'NOT met'}; "
          f"goal no missed deadline: {'met' if real.missed_deadlines == 0 else 'NOT met'}")
    if variants:
        print(f"\n{'variant':<34} {'lockstep x real time':>21} {'rt jitter p99 ms':>17} {'max ms':>8} "
              f"{'missed':>7}")
        print(f"{'loopback':<34} {ros.realtime_factor:>20.1f}x {ms(jit99):>17} {ms(lat.max()):>8} "
              f"{real.missed_deadlines:>7}")
        for label, lk, r in variants:
            lx = f"{float(lk['realtime_factor']):.1f}x" if lk is not None else "-"
            print(f"{label:<34} {lx:>21} {float(r['jitter_ms_p99']):>17.3f} {float(r['jitter_ms_max']):>8.3f} "
                  f"{r['missed_deadlines']:>7}")
    return 0


def _cli_run(out: Path, domain: int, seconds: float, step: float, mode: str, extra: list) -> dict:
    """``interarea run`` of the paper's scenario in a child process; its recording's ``run_result``."""
    import subprocess

    from interarea.bridge.recording import read_recording

    cmd = [sys.executable, "-m", "interarea", "run", "-o", str(out), "--domain-id", str(domain), "--no-progress",
           "--duration", f"{seconds:g}", "--step-size", f"{step:g}", "--mode", mode, *extra]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip().splitlines()[-1:]}")
    return read_recording(out).metadata["run_result"]


if __name__ == "__main__":
    sys.exit(main())
