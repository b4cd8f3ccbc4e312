"""The damping-controller node: one OS process per device.

Started as ``interarea-csc-controller`` (``-svc-``, ``-cps-``) or
``interarea-controller --device DEV``; every option is also a ROS parameter
(``--ros-args -p controller_file:=FILE -p step_size:=0.01``), and ``-p`` wins.

Per measurement the node answers with exactly one command (see
:mod:`interarea.wire.topics` for the layouts):

* ``input_mode = stamped`` (default, the bridge's protocol): subscribes to
  ``/<dev>/measurement`` [k, t, h, y]; publishes ``/<dev>/command_stamped``
  [k, t, u, flags] and ``/<dev>/command`` (Float64 u);
* ``input_mode = plain``: subscribes to the plain signal topic
  (``/plant/line_50_51/P``), numbers the samples itself and assumes the step
  ``step_size``, for use with other FMU-to-ROS adapters.

A non-finite measurement holds the last command and is reported on
``/diagnostics`` at once; otherwise diagnostics go out every
``diagnostics_period`` seconds of wall time. A controller file that does not
validate, or a pole the step cannot represent, stops the node at start-up,
before it subscribes or publishes anything: one line per problem on stderr,
exit status 2. SIGINT or SIGTERM (once or repeatedly) stops it with exit
status 0 (:mod:`interarea.controllers.stopsignals`).

Every parameter but ``diagnostics_period`` is read at start-up only and declared
read-only: setting one on a running node is refused, with the reason, by its
parameter service. ``diagnostics_period`` may be set at run time (a positive
number of seconds; anything else is refused with the reason) and takes effect
at once.

rclpy, the message packages and the controller code are imported inside the
functions that use them: :func:`main` takes the stop signals before those
slow imports.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import struct
import sys
import time

from interarea.core.errors import UserError
from interarea.wire import auth
from interarea.wire.cdr import cdr_float64, cdr_float64_array, parse_float64, parse_float64_array
from interarea.wire.topics import (
    COMMAND_LABEL,
    COMMAND_LABEL_SIGNED,
    DEVICES,
    DIAGNOSTICS_TOPIC,
    END_STEP,
    FLAG_BUSY,
    FLAG_NONFINITE,
    FLAG_PING,
    FLAG_SHARED,
    PING_STEP,
    command_stamped_topic,
    command_topic,
    measurement_topic,
    node_name,
    reliable_qos,
    ros_name,
    run_id_of,
    signal_topic,
)

#: How often the idle loop lets the executor serve parameter services, s.
HOUSEKEEPING_PERIOD = 0.2
#: A node started on its own (run_id 0) takes a new run's ping only after the run it serves has
#: been silent this long, wall s: a bridge that pings while another run is live is told "busy".
REBIND_IDLE = 1.0
#: A ping answer says FLAG_SHARED when another run's message arrived within this many wall s: a run
#: that is still going publishes every step, one that ended (or fell silent) no longer counts.
SHARED_RECENT = 2.0


def _parse_cli(argv: list[str], device: str | None):
    p = argparse.ArgumentParser(
        prog=f"interarea-{device}-controller" if device else "interarea-controller",
        description="Damping-controller node (rclpy). Options are defaults for the ROS parameters "
                    "of the same name; --ros-args -p NAME:=VALUE overrides them.")
    if device is None:
        p.add_argument("--device", choices=DEVICES, default=None, help="device this node controls")
    p.add_argument("--controllers", default="", metavar="FILE",
                   help="controller file, or 'committed' (default: the committed design) or 'placeholder' "
                        "(the shipped PLACEHOLDER washout + lead-lag, not a design)")
    p.add_argument("--step-size", type=float, default=0.0, metavar="S",
                   help="step the controller is discretized for, s (default: the file's sample_time)")
    p.add_argument("--input-mode", choices=("stamped", "plain"), default="stamped")
    p.add_argument("--allow-fast-poles", action="store_true",
                   help="warn instead of refusing a pole with |p|h > 2")
    p.add_argument("--diagnostics-period", type=float, default=1.0, metavar="S",
                   help="period of the diagnostics, s of wall time (default 1; may be set at run time)")
    return p.parse_args(argv)


class ControllerNode:
    """The node's ROS side: parameters, topics, the lean lockstep loop, diagnostics.

    Parameters
    ----------
    defaults : argparse.Namespace
        Parsed command-line options, the defaults of the ROS parameters.
    device : str or None
        Device fixed by the console script.
    """

    def __init__(self, defaults, device: str | None):
        from rcl_interfaces.msg import ParameterDescriptor
        from rclpy.node import Node
        from std_msgs.msg import Float64, Float64MultiArray

        from interarea.controllers.discrete import DiscreteController
        from interarea.controllers.spec import load_controller_file

        dev0 = device or getattr(defaults, "device", None) or ""
        dev0 = _device_override(getattr(defaults, "ros_argv", [])) or dev0
        self._node = None
        if dev0 not in DEVICES:
            raise UserError(f"device {dev0!r} is not one of {', '.join(DEVICES)} (set --device or -p device:=...)")
        self.device = dev0
        node = Node(node_name(dev0))
        self._node = node

        def declare(name, value, description):
            # Every parameter is read once, here: read-only, so that a change at runtime is refused
            # (rclpy answers with the reason) rather than accepted and ignored.
            descriptor = ParameterDescriptor(description=f"{description} (start-up only)", read_only=True)
            return node.declare_parameter(name, value, descriptor).value

        declare("device", dev0, "device this node controls: csc, svc or cps")
        cfile = declare("controller_file", defaults.controllers,
                        "controller file (YAML, format interarea-controllers v1); '' or 'committed' = the "
                        "committed design, 'placeholder' = the shipped PLACEHOLDER file")
        h = declare("step_size", float(defaults.step_size),
                    "step the controller is discretized for, s; 0 = the file's sample_time")
        self.input_mode = declare("input_mode", defaults.input_mode,
                                  "stamped: /<dev>/measurement [k,t,h,y] (bridge protocol); "
                                  "plain: the Float64 signal topic, samples numbered here")
        allow = declare("allow_fast_poles", bool(defaults.allow_fast_poles),
                        "warn instead of refusing a controller pole with |p|h > 2")
        self.diag_period = float(node.declare_parameter(
            "diagnostics_period", float(defaults.diagnostics_period), ParameterDescriptor(
                description="period of the diagnostics, s of wall time (> 0; may be changed at run time)")).value)
        if not (math.isfinite(self.diag_period) and self.diag_period > 0):
            raise UserError(f"diagnostics_period {self.diag_period!r} must be a positive number of seconds")
        node.add_on_set_parameters_callback(self._on_set_parameters)
        self.run_id = int(declare("run_id", 0, "run id of the bridge this node serves (set by the run that "
                                               "starts it); 0 = one run at a time, whichever pings first"))
        if self.input_mode not in ("stamped", "plain"):
            raise UserError(f"input_mode {self.input_mode!r} must be 'stamped' or 'plain'")

        bias = declare("input_bias", math.nan, "steady-state value subtracted from the input, pu; NaN = the "
                                               "controller file's (a node respawned during a run gets the run's)")
        try:
            # The run's key (wire/auth.py), handed over in the environment by the run that starts
            # the node; only a node serving that one run (run_id set) uses it.
            self.key = auth.key_from_environment() if self.run_id else None
        except ValueError as exc:
            raise UserError(str(exc)) from None
        self.n_forged = 0
        self.file = load_controller_file(cfile or None)
        self.spec = self.file.spec(dev0)
        if math.isfinite(bias):
            self.spec = dataclasses.replace(self.spec, input_bias=float(bias))
        for w in self.spec.pole_warnings():
            node.get_logger().warning(f"{self.file.path}: {w}")
        self.h = float(h) if h and h > 0 else self.spec.sample_time
        self.ctrl = DiscreteController(self.spec, self.h, allow_fast_poles=allow)
        for w in self.ctrl.pole_check.warnings:
            node.get_logger().warning(w)

        qos = reliable_qos()
        self.pub_stamped = node.create_publisher(Float64MultiArray, ros_name(command_stamped_topic(dev0)), qos)
        self.pub_plain = node.create_publisher(Float64, ros_name(command_topic(dev0)), qos)
        from diagnostic_msgs.msg import DiagnosticArray
        self.pub_diag = node.create_publisher(DiagnosticArray, ros_name(DIAGNOSTICS_TOPIC), qos)
        # Raw subscriptions and serialized publishing: see interarea.wire.cdr for why.
        if self.input_mode == "stamped":
            self.in_topic = measurement_topic(dev0)
            self.sub = node.create_subscription(Float64MultiArray, ros_name(self.in_topic), self._on_stamped, qos,
                                                raw=True)
        else:
            self.in_topic = signal_topic(self.spec.input)
            self.sub = node.create_subscription(Float64, ros_name(self.in_topic), self._on_plain, qos, raw=True)
        self._plain_listeners = True  # re-checked at housekeeping: skip the plain publish when no one listens
        self._plain_k = 0
        self.serving = self.run_id or None       # the run being answered (None: none yet)
        self._last_seen = 0.0                    # monotonic time of its last accepted message
        self._last_run = self.serving            # the run answered last (for the log)
        self.foreign: dict[int, int] = {}        # other runs' messages ignored, by run id
        self._foreign_last = -math.inf           # monotonic time of the last of them
        self.last_nonfinite: tuple[int, float] | None = None
        self._t_last: float | None = None        # simulated time of the last step served, s
        self._reported_nonfinite = 0
        self._next_diag = time.monotonic()
        node.get_logger().info(
            f"{self.ctrl.describe()}; input {self.spec.input} on {self.in_topic}, output {self.spec.output} "
            f"limits [{self.spec.u_min:g}, {self.spec.u_max:g}]; file {self.file.path} "
            f"(sha256 {self.file.sha256[:12]}{', PLACEHOLDER' if self.file.is_placeholder else ''})")

    @property
    def node(self):
        return self._node

    def _on_set_parameters(self, params):
        """Apply a change of a run-time parameter (``diagnostics_period``), or refuse it with the reason.

        The start-up parameters are read-only: rclpy refuses a change of them before this is called.
        """
        from rcl_interfaces.msg import SetParametersResult

        for p in params:
            if p.name == "diagnostics_period":
                v = p.value
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                    return SetParametersResult(successful=False,
                                               reason=f"diagnostics_period {v!r}: must be a positive number of s")
        for p in params:
            if p.name == "diagnostics_period":
                self.diag_period = float(p.value)
                self._next_diag = min(self._next_diag, time.monotonic() + self.diag_period)
                self._node.get_logger().info(f"diagnostics every {self.diag_period:g} s")
        return SetParametersResult(successful=True)

    # -- measurements ------------------------------------------------------------------------
    def _on_stamped(self, raw: bytes) -> None:
        try:
            _label, d = parse_float64_array(raw)
        except (ValueError, struct.error) as exc:
            self._node.get_logger().error(f"undecodable measurement ignored ({exc})")
            return
        if len(d) < 4:
            self._node.get_logger().error(f"measurement with {len(d)} values ignored (expected k,t,h,y)")
            return
        k, t, h_next, y = int(d[0]), float(d[1]), float(d[2]), float(d[3])
        run = run_id_of(d)
        if k == END_STEP:           # the run is over: a node started on its own is free again
            if run == self.serving and not self.run_id:
                self.serving = None
            return
        if not self._accept(run, k):
            if k == PING_STEP:   # tell that bridge at once, instead of letting it time out
                self._answer(k, t, math.nan, FLAG_PING | FLAG_BUSY, run)
            return
        if self.key is not None and not auth.verify(self.key, d, 5):
            self._forged(k)      # this run's id without the run's key: not from its bridge
            return
        if k == PING_STEP:
            # Another run's messages lately: tell this bridge, which then refuses to start.
            shared = time.monotonic() - self._foreign_last < SHARED_RECENT
            self._answer(k, t, math.nan, FLAG_PING | (FLAG_SHARED if shared else 0), run)
            return
        if self.ctrl.k_last is not None and k < self.ctrl.k_last:
            # Step numbers went back: a new run (the node outlives runs under `interarea launch`).
            self._node.get_logger().info(f"step {k} after step {self.ctrl.k_last}: new run, controller state reset")
            self.ctrl.reset()
        u, flags = self.ctrl.step(k, t, h_next, y)
        self._t_last = t
        self._answer(k, t, u, flags, run)
        if flags & FLAG_NONFINITE:
            self._nonfinite(k, y)

    def _accept(self, run: int, k: int) -> bool:
        """Whether a measurement of run ``run`` is this node's to answer (see the topics module).

        A node started by a run answers that run only. A node started on its own
        serves the first run that reaches it, and the next one once the first has
        been silent for :data:`REBIND_IDLE` s and the new one pings (its first
        message); meanwhile the other run's messages are ignored and reported.
        """
        now = time.monotonic()
        if run == self.serving:
            self._last_seen = now
            return True
        if not self.run_id and (self.serving is None
                                or (k == PING_STEP and now - self._last_seen >= REBIND_IDLE)):
            if self.ctrl.k_last is not None:
                self._node.get_logger().info(f"run {run} after run {self._last_run}: controller state reset")
                self.ctrl.reset()
            self.serving, self._last_seen = run, now
            self._last_run = run
            return True
        n = self.foreign.get(run, 0)
        self.foreign[run] = n + 1
        if k != PING_STEP:          # a live run's steps; another bridge's ping is answered "busy" instead
            self._foreign_last = now
        if n == 0:
            self._node.get_logger().error(
                f"messages of another run (id {run}) on {self.in_topic} ignored: this node serves run "
                f"{self.serving}; two runs share ROS domain {self._node.context.get_domain_id()}")
            self.publish_diagnostics()
        return False

    def _on_plain(self, raw: bytes) -> None:
        y = parse_float64(raw)
        k = self._plain_k
        self._plain_k += 1
        u, flags = self.ctrl.step(k, k * self.h, self.h, y)
        self._answer(k, k * self.h, u, flags, 0)
        if flags & FLAG_NONFINITE:
            self._nonfinite(k, y)

    def _forged(self, k: int) -> None:
        self.n_forged += 1
        if self.n_forged == 1:
            self._node.get_logger().error(
                f"measurements with this run's id but without a valid tag on {self.in_topic} ignored (step {k}): "
                f"not from the run's bridge, which has the run's key")
            self.publish_diagnostics()

    def _answer(self, k: int, t: float, u: float, flags: int, run: int) -> None:
        if self.key is not None and run == self.run_id:
            self.pub_stamped.publish(cdr_float64_array(COMMAND_LABEL_SIGNED,
                                                       auth.signed(self.key, (k, t, u, flags, run))))
        else:
            self.pub_stamped.publish(cdr_float64_array(COMMAND_LABEL, (k, t, u, flags, run)))
        if k != PING_STEP and self._plain_listeners:
            self.pub_plain.publish(cdr_float64(u))

    def _nonfinite(self, k: int, y: float) -> None:
        self.last_nonfinite = (k, y)
        self._node.get_logger().warning(
            f"non-finite measurement {y!r} on {self.in_topic} at step {k}: command held at {self.ctrl.u:.6g}")
        self.publish_diagnostics()

    # -- diagnostics -------------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        from interarea.wire.messages import OK, WARN, diagnostics

        c = self.ctrl
        level, text = OK, "running"
        if self.last_nonfinite is not None and c.n_nonfinite > self._reported_nonfinite:
            k, y = self.last_nonfinite
            level, text = WARN, f"non-finite measurement {y!r} at step {k}: command held at {c.u:.6g}"
            self._reported_nonfinite = c.n_nonfinite
        elif self.n_forged:
            level, text = WARN, f"{self.n_forged} measurement(s) with this run's id but no valid tag ignored"
        elif self.foreign:
            level = WARN
            text = (f"messages of {len(self.foreign)} other run(s) ignored (ids "
                    f"{', '.join(map(str, self.foreign))}): two runs share this ROS domain")
        elif c.k_last is None:
            text = "waiting for measurements"
        values = {"step": c.k_last if c.k_last is not None else -1, "command": repr(c.u),
                  "flags": c.flags, "nonfinite_count": c.n_nonfinite, "saturated_count": c.n_saturated,
                  "steps": c.n_steps, "step_size": repr(self.h), "discretization": c.describe(),
                  "input": self.spec.input, "input_topic": self.in_topic, "output": self.spec.output,
                  "controller_file": self.file.path, "controller_sha256": self.file.sha256,
                  "placeholder": self.file.is_placeholder, "run_id": self.serving or 0,
                  "foreign_messages": sum(self.foreign.values()), "forged_messages": self.n_forged}
        now = self._stamp_ns()
        # Named after the node as it runs (a rename or namespace shows), as diagnostic_updater does.
        self.pub_diag.publish(diagnostics(now, [(level, f"{self._node.get_name()}: damping controller",
                                                 text, self.device, values)]))
        self._next_diag = time.monotonic() + self.diag_period

    def _stamp_ns(self) -> int:
        """The diagnostics' stamp: in a run on simulated time (``use_sim_time``, set by ``interarea
        run``), the simulated time of the last step served -- exactly the bridge's /clock of that
        step; the node's ROS clock would lag, as it takes /clock only between steps. Else wall time."""
        clock = self._node.get_clock()
        if self._t_last is not None and getattr(clock, "ros_time_is_active", False):
            return int(round(self._t_last * 1e9))
        return clock.now().nanoseconds

    # -- loop --------------------------------------------------------------------------------
    def spin(self, stop) -> None:
        """Serve measurements until ``stop`` (a :class:`StopSignals`) is requested: the lean lockstep loop."""
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.guard_condition import GuardCondition

        from interarea.wire.waitset import SubscriptionWaiter

        executor = SingleThreadedExecutor(context=self._node.context)
        executor.add_node(self._node)
        stop_guard = GuardCondition(None, None, context=self._node.context)
        stop.wake(stop_guard)
        waiter = SubscriptionWaiter(self._node, [self.sub], guards=[stop_guard])
        handler = self._on_stamped if self.input_mode == "stamped" else self._on_plain
        next_house = time.monotonic()
        try:
            while not stop.requested and self._node.context.ok():
                now = time.monotonic()
                timeout = max(0.0, min(self._next_diag, next_house) - now)
                for _sub, msg in waiter.wait(timeout):
                    handler(msg)
                now = time.monotonic()
                if now >= self._next_diag:
                    self.publish_diagnostics()
                if now >= next_house:
                    # Parameter services etc.; a measurement taken here goes to the same handler.
                    executor.spin_once(timeout_sec=0)
                    self._plain_listeners = self.pub_plain.get_subscription_count() > 0
                    next_house = now + HOUSEKEEPING_PERIOD
        finally:
            stop.forget(stop_guard)
            waiter.destroy()
            stop_guard.destroy()
            executor.remove_node(self._node)

    def destroy(self) -> None:
        if self._node is not None:
            self._node.destroy_node()


