"""``interarea run``: launch the controller nodes, run the co-simulation bridge, record MCAP."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from interarea.wire.rosenv import DISCOVERY_GUARD

    p = sub.add_parser(
        "run", help="co-simulate a scenario: controller nodes + FMU bridge, recorded to MCAP",
        description="Start one ROS 2 node per device, step the plant FMU through the bridge (lockstep or "
                    "real time) and record every topic to MCAP. Without SCENARIO: the paper's run (700 MW, "
                    "80 ms three-phase fault at bus 1, line_1_2_1 opened, 30 s). Exit status: 0; 2 for bad "
                    "input (also: another run already uses the ROS domain); 10 + mask of the devices whose node "
                    "missed a command (csc = 1, svc = 2, cps = 4); 130 after Ctrl-C or SIGTERM (the recording "
                    "is closed, the nodes stopped).",
        epilog="Every ROS 2 process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the domain of "
               "--domain-id (default $ROS_DOMAIN_ID, else one derived from the process id).")
    p.add_argument("scenario", nargs="?", type=Path, default=None, metavar="SCENARIO",
                   help="scenario file (YAML); default: bridge/scenarios/paper_fault.yaml")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="PATH",
                   help="MCAP file to write (default: recordings/<name>-<link>-<time>.mcap)")
    p.add_argument("--controllers", default=None, metavar="FILE",
                   help="controller file, or 'committed' or 'placeholder' (default: the scenario's, else the "
                        "committed design, docs/design/controllers.yaml)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None, help="override the scenario's mode")
    p.add_argument("--realtime-factor", type=float, default=None, metavar="X",
                   help="simulated seconds per wall second (realtime mode; paces lockstep too)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="override the duration, s")
    p.add_argument("--step-size", type=float, default=None, metavar="S", help="override the step, s")
    p.add_argument("--devices", default=None, metavar="LIST",
                   help="override the devices in the loop, e.g. csc,svc ('none' for open loop)")
    imp = p.add_argument_group("impaired links (every measurement and command link; bridge/impair.py, "
                               "applied by the bridge in simulated time, quantized to the step)")
    imp.add_argument("--link-delay", type=float, default=None, metavar="MS", help="delay of each message, ms")
    imp.add_argument("--link-jitter", type=float, default=None, metavar="MS",
                     help="the delay varies uniformly within +-MS, ms")
    imp.add_argument("--link-loss", type=float, default=None, metavar="P",
                     help="probability that a message is lost, in [0, 1)")
    imp.add_argument("--link-seed", type=int, default=None, metavar="N", help="seed of the loss and jitter draws")
    p.add_argument("--no-ros", action="store_true",
                   help="compute the controllers in this process (the reference run; no ROS 2 at all)")
    p.add_argument("--no-launch", action="store_true",
                   help="do not start nodes: use nodes already running in the domain")
    p.add_argument("--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID of the run")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="real-time scheduling for the run: SCHED_FIFO priority N (1-99) for the bridge, its DDS "
                        "threads and the nodes, memory locked, the garbage collector frozen; each where the "
                        "machine permits, said so (meant for --mode realtime)")
    p.add_argument("--respawn", action="store_true",
                   help="start a node again when it dies during the run (zero state, the run's steady-state "
                        "input bias); the recording shows the gap and the return")
    p.add_argument("--accept-unstamped", action="store_true",
                   help="also apply commands without this run's id (a controller of another tool that does not "
                        "echo it); by default they are refused and listed in the run's faults")
    p.add_argument("--discovery-guard", type=float, default=DISCOVERY_GUARD, metavar="S",
                   help=f"listen in the ROS domain at least S wall seconds (from the bridge's topics, before "
                        f"the nodes start) before the first step, so that another run sharing the domain is "
                        f"refused; Fast DDS re-announces participants every 3 s (default {DISCOVERY_GUARD:g})")
    p.add_argument("--netns", action="store_true",
                   help="separate hosts: the bridge and each node in a network namespace of its own on a "
                        "private subnet (10.213.0.0/24, DDS over UDP to those addresses only), removed when "
                        "the run ends, also after SIGKILL; needs root (docs/ros.md)")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="ROS namespace of the bridge and its nodes, e.g. /grid1: every topic of the run under it "
                        "(/grid1/csc/measurement, /grid1/clock), so runs in different namespaces share a "
                        "ROS domain (default: /)")
    p.add_argument("--wait-for-subscribers", default="", metavar="TOPICS",
                   help="comma-separated topics the bridge publishes (e.g. /clock,/plant/line_50_51/P): before "
                        "the first step, wait up to 30 s until each has a subscriber besides the controller "
                        "nodes, so a plotter or recorder started first hears the whole run (default: no wait)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def apply_overrides(sc, args):
    """The scenario with the command line's overrides."""
    from interarea.core.errors import UserError
    from interarea.devices import devices_option

    kw = {}
    if args.mode:
        kw["mode"] = args.mode
        if args.mode == "realtime" and sc.realtime_factor is None and args.realtime_factor is None:
            kw["realtime_factor"] = 1.0
    if args.realtime_factor is not None:
        if not args.realtime_factor > 0:
            raise UserError(f"--realtime-factor {args.realtime_factor} must be positive")
        kw["realtime_factor"] = args.realtime_factor
    if args.duration is not None:
        if not args.duration > 0:
            raise UserError(f"--duration {args.duration} must be positive")
        kw["duration_ns"] = int(round(args.duration * 1e9))
    if args.step_size is not None:
        if not args.step_size > 0:
            raise UserError(f"--step-size {args.step_size} must be positive")
        kw["step_ns"] = int(round(args.step_size * 1e9))
    if args.devices is not None:
        kw["devices"] = tuple(devices_option(args.devices, allow_none=True))
    link_opts = {"delay": args.link_delay, "jitter": args.link_jitter, "loss": args.link_loss}
    if any(v is not None for v in link_opts.values()) or args.link_seed is not None:
        from interarea.bridge.impair import with_overrides

        ms = {k: (v / 1e3 if k != "loss" and v is not None else v) for k, v in link_opts.items()}
        try:
            kw["links"] = with_overrides(sc.links, seed=args.link_seed, **ms)
        except ValueError as exc:
            raise UserError(f"--link-*: {exc}") from None
    return sc.with_changes(**kw) if kw else sc


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    import signal
    import sys

    from interarea.bridge.run import report_line, run_scenario
    from interarea.bridge.scenario import load_scenario
    from interarea.core.errors import UserError

    wait_topics = [t.strip() for t in args.wait_for_subscribers.split(",") if t.strip()]
    if wait_topics and args.no_ros:
        raise UserError("--wait-for-subscribers needs ROS 2 (not with --no-ros)")
    bad = [t for t in wait_topics if not t.startswith("/")]
    if bad:
        raise UserError(f"--wait-for-subscribers: {', '.join(bad)}: a topic name starts with '/'")
    sc = apply_overrides(load_scenario(args.scenario), args)
    # SIGTERM as Ctrl-C: the recording is closed (status "interrupted") and the nodes are stopped.
    signal.signal(signal.SIGTERM, _interrupt)
    result, out = run_scenario(sc, out_path=args.output, link="local" if args.no_ros else "ros",
                               controllers=args.controllers, domain_id=args.domain_id,
                               launch=not args.no_launch, progress=not args.no_progress,
                               wait_subscribers=wait_topics, netns=args.netns,
                               accept_unstamped=args.accept_unstamped, respawn=args.respawn,
                               rt_priority=args.rt_priority, namespace=args.namespace,
                               discovery_guard=args.discovery_guard)
    print(report_line(result, out), file=sys.stderr)
    for f in result.faults:
        if f["kind"] in ("timeout", "lost", "invalid"):
            print(f"[bridge] fault at t = {f['t']:.3f} s: {f['device']}: {f['detail']}", file=sys.stderr)
        elif f["kind"] in ("crosstalk", "intruder"):
            print(f"[bridge] warning at t = {f['t']:.3f} s: {f['detail']}", file=sys.stderr)
    return result.exit_status
