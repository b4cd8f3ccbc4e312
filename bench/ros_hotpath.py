"""Benchmark of the hand-written hot paths against the library paths they replace.

One run, four comparisons, each timing the project's path and the library's on
the same work in the same process, interleaved, and printing their ratio
(library time / project time: above 1, the hand-written path pays):

1. CDR (:mod:`interarea.wire.cdr`) against rclpy's ``serialize_message`` /
   ``deserialize_message`` for the messages of every lockstep step: the
   stamped measurement and command (Float64MultiArray of five values), a
   plain signal (Float64), ``/clock`` and a ``/bridge/faults`` text. The
   library path includes building the rclpy message, as publishing one would;
   the project's bytes are checked to decode, with rclpy, to that message.
2. The MCAP writer (:mod:`interarea.bridge.mcapwriter`) against the ``mcap``
   package's ``mcap.writer.Writer``, both with zstd chunks of the recorder's
   size, writing the messages of a three-device run (22 a step) to a file;
   both files are read back with the ``mcap`` reader and compared.
3. The wait set (:mod:`interarea.wire.waitset`) against rclpy's executors'
   ``spin_once`` (``SingleThreadedExecutor`` and the C++
   ``rclpy.experimental.EventsExecutor``) for taking one message: publish on
   a topic, block until the node's raw subscription has it (one process,
   loopback discovery, a domain of its own). Also shown: whether a guard
   condition triggered from another thread, as a stop signal does, ends a
   wait of each.
4. BLAS threads (:func:`interarea.core.blas.single_blas_thread`) against
   OpenBLAS's default thread count, on dense eigenproblems of the size of the
   design's closed loop (``scipy.linalg.eig``). ``--busy-core`` keeps one
   core busy meanwhile, as another user of a shared machine does.

Usage: ``python bench/ros_hotpath.py [--quick] [--busy-core]``. Times are
medians of interleaved repetitions; they depend on the machine's load, which
is printed.
"""

from __future__ import annotations

import argparse
import functools
import json
import multiprocessing
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
import scipy.linalg
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.guard_condition import GuardCondition
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64, Float64MultiArray

from interarea.bridge.mcapwriter import McapWriter
from interarea.bridge.recorder import CHUNK_SIZE, qos_yaml
from interarea.core.blas import single_blas_thread
from interarea.wire import cdr, messages, msgdefs
from interarea.wire.rosenv import apply_to_this_process, choose_domain_id
from interarea.wire.topics import (
    BRIDGE_TIMING_TOPIC,
    CLOCK_TOPIC,
    COMMAND_LABEL,
    MEASUREMENT_LABEL,
    TIMING_LABEL,
    command_stamped_topic,
    command_topic,
    measurement_topic,
    reliable_qos,
)
from interarea.wire.waitset import SubscriptionWaiter


