"""The bridge's ROS 2 side: publishing a step, collecting the commands that answer it.

Lockstep (:meth:`RosLink.collect` with ``lockstep=True``): after publishing
step k the bridge waits until every device in the loop has answered step k
on ``/<dev>/command_stamped``. A command carrying another step index is
stale and dropped (recorded); so is an answer that arrives after its step
was closed. A device that has not answered within ``command_timeout`` wall
seconds is *lost*: the step goes on without it (the loop holds or zeroes its
signal) and the bridge stops waiting for it -- except every
:data:`PROBE_EVERY` steps, when it waits up to :data:`PROBE_WAIT` s for the
lost device's answer to that step; an answer to the current step re-admits
the device (recorded as ``recovered``). A dead node so costs 20 ms per 100
steps, and a node that was only slow comes back.

Real time (``lockstep=False``): nothing waits; the latest command of each
device is used, whatever step it answers (its age in steps is recorded); a
device with no new command for ``command_timeout`` wall seconds is lost.

Two runs in one ROS domain (see :mod:`interarea.wire.topics`, run
id): commands of another run are dropped and reported (``crosstalk``), so
they can never steer this run; before the first step the bridge refuses to
start when a node answers its ping as busy with another run or another
bridge publishes on its measurement topics, and during the run it checks
the publishers once a second.

Hot-path messages are published as serialized CDR and taken from raw
subscriptions (:mod:`interarea.wire.cdr`). The plain Float64 topics
and ``/clock`` are published only while someone subscribes (checked once a
second), because the bridge records them itself and every publish costs
time on the hot path.
"""

# diagnostic_msgs, rosgraph_msgs, std_msgs: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import math
import time

from interarea.bridge.core import Answer, LinkNote
from interarea.core.errors import UserError
from interarea.wire import auth, cdr
from interarea.wire.msgdefs import DIAGNOSTIC_ARRAY
from interarea.wire.rosenv import DISCOVERY_GUARD
from interarea.wire.topics import (
    BRIDGE_FAULTS_TOPIC,
    CLOCK_TOPIC,
    DIAGNOSTICS_TOPIC,
    END_STEP,
    FLAG_BUSY,
    FLAG_PING,
    FLAG_SHARED,
    MEASUREMENT_LABEL,
    MEASUREMENT_LABEL_SIGNED,
    PING_STEP,
    SCENARIO_EVENTS_TOPIC,
    command_stamped_topic,
    measurement_topic,
    node_name,
    reliable_qos,
    ros_name,
    run_id_of,
    signal_topic,
)

#: Steps between two chances for a lost device to answer again (lockstep).
PROBE_EVERY = 100
#: How long such a chance lasts, wall s.
PROBE_WAIT = 0.02
#: How long nodes may answer "busy with another run" before the bridge refuses, wall s: a node started
#: on its own frees itself one second after its last run fell silent (controllers.node.REBIND_IDLE).
BUSY_PATIENCE = 2.5
#: Graph checks (one a second) a new publisher may stay without its node's name before it is reported;
#: more while a respawned node of the device is due (a process starting on a loaded machine can take
#: seconds before discovery carries its node's name).
UNNAMED_CHECKS = 3
UNNAMED_CHECKS_RESPAWN = 15


