"""Starting the controller nodes as separate OS processes and stopping them cleanly.

:class:`Launcher` starts one process per device (``python -m
interarea.controllers.node``), forwards each line of their output prefixed
with the node's name, waits until every node is seen in the ROS graph, and
stops them all with SIGINT (then SIGTERM, then SIGKILL after a grace period).
A node that exits while it is starting is reported with its last error line.

Every node is tied to the launching process (``$INTERAREA_PARENT_PID``, see
:func:`interarea.controllers.stopsignals.tie_to_parent`): if that process is
killed (SIGKILL leaves no chance to stop anything) or exits without stopping
them, the nodes stop by themselves within a fraction of a second.

The nodes get a process group of their own (so a terminal's Ctrl-C reaches
the launcher, which stops them in order) but stay in the launcher's session:
with the kernel's scheduler autogroups, a new session per node (``setsid``)
puts each node in its own CPU group, which made the lockstep round trip
several times longer on a loaded 2-core machine (``interarea run`` prints
the round trip; ``bench/cosim.py`` measures it).
"""

# rclpy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from interarea.controllers.stopsignals import PARENT_PID_ENV
from interarea.controllers.teardown import TEARDOWN_CUT_STATUS, TEARDOWN_LIMIT_S, stopped_on_request
from interarea.core.errors import UserError
from interarea.wire.auth import KEY_ENV
from interarea.wire.rosenv import apply_to_this_process, ros_env
from interarea.wire.topics import CLOCK_TOPIC, ROOT_NAMESPACE, check_namespace, device_mask, in_namespace, node_name

#: How long a node has to stop after SIGINT before the launcher escalates (SIGTERM, then SIGKILL
#: ESCALATION_S later), s. Generous because a heavily loaded machine has been seen to need more than 5 s
#: (a SIGKILLed node fails a clean run); a node that stops cleanly is not slowed by it.
STOP_GRACE_S = 10.0
#: After SIGTERM, how long before SIGKILL, s.
ESCALATION_S = 2.0


@dataclass
class NodeProcess:
    """A started node."""

    device: str
    proc: subprocess.Popen
    tail: deque = field(default_factory=lambda: deque(maxlen=20))
    threads: list = field(default_factory=list)
    node: str = ""                   # its ROS node name (default <device>_controller)
    namespace: str = ROOT_NAMESPACE

    @property
    def name(self) -> str:
        return self.node or node_name(self.device)


def namespace_args(namespace: str) -> list:
    """``--ros-args`` that put a node under ``namespace``: ``__ns``, and ``/clock`` remapped to the
    namespace's clock (rclpy's time source subscribes to the absolute ``/clock``; a run's bridge
    publishes its clock in its namespace, so two runs in one domain keep their simulated times apart)."""
    ns = check_namespace(namespace)
    if ns == ROOT_NAMESPACE:
        return []
    return ["-r", f"__ns:={ns}", "-r", f"{CLOCK_TOPIC}:={in_namespace(CLOCK_TOPIC, ns)}"]


def node_command(device: str, controllers=None, step_size: float | None = None, extra: list | None = None,
                 run_id: int | None = None) -> list:
    """Command line of one node process."""
    cmd = [sys.executable, "-m", "interarea.controllers.node", "--device", device]
    if controllers:
        cmd += ["--controllers", str(controllers)]
    ros = []
    if step_size:
        ros += ["-p", f"step_size:={float(step_size)!r}"]
    if run_id:
        ros += ["-p", f"run_id:={int(run_id)}"]
    ros += list(extra or [])
    if ros:
        cmd += ["--ros-args"] + ros
    return cmd


#: How often the respawn loop looks at the nodes, s; how many times a node is started again at most.
RESPAWN_POLL_S = 0.1
RESPAWN_LIMIT = 5


