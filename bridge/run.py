"""``interarea run``: launch the nodes, run the bridge, record -- or the same run without ROS.

:func:`run_scenario` is the one place a run is put together, for the ROS 2
lockstep and real-time modes and for the in-process reference (``link =
"local"``), so every mode writes the same recording layout with the same
metadata.
"""

# rclpy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import datetime as _dt
import json
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from interarea.bridge.core import CoSimulation, LocalLink, RunResult, check_signals, signal_list
from interarea.bridge.plant import FmuPlant, ensure_fmu, file_sha256
from interarea.bridge.recorder import Recorder
from interarea.controllers.discrete import METHOD, DiscreteController
from interarea.controllers.spec import load_controller_file
from interarea.core.errors import UserError
from interarea.core.version import __version__
from interarea.wire import auth
from interarea.wire.rosenv import DISCOVERY_GUARD, apply_to_this_process, choose_domain_id
from interarea.wire.topics import (
    ROOT_NAMESPACE,
    check_namespace,
    command_stamped_topic,
    command_topic,
    is_fmu_variable_name,
    measurement_topic,
    new_run_id,
    node_name,
    signal_topic,
)


def default_output(scenario, link: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("recordings") / f"{scenario.name}-{'reference' if link == 'local' else 'ros'}-{stamp}.mcap"


def run_metadata(scenario, cfile, fmu_path, model_description, link_mode: str, domain_id=None, run_id: int = 0,
                 network=None) -> dict:
    """The MCAP metadata records of a run (written first); ``model_description``: the FMU's, as
    fmpy read it (the plant's)."""

    run = {"scenario": scenario.name, "scenario_file": scenario.path, "scenario_sha256": scenario.sha256,
           "mode": scenario.mode, "link": link_mode, "step_size": repr(scenario.step_size),
           "duration": repr(scenario.duration), "devices": ",".join(scenario.devices),
           "realtime_factor": repr(scenario.realtime_factor), "on_timeout": scenario.on_timeout,
           "command_timeout": repr(scenario.command_timeout),
           "fmu_file": str(fmu_path), "fmu_sha256": file_sha256(fmu_path),
           "controllers_file": cfile.path, "controllers_sha256": cfile.sha256,
           "controllers_placeholder": str(cfile.is_placeholder), "discretization": METHOD,
           "interarea_version": __version__, "python": sys.version.split()[0], "run_id": str(run_id),
           "started_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}
    ref = angle_reference(model_description)
    if ref:
        run["angle_reference"] = ref
    if domain_id is not None:
        run["ros_domain_id"] = str(domain_id)
    if scenario.links.active:
        run["links"] = json.dumps(scenario.links.describe())
    if network is not None:
        run["network"] = json.dumps({"hosts": {h: network.address(h) for h in network.hosts},
                                     "namespaces": {h: network.namespace(h) for h in network.hosts},
                                     **network.ros_environment()})
    return {"run": run, "scenario": {"yaml": scenario.text},
            "controllers": {"yaml": cfile.text, "path": cfile.path},
            "operating_point": {k: json.dumps(v) for k, v in scenario.operating_point.items()},
            "units": topic_units(scenario, cfile, model_description)}


def angle_reference(model_description) -> str | None:
    """The machine the FMU's rotor angles are relative to (``G13``), from its ``G<k>.delta``
    descriptions ("... rotor angle relative to G13"); None if the FMU does not say."""
    import re

    for v in model_description.modelVariables:
        if v.name.endswith(".delta") and v.description:
            m = re.search(r"relative to (G\d+)", v.description)
            if m:
                return m.group(1)
    return None


def topic_units(scenario, cfile, model_description) -> dict[str, str]:
    """Topic -> unit of the value it carries, from the FMU's model description (its ``unit``s).

    ``/plant/<variable>`` carries the variable; a device's measurement (``y``) its controller's
    input, its commands (``u``) and ``/plant/<device>/u_ss`` its FMU input. Export writes the
    units into the CSV headers; a topic of a variable without a unit is left out.
    """
    unit = {v.name: v.unit for v in model_description.modelVariables if v.unit}
    out = {}
    for name in dict.fromkeys([*scenario.record, *(cfile.spec(d).input for d in scenario.devices)]):
        if name in unit and is_fmu_variable_name(name):
            out[signal_topic(name)] = unit[name]
    for d in scenario.devices:
        spec = cfile.spec(d)
        if spec.input in unit:
            out[measurement_topic(d)] = unit[spec.input]
        if spec.output in unit:
            for topic in (command_topic(d), command_stamped_topic(d), f"/plant/{d}/u_ss"):
                out[topic] = unit[spec.output]
    return out


def run_scenario(scenario, *, out_path=None, link: str = "ros", controllers=None, domain_id=None,
                 launch: bool = True, progress: bool = False, log=None, on_started=None,
                 wait_subscribers=(), netns: bool = False, accept_unstamped: bool = False,
                 respawn: bool = False, rt_priority: int | None = None, namespace: str = "/",
                 discovery_guard: float = DISCOVERY_GUARD):
    """Run a scenario and record it.

    Parameters
    ----------
    scenario : Scenario
    out_path : path, optional
        The MCAP file (default: ``recordings/<name>-<link>-<stamp>.mcap``).
    link : {"ros", "local"}
        Commands from ROS 2 nodes, or computed in this process (the reference).
    controllers : path, optional
        Controller file or name (default: the scenario's, else the committed design).
    domain_id : int, optional
        ROS domain (default: :func:`interarea.wire.rosenv.choose_domain_id`).
    launch : bool
        Start the nodes (else use nodes already running in the domain).
    progress : bool
        Progress bar of simulated time on stderr.
    log : callable
        Receives status lines (default: stderr).
    on_started : callable, optional
        Called with the launcher once the nodes are up (tests use it).
    wait_subscribers : list of str
        Before the first step, wait until each of these topics has a
        subscriber besides the nodes (:meth:`RosLink.wait_subscribers`).
    netns : bool
        Put the bridge and each node on a host of its own: network namespaces
        on a private subnet (:class:`interarea.wire.netns.PrivateNetwork`),
        removed when the run ends. Needs root; with ``launch`` only. This
        process's main thread stays in the bridge's namespace afterwards.
    accept_unstamped : bool
        Apply commands without a run id (a controller of another tool); by
        default refused and reported (:class:`RosLink`).
    respawn : bool
        Start a node again when it dies during the run
        (:class:`~interarea.controllers.launcher.Launcher`); it comes back with
        zero state and the run's steady-state input bias (the measurement at
        t = 0), and the run records the gap and the return (faults
        ``timeout`` and ``recovered``).
    rt_priority : int, optional
        Real-time scheduling for the run (:mod:`interarea.bridge.rtsched`: SCHED_FIFO at this
        priority, inherited by the DDS threads and the nodes; locked memory; the garbage collector
        frozen), each measure where the machine permits it, said in the log and the metadata.

    namespace : str
        ROS namespace of the bridge and of the nodes it starts (default ``/``): every topic of the
        run is under it (``/grid1/csc/measurement``, ``/grid1/clock``), so runs in different
        namespaces share a ROS domain without meeting (:func:`interarea.wire.topics.ros_name`). The
        recording names the topics as in the root namespace and keeps the namespace in ``run``.
    discovery_guard : float
        Wall seconds the bridge listens in the domain, from the creation of its topics, before the
        first step: the window in which another run sharing the domain is refused
        (:data:`interarea.wire.rosenv.DISCOVERY_GUARD`).

    Returns
    -------
    (RunResult, Path)
    """
    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    if not 0 <= discovery_guard < float("inf"):
        raise UserError(f"--discovery-guard {discovery_guard} must be a finite number of seconds >= 0")
    try:
        namespace = check_namespace(namespace)
    except ValueError as exc:
        raise UserError(f"--namespace: {exc}") from None
    if namespace != ROOT_NAMESPACE and link != "ros":
        raise UserError("--namespace puts the run's ROS 2 topics under a namespace: it needs ROS 2 (not with --no-ros)")
    if netns and link != "ros":
        raise UserError("--netns puts the bridge and the nodes on hosts of their own: it needs ROS 2 "
                        "(not with --no-ros)")
    if respawn and (link != "ros" or not launch):
        raise UserError("--respawn restarts the nodes this run starts: not with --no-ros or --no-launch "
                        "(interarea launch --respawn does it for nodes started on their own)")
    if netns and not launch:
        raise UserError("--netns starts the nodes in their namespaces itself: it cannot use nodes already "
                        "running (not with --no-launch)")
    if netns:
        from interarea.wire.netns import unavailable
        why = unavailable()
        if why:
            raise UserError(f"--netns: {why}")
    cpath = controllers if controllers is not None else scenario.controllers
    cfile = load_controller_file(cpath)
    for w in cfile.warnings():
        log(f"[bridge] warning: {w}")
    specs = {d: cfile.spec(d) for d in scenario.devices}
    # Refuse a controller the step cannot represent before anything starts.
    refs = {d: DiscreteController(specs[d], scenario.step_size) for d in scenario.devices}
    fmu = ensure_fmu(scenario, progress=log)
    out = Path(out_path) if out_path is not None else default_output(scenario, link)
    if not out.parent.is_dir():
        if out_path is None:
            out.parent.mkdir(parents=True, exist_ok=True)
        else:
            raise UserError(f"cannot write {out}: folder {out.parent} does not exist")
    check_events(fmu, scenario)   # every event's bus and circuit, before any process starts
    plant = FmuPlant(fmu)
    try:
        check_signals(plant, signal_list(scenario, specs))  # before any process starts
    except BaseException:
        plant.close()
        raise
    run_id = new_run_id()
    measures = []
    if rt_priority is not None:
        from interarea.bridge import rtsched

        try:
            measures = rtsched.apply(rt_priority)
        except ValueError as exc:
            plant.close()
            raise UserError(f"--rt-priority: {exc}") from None
        for m in measures:
            log(f"[bridge] real time: {m}")
    launcher = None
    rclpy_ctx = None
    rec = None
    result = None
    status = "error"
    try:
        if link == "local":
            lk = LocalLink(refs, run_id)
        else:
            bias = None
            if respawn:
                # The steady state the run starts in: a respawned node's bias (not its first, disturbed sample).
                y0 = plant.output_reader([specs[d].input for d in scenario.devices])()
                bias = {d: float(v) for d, v in zip(scenario.devices, y0) if specs[d].input_bias is None}
            lk, launcher, rclpy_ctx, domain_id = _start_ros(scenario, cfile, domain_id, launch, log,
                                                            wait_subscribers, run_id, netns, accept_unstamped,
                                                            bias, namespace, discovery_guard)
            if on_started is not None:
                on_started(launcher)
        sim = CoSimulation(scenario, plant, specs, lk, None, progress)
        network = launcher.network if launcher is not None else None
        meta = run_metadata(scenario, cfile, fmu, plant.model_description, lk.mode, domain_id, run_id, network)
        if namespace != ROOT_NAMESPACE:
            meta["run"]["namespace"] = namespace
        if measures:
            meta["run"]["realtime_measures"] = json.dumps(measures)
        rec = Recorder(out, meta, metadata_topic=True)   # the metadata also as a topic: converters keep it
        sim.rec = rec
        log(f"[bridge] {scenario.name}: {lk.mode}, {scenario.duration:g} s at h = {scenario.step_size:g} s, "
            f"devices {','.join(scenario.devices) or 'none'}, recording {out}")
        result = sim.run()
        status = "completed" if not result.fault_devices else "completed with controller faults"
        return result, out
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        # A second Ctrl-C (or SIGTERM) must not cut the cleanup short: the recording would lose its
        # summary and footer. SIGKILL still ends everything (the nodes stop by themselves then).
        with _signals_deferred(log):
            if measures:
                from interarea.bridge import rtsched

                rtsched.restore()
            plant.close()
            if rclpy_ctx is not None:
                rclpy_ctx()
            codes = launcher.stop() if launcher is not None else {}
            traffic = None
            if launcher is not None and launcher.network is not None:
                try:
                    traffic = launcher.network.traffic()
                except UserError as exc:
                    log(f"[bridge] warning: the links' counters were not read: {exc}")
                launcher.network.down()
            if rec is not None:
                summary = result.summary() if result is not None else {}
                summary["status"] = status
                if launcher is not None:
                    summary["node_exit_status"] = json.dumps({node_name(d): c for d, c in codes.items()})
                    if launcher.respawn:
                        summary["node_respawns"] = json.dumps({node_name(d): k for d, k in launcher.respawns.items()})
                if traffic is not None:
                    summary["network_traffic"] = json.dumps(traffic)
                rec.close(summary)


@contextmanager
def _signals_deferred(log):
    """Within the block, SIGINT and SIGTERM are noted and ignored (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def note(signum, frame):
        log(f"[bridge] {signal.Signals(signum).name} ignored while the nodes are stopped and the recording "
            f"is closed (SIGKILL would leave a partial recording)")

    prev = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in prev.items():
            signal.signal(sig, handler)


def check_events(fmu_path, scenario) -> None:
    """Apply the scenario's events, in order, to a throwaway instance of the plant: refuse bad targets now.

    A fault at a bus the case does not have, a circuit it does not have or an
    opening that islands the network (the FMU refuses those) would otherwise
    be found only when the event fires, after the nodes started and with a
    partial recording.

    Raises
    ------
    UserError
        Naming the scenario file, the event and the reason.
    """
    if not scenario.events:
        return
    plant = FmuPlant(fmu_path, instance_name="event-check")
    try:
        for ev in scenario.events:
            if ev.action in ("open", "close") and f"{ev.line}.in_service" not in plant.vars:
                raise UserError(f"scenario {scenario.path}: event {json.dumps(ev.describe())}: the plant has no "
                                f"circuit {ev.line} (circuits are named like line_1_2_1; see interarea "
                                f"powerflow --json for the branches)")
            try:
                plant.apply_event(ev)
            except UserError as exc:   # its message names the event
                raise UserError(f"scenario {scenario.path}: {exc}") from None
    finally:
        plant.close()


#: Whether this process has started ROS 2 (a run with ``netns`` must be the first).
_ROS_STARTED = False


def _start_ros(scenario, cfile, domain_id, launch, log, wait_subscribers, run_id, netns=False,
               accept_unstamped=False, respawn_bias=None, namespace="/", discovery_guard=DISCOVERY_GUARD):
    """rclpy in this process, the nodes, the bridge's link; returns (link, launcher, closer, domain).

    Everything that starts is inside one ``try``: an error or a Ctrl-C at any
    point (also while the nodes are starting) stops the nodes (and removes the
    private network) before it propagates.
    """
    # The ROS side only here: a --no-ros run neither loads rclpy nor starts DDS.
    from interarea.controllers.launcher import Launcher

    domain_id = choose_domain_id(domain_id)
    apply_to_this_process(domain_id)
    import rclpy

    from interarea.bridge.rosio import RosLink

    launcher = None
    ctx = node = lk = network = None

    def close():
        if lk is not None:
            lk.close()
        if node is not None:
            node.destroy_node()
        if ctx is not None:
            rclpy.shutdown(context=ctx)

    global _ROS_STARTED
    if netns and _ROS_STARTED:
        # Fast DDS keeps per-process state (the interfaces it found, its transports) from the first
        # participant: a participant made later in a namespace announces the old addresses.
        raise UserError("--netns must be this process's first ROS 2 run (Fast DDS keeps the network it "
                        "found first); start a new process for it")
    _ROS_STARTED = True
    try:
        if netns:
            from interarea.wire.netns import PREFIX_LEN, SUBNET, PrivateNetwork

            network = PrivateNetwork(["bridge", *scenario.devices])
            network.up()
            network.join("bridge")           # before rclpy.init: the DDS threads inherit the namespace
            log(f"[bridge] private network {SUBNET}.0/{PREFIX_LEN}: "
                + ", ".join(f"{h} {network.address(h)}" for h in network.hosts))
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx, domain_id=domain_id)
        # No parameter services: the bridge has no parameters to change (its options are the
        # scenario's), and services no executor serves would leave `ros2 param list` hanging.
        node = rclpy.create_node("interarea_bridge", context=ctx, start_parameter_services=False,
                                 namespace=namespace)
        sc = scenario
        signals = signal_list(sc, {d: cfile.spec(d) for d in sc.devices})
        # The link's topics before the nodes start: discovery of this run's endpoints by anyone else
        # in the domain (another run's nodes, an intruder) then has the nodes' start-up time too.
        # A run that starts its nodes gives them a key: every message is tagged (wire/auth.py).
        key = auth.new_key() if launch else None
        lk = RosLink(node, sc.devices, signals, sc.command_timeout, lockstep=(sc.mode == "lockstep"),
                     on_timeout=sc.on_timeout, run_id=run_id, accept_unstamped=accept_unstamped, key=key,
                     discovery_guard=discovery_guard)
        if launch:
            # The run's time is the simulated time the bridge publishes on /clock: the nodes' clocks
            # (their diagnostics' stamps) follow it. The bridge itself is the clock's source and stamps
            # with the simulated time it computes, as a simulator's clock publisher does.
            launcher = Launcher(scenario.devices, domain_id, controllers=cfile.path,
                                step_size=scenario.step_size, log=log, run_id=run_id, network=network,
                                respawn=respawn_bias is not None, key=key, namespace=namespace,
                                extra_args={d: ["-p", "use_sim_time:=true"] for d in scenario.devices})
            for d, b in (respawn_bias or {}).items():
                launcher.respawn_args[d] = ["-p", f"input_bias:={b!r}"]
            launcher.start()
            launcher.wait_in_graph(node)
            lk.respawned = lambda: dict(launcher.respawns)
        lk.wait_ready()
        log(f"[bridge] nodes answering: {', '.join(node_name(d) for d in sc.devices)}")
        lk.wait_subscribers(list(wait_subscribers), log=log)
    except BaseException:
        with _signals_deferred(log):
            close()
            if launcher is not None:
                launcher.stop()
            if network is not None:
                network.down()
        raise
    return lk, launcher, close, domain_id


def report_line(result: RunResult, out: Path) -> str:
    s = result.summary()
    line = (f"[bridge] wrote {out}: {s['steps']} steps, {s['sim_s']:g} s simulated in {s['wall_s']:g} s "
            f"({s['realtime_factor']:g}x real time)")
    if s.get("roundtrip_ms_median") is not None:
        line += f", round trip median {s['roundtrip_ms_median']:.3g} ms p99 {s['roundtrip_ms_p99']:.3g} ms"
    if "jitter_ms_p99" in s:
        line += f", jitter p99 {s['jitter_ms_p99']:.3g} ms, missed deadlines {s['missed_deadlines']}"
    if result.fault_devices:
        line += f"; FAULTS: {', '.join(node_name(d) for d in result.fault_devices)} (exit status {result.exit_status})"
    return line
