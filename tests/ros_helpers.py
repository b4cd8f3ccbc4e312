"""Helpers for the ROS 2, bridge and recording tests.

Every ROS 2 process a test starts runs with discovery on localhost and a
domain id of its own (:func:`domain_id`), so tests never hear each other,
nor another engineer's runs.
"""

from __future__ import annotations

import atexit
import itertools
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from interarea.controllers.teardown import stopped_on_request

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable

_BASE = os.getpid() % 60
_counter = itertools.count()
_fmu_lock = threading.Lock()
_fmu_path: Path | None = None
_tmp = None


def domain_id() -> int:
    """A fresh ROS domain id for one test (1..101, distinct within this pytest run)."""
    return 1 + (_BASE + next(_counter) * 7) % 101


def nodes_stopped_on_request(statuses: dict) -> bool:
    """The three nodes of a run, each stopped when asked (exit 0, or its deadlocked teardown cut)."""
    return (set(statuses) == {"csc_controller", "svc_controller", "cps_controller"}
            and all(stopped_on_request(s) for s in statuses.values()))


def ros_env(dom: int, **extra) -> dict:
    env = dict(os.environ)
    env.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(dom),
                "PYTHONUNBUFFERED": "1", "INTERAREA_CACHE": str(cache_dir())})
    env.update({k: str(v) for k, v in extra.items()})
    return env


def cache_dir() -> Path:
    global _tmp
    if _tmp is None:
        _tmp = Path(tempfile.mkdtemp(prefix="interarea-rostests-"))
        atexit.register(shutil.rmtree, _tmp, True)
    return _tmp


def plant_fmu() -> Path:
    """The project's plant FMU for the 700 MW base case, built once per test session."""
    global _fmu_path
    with _fmu_lock:
        if _fmu_path is None:
            from interarea.design.grid.case import load_case
            from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
            from interarea.plant_fmu.builder import build_fmu

            os.environ.setdefault("INTERAREA_CACHE", str(cache_dir()))
            op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700))
            _fmu_path = build_fmu(op, cache_dir() / "NetsNyps68-700MW.fmu")
        return _fmu_path


def write_scenario(path: Path, **kw) -> Path:
    """A scenario file: 1 s, fault at 0.3 s for 80 ms, line_1_2_1 opened, the shared FMU; ``kw`` overrides."""
    import yaml

    doc = {"format": "interarea-scenario", "version": 1, "name": path.stem,
           "operating_point": {"tie_flow_mw": 700}, "fmu": str(plant_fmu()), "step_size": 0.01,
           "duration": 1.0, "mode": "lockstep", "devices": ["csc", "svc", "cps"], "command_timeout": 2.0,
           "on_timeout": "hold",
           "events": [{"time": 0.3, "action": "fault_on", "bus": 1}, {"time": 0.38, "action": "fault_off"},
                      {"time": 0.38, "action": "open", "line": "line_1_2_1"}],
           "record": ["G1.delta", "line_1_2_2.P", "csc.kc"]}
    doc.update(kw)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def interarea(*args, dom: int, timeout: float = 180, **env) -> subprocess.CompletedProcess:
    """Run ``python -m interarea ARGS`` to completion."""
    return subprocess.run([PYTHON, "-m", "interarea", *map(str, args)], env=ros_env(dom, **env),
                          capture_output=True, text=True, timeout=timeout, cwd=str(REPO))


class Proc:
    """A background process whose stderr/stdout lines are collected by a thread."""

    def __init__(self, cmd, env):
        self.p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  cwd=str(REPO), bufsize=1)
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, pattern: str, timeout: float = 60.0) -> re.Match:
        rx = re.compile(pattern)
        t_end = time.monotonic() + timeout
        i = 0
        while time.monotonic() < t_end:
            while i < len(self.lines):
                m = rx.search(self.lines[i])
                if m:
                    return m
                i += 1
            if self.p.poll() is not None and i >= len(self.lines):
                self._t.join(timeout=2)
                if i >= len(self.lines):
                    break
            time.sleep(0.05)
        raise AssertionError(f"{pattern!r} not seen; output:\n" + "\n".join(self.lines[-40:]))

    def node_pids(self) -> dict:
        out = {}
        for ln in self.lines:
            m = re.search(r"\[launch\] started (\w+)_controller \(pid (\d+)", ln)
            if m:
                out[m.group(1)] = int(m.group(2))
        return out

    def wait(self, timeout: float = 120.0) -> int:
        rc = self.p.wait(timeout=timeout)
        self._t.join(timeout=5)
        return rc

    def text(self) -> str:
        return "\n".join(self.lines)

    def kill_all(self) -> None:
        """Leave nothing running: this process and any node it started."""
        for pid in self.node_pids().values():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(timeout=10)


