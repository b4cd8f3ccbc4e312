"""``interarea replay``: check controller nodes against a recorded run."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay", help="feed a recording's measurements to new nodes and compare their commands",
        description="Start the controller nodes, feed them the recorded step-stamped measurements in step "
                    "order (lockstep, as the bridge does), and compare each command with the one recorded "
                    "for the same step. Exit status 0 when every command agrees within the tolerance, 1 "
                    "otherwise (one line per device says where and by how much), 2 for bad input (also an "
                    "incomplete or damaged recording, unless --allow-incomplete).")
    p.add_argument("file", type=Path, metavar="FILE")
    p.add_argument("--devices", default=None, metavar="LIST",
                   help="devices to replay, e.g. csc,svc (default: all in the recording)")
    p.add_argument("--controllers", type=Path, default=None, metavar="FILE",
                   help="controller file for the nodes (default: the copy embedded in the recording)")
    p.add_argument("--tolerance", type=float, default=1e-9, metavar="X",
                   help="largest allowed |u_replay - u_recorded| (default 1e-9)")
    p.add_argument("--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID")
    p.add_argument("--allow-incomplete", action="store_true",
                   help="replay an incomplete or damaged recording (a killed run) over the steps that survived; "
                        "without it such a recording is refused (exit 2); the verdicts then say they cover "
                        "only those steps")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from interarea.bridge.replay import replay
    from interarea.core.errors import UserError
    from interarea.devices import devices_option

    devices = devices_option(args.devices or None)
    if not args.tolerance >= 0:
        raise UserError(f"--tolerance {args.tolerance} must be >= 0")
    res = replay(args.file, devices=devices, controllers=args.controllers, tolerance=args.tolerance,
                 domain_id=args.domain_id, allow_incomplete=args.allow_incomplete)
    for line in res.lines():
        print(line)
    return 0 if res.passed else 1