class RosLink:
    """Topics of one bridge node.

    Parameters
    ----------
    node : rclpy.node.Node
    devices : list of str
        Devices in the loop.
    signals : list of str
        FMU outputs published on ``/plant/...``.
    command_timeout : float
        Wall seconds (see the module docstring).
    lockstep : bool
    on_timeout : {"hold", "zero"}
    run_id : int
        This run's id, sent with every measurement; commands must echo it.
    accept_unstamped : bool
        Also apply commands without a run id (run 0: a controller of another tool that does not
        echo it); by default they are refused and reported like any publisher not of this run.
    key : bytes, optional
        The run's key (:mod:`interarea.wire.auth`): measurements go out tagged, and a command of
        this run without a valid tag is refused and reported. None: no tags (nodes not started by
        this run do not have the key).
    discovery_guard : float
        Wall seconds from the creation of the topics before :meth:`wait_ready` may return
        (:data:`interarea.wire.rosenv.DISCOVERY_GUARD`).
    """

    def __init__(self, node, devices, signals, command_timeout: float, lockstep: bool = True,
                 on_timeout: str = "hold", run_id: int = 0, accept_unstamped: bool = False,
                 discovery_guard: float = DISCOVERY_GUARD,
                 key: bytes | None = None):
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64, Float64MultiArray, String

        from interarea.wire.waitset import SubscriptionWaiter

        self.node = node
        self.devices = list(devices)
        self.lockstep = lockstep
        self.mode = "ros2 lockstep" if lockstep else "ros2 real time"
        self.timeout = float(command_timeout)
        self.on_timeout = on_timeout
        self.run_id = int(run_id)
        self.accept_unstamped = bool(accept_unstamped)
        self.discovery_guard = float(discovery_guard)
        self.key = key
        self._meas_label = MEASUREMENT_LABEL_SIGNED if key else MEASUREMENT_LABEL
        self.forged: dict = {}                 # device -> commands with this run's id but no valid tag
        qos = reliable_qos()
        self.pub_clock = node.create_publisher(Clock, ros_name(CLOCK_TOPIC), qos)
        self.pub_sig = [node.create_publisher(Float64, ros_name(signal_topic(s)), qos) for s in signals]
        self.pub_meas = {d: node.create_publisher(Float64MultiArray, ros_name(measurement_topic(d)), qos)
                         for d in devices}
        self.pub_u = {d: node.create_publisher(Float64, ros_name(f"/plant/{d}/u_ss"), qos) for d in devices}
        self.pub_diag = node.create_publisher(DiagnosticArray, ros_name(DIAGNOSTICS_TOPIC), qos)
        self.pub_text = {t: node.create_publisher(String, ros_name(t), qos) for t in (SCENARIO_EVENTS_TOPIC,
                                                                           BRIDGE_FAULTS_TOPIC)}
        self.sub_cmd = {d: node.create_subscription(Float64MultiArray, ros_name(command_stamped_topic(d)), _noop, qos,
                                                    raw=True) for d in devices}
        self.sub_diag = node.create_subscription(DiagnosticArray, ros_name(DIAGNOSTICS_TOPIC), _noop, qos)
        self._dev_of = {id(s): d for d, s in self.sub_cmd.items()}
        self.waiter = SubscriptionWaiter(node, list(self.sub_cmd.values()) + [self.sub_diag])
        self.latest: dict[str, Answer] = {}
        self.latest_wall: dict[str, float] = {}
        self.lost: dict[str, float] = {}
        self.stale = {d: 0 for d in devices}
        self.answered = {d: 0 for d in devices}
        self.ping_ok: set = set()
        self.busy: dict = {}                   # device -> when its node first answered "busy with another run"
        self.foreign: dict = {}                # (device, run id) -> commands of another run dropped
        self.shared: set = set()               # devices whose node has just seen another run's messages
        self.unstamped: dict = {}              # device -> commands without a run id refused
        self._unstamped_since: dict = {}       # device -> when the first of them came
        self._trusted: dict = {}               # topic -> publisher GIDs in the graph when the run started
        self._intruders: set = set()           # (topic, GID) reported
        self._unnamed: dict = {}               # (topic, GID) -> checks its node's name was still unknown
        #: device -> how many times the run's launcher has started its node again (set by the run):
        #: that many new publishers named like the device's node are the respawned node, not intruders.
        self.respawned = lambda: {}
        self._respawns_seen = {d: 0 for d in self.devices}
        self._created = time.monotonic()
        self._other_bridge = False
        self._diag_in: list = []
        self._pending: dict[str, Answer] = {}
        self._notes: list[LinkNote] = []
        self._k = PING_STEP
        self._collected = False
        self._arrival = 0.0
        self._listen_plain = True
        self._listen_clock = True

    # -- message intake -----------------------------------------------------------------------
    def _take(self, timeout_s: float | None) -> None:
        for sub, msg in self.waiter.wait(timeout_s):
            if sub is self.sub_diag:
                if not any(st.name.startswith("bridge") for st in msg.status):
                    self._diag_in.append(msg)
                continue
            dev = self._dev_of[id(sub)]
            try:
                _label, v = cdr.parse_float64_array(msg)
                a = Answer(int(v[0]), float(v[1]), float(v[2]), int(v[3]), run_id_of(v))
            except Exception as exc:  # noqa: BLE001 - any undecodable answer is a fault, not a crash
                self._notes.append(LinkNote(dev, "invalid", f"undecodable command ({exc})"))
                continue
            if a.run != self.run_id:
                if a.run:
                    self._foreign(dev, a.run)
                    continue
                if not self.accept_unstamped:    # run 0: not echoing the run id (another tool, or an intruder)
                    self._unstamped(dev)
                    continue
            elif self.key is not None and not auth.verify(self.key, v, 5):
                self._forged(dev)                # this run's id without the key: a copied id
                continue
            if a.k == PING_STEP and a.flags & FLAG_PING:
                if a.flags & FLAG_SHARED:
                    self.shared.add(dev)
                if a.flags & FLAG_BUSY:
                    self.busy.setdefault(dev, time.monotonic())
                else:
                    self.ping_ok.add(dev)
                    self.busy.pop(dev, None)
                continue
            now = time.perf_counter()
            self.latest[dev] = a
            self.latest_wall[dev] = now
            if self.lockstep:
                if a.k == self._k and not self._collected:
                    self._pending[dev] = a
                    self._arrival = now
                else:
                    self.stale[dev] += 1
                    self._notes.append(LinkNote(dev, "stale", f"command for step {a.k} arrived at step "
                                                              f"{self._k}: dropped"))

    def _refused(self, counts: dict, key, dev: str, kind: str, text) -> bool:
        """Count a refused command under ``key``; the first one is noted (``text()``). Whether it was the first."""
        n = counts.get(key, 0)
        counts[key] = n + 1
        if n == 0:
            self._notes.append(LinkNote(dev, kind, text()))
        return n == 0

    def _foreign(self, dev: str, run: int) -> None:
        """A command of another run: dropped, and reported once per device and run."""
        self._refused(self.foreign, (dev, run), dev, "crosstalk", lambda: (
            f"commands of another run (id {run}) on {command_stamped_topic(dev)} dropped: two runs share ROS "
            f"domain {self.node.context.get_domain_id()}"))

    def _forged(self, dev: str) -> None:
        """A command with this run's id but no valid tag: refused, reported once per device."""
        self._refused(self.forged, dev, dev, "intruder", lambda: (
            f"commands with this run's id but without a valid tag on {command_stamped_topic(dev)} refused (a "
            f"publisher that copied the run id; the run's nodes have its key)"))

    def _send(self, dev: str, values) -> None:
        """A measurement-topic message of this run (tagged when the run has a key)."""
        if self.key is not None:
            values = auth.signed(self.key, values)
        self.pub_meas[dev].publish(cdr.cdr_float64_array(self._meas_label, values))

    def _unstamped(self, dev: str) -> None:
        """A command without a run id: refused (unless accept_unstamped), reported once per device."""
        if self._refused(self.unstamped, dev, dev, "intruder", lambda: (
                f"commands without this run's id on {command_stamped_topic(dev)} refused (a publisher not of "
                f"this run; --accept-unstamped admits a controller of another tool)")):
            self._unstamped_since[dev] = time.monotonic()

    def _publishers(self, topic: str) -> dict:
        """GID -> ``namespace/name`` of the nodes publishing on ``topic`` (the ROS graph)."""
        return {".".join(f"{b:02x}" for b in i.endpoint_gid): f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.node.get_publishers_info_by_topic(ros_name(topic))}

    def _own_node(self, dev: str) -> str:
        """``namespace/name`` of the device's node as this run starts it (in the bridge's namespace)."""
        return f"{self.node.get_namespace().rstrip('/')}/{node_name(dev)}"

    def _guarded_topics(self) -> list[str]:
        return [t for d in self.devices for t in (command_stamped_topic(d), measurement_topic(d))]

    def trust_current_publishers(self) -> None:
        """Take the publishers now in the graph (this bridge, the run's nodes) as the run's own."""
        self._trusted = {t: set(self._publishers(t)) for t in self._guarded_topics()}
        for t in self._guarded_topics():
            if t.endswith("/command_stamped") and len(self._trusted[t]) > 1:
                self._notes.append(LinkNote(t.split("/")[1], "intruder", f"{len(self._trusted[t])} publishers on "
                                            f"{t} when the run started: {self._describe(t, self._trusted[t])}"))

    def _describe(self, topic: str, gids) -> str:
        names = self._publishers(topic)
        return ", ".join(f"{names.get(g, '?')} (gid {g})" for g in sorted(gids))

    def _check_publishers(self) -> None:
        """Report (once each) publishers on the run's topics that were not there when it started.

        rclpy does not give a message's publisher GID here (its message info has no such field), so
        a message cannot be refused by its sender: an intruder's commands are refused by their run id
        and tag (:meth:`_take`), and this check says who published (docs/ros.md, *Who may talk*).
        """
        respawned = self.respawned()
        for t in self._guarded_topics():
            pubs = self._publishers(t)
            dev = t.split("/")[1]
            for g in sorted(set(pubs) - self._trusted.get(t, set())):
                if (t, g) in self._intruders:
                    continue
                name = pubs[g]
                # Discovery can show an endpoint before its node's name: wait a few checks for it.
                due = respawned.get(dev, 0) > self._respawns_seen[dev]
                patience = UNNAMED_CHECKS_RESPAWN if due else UNNAMED_CHECKS
                if "_NODE_NAME_UNKNOWN_" in name and self._unnamed.get((t, g), 0) < patience:
                    self._unnamed[(t, g)] = self._unnamed.get((t, g), 0) + 1
                    continue
                if (t.endswith("/command_stamped") and name == self._own_node(dev)
                        and respawned.get(dev, 0) > self._respawns_seen[dev]):
                    self._respawns_seen[dev] += 1
                    self._trusted[t].add(g)
                    self._notes.append(LinkNote(dev, "respawned", f"{name} (gid {g}) publishes on {t}: the node "
                                                f"this run started again ({self._respawns_seen[dev]})"))
                    continue
                self._intruders.add((t, g))
                self._notes.append(LinkNote(dev, "intruder", f"{name} (gid {g}) publishes on {t}: not of this run"))

    def other_bridges(self) -> list[str]:
        """Measurement topics of this run on which someone else publishes too (another bridge)."""
        return [measurement_topic(d) for d in self.devices
                if self.node.count_publishers(ros_name(measurement_topic(d))) > 1]

    def _refuse_if_shared(self) -> None:
        """UserError when another run uses this domain.

        Its signs: a node busy with another run; a node of this run that has just
        seen another run's messages (FLAG_SHARED); another run's commands; another
        bridge's publisher on a measurement topic. Any one is enough, since
        discovery can show them in any order.
        """
        dom = self.node.context.get_domain_id()
        now = time.monotonic()
        seen = {d for d, _run in self.foreign} | self.shared
        if seen:
            names = ", ".join(node_name(d) for d in self.devices if d in seen)
            raise UserError(f"another run's messages reach {names} in ROS domain {dom}: two runs cannot share "
                            f"one domain; give this run another --domain-id")
        if any(now - t0 > BUSY_PATIENCE for t0 in self.busy.values()):
            names = ", ".join(node_name(d) for d in self.devices if d in self.busy)
            raise UserError(f"{names} in ROS domain {dom} serve(s) another run: two runs cannot share "
                            f"one domain; give this run another --domain-id")
        others = self.other_bridges()
        if others:
            raise UserError(f"another bridge publishes on {', '.join(others)} in ROS domain {dom}: two runs "
                            f"cannot share one domain; give this run another --domain-id")

    # -- lifecycle ----------------------------------------------------------------------------
    def wait_ready(self, timeout: float = 30.0) -> None:
        """Block until every device's node is matched both ways and answers the ping.

        Raises
        ------
        UserError
            Naming the devices that did not come up in time, or saying that
            another run shares the ROS domain (:meth:`_refuse_if_shared`).
        """
        t_end = time.monotonic() + timeout
        next_ping = 0.0
        ping = (PING_STEP, 0.0, 0.0, math.nan, self.run_id)
        while True:
            now = time.monotonic()
            if now >= next_ping:
                # Every device, also those that answered: until the run starts, a node's answer can
                # still bring FLAG_SHARED.
                for d in self.devices:
                    if self.pub_meas[d].get_subscription_count() > 0:
                        self._send(d, ping)
                next_ping = now + 0.2
            self._take(0.05)
            self._refuse_if_shared()
            lone = [d for d in self.devices if d not in self.ping_ok
                    and now - self._unstamped_since.get(d, now) > BUSY_PATIENCE]
            if lone:
                raise UserError(f"{', '.join(node_name(d) for d in lone)} answer(s) the ping without this run's "
                                f"id (a controller of another tool?): refused; --accept-unstamped admits it")
            if self.ping_ok >= set(self.devices) and now - self._created >= self.discovery_guard:
                self._notes = [n for n in self._notes if n.kind in ("crosstalk", "intruder")]
                self.trust_current_publishers()
                return
            if now >= t_end:
                missing = [node_name(d) for d in self.devices if d not in self.ping_ok]
                raise UserError(f"no answer from {', '.join(missing)} on its measurement topic within "
                                f"{timeout:g} s (is the node running, in ROS_DOMAIN_ID "
                                f"{self.node.context.get_domain_id()}?)")

    def wait_subscribers(self, topics, timeout: float = 30.0, log=None) -> None:
        """Block until each of ``topics`` has a matched subscriber besides the controller nodes.

        A plotter or recorder started before the run then receives the first
        step: with volatile durability a subscriber misses what was published
        before it matched, and a lockstep run can be over in a fraction of a
        second. On a measurement topic the device's node is one subscriber,
        so two are needed.

        Parameters
        ----------
        topics : list of str
            Topics this bridge publishes (``/clock``, ``/plant/...``, ``/<dev>/measurement``, ...).

        Raises
        ------
        UserError
            A topic this bridge does not publish, or topics still without a
            listener after ``timeout`` s.
        """
        pubs = {p.topic_name: (p, 1) for p in [self.pub_clock, self.pub_diag, *self.pub_sig,
                                               *self.pub_u.values(), *self.pub_text.values()]}
        pubs.update({p.topic_name: (p, 2) for p in self.pub_meas.values()})
        ns = self.node.get_namespace().rstrip("/")
        if ns:   # in a namespace: a topic by its full name (/grid1/clock) or as the run names it (/clock)
            pubs.update({t[len(ns):]: v for t, v in list(pubs.items()) if t.startswith(ns + "/")})
        unknown = [t for t in topics if t not in pubs]
        if unknown:
            raise UserError(f"--wait-for-subscribers: this run does not publish {', '.join(unknown)} "
                            f"(it publishes {', '.join(sorted(pubs))})")
        want = [pubs[t] + (t,) for t in topics]
        t_end = time.monotonic() + timeout
        while True:
            short = [t for p, n, t in want if p.get_subscription_count() < n]
            if not short:
                if topics and log is not None:
                    log(f"[bridge] subscribers matched on {', '.join(topics)}")
                return
            if time.monotonic() >= t_end:
                raise UserError(f"no subscriber within {timeout:g} s on {', '.join(short)}")
            self._take(0.05)   # keep the nodes' answers and diagnostics flowing meanwhile

    def start(self) -> None:
        self._t_start = time.perf_counter()
        self._check_listeners()

    def _check_listeners(self) -> None:
        self._listen_plain = any(p.get_subscription_count() > 0 for p in self.pub_sig + list(self.pub_u.values()))
        self._listen_clock = self.pub_clock.get_subscription_count() > 0

    # -- one step -----------------------------------------------------------------------------
    def last_arrival(self, t_pub: float) -> float:
        """Arrival time of this step's last command (lockstep), else now: the round trip's end."""
        return self._arrival if self.lockstep and self._arrival >= t_pub else time.perf_counter()

    def publish_step(self, k: int, t_ns: int, h_ns: int, signals, meas) -> None:
        """Publish step k's measurements ([k, t, h, y], with this run's id as the fifth value)."""
        self._k = k
        self._pending = {}
        self._arrival = 0.0
        self._collected = False
        for d, m in meas.items():
            self._send(d, (*m[:4], self.run_id))
        self.publish_signals(t_ns, signals)

    def publish_signals(self, t_ns: int, signals) -> None:
        """``/clock`` and the plain signal topics (only while someone listens)."""
        if self._listen_clock:
            self.pub_clock.publish(cdr.cdr_clock(t_ns))
        if self._listen_plain:
            for p, v in zip(self.pub_sig, signals):
                p.publish(cdr.cdr_float64(v))

    def collect(self, k: int) -> tuple[dict, list]:
        """Answers for step k (lockstep) or the latest answers (real time), and notes."""
        if self.lockstep:
            return self._collect_lockstep(k)
        return self._collect_latest(k)

    def _collect_lockstep(self, k: int) -> tuple[dict, list]:
        start = time.perf_counter()
        deadline = start + self.timeout
        probe_until = start + min(self.timeout, PROBE_WAIT) if k % PROBE_EVERY == 0 else start
        while True:
            now = time.perf_counter()
            waiting = [d for d in self.devices if d not in self._pending and d not in self.lost]
            probing = [d for d in self.lost if d not in self._pending] if now < probe_until else []
            if not waiting and not probing:
                break
            if waiting and now >= deadline:
                for d in waiting:
                    self.lost[d] = start
                    self._notes.append(LinkNote(d, "timeout", f"no command for step {k} within {self.timeout:g} s: "
                                                              f"{node_name(d)} marked lost, supplementary signal "
                                                              f"{'held' if self.on_timeout == 'hold' else 'zeroed'}"))
                break
            self._take(max(0.0, (deadline if waiting else probe_until) - now))
        self._take(0)  # a lost device's answer to this very step may already be here
        self._collected = True
        for d in list(self.lost):
            if d in self._pending:
                del self.lost[d]
                self._notes.append(LinkNote(d, "recovered", f"{node_name(d)} answered step {k} again"))
        for d in self._pending:
            self.answered[d] += 1
        notes, self._notes = self._notes, []
        return dict(self._pending), notes

    def _collect_latest(self, k: int) -> tuple[dict, list]:
        self._take(0)
        now = time.perf_counter()
        out = {}
        for d in self.devices:
            a = self.latest.get(d)
            last = self.latest_wall.get(d, self._t_start)
            if now - last > self.timeout:
                if d not in self.lost:
                    self.lost[d] = now
                    self._notes.append(LinkNote(d, "timeout", f"no command for {now - last:.3g} s at step {k}: "
                                                              f"{node_name(d)} marked lost"))
                continue
            if d in self.lost:
                del self.lost[d]
                self._notes.append(LinkNote(d, "recovered", f"{node_name(d)} commands again at step {k}"))
            if a is not None:
                out[d] = a
                self.answered[d] += 1
        notes, self._notes = self._notes, []
        return out, notes

    def idle_until(self, wall_deadline: float) -> None:
        """Wait for a wall-clock instant, taking commands meanwhile."""
        while True:
            dt = wall_deadline - time.perf_counter()
            if dt <= 0:
                return
            # The wait set's timeout is coarse under load; sleep the last 0.3 ms on the clock.
            if dt > 3e-4:
                self._take(dt - 3e-4)
            else:
                time.sleep(dt)

    def publish_inputs(self, t_ns: int, applied: dict) -> None:
        if self._listen_plain:
            for d, p in self.pub_u.items():
                p.publish(cdr.cdr_float64(applied[d]))

    def publish_text(self, topic: str, text: str) -> None:
        self.pub_text[topic].publish(cdr.cdr_string(text))

    def housekeeping(self, t_ns: int, status: dict) -> list:
        """Once a second: bridge diagnostics out, node diagnostics in; returns what to record."""
        from interarea.wire.messages import ERROR, OK, WARN, diagnostics

        self._check_listeners()
        self._check_publishers()
        others = self.other_bridges()
        if others and not self._other_bridge:
            self._other_bridge = True
            self._notes.append(LinkNote("bridge", "crosstalk", f"another bridge publishes on "
                                        f"{', '.join(others)}: two runs share ROS domain "
                                        f"{self.node.context.get_domain_id()} (its messages are ignored)"))
        rows = [(OK, "bridge: co-simulation", f"{self.mode}, step {status['step']}, t = {status['t']:.3f} s",
                 "bridge", {k: v for k, v in status.items()})]
        for d in self.devices:
            if d in self.lost:
                lvl, text = ERROR, f"{node_name(d)} lost (no command within {self.timeout:g} s)"
            elif self.stale[d]:
                lvl, text = WARN, f"{self.stale[d]} stale command(s) dropped"
            else:
                lvl, text = OK, "answering"
            rows.append((lvl, f"bridge: {d} link", text, d,
                         {"answered": self.answered[d], "stale": self.stale[d], "lost": d in self.lost}))
        if self.foreign or self._other_bridge:
            rows.append((WARN, "bridge: cross-talk", "another run shares this ROS domain; its messages are "
                         "dropped", "bridge", {"foreign_commands": sum(self.foreign.values()),
                                               "other_bridge": self._other_bridge}))
        msg = diagnostics(t_ns, rows)
        self.pub_diag.publish(msg)
        out = [(DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY, msg)]
        self._take(0)
        out += [(DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY, m) for m in self._diag_in]
        self._diag_in = []
        return out

    _t_start = 0.0

    def close(self) -> None:
        """Say goodbye on the measurement topics (nodes started on their own are free at once), then leave."""
        for d in self.devices:
            self._send(d, (END_STEP, 0.0, 0.0, math.nan, self.run_id))
        self.waiter.destroy()


def _noop(_msg) -> None:
    """Subscriptions are drained by the waiter, never by an executor."""