def start_interarea(*args, dom: int, **env) -> Proc:
    return Proc([PYTHON, "-m", "interarea", *map(str, args)], ros_env(dom, **env))


def start_node(device: str, *args, dom: int, console_script: bool = True) -> Proc:
    exe = Path(PYTHON).with_name(f"interarea-{device}-controller")
    cmd = [str(exe), *args] if console_script and exe.exists() else \
        [PYTHON, "-m", "interarea.controllers.node", "--device", device, *args]
    return Proc(cmd, ros_env(dom))


@contextmanager
def ros_node(dom: int, name: str = "test_probe"):
    """An rclpy node in this (pytest) process, in a context of its own on domain ``dom``."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(dom)
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=dom)
    node = rclpy.create_node(name, context=ctx)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def node_probe(probe, device: str = "csc"):
    """A publisher on ``device``'s measurement topic and a waiter on its command_stamped topic, on the
    rclpy node ``probe``: a bridge's side of one link, to drive a node by hand. Returns (pub, waiter)."""
    from std_msgs.msg import Float64MultiArray

    from interarea.wire.topics import reliable_qos
    from interarea.wire.waitset import SubscriptionWaiter

    pub = probe.create_publisher(Float64MultiArray, f"/{device}/measurement", reliable_qos())
    sub = probe.create_subscription(Float64MultiArray, f"/{device}/command_stamped", lambda m: None,
                                    reliable_qos(), raw=True)
    return pub, SubscriptionWaiter(probe, [sub])


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by its parent) counts as gone
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def signal_topics(rec) -> list[str]:
    """The topics that carry the run's numbers: /clock, plant signals, measurements and commands."""
    return [t for t in rec.topics() if t == "/clock" or t.startswith("/plant/") or t.endswith("/measurement")
            or t.endswith("/command") or t.endswith("/command_stamped")]


def assert_matches_reference(ros, ref, tol: float = 1e-12) -> list[str]:
    """Every signal topic of recording ``ros`` equals the in-process reference ``ref`` within ``tol``.

    Same machine, FMU and controllers, only the transport differs: the tolerance is rounding noise.
    The fifth value of a step-stamped array is each run's own id, compared with its metadata.
    Returns the topics compared.
    """
    import numpy as np

    topics = signal_topics(ros)
    assert topics == signal_topics(ref) and len(topics) > 10, (topics, signal_topics(ref))
    for t in topics:
        ra, rb = ros.of(t), ref.of(t)
        assert [x for x, _ in ra] == [x for x, _ in rb], t              # same log times
        if t == "/clock":
            continue
        if t.endswith(("measurement", "stamped")):
            va, vb = ros.arrays(t), ref.arrays(t)
            assert np.all(va[:, 4] == int(ros.metadata["run"]["run_id"])), t
            va, vb = va[:, :4], vb[:, :4]
        else:
            va, vb = ros.series(t)[1], ref.series(t)[1]
        assert va.shape == vb.shape and va.size > 0, t
        assert np.max(np.abs(va - vb)) <= tol, t
    return topics


def call_service(node, srv_type, name: str, request):
    """Call a ROS 2 service from ``node`` and return its answer (30 s for the service, 30 s for the answer)."""
    from rclpy.executors import SingleThreadedExecutor

    client = node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=30), f"no service {name}"
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        try:
            future = client.call_async(request)
            executor.spin_until_future_complete(future, timeout_sec=30)
        finally:
            executor.remove_node(node)
        assert future.done(), f"{name}: no answer"
        return future.result()
    finally:
        node.destroy_client(client)


def parameter_value(p):
    """The Python value of an rcl_interfaces/ParameterValue."""
    from rcl_interfaces.msg import ParameterType

    return {ParameterType.PARAMETER_BOOL: p.bool_value, ParameterType.PARAMETER_INTEGER: p.integer_value,
            ParameterType.PARAMETER_DOUBLE: p.double_value, ParameterType.PARAMETER_STRING: p.string_value}[p.type]
