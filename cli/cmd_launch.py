"""``interarea launch``: start the damping-controller nodes, one OS process each."""

from __future__ import annotations

import argparse
import sys

from interarea.ctlarg import add_controllers_option


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "launch", help="start the controller nodes (one process per device) and supervise them",
        description="Start one ROS 2 damping-controller node per device, forward their logs prefixed with "
                    "the node name, wait until each is seen in the ROS graph, and keep them running. Ctrl-C "
                    "(or SIGTERM) stops all cleanly (exit 0); if one dies the others are stopped and the exit "
                    "status is 10 + mask of the dead devices (csc = 1, svc = 2, cps = 4). A node that refuses "
                    "to start (e.g. a malformed controller file) gives exit status 2 with its error line.")
    p.add_argument("--devices", default="csc,svc,cps", metavar="LIST", help="devices, e.g. csc,svc (default: all)")
    add_controllers_option(p, " (the shipped PLACEHOLDER washout + lead-lag, not a design)")
    p.add_argument("--step-size", type=float, default=None, metavar="S",
                   help="step the nodes discretize for, s (default: the file's sample_time)")
    p.add_argument("--domain-id", type=int, default=None, metavar="N",
                   help="ROS_DOMAIN_ID (default $ROS_DOMAIN_ID, else one derived from the process id)")
    p.add_argument("--netns", action="store_true",
                   help="each node in a network namespace of its own on a private subnet, with one more host for "
                        "a bridge (the command to start it is printed); removed on exit; needs root (docs/ros.md)")
    p.add_argument("--respawn", action="store_true",
                   help="start a node again when it dies (up to 5 times each; zero state, the controller "
                        "file's input bias) instead of stopping the others")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from interarea.controllers.launcher import launch_and_wait
    from interarea.controllers.spec import load_controller_file
    from interarea.devices import devices_option
    from interarea.wire.rosenv import choose_domain_id

    devices = devices_option(args.devices)
    cfile = load_controller_file(args.controllers)  # refuse a bad file before any process starts
    for d in devices:
        cfile.spec(d)
    for w in cfile.warnings():
        print(f"[launch] warning: {w}", file=sys.stderr)
    return launch_and_wait(devices, choose_domain_id(args.domain_id), controllers=cfile.path,
                           step_size=args.step_size, respawn=args.respawn, netns=args.netns)