def _device_override(argv: list[str]) -> str | None:
    """``-p device:=svc`` among the ROS arguments: the node's name depends on it."""
    for i, a in enumerate(argv[:-1]):
        if a in ("-p", "--param") and argv[i + 1].startswith("device:="):
            return argv[i + 1].split(":=", 1)[1].strip()
    return None


def main(argv: list[str] | None = None, device: str | None = None) -> int:
    """Entry point of the controller node.

    Parameters
    ----------
    argv : list of str, optional
        Command line without the program name (default ``sys.argv[1:]``),
        ``--ros-args ...`` included.
    device : str, optional
        Fixed by the per-device console scripts.

    Returns
    -------
    int
        0 after a clean shutdown, 2 when the node refused to start. A process whose middleware
        teardown deadlocks ends with status 14 instead
        (:data:`interarea.controllers.teardown.TEARDOWN_CUT_STATUS`).
    """
    # First of all, before the slow imports: stop signals and the tie to the launcher's process.
    from interarea.controllers.stopsignals import StopSignals, tie_to_parent

    stop = StopSignals()
    tie_to_parent(stop, say=lambda m: print(f"{device or 'controller'} node: {m}", file=sys.stderr, flush=True))

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv[1:] if argv is None else argv)
    defaults = _parse_cli(remove_ros_args(["prog"] + argv)[1:], device)
    defaults.ros_argv = argv
    prog = f"{device or defaults.device or 'interarea'}_controller"
    # The node takes SIGINT/SIGTERM itself (see interarea.controllers.stopsignals for why): the
    # signals were blocked above, before rclpy starts the middleware's threads.
    rclpy.init(args=["prog"] + argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = ControllerNode(defaults, device)
        node.spin(stop)
        return 0
    except UserError as exc:
        for line in str(exc).splitlines():
            print(f"{prog}: error: {line}", file=sys.stderr)
        return 2
    finally:
        # The middleware's teardown can deadlock (interarea.controllers.teardown): bounded, so a
        # node that has stopped serving cannot hang until the launcher kills it.
        from interarea.controllers.teardown import bound_teardown

        bound_teardown()
        if node is not None:
            node.destroy()
        if rclpy.ok():
            rclpy.shutdown()


def main_csc() -> int:
    return main(device="csc")


def main_svc() -> int:
    return main(device="svc")


def main_cps() -> int:
    return main(device="cps")


if __name__ == "__main__":
    raise SystemExit(main())