class Launcher:
    """The node processes of one run.

    Parameters
    ----------
    devices : list of str
    domain_id : int
    controllers : str or Path, optional
        Controller file handed to every node (default: the committed design).
    step_size : float, optional
        Step the nodes discretize for.
    log : callable
        Receives every forwarded line (default: print to stderr).
    extra_args : dict[str, list], optional
        More ``--ros-args`` per device.
    run_id : int, optional
        The run the nodes serve (``-p run_id:=N``); None: whichever run pings first.
    network : interarea.wire.netns.PrivateNetwork, optional
        Start each node inside its device's host of this network (``ip netns exec``), with the
        network's DDS environment; default: every node on this machine's loopback.
    respawn : bool or set of str
        Start a node (every node, or the devices named) again when it exits without being asked
        (up to :data:`RESPAWN_LIMIT` times each); the new node starts from its controller file with zero state, and with
        :attr:`respawn_args` (a run puts its steady-state input bias there).
    key : bytes, optional
        The run's key (:mod:`interarea.wire.auth`), handed to the nodes in their environment
        (with ``run_id``; not on the command line, which any user of the machine can list).
    namespace : str
        ROS namespace of every node (default ``/``): :func:`namespace_args`.
    names, namespaces : dict, optional
        Device -> node name / namespace of its own (a launch description's), instead of
        ``<device>_controller`` / ``namespace``. The ``--ros-args`` that rename a node are the
        caller's (in ``extra_args``); these say what to look for in the graph.
    """

    def __init__(self, devices, domain_id: int, controllers=None, step_size=None, log=None, extra_args=None,
                 run_id: int | None = None, network=None, respawn: bool = False, key: bytes | None = None,
                 namespace: str = ROOT_NAMESPACE, names: dict | None = None, namespaces: dict | None = None):
        self.devices = list(devices)
        self.namespace = check_namespace(namespace)
        self.names = dict(names or {})
        self.namespaces = {d: check_namespace(ns) for d, ns in (namespaces or {}).items()}
        self.domain_id = domain_id
        self.controllers = controllers
        self.step_size = step_size
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.extra = extra_args or {}
        self.run_id = run_id
        self.network = network
        self.key = key
        self.respawn = respawn
        self.respawn_args: dict[str, list] = {}   # device -> more --ros-args for a respawned node
        self.respawns: dict[str, int] = {d: 0 for d in self.devices}
        self.nodes: list[NodeProcess] = []
        self._env: dict = {}
        self._stopping = threading.Event()
        self._supervisor: threading.Thread | None = None

    def start(self) -> None:
        env = ros_env(self.domain_id)
        env[PARENT_PID_ENV] = str(os.getpid())
        if self.network is not None:
            env.update(self.network.ros_environment())
        env.pop(KEY_ENV, None)
        if self.key is not None and self.run_id:
            env[KEY_ENV] = self.key.hex()
        self._env = env
        for d in self.devices:
            self.nodes.append(self._spawn(d, self.extra.get(d)))
        if self.respawn:       # True, or the devices to respawn (a launch description's)
            self._supervisor = threading.Thread(target=self._supervise, name="respawn", daemon=True)
            self._supervisor.start()

    def _spawn(self, d: str, extra, note: str = "") -> NodeProcess:
        ns = self.namespaces.get(d, self.namespace)
        cmd = node_command(d, self.controllers, self.step_size, namespace_args(ns) + list(extra or []),
                           self.run_id)
        if self.network is not None:
            cmd = self.network.command(d, cmd)
        p = subprocess.Popen(cmd, env=self._env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             bufsize=1, process_group=0)
        np_ = NodeProcess(d, p, node=self.names.get(d, ""), namespace=ns)
        for stream in (p.stdout, p.stderr):
            th = threading.Thread(target=self._forward, args=(np_, stream), daemon=True)
            th.start()
            np_.threads.append(th)
        where = f", host {self.network.address(d)}" if self.network is not None else ""
        self.log(f"[launch] started {np_.name} (pid {p.pid}, ROS_DOMAIN_ID {self.domain_id}{where}{note})")
        return np_

    def _supervise(self) -> None:
        """The respawn loop: a node that exited unasked is started again, until the limit."""
        while not self._stopping.wait(RESPAWN_POLL_S):
            for i, n in enumerate(self.nodes):
                rc = n.proc.poll()
                if rc is None or self._stopping.is_set() or not self._will_respawn(n):
                    continue
                self.respawns[n.device] += 1
                k = self.respawns[n.device]
                self.log(f"[launch] {n.name} exited with status {rc}: starting it again "
                         f"({k} of at most {RESPAWN_LIMIT}), zero state")
                extra = list(self.extra.get(n.device) or []) + list(self.respawn_args.get(n.device, []))
                self.nodes[i] = self._spawn(n.device, extra, note=f", respawn {k}")

    def _forward(self, np_: NodeProcess, stream) -> None:
        for line in stream:
            line = line.rstrip("\n")
            np_.tail.append(line)
            self.log(f"[{np_.name}] {line}")

    def pids(self) -> dict:
        return {n.device: n.proc.pid for n in self.nodes}

    def _will_respawn(self, n: NodeProcess) -> bool:
        wanted = self.respawn if isinstance(self.respawn, bool) else n.device in self.respawn
        return wanted and self.respawns[n.device] < RESPAWN_LIMIT

    def dead(self) -> list[NodeProcess]:
        """Nodes whose process has exited (and that will not be respawned)."""
        return [n for n in self.nodes if n.proc.poll() is not None and not self._will_respawn(n)]

    def _startup_error(self, n: NodeProcess) -> UserError:
        for th in n.threads:
            th.join(timeout=2)
        errs = [ln for ln in n.tail if "error" in ln.lower()] or list(n.tail)[-1:]
        why = errs[-1] if errs else "no output"
        return UserError(f"{n.name} exited with status {n.proc.returncode} while starting: {why}")

    def wait_in_graph(self, node, timeout: float = 30.0) -> None:
        """Block until every node is seen in the ROS graph by ``node`` (an rclpy node).

        Raises
        ------
        UserError
            A node exited while starting (its last error line), or did not appear in time.
        """
        want = {(n.name, n.namespace) for n in self.nodes}
        t_end = time.monotonic() + timeout
        while True:
            for n in self.dead():
                raise self._startup_error(n)
            seen = {(name, check_namespace(ns)) for name, ns in node.get_node_names_and_namespaces()}
            if want <= seen:
                self.log(f"[launch] in the ROS graph: {', '.join(sorted(_shown(*w) for w in want))}")
                return
            if time.monotonic() > t_end:
                missing = sorted(_shown(*w) for w in want - seen)
                raise UserError(f"not seen in the ROS graph within {timeout:g} s: {', '.join(missing)}")
            time.sleep(0.1)

    def stop(self, grace: float = STOP_GRACE_S) -> dict:
        """SIGINT every live node, then SIGTERM / SIGKILL after ``grace`` s; returns device -> status."""
        self._stopping.set()
        if self._supervisor is not None:
            self._supervisor.join(timeout=5)
        for n in self.nodes:
            if n.proc.poll() is None:
                try:
                    n.proc.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        t_end = time.monotonic() + grace
        waited = grace
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for n in self.nodes:
                try:
                    n.proc.wait(timeout=max(0.0, t_end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
            alive = [n for n in self.nodes if n.proc.poll() is None]
            if not alive:
                break
            for n in alive:
                self.log(f"[launch] {n.name} did not stop in {waited:g} s: sending {sig.name}")
                try:
                    os.kill(n.proc.pid, sig)
                except ProcessLookupError:
                    pass
            t_end = time.monotonic() + ESCALATION_S
            waited += ESCALATION_S
        for n in self.nodes:                 # reap what the last signal stopped, so its status is known
            try:
                n.proc.wait(timeout=max(0.0, t_end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for n in self.nodes:
            for th in n.threads:
                th.join(timeout=2)
            if n.proc.returncode == TEARDOWN_CUT_STATUS:
                self.log(f"[launch] {n.name} stopped, but its middleware teardown did not finish in "
                         f"{TEARDOWN_LIMIT_S:g} s and was cut (exit status {TEARDOWN_CUT_STATUS}; "
                         f"see interarea.controllers.teardown)")
        return {n.device: n.proc.returncode for n in self.nodes}


def _shown(name: str, namespace: str) -> str:
    """A node as the log names it: ``csc_controller`` in the root namespace, else ``/grid1/csc_controller``."""
    return name if namespace == ROOT_NAMESPACE else in_namespace("/" + name, namespace)


def graph_watcher(domain_id: int):
    """An rclpy node in a context of its own (no signal handlers); returns (node, close)."""
    import rclpy
    from rclpy.context import Context


    apply_to_this_process(domain_id)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("interarea_launcher", context=ctx, start_parameter_services=False)  # nothing to set

    def close():
        node.destroy_node()
        rclpy.shutdown(context=ctx)

    return node, close


def launch_and_wait(devices, domain_id: int, controllers=None, step_size=None, log=None, ready=None,
                    respawn=False, netns: bool = False, namespace: str = ROOT_NAMESPACE,
                    extra_args: dict | None = None, names: dict | None = None, namespaces: dict | None = None) -> int:
    """``interarea launch``: start the nodes, wait for them in the graph, supervise until Ctrl-C or a death.

    Returns
    -------
    int
        0 after Ctrl-C / SIGTERM with every node stopped cleanly; 10 + mask of
        the devices whose node died on its own (the others are stopped); 1 if
        a node did not stop cleanly when asked.

    Raises
    ------
    UserError
        A node refused to start (its error line) or never appeared in the graph.
    """

    network = None
    if netns:
        # Each node on a host of its own, and one host left for a bridge (interarea run --no-launch in it).
        from interarea.wire.netns import PrivateNetwork

        network = PrivateNetwork(["bridge", *devices])
    launcher = Launcher(devices, domain_id, controllers=controllers, step_size=step_size, log=log,
                        respawn=respawn, network=network, namespace=namespace, extra_args=extra_args,
                        names=names, namespaces=namespaces)
    log = launcher.log
    prev = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if network is not None:
            network.up()
        launcher.start()
        if network is not None:
            network.join("bridge")            # this process watches the graph from the bridge's host
            env = " ".join(f"{k}='{v}'" for k, v in network.ros_environment().items())
            log(f"[launch] private network: {', '.join(f'{h} {network.address(h)}' for h in network.hosts)}; "
                f"a bridge for these nodes: ip netns exec {network.namespace('bridge')} env "
                f"ROS_DOMAIN_ID={domain_id} {env} {sys.executable} -m interarea run --no-launch"
                + (f" --namespace {launcher.namespace}" if launcher.namespace != ROOT_NAMESPACE else ""))
        node, close = graph_watcher(domain_id)
        try:
            launcher.wait_in_graph(node)
        finally:
            close()
        if ready is not None:
            ready(launcher)
        log("[launch] running; Ctrl-C stops all nodes")
        while True:
            dead = launcher.dead()
            if dead:
                for n in dead:
                    log(f"[launch] {n.name} exited with status {n.proc.returncode}: stopping the others")
                launcher.stop()
                names = ", ".join(n.name for n in dead)
                status = 10 + device_mask([n.device for n in dead])
                log(f"[launch] stopped; died: {names} (exit status {status})")
                return status
            time.sleep(0.2)
    except KeyboardInterrupt:
        codes = launcher.stop()
        bad = {d: c for d, c in codes.items() if c is not None and not stopped_on_request(c)}
        if bad:
            log(f"[launch] stopped; not clean: {', '.join(f'{node_name(d)} status {c}' for d, c in bad.items())}")
            return 1
        cut = [node_name(d) for d, c in codes.items() if c == TEARDOWN_CUT_STATUS]
        log("[launch] stopped all nodes " + (f"(teardown cut: {', '.join(cut)})" if cut else "cleanly"))
        return 0
    except BaseException:
        launcher.stop()
        raise
    finally:
        signal.signal(signal.SIGTERM, prev)
        if network is not None:
            network.down()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt
