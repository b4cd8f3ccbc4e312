"""Replaying a recording through freshly started controller nodes (hardware-in-the-loop style).

The recorded step-stamped measurements of each device are fed, in step
order, to nodes started for the purpose (with ``/clock`` as recorded, when
someone listens), using the same lockstep link as the bridge; each answer is
compared with the command recorded for that step. This is how a rebuilt
controller (a new controller file, a changed node) is checked against a
reference run without the plant.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from interarea.bridge.recording import read_recording
from interarea.bridge.rosio import RosLink
from interarea.controllers.launcher import Launcher, graph_watcher
from interarea.controllers.spec import load_controller_file, recorded_controller_file
from interarea.core.errors import UserError
from interarea.wire import auth
from interarea.wire.rosenv import choose_domain_id
from interarea.wire.topics import DEVICES, command_stamped_topic, measurement_topic, new_run_id


@dataclass
class DeviceReplay:
    """Comparison of one device's commands."""

    device: str
    steps: int = 0
    max_abs_diff: float = 0.0
    worst_step: int | None = None
    worst_t: float | None = None
    over_tolerance: int = 0
    missing: int = 0
    flags_differ: int = 0
    recorded: list = field(default_factory=list)
    replayed: list = field(default_factory=list)


@dataclass
class ReplayResult:
    devices: dict
    tolerance: float
    incomplete: str | None = None   # the recording's damage line: the verdicts cover the surviving steps only

    @property
    def passed(self) -> bool:
        return all(d.over_tolerance == 0 and d.missing == 0 for d in self.devices.values())

    def lines(self) -> list[str]:
        out = []
        for d in self.devices.values():
            verdict = "PASS" if d.over_tolerance == 0 and d.missing == 0 else "FAIL"
            if self.incomplete:
                verdict += " over the surviving steps only (incomplete recording)"
            line = (f"replay {d.device}: {verdict}: {d.steps} steps, largest |u_replay - u_recorded| = "
                    f"{d.max_abs_diff:.3g}")
            if d.worst_step is not None and d.max_abs_diff > 0:
                line += f" at step {d.worst_step} (t = {d.worst_t:.3f} s)"
            if d.over_tolerance:
                line += f"; {d.over_tolerance} command(s) beyond the tolerance {self.tolerance:g}"
            if d.missing:
                line += f"; {d.missing} step(s) not answered"
            if d.flags_differ:
                line += f"; flags differ at {d.flags_differ} step(s)"
            out.append(line)
        return out


def recorded_steps(rec, device: str) -> tuple[np.ndarray, dict]:
    """Measurements [k, t, h, y] of a device, and its recorded commands by step."""
    meas = rec.arrays(measurement_topic(device))
    cmds = {int(r[0]): r for r in rec.arrays(command_stamped_topic(device))}
    return meas, cmds


def replay(path, devices=None, controllers=None, tolerance: float = 1e-9, domain_id=None, timeout: float = 5.0,
           log=None, allow_incomplete: bool = False) -> ReplayResult:
    """Feed a recording's measurements to new nodes and compare their commands.

    Parameters
    ----------
    path : path
        An MCAP recording made by ``interarea run``.
    devices : list of str, optional
        Default: every device whose measurements are in the recording.
    controllers : path, optional
        Controller file for the nodes; default: the copy embedded in the
        recording (so an unchanged controller must reproduce the run).
    tolerance : float
        Largest allowed absolute difference of a command.
    domain_id : int, optional
    timeout : float
        Wall seconds to wait for each answer.
    allow_incomplete : bool
        Replay an incomplete or damaged recording (the steps that survived); without it
        such a recording is refused before any node is started.

    Returns
    -------
    ReplayResult

    Raises
    ------
    UserError
        Bad input, or an incomplete recording without ``allow_incomplete``.
    """

    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    rec = read_recording(path, topics=[t for d in DEVICES for t in (measurement_topic(d), command_stamped_topic(d))])
    damage = check_complete(rec, allow_incomplete, log)
    have = [d for d in DEVICES if rec.channels.get(measurement_topic(d))]
    devices = list(devices) if devices else have
    for d in devices:
        if d not in have:
            raise UserError(f"{path} has no measurements of {d} ({measurement_topic(d)}); it has "
                            f"{', '.join(have) or 'none'}")
    run_md = rec.metadata.get("run", {})
    try:
        h = float(run_md["step_size"])
    except (KeyError, ValueError):
        raise UserError(f"{path} has no run metadata with the step size: not a recording of interarea run") from None
    tmpdir = None

    if controllers is None:
        recorded = recorded_controller_file(rec.metadata)
        if recorded is None:
            raise UserError(f"{path} does not embed its controller file and did not run the committed "
                            f"design: give --controllers")
        tmpdir = tempfile.mkdtemp(prefix="interarea-replay-")
        controllers = Path(tmpdir) / "controllers_from_recording.yaml"
        controllers.write_text(recorded.text)

    load_controller_file(controllers)
    series = {d: recorded_steps(rec, d) for d in devices}
    try:
        result = _replay_ros(series, devices, controllers, h, tolerance, domain_id, timeout, log)
        result.incomplete = damage
        return result
    finally:
        if tmpdir:
            for p in Path(tmpdir).iterdir():
                p.unlink()
            os.rmdir(tmpdir)


def check_complete(rec, allow_incomplete: bool, log) -> str | None:
    """The damage line of an incomplete recording (warned through ``log``), None for a complete one.

    A PASS over the steps that survived would read as a PASS of the run: refused (UserError)
    unless ``allow_incomplete``.
    """
    line = rec.damage_line()
    if line is None:
        return None
    if not allow_incomplete:
        raise UserError(f"{line}; a replay would check only the surviving steps: give --allow-incomplete "
                        f"to replay them, or replay a complete recording")
    log(f"interarea replay: warning: {line}; replaying the surviving steps only (--allow-incomplete)")
    return line


def _replay_ros(series, devices, controllers, h, tolerance, domain_id, timeout, log) -> ReplayResult:

    domain_id = choose_domain_id(domain_id)
    run_id = new_run_id()   # the replay is a run of its own: another run in the domain cannot steer it
    key = auth.new_key()
    launcher = Launcher(devices, domain_id, controllers=controllers, step_size=h, log=log, run_id=run_id, key=key)
    launcher.start()
    node, close = graph_watcher(domain_id)
    link = None
    try:
        launcher.wait_in_graph(node)
        link = RosLink(node, devices, [], timeout, lockstep=True, run_id=run_id, key=key)
        link.wait_ready()
        link.start()
        res = {d: DeviceReplay(d) for d in devices}
        steps = sorted({int(r[0]) for d in devices for r in series[d][0]})
        by_step = {d: {int(r[0]): r for r in series[d][0]} for d in devices}
        for k in steps:
            meas = {d: tuple(by_step[d][k]) for d in devices if k in by_step[d]}
            t_ns = int(round(next(iter(meas.values()))[1] * 1e9))
            link.publish_step(k, t_ns, 0, [], meas)
            answers, notes = link.collect(k)
            for d in meas:
                r = res[d]
                r.steps += 1
                a = answers.get(d)
                rec_cmd = series[d][1].get(k)
                if rec_cmd is None:
                    continue  # the original run had no answer for this step (a fault): nothing to compare
                if a is None:
                    r.missing += 1
                    continue
                diff = abs(a.u - rec_cmd[2]) if math.isfinite(a.u) or math.isfinite(rec_cmd[2]) else 0.0
                if not math.isfinite(diff):
                    diff = math.inf
                r.recorded.append(rec_cmd[2])
                r.replayed.append(a.u)
                if diff > r.max_abs_diff or r.worst_step is None:
                    r.max_abs_diff, r.worst_step, r.worst_t = max(diff, r.max_abs_diff), k, rec_cmd[1]
                if diff > tolerance:
                    r.over_tolerance += 1
                if int(a.flags) != int(rec_cmd[3]):
                    r.flags_differ += 1
        return ReplayResult(res, tolerance)
    finally:
        if link is not None:
            link.close()
        close()
        launcher.stop()
