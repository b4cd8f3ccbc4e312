"""The co-simulation loop, independent of how commands are obtained.

At step k (time t_k, integer nanoseconds):

1. apply the scenario events due at t_k (fault on/off, circuit open/close);
2. read the FMU outputs y_k;
3. hand y_k to the *link* (ROS 2 topics, or controllers in this process) and
   get one command per device answering step k -- or none, a fault;
4. set the three supplementary inputs (devices out of the loop: 0; a missing
   command: the held last value or 0, per ``on_timeout``) and
   ``doStep(t_k, h_k)``; h_k is the scenario step, shortened to land on the
   next event or the end time.

Everything recorded comes from this loop, so the ROS 2 run and the
in-process reference write the same topics with the same values; the only
difference is who computed the commands. Recording topics (units in the
README's topic table): ``/clock``; ``/plant/<var>`` per recorded FMU output;
``/plant/<dev>/u_ss`` the input applied; ``/<dev>/measurement`` and
``/<dev>/command_stamped`` and ``/<dev>/command``; ``/scenario/events``;
``/bridge/faults``; ``/bridge/timing``; ``/diagnostics``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from interarea.wire.topics import (BRIDGE_FAULTS_TOPIC, BRIDGE_TIMING_TOPIC, COMMAND_LABEL, DEVICES,
                                          MEASUREMENT_LABEL, SCENARIO_EVENTS_TOPIC, TIMING_LABEL,
                                          command_stamped_topic, command_topic, device_mask, measurement_topic,
                                          signal_topic)


@dataclass
class Answer:
    """A device's command for one step: the stamped message's values."""

    k: int
    t: float
    u: float
    flags: int
    run: int = 0


@dataclass
class LinkNote:
    """Something the link saw that the run must record: a timeout, a stale command..."""

    device: str    # a device, or "bridge"
    kind: str      # timeout | lost | recovered | stale | invalid | crosstalk
    detail: str


@dataclass
class RunResult:
    """Outcome of a run.

    Attributes
    ----------
    steps : int
    faults : list of dict
        Every fault entry as recorded on ``/bridge/faults``.
    fault_devices : list of str
        Devices that missed at least one command.
    wall_s : float
    sim_s : float
    roundtrip_s : numpy.ndarray
        Per step: publishing the measurements to having every command.
    lateness_s : numpy.ndarray
        Per step: actual start minus its wall-clock deadline (paced runs only).
    missed_deadlines : int
    crosstalk : list of str
        What was seen of another run in the same ROS domain (its messages were dropped).
    """

    steps: int = 0
    faults: list = field(default_factory=list)
    fault_devices: list = field(default_factory=list)
    wall_s: float = 0.0
    sim_s: float = 0.0
    roundtrip_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_wall_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lateness_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    missed_deadlines: int = 0
    max_age_steps: dict = field(default_factory=dict)
    crosstalk: list = field(default_factory=list)

    @property
    def exit_status(self) -> int:
        """0, or 10 + mask of the faulted devices (csc = 1, svc = 2, cps = 4)."""
        return 10 + device_mask(self.fault_devices) if self.fault_devices else 0

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> dict:
        rt = self.roundtrip_s * 1e3
        d = {"steps": self.steps, "sim_s": round(self.sim_s, 9), "wall_s": round(self.wall_s, 3),
             "realtime_factor": round(self.realtime_factor, 2),
             "roundtrip_ms_median": round(float(np.median(rt)), 4) if rt.size else None,
             "roundtrip_ms_p99": round(float(np.percentile(rt, 99)), 4) if rt.size else None,
             "faults": len(self.faults), "fault_devices": ",".join(self.fault_devices),
             "exit_status": self.exit_status}
        if self.crosstalk:
            d["crosstalk"] = json.dumps(self.crosstalk)
        if self.lateness_s.size:
            d["jitter_ms_p99"] = round(float(np.percentile(np.abs(self.lateness_s), 99)) * 1e3, 4)
            d["jitter_ms_max"] = round(float(np.max(np.abs(self.lateness_s))) * 1e3, 4)
            d["missed_deadlines"] = self.missed_deadlines
        if self.max_age_steps:
            d["max_command_age_steps"] = json.dumps(self.max_age_steps)
        return d


class LocalLink:
    """Controllers computed in this process: the no-ROS reference.

    Parameters
    ----------
    controllers : dict[str, DiscreteController]
        The same discretized controllers the nodes build.
    """

    mode = "in-process reference"

    def __init__(self, controllers: dict, run_id: int = 0):
        self.controllers = controllers
        self.run_id = run_id

    def start(self) -> None:
        pass

    def publish_step(self, k, t_ns, h_ns, signals, meas) -> None:
        self._meas = meas

    def collect(self, k: int) -> tuple[dict, list]:
        out = {}
        for dev, (kk, t, h, y, run) in self._meas.items():
            u, flags = self.controllers[dev].step(kk, t, h, y)
            out[dev] = Answer(kk, t, u, flags, run)
        return out, []

    def publish_inputs(self, t_ns, applied) -> None:
        pass

    def last_arrival(self, t_pub: float) -> float:
        """When the last command of this step was in (here: when collect returned)."""
        return time.perf_counter()

    def publish_signals(self, t_ns, signals) -> None:
        pass

    def publish_text(self, topic, text) -> None:
        pass

    def idle_until(self, wall_deadline: float) -> None:
        while True:
            dt = wall_deadline - time.perf_counter()
            if dt <= 0:
                return
            time.sleep(dt)

    def housekeeping(self, t_ns, status) -> list:
        return []

    def close(self) -> None:
        pass


class CoSimulation:
    """One run of a scenario.

    Parameters
    ----------
    scenario : interarea.bridge.scenario.Scenario
    plant : FmuPlant or compatible
    specs : dict[str, ControllerSpec]
        Controller entries of the devices in the loop (their ``input`` is
        the measured signal).
    link : LocalLink or RosLink
    recorder : Recorder or None
    progress : bool
        Show a tqdm bar of simulated time on stderr.
    """

    def __init__(self, scenario, plant, specs: dict, link, recorder=None, progress: bool = False):
        self.sc = scenario
        self.plant = plant
        self.specs = specs
        self.link = link
        self.rec = recorder
        self.progress = progress
        self.devices = [d for d in DEVICES if d in scenario.devices]
        self.signals = sigs = signal_list(scenario, specs)
        self.sig_topics = [signal_topic(s) for s in sigs]
        self.dev_index = {d: sigs.index(specs[d].input) for d in self.devices}
        self.faults: list[dict] = []
        self._fault_devs: set = set()
        self.t_ns = 0
        self.k = 0

    # -- recording helpers ----------------------------------------------------------------------
    def _fault(self, device: str, kind: str, detail: str) -> None:
        entry = {"t": self.t_ns / 1e9, "k": self.k, "device": device, "kind": kind, "detail": detail}
        self.faults.append(entry)
        if kind in ("timeout", "lost", "invalid"):
            self._fault_devs.add(device)
        text = json.dumps(entry)
        if self.rec:
            self.rec.string(BRIDGE_FAULTS_TOPIC, self.t_ns, text)
        self.link.publish_text(BRIDGE_FAULTS_TOPIC, text)

    def _event(self, ev) -> None:
        text = json.dumps(ev.describe())
        if self.rec:
            self.rec.string(SCENARIO_EVENTS_TOPIC, self.t_ns, text)
        self.link.publish_text(SCENARIO_EVENTS_TOPIC, text)

    # -- the loop -------------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Run the scenario to its end; faults of controllers never stop it.

        Raises
        ------
        UserError
            When the FMU refuses an event or a step (the recording is closed by the caller).
        """
        sc, rec, link = self.sc, self.rec, self.link
        read = self.plant.output_reader(self.signals)
        write = self.plant.input_writer([f"{d}.u_ss" for d in DEVICES])
        events = list(sc.events)
        ev_i = 0
        end, step = sc.duration_ns, sc.step_ns
        applied = {d: 0.0 for d in DEVICES}
        last_good = {d: 0.0 for d in DEVICES}
        rtf = sc.realtime_factor
        n_est = int(math.ceil(end / step)) + len(events) + 2
        roundtrip = np.zeros(n_est)
        busy = np.zeros(n_est)
        lateness = np.zeros(n_est) if rtf else np.zeros(0)
        max_age = {d: 0 for d in self.devices}
        last_rec_k = {d: None for d in self.devices}  # real time holds a command: record it once
        # Step k's commands, inputs and timing are written during step k+1's round trip (after its
        # measurements are out), so that work overlaps the nodes' computing; file order stays t order.
        pending: list = []
        missed = 0
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=round(sc.duration, 6), unit="s sim", desc=f"{sc.name} ({link.mode})",
                       bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated "
                                  "[{elapsed}<{remaining}]", leave=False, disable=None)  # None: a terminal only
        timing_label = TIMING_LABEL + "".join(f",age_{d}" for d in self.devices)
        run_id = getattr(link, "run_id", 0)
        link.start()
        wall0 = time.perf_counter()
        next_house = wall0
        shown = 0.0
        k = 0
        try:
            while True:
                self.k = k
                t_ns = self.t_ns
                while ev_i < len(events) and events[ev_i].t_ns <= t_ns:
                    self._flush(pending)
                    self.plant.apply_event(events[ev_i])
                    self._event(events[ev_i])
                    ev_i += 1
                if rtf:
                    deadline = wall0 + t_ns / 1e9 / rtf
                    link.idle_until(deadline)
                    start = time.perf_counter()
                    lateness[k] = start - deadline
                else:
                    start = time.perf_counter()
                y = read()
                t = t_ns / 1e9
                if t_ns >= end:
                    link.publish_signals(t_ns, y)  # the final instant: published and recorded, no command
                    self._flush(pending)
                    self._record_step(t_ns, y, {})
                    for topic, msgtype, msg in link.housekeeping(t_ns, self._status(k)):
                        if rec:
                            rec.message(topic, msgtype, t_ns, msg)
                    break
                nxt = min(t_ns + step, end, events[ev_i].t_ns if ev_i < len(events) else end)
                h_ns = nxt - t_ns
                h = h_ns / 1e9
                meas = {d: (k, t, h, y[self.dev_index[d]], run_id) for d in self.devices}
                t_pub = time.perf_counter()
                link.publish_step(k, t_ns, h_ns, y, meas)
                # Recording while the nodes compute: the bridge's own work overlaps the round trip.
                self._flush(pending)
                self._record_step(t_ns, y, meas)
                answers, notes = link.collect(k)
                roundtrip[k] = link.last_arrival(t_pub) - t_pub
                for note in notes:
                    self._fault(note.device, note.kind, note.detail)
                for d in self.devices:
                    a = answers.get(d)
                    if a is not None and a.k == k and math.isfinite(a.u):
                        applied[d] = last_good[d] = a.u
                    elif a is not None and a.k != k:
                        # Real time: the latest command, answering an earlier step, is held.
                        applied[d] = last_good[d] = a.u if math.isfinite(a.u) else last_good[d]
                        max_age[d] = max(max_age[d], k - a.k)
                    else:
                        if a is not None:
                            self._fault(d, "invalid", f"non-finite command {a.u!r} for step {k}")
                        applied[d] = last_good[d] if sc.on_timeout == "hold" else 0.0
                    if rec and a is not None and a.k != last_rec_k[d]:
                        last_rec_k[d] = a.k
                        pending.append((command_stamped_topic(d), t_ns, COMMAND_LABEL,
                                        (a.k, a.t, a.u, a.flags, a.run)))
                        pending.append((command_topic(d), t_ns, None, a.u))
                inputs = [applied[d] for d in DEVICES]
                write(inputs)
                link.publish_inputs(t_ns, applied)
                if rec:
                    for d in self.devices:
                        pending.append((f"/plant/{d}/u_ss", t_ns, None, applied[d]))
                self.plant.do_step(t, h)
                done = time.perf_counter()
                busy[k] = done - start
                if rtf and done > wall0 + nxt / 1e9 / rtf:
                    missed += 1
                if rec:
                    timing = [k, t, lateness[k] if rtf else 0.0, busy[k], roundtrip[k]]
                    timing += [float(k - answers[d].k) if d in answers else math.nan for d in self.devices]
                    pending.append((BRIDGE_TIMING_TOPIC, t_ns, timing_label, timing))
                if done >= next_house:
                    for topic, msgtype, msg in link.housekeeping(t_ns, self._status(k)):
                        if rec:
                            rec.message(topic, msgtype, t_ns, msg)
                    next_house = done + 1.0
                self.t_ns = nxt
                k += 1
                if bar is not None and nxt / 1e9 - shown >= 0.1:
                    bar.update(round(nxt / 1e9 - shown, 6))
                    shown = nxt / 1e9
        finally:
            self._flush(pending)  # also when the FMU failed: what was computed is recorded
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - wall0
        n = k
        return RunResult(steps=n, faults=list(self.faults),
                         fault_devices=[d for d in DEVICES if d in self._fault_devs], wall_s=wall,
                         sim_s=self.t_ns / 1e9, roundtrip_s=roundtrip[:n], step_wall_s=busy[:n],
                         lateness_s=lateness[:n] if rtf else np.zeros(0), missed_deadlines=missed,
                         max_age_steps=max_age if rtf else {},
                         crosstalk=[f["detail"] for f in self.faults if f["kind"] == "crosstalk"])

    def _flush(self, pending: list) -> None:
        """Write the deferred records: (topic, t_ns, label or None for Float64, value(s))."""
        rec = self.rec
        if rec:
            for topic, t_ns, label, v in pending:
                if label is None:
                    rec.float64(topic, t_ns, v)
                else:
                    rec.array(topic, t_ns, label, v)
        pending.clear()

    def _record_step(self, t_ns: int, y, meas: dict) -> None:
        rec = self.rec
        if rec:
            rec.clock(t_ns)
            for topic, v in zip(self.sig_topics, y):
                rec.float64(topic, t_ns, v)
            for d, m in meas.items():
                rec.array(measurement_topic(d), t_ns, MEASUREMENT_LABEL, m)

    def _status(self, k: int) -> dict:
        return {"step": k, "t": self.t_ns / 1e9, "faults": len(self.faults),
                "fault_devices": ",".join(sorted(self._fault_devs))}


def check_signals(plant, signals) -> None:
    """UserError naming the first recorded/measured signal the FMU does not output."""
    for s in signals:
        v = plant.vars.get(s)
        if v is None or v.causality != "output":
            plant.vr(s, "output")


def signal_list(scenario, specs: dict) -> list[str]:
    """FMU outputs a run publishes and records: the controller inputs, then ``record``."""
    sigs = [specs[d].input for d in DEVICES if d in scenario.devices]
    return sigs + [r for i, r in enumerate(scenario.record) if r not in sigs and r not in scenario.record[:i]]