def per_call(fn, n: int) -> float:
    """Seconds per call of ``fn`` over a loop of ``n`` calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def compare(ours, theirs, n: int, repeat: int) -> tuple[float, float]:
    """Median per-call times (ours, theirs) of ``repeat`` interleaved loops of ``n`` calls."""
    a, b = [], []
    for _ in range(repeat):
        a.append(per_call(ours, n))
        b.append(per_call(theirs, n))
    return statistics.median(a), statistics.median(b)


def row(name: str, ours: float, theirs: float, unit: float = 1e6, uname: str = "us") -> tuple:
    return (name, f"{ours * unit:.2f} {uname}", f"{theirs * unit:.2f} {uname}", f"{theirs / ours:.1f}x")


def print_table(title: str, peer: str, rows: list) -> None:
    print(f"\n{title}")
    print(f"  {'work':<66} {'project':>11} {peer:>21} {'ratio':>6}")
    for r in rows:
        if len(r) == 1:   # a note
            print(f"  {r[0]}")
        else:
            print(f"  {r[0]:<66} {r[1]:>11} {r[2]:>21} {r[3]:>6}")


# -- 1. CDR -----------------------------------------------------------------------------------------
def bench_cdr(n: int, repeat: int) -> list:
    meas = (1234.0, 12.34, 0.01, 11.52345678, 1_234_567.0)
    text = json.dumps({"t": 12.34, "k": 1234, "device": "svc", "kind": "stale",
                       "detail": "command for step 1233 arrived at step 1234: dropped"})
    cases = [
        ("encode measurement [k,t,h,y,run] (Float64MultiArray)",
         lambda: cdr.cdr_float64_array(MEASUREMENT_LABEL, meas),
         lambda: serialize_message(messages.stamped(MEASUREMENT_LABEL, meas))),
        ("encode signal (Float64)", lambda: cdr.cdr_float64(11.52345678),
         lambda: serialize_message(messages.float64(11.52345678))),
        ("encode /clock (rosgraph_msgs/Clock)", lambda: cdr.cdr_clock(12_340_000_000),
         lambda: serialize_message(messages.clock(12_340_000_000))),
        ("encode fault text (String)", lambda: cdr.cdr_string(text),
         lambda: serialize_message(messages.string(text))),
    ]
    built = [messages.stamped(MEASUREMENT_LABEL, meas), messages.float64(11.52345678),
             messages.clock(12_340_000_000), messages.string(text)]
    for (name, ours, _theirs), msg in zip(cases, built, strict=True):
        if deserialize_message(ours(), type(msg)) != msg:   # padding bytes may differ, values may not
            raise SystemExit(f"CDR of {name} does not decode to rclpy's message")
    command = cdr.cdr_float64_array(COMMAND_LABEL, (1234.0, 12.34, 0.0123, 0.0, 1_234_567.0))
    signal = cdr.cdr_float64(11.52345678)

    def rclpy_array(raw):
        m = deserialize_message(raw, Float64MultiArray)
        return m.layout.dim[0].label, m.data

    if tuple(cdr.parse_float64_array(command)[1]) != tuple(rclpy_array(command)[1]):
        raise SystemExit("CDR decoding differs from rclpy's")
    cases += [
        ("decode command [k,t,u,flags,run] (Float64MultiArray)", lambda: cdr.parse_float64_array(command),
         lambda: rclpy_array(command)),
        ("decode signal (Float64)", lambda: cdr.parse_float64(signal),
         lambda: deserialize_message(signal, Float64).data),
    ]
    return [row(name, *compare(ours, theirs, n, repeat)) for name, ours, theirs in cases]


# -- 2. MCAP writer ---------------------------------------------------------------------------------
def _run_messages(steps: int) -> tuple[list, list]:
    """(topics with their types, [(topic index, t_ns, CDR bytes)]) of a three-device run of ``steps`` steps."""
    devs = ("csc", "svc", "cps")
    signals = ["/plant/line_50_51/P", "/plant/line_52_68/P", "/plant/line_37_65/P", "/plant/G1/delta",
               "/plant/line_1_2_2/P", "/plant/csc/kc"]
    topics = [(CLOCK_TOPIC, msgdefs.CLOCK)] + [(s, msgdefs.FLOAT64) for s in signals]
    topics += [(measurement_topic(d), msgdefs.FLOAT64_ARRAY) for d in devs]
    topics += [(command_stamped_topic(d), msgdefs.FLOAT64_ARRAY) for d in devs]
    topics += [(command_topic(d), msgdefs.FLOAT64) for d in devs]
    topics += [(f"/plant/{d}/u_ss", msgdefs.FLOAT64) for d in devs]
    topics += [(BRIDGE_TIMING_TOPIC, msgdefs.FLOAT64_ARRAY)]
    timing_label = TIMING_LABEL + "".join(f",age_{d}" for d in devs)
    rng = np.random.default_rng(1)
    out = []
    for k in range(steps):
        t_ns = k * 10_000_000
        t = t_ns / 1e9
        y = rng.standard_normal(len(signals))
        payloads = [cdr.cdr_clock(t_ns)] + [cdr.cdr_float64(v) for v in y]
        payloads += [cdr.cdr_float64_array(MEASUREMENT_LABEL, (k, t, 0.01, y[i], 7)) for i in range(3)]
        payloads += [cdr.cdr_float64_array(COMMAND_LABEL, (k, t, y[i] * 1e-3, 0, 7)) for i in range(3)]
        payloads += [cdr.cdr_float64(y[i] * 1e-3) for i in range(3)] * 2
        payloads += [cdr.cdr_float64_array(timing_label, (k, t, 0.0, 2e-4, 7e-4, 0.0, 0.0, 0.0))]
        out += [(i, t_ns, p) for i, p in enumerate(payloads)]
    return topics, out


def _write_ours(path: Path, topics, msgs) -> float:
    with open(path, "wb") as fh:
        t0 = time.perf_counter()
        w = McapWriter(fh, profile="ros2", library="bench", chunk_size=CHUNK_SIZE)
        schema = {}
        for cid, (topic, typ) in enumerate(topics, start=1):
            if typ not in schema:
                schema[typ] = len(schema) + 1
                w.register_schema(schema[typ], typ, "ros2msg", msgdefs.schema_text(typ).encode())
            w.register_channel(cid, schema[typ], topic, "cdr", {"offered_qos_profiles": qos_yaml()})
        seq = [0] * (len(topics) + 1)
        for i, t_ns, data in msgs:
            seq[i + 1] += 1
            w.add_message(i + 1, seq[i + 1], t_ns, t_ns, data)
        w.finish()
        return time.perf_counter() - t0


def _write_mcap_package(path: Path, topics, msgs) -> float:
    with open(path, "wb") as fh:
        t0 = time.perf_counter()
        w = Writer(fh, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bench")
        schema, chan = {}, []
        for topic, typ in topics:
            if typ not in schema:
                schema[typ] = w.register_schema(typ, "ros2msg", msgdefs.schema_text(typ).encode())
            chan.append(w.register_channel(topic, "cdr", schema[typ], {"offered_qos_profiles": qos_yaml()}))
        seq = [0] * len(topics)
        for i, t_ns, data in msgs:
            seq[i] += 1
            w.add_message(chan[i], t_ns, data, t_ns, seq[i])
        w.finish()
        return time.perf_counter() - t0


def _read_back(path: Path) -> list:
    with open(path, "rb") as fh:
        return [(ch.topic, m.log_time, m.data) for _s, ch, m in make_reader(fh).iter_messages()]


def bench_mcap(steps: int, repeat: int) -> list:
    topics, msgs = _run_messages(steps)
    with tempfile.TemporaryDirectory(prefix="interarea-bench-") as tmp:
        ours_p, theirs_p = Path(tmp) / "ours.mcap", Path(tmp) / "mcap.mcap"
        a, b = [], []
        for _ in range(repeat):
            a.append(_write_ours(ours_p, topics, msgs))
            b.append(_write_mcap_package(theirs_p, topics, msgs))
        if _read_back(ours_p) != _read_back(theirs_p):
            raise SystemExit("the two MCAP files hold different messages")
        sizes = (ours_p.stat().st_size, theirs_p.stat().st_size)
    n = len(msgs)
    ours, theirs = statistics.median(a) / n, statistics.median(b) / n
    return [row(f"write one message ({steps} steps x 22; zstd, {sizes[0] // 1024} / {sizes[1] // 1024} KiB)",
                ours, theirs),
            row("  the same per step of a three-device run", ours * 22, theirs * 22)]


# -- 3. wait set ------------------------------------------------------------------------------------
def bench_waitset(n: int, repeat: int) -> list:
    apply_to_this_process(choose_domain_id())   # $ROS_DOMAIN_ID, else one of this process's own
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("interarea_bench_hotpath", context=ctx)
    taken: list = []
    try:
        qos = reliable_qos()
        sub = node.create_subscription(Float64MultiArray, "/bench/hotpath", taken.append, qos, raw=True)
        pub = node.create_publisher(Float64MultiArray, "/bench/hotpath", qos)
        data = cdr.cdr_float64_array(MEASUREMENT_LABEL, (1.0, 0.01, 0.01, 11.5, 7.0))
        t_end = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            time.sleep(0.05)
        waiter = SubscriptionWaiter(node, [sub])

        def round_trip(take):
            def one():
                n0 = len(taken)
                pub.publish(data)
                while len(taken) == n0:
                    take()
            return one

        def with_waiter():
            taken.extend(m for _s, m in waiter.wait(1.0))

        single = SingleThreadedExecutor(context=ctx)
        events = EventsExecutor(context=ctx)
        results = {}
        for name, executor in (("SingleThreadedExecutor", single), ("experimental.EventsExecutor", events)):
            executor.add_node(node)   # a node is in one executor at a time
            with_executor = round_trip(functools.partial(executor.spin_once, 1.0))
            for _ in range(50):       # warm-up
                round_trip(with_waiter)()
                with_executor()
            results[name] = compare(round_trip(with_waiter), with_executor, n, repeat)
            executor.remove_node(node)
        waiter.destroy()
        single.shutdown()
        events.shutdown()
        wake = _guard_wakes(ctx, node, sub)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return [row(f"publish + take one message; peer: {name}", *results[name]) for name in results] + wake


def _guard_wakes(ctx, node, sub) -> list:
    """Notes: whether a guard condition triggered from another thread (a stop signal) ends a wait."""
    guard = GuardCondition(None, None, context=ctx)
    waiter = SubscriptionWaiter(node, [sub], guards=[guard])
    trigger = threading.Timer(0.05, guard.trigger)
    trigger.start()
    t0 = time.perf_counter()
    waiter.wait(1.0)
    ours = f"{(time.perf_counter() - t0) * 1e3:.0f} ms"
    trigger.join()
    waiter.destroy()
    guard.destroy()
    # A node with nothing else to wait on, so that nothing but the guard could end the wait.
    bare = rclpy.create_node("interarea_bench_guard", context=ctx, start_parameter_services=False)
    fired: list = []
    node_guard = bare.create_guard_condition(lambda: fired.append(1))
    events = EventsExecutor(context=ctx)
    events.add_node(bare)
    said = ""
    try:
        events.spin_once(0)   # the first spin of a node with a guard condition raises, the later ones ignore it
    except RuntimeError as exc:
        said = f" (it says: {exc})"
    trigger = threading.Timer(0.05, node_guard.trigger)
    trigger.start()
    t0 = time.perf_counter()
    try:
        events.spin_once(1.0)
        theirs = (f"EventsExecutor.spin_once(1 s) ends after {(time.perf_counter() - t0) * 1e3:.0f} ms, "
                  f"the guard's callback {'ran' if fired else 'not run'}{said}")
    finally:
        trigger.join()
        events.remove_node(bare)
        events.shutdown()
        bare.destroy_node()
    note = f"a guard condition triggered 50 ms into a wait (a stop signal) ends the wait set's wait after {ours};"
    return [(note,), (f"  {theirs}",)]


# -- 4. BLAS threads --------------------------------------------------------------------------------
def _spin(stop) -> None:
    while not stop.is_set():
        pass


def bench_blas(n_mat: int, repeat: int, busy_core: bool) -> list:
    # The size of the design's closed loop (plant, three controllers); dense, seeded.
    rng = np.random.default_rng(0)
    mats = [rng.standard_normal((134, 134)) for _ in range(n_mat)]

    def eigs():
        for a in mats:
            scipy.linalg.eig(a)

    def eigs_one_thread():
        with single_blas_thread():
            eigs()

    stop, busy = multiprocessing.Event(), None
    if busy_core:
        busy = multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
        busy.start()
    try:
        eigs()  # warm-up
        ours, theirs = compare(eigs_one_thread, eigs, 1, repeat)
    finally:
        stop.set()
        if busy is not None:
            busy.join()
    note = ", one core kept busy" if busy_core else ""
    return [row(f"scipy.linalg.eig of a 134x134 matrix{note}", ours / n_mat, theirs / n_mat, 1e3, "ms")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    ap.add_argument("--busy-core", action="store_true", help="keep one core busy during the BLAS comparison")
    args = ap.parse_args(argv)
    q = args.quick
    print(f"hot-path benchmark: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          f"(ratio = library time / project time)", flush=True)
    print_table("1. CDR, per message (wire/cdr.py vs rclpy.serialization)", "rclpy serialization",
                bench_cdr(n=2000 if q else 20000, repeat=3 if q else 7))
    print_table("2. MCAP writing (bridge/mcapwriter.py vs mcap.writer.Writer)", "mcap.writer.Writer",
                bench_mcap(steps=300 if q else 3000, repeat=2 if q else 5))
    print_table("3. taking a message (wire/waitset.py vs an rclpy executor)", "executor spin_once",
                bench_waitset(n=200 if q else 2000, repeat=3 if q else 5))
    print_table("4. BLAS threads (core/blas.py single_blas_thread vs OpenBLAS default threads)",
                "default threads", bench_blas(n_mat=10 if q else 40, repeat=3 if q else 7,
                                                           busy_core=args.busy_core))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
