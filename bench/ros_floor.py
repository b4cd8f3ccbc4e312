"""The fastest lockstep any rclpy bridge and rclpy nodes can reach on this machine (issue 15's 30x bar).

The project's lockstep (``bench/cosim.py``) does, per step of 10 ms simulated
time, this exchange: the bridge publishes one measurement per device, each
device's node (a process of its own) takes it, computes and publishes one
command, and the bridge takes the three commands before it steps the FMU.
This benchmark does the same exchange and nothing else -- no FMU, no
controller, no recording, no ``/clock``, no tag, no checks: pre-encoded
messages of the project's types and sizes, published as raw bytes (rclpy's
cheapest publication), taken with the project's wait set
(:mod:`interarea.wire.waitset`, the cheapest take, ``bench/ros_hotpath.py``),
echoed as they came. What it measures is therefore a floor: the project's
own loop cannot be faster than this with rclpy nodes, as the mission asks for,
on the same machine and at the same load.

Variants, each in one run:

* ``3 topics``: the project's layout, one measurement topic per device;
* ``1 topic``: one measurement message that all nodes take (one publication per
  step instead of three);
* ``1 node``: one device only, the round trip of a single process pair;
* ``+ one FMU step``: the first two again with the plant's 10 ms step after each
  exchange, the one piece of the project's work that cannot overlap it (the step
  needs the commands): the least any lockstep loop of the project does.

The real-time factor is the 10 ms step over the wall time per step; the
project's figure in the same run (``interarea`` lockstep, the paper's fault,
30 s) is printed beside it, with its CPU per step (every process of the run).

Usage: ``python bench/ros_floor.py [--steps 3000] [--no-project]``.
Needs ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID``;
sets them when missing.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEP_S = 0.01
DEVICES = ("csc", "svc", "cps")
READY_TIMEOUT_S = 30.0


def _topics(variant: str, dev: str) -> tuple[str, str]:
    meas = "/floor/measurement" if variant == "1topic" else f"/floor/{dev}/measurement"
    return meas, f"/floor/{dev}/command"


def _message(n_values: int) -> bytes:
    """A Float64MultiArray of ``n_values`` doubles, CDR-encoded the way the project sends them."""
    from interarea.wire import cdr

    return cdr.cdr_float64_array("floor", [float(i) for i in range(n_values)])


def echo_main(variant: str, dev: str) -> int:
    """One node: take a measurement, publish the command; stop on a message whose first value is < 0."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from interarea.wire import cdr
    from interarea.wire.topics import reliable_qos
    from interarea.wire.waitset import SubscriptionWaiter

    rclpy.init()
    node = rclpy.create_node(f"floor_{dev}", start_parameter_services=False)
    meas, cmd = _topics(variant, dev)
    pub = node.create_publisher(Float64MultiArray, cmd, reliable_qos())
    sub = node.create_subscription(Float64MultiArray, meas, lambda _m: None, reliable_qos(), raw=True)
    waiter = SubscriptionWaiter(node, [sub])
    answer = _message(6)                 # a command: [k, t, u, flags, run, tag]
    try:
        while True:
            for _s, raw in waiter.wait(None):
                first = cdr.parse_float64_array(raw)[1][0]
                if first < 0:
                    return 0
                pub.publish(answer)
    finally:
        waiter.destroy()
        node.destroy_node()
        rclpy.try_shutdown()


def _run_variant(variant: str, devices, steps: int, plant=None) -> dict:
    """Start one echo process per device, run ``steps`` lockstep exchanges; wall and CPU per step.

    With ``plant`` (an FMU), each exchange is followed by one FMU step of 10 ms, as in the project's
    loop: the one piece of work that cannot overlap the exchange (the step needs the commands).
    """
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from interarea.wire import cdr
    from interarea.wire.topics import reliable_qos
    from interarea.wire.waitset import SubscriptionWaiter

    procs = [subprocess.Popen([sys.executable, __file__, "--echo", variant, d]) for d in devices]
    node = rclpy.create_node(f"floor_bridge_{variant}", start_parameter_services=False)
    qos = reliable_qos()
    if variant == "1topic":
        pubs = [node.create_publisher(Float64MultiArray, _topics(variant, devices[0])[0], qos)]
    else:
        pubs = [node.create_publisher(Float64MultiArray, _topics(variant, d)[0], qos) for d in devices]
    subs = [node.create_subscription(Float64MultiArray, _topics(variant, d)[1], lambda _m: None, qos, raw=True)
            for d in devices]
    waiter = SubscriptionWaiter(node, subs)
    ping = cdr.cdr_float64_array("floor", [0.0] * 5)   # a measurement: [k, t, h, y, run] (+ tag: 6)
    try:
        # Discovery: ping until every node has answered once (pings may be lost before matching).
        deadline = time.monotonic() + READY_TIMEOUT_S
        answered: set = set()
        while len(answered) < len(devices):
            if time.monotonic() > deadline:
                raise SystemExit(f"{variant}: nodes not ready within {READY_TIMEOUT_S:g} s")
            for p in pubs:
                p.publish(ping)
            for s, _raw in waiter.wait(0.05):
                answered.add(id(s))
        while waiter.wait(0.2):              # drain late answers to the pings
            pass
        msg = _message(6)
        c0 = _cpu_s()
        t0 = time.perf_counter()
        for _k in range(steps):
            for p in pubs:
                p.publish(msg)
            got = 0
            while got < len(devices):
                got += len(waiter.wait(READY_TIMEOUT_S) or ())
            if plant is not None:
                plant.do_step(_k * STEP_S, STEP_S)
        wall = time.perf_counter() - t0
        bridge_cpu = _cpu_s() - c0
        stop = cdr.cdr_float64_array("floor", [-1.0] * 5)
        for p in pubs:
            p.publish(stop)
        for pr in procs:
            pr.wait(timeout=READY_TIMEOUT_S)
    finally:
        for pr in procs:
            if pr.poll() is None:
                pr.kill()
        if plant is not None:
            plant.close()
        waiter.destroy()
        node.destroy_node()
    return {"wall_per_step_s": wall / steps, "bridge_cpu_per_step_s": bridge_cpu / steps}


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _project_run(seconds: float) -> dict:
    """``interarea run`` of the paper's fault in lockstep for ``seconds``; its factor and CPU per step.

    The factor is the loop's own (the recording's ``run_result``). Its CPU is every process of the run
    (children too), over two runs, 1 s and ``seconds`` simulated, the difference taken, so that start-up
    (discovery, the nodes' imports) is not charged to the loop.
    """
    from interarea.bridge.recording import read_recording

    def one(sim_s: float, out: Path) -> tuple[float, int]:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        cmd = [sys.executable, "-m", "interarea", "run", "-o", str(out), "--no-progress", "--duration",
               f"{sim_s:g}", "--mode", "lockstep"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip().splitlines()[-1:]}")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        steps = int(read_recording(out).metadata["run_result"]["steps"])
        return cpu, steps

    with tempfile.TemporaryDirectory(prefix="interarea-floor-") as tmp:
        c1, n1 = one(1.0, Path(tmp) / "short.mcap")
        c2, n2 = one(seconds, Path(tmp) / "long.mcap")
        rr = read_recording(Path(tmp) / "long.mcap").metadata["run_result"]
    n = n2 - n1
    factor = float(rr["realtime_factor"])
    return {"loop_factor": factor, "cpu_per_step_s": (c2 - c1) / n, "wall_per_step_s": STEP_S / factor}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="lockstep exchanges per variant (default 3000: 30 s)")
    ap.add_argument("--no-project", action="store_true", help="skip the project's own lockstep run beside it")
    ap.add_argument("--echo", nargs=2, metavar=("VARIANT", "DEVICE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    if args.echo:
        return echo_main(*args.echo)
    if args.steps < 1:
        ap.error("--steps must be at least 1")

    import rclpy

    print(f"rclpy lockstep floor: {args.steps} exchanges per variant, ROS_DOMAIN_ID "
          f"{os.environ['ROS_DOMAIN_ID']}, load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores",
          flush=True)
    from interarea.bridge.plant import FmuPlant, ensure_fmu
    from interarea.bridge.scenario import load_scenario

    fmu = ensure_fmu(load_scenario(), progress=lambda _line: None)
    rclpy.init()
    try:
        rows = [("3 nodes, 3 measurement topics (the project's layout)", _run_variant("3topics", DEVICES, args.steps)),
                ("3 nodes, 1 measurement topic", _run_variant("1topic", DEVICES, args.steps)),
                ("1 node", _run_variant("3topics", DEVICES[:1], args.steps)),
                ("3 nodes, 3 topics, + one FMU step per exchange", _run_variant("3topics", DEVICES, args.steps,
                                                                                 FmuPlant(fmu))),
                ("3 nodes, 1 topic, + one FMU step per exchange", _run_variant("1topic", DEVICES, args.steps,
                                                                               FmuPlant(fmu)))]
    finally:
        rclpy.try_shutdown()
    print(f"\n{'exchange only (floor)':<56} {'x real time':>12} {'wall/step ms':>13} {'bridge CPU/step ms':>19}")
    for label, r in rows:
        print(f"{label:<56} {STEP_S / r['wall_per_step_s']:>11.1f}x {r['wall_per_step_s'] * 1e3:>13.3f} "
              f"{r['bridge_cpu_per_step_s'] * 1e3:>19.3f}")
    if not args.no_project:
        p = _project_run(STEP_S * args.steps)
        print(f"\n{'interarea run, lockstep, paper fault (the loop)':<56} {p['loop_factor']:>11.1f}x "
              f"{p['wall_per_step_s'] * 1e3:>13.3f}   CPU of every process {p['cpu_per_step_s'] * 1e3:.3f} ms/step")
        floor = STEP_S / rows[0][1]["wall_per_step_s"]
        print(f"the project's loop reaches {p['loop_factor'] / floor:.2f} of the floor of its layout")
    best = max(STEP_S / r["wall_per_step_s"] for _l, r in rows[3:])
    print(f"goal 30x through three nodes: the exchange and the FMU alone, the least any rclpy loop of the "
          f"project does, reach {best:.1f}x ({'above' if best >= 30 else 'below'} the goal)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
