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

:class:`CoSimulation` runs these steps with a few parts that each keep
their own state: :class:`EventSchedule` (events due), :class:`Pacing` (the
wall-clock deadlines of a real-time run), :class:`CommandPolicy` (the input
applied from this step's command, from the latest one of an earlier step in
real time, or held or zeroed without one; command ages),
:class:`DeferredRecords` (what is written while the next round trip runs) and
:class:`Progress` (the bar).

Everything recorded comes from this loop, so the ROS 2 run and the
in-process reference write the same topics with the same values; the only
difference is who computed the commands. Recording topics (units in the
README's topic table): ``/clock``; ``/plant/<var>`` per recorded FMU output;
``/plant/<dev>/u_ss`` the input applied; ``/<dev>/measurement`` and
``/<dev>/command_stamped`` and ``/<dev>/command``; ``/scenario/events``;
``/bridge/faults``; ``/bridge/timing``; ``/diagnostics``.
"""

# tqdm: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from interarea.bridge.impair import ImpairedLinks
from interarea.wire.topics import (
    BRIDGE_FAULTS_TOPIC,
    BRIDGE_TIMING_TOPIC,
    COMMAND_LABEL,
    DEVICES,
    LINKS_TOPIC,
    MEASUREMENT_LABEL,
    SCENARIO_EVENTS_TOPIC,
    TIMING_LABEL,
    command_stamped_topic,
    command_topic,
    device_mask,
    measurement_topic,
    signal_topic,
)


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
    links : dict
        Impaired links (:meth:`ImpairedLinks.summary`): per device, messages lost and the
        largest age of what was used; empty without impairment.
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
    links: dict = field(default_factory=dict)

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
        if self.links:
            d["links"] = json.dumps(self.links)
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


class CommandPolicy:
    """The supplementary input each device gets at a step, from the commands the link returned.

    A finite command answering step k is applied. In real time the latest
    command may answer an earlier step: it is applied (a non-finite one holds
    the last good value) and its age in steps is kept. A missing command, or a
    non-finite one for step k, holds the last good value or zeroes the input,
    per ``on_timeout``; the non-finite one is reported.

    Attributes
    ----------
    devices : list of str
        Devices in the loop; the others' inputs stay 0.
    on_timeout : {"hold", "zero"}
    applied : dict[str, float]
        The input of every device (:data:`DEVICES`) at the current step.
    last_good : dict[str, float]
        The last finite command of every device.
    max_age : dict[str, int]
        Largest age, in steps, of a command applied (real time).
    """

    def __init__(self, devices, on_timeout: str):
        self.devices = list(devices)
        self.on_timeout = on_timeout
        self.applied = {d: 0.0 for d in DEVICES}
        self.last_good = {d: 0.0 for d in DEVICES}
        self.max_age = {d: 0 for d in self.devices}

    def apply(self, k: int, answers: dict) -> list[tuple[str, str]]:
        """Set :attr:`applied` for step k; returns the (device, detail) of non-finite commands for step k."""
        invalid = []
        for d in self.devices:
            a = answers.get(d)
            if a is not None and a.k == k and math.isfinite(a.u):
                self.applied[d] = self.last_good[d] = a.u
            elif a is not None and a.k != k:
                self.applied[d] = self.last_good[d] = a.u if math.isfinite(a.u) else self.last_good[d]
                self.max_age[d] = max(self.max_age[d], k - a.k)
            else:
                if a is not None:
                    invalid.append((d, f"non-finite command {a.u!r} for step {k}"))
                self.applied[d] = self.last_good[d] if self.on_timeout == "hold" else 0.0
        return invalid

    def inputs(self) -> list[float]:
        """The FMU's supplementary inputs, in :data:`DEVICES` order."""
        return [self.applied[d] for d in DEVICES]


class DeferredRecords:
    """Records of step k written during step k+1's round trip, after its measurements are out.

    That work then overlaps the nodes' computing. The file stays in time
    order: the loop flushes what is pending before it writes anything of a
    later time. A command is recorded once per step it answers (real time may
    hold one over several steps). With no recorder, nothing is kept.

    Parameters
    ----------
    recorder : Recorder or None
    devices : list of str
    """

    def __init__(self, recorder, devices):
        self.rec = recorder
        self.devices = list(devices)
        self.pending: list = []          # (topic, t_ns, label or None for Float64, value(s))
        self.last_k = {d: None for d in self.devices}

    def commands(self, t_ns: int, answers: dict) -> None:
        if not self.rec:
            return
        for d in self.devices:
            a = answers.get(d)
            if a is not None and a.k != self.last_k[d]:
                self.last_k[d] = a.k
                self.pending.append((command_stamped_topic(d), t_ns, COMMAND_LABEL, (a.k, a.t, a.u, a.flags, a.run)))
                self.pending.append((command_topic(d), t_ns, None, a.u))

    def inputs(self, t_ns: int, applied: dict) -> None:
        if self.rec:
            for d in self.devices:
                self.pending.append((f"/plant/{d}/u_ss", t_ns, None, applied[d]))

    def timing(self, t_ns: int, label: str, values: list) -> None:
        if self.rec:
            self.pending.append((BRIDGE_TIMING_TOPIC, t_ns, label, values))

    def flush(self) -> None:
        """Write what is pending."""
        rec = self.rec
        if rec:
            for topic, t_ns, label, v in self.pending:
                if label is None:
                    rec.float64(topic, t_ns, v)
                else:
                    rec.array(topic, t_ns, label, v)
        self.pending.clear()


class Pacing:
    """Real-time pacing: each step starts at its wall-clock deadline (none when ``realtime_factor`` is None).

    Attributes
    ----------
    lateness : numpy.ndarray
        Per step: its start minus its deadline, wall s (empty when not paced).
    missed : int
        Steps that finished after the next step's deadline.
    """

    def __init__(self, realtime_factor, n_steps: int):
        self.rtf = realtime_factor
        self.lateness = np.zeros(n_steps) if realtime_factor else np.zeros(0)
        self.missed = 0
        self.wall0 = 0.0

    def begin(self, wall0: float) -> None:
        self.wall0 = wall0

    def start_step(self, k: int, t_ns: int, link) -> float:
        """Wait for step k's deadline (taking commands meanwhile); returns the step's start, wall s."""
        if not self.rtf:
            return time.perf_counter()
        deadline = self.wall0 + t_ns / 1e9 / self.rtf
        link.idle_until(deadline)
        start = time.perf_counter()
        self.lateness[k] = start - deadline
        return start

    def end_step(self, next_t_ns: int, done: float) -> None:
        if self.rtf and done > self.wall0 + next_t_ns / 1e9 / self.rtf:
            self.missed += 1

    def lateness_of(self, k: int) -> float:
        return self.lateness[k] if self.rtf else 0.0


class EventSchedule:
    """The scenario's events in time order, consumed as the run reaches them."""

    def __init__(self, events):
        self.events = list(events)
        self.i = 0

    def due(self, t_ns: int) -> list:
        """Events due at or before ``t_ns`` not yet applied; marks them applied."""
        out = []
        while self.i < len(self.events) and self.events[self.i].t_ns <= t_ns:
            out.append(self.events[self.i])
            self.i += 1
        return out

    def next_t_ns(self, default: int) -> int:
        """Time of the next event, or ``default`` when none is left."""
        return self.events[self.i].t_ns if self.i < len(self.events) else default


class Progress:
    """A tqdm bar of simulated time on stderr (a terminal only), updated every 0.1 s simulated."""

    def __init__(self, scenario, mode: str, show: bool):
        self.bar = None
        self.shown = 0.0
        if show:
            from tqdm import tqdm

            self.bar = tqdm(total=round(scenario.duration, 6), unit="s sim", desc=f"{scenario.name} ({mode})",
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated "
                                       "[{elapsed}<{remaining}]", leave=False, disable=None)  # None: a terminal only

    def update(self, t_ns: int) -> None:
        if self.bar is not None and t_ns / 1e9 - self.shown >= 0.1:
            self.bar.update(round(t_ns / 1e9 - self.shown, 6))
            self.shown = t_ns / 1e9

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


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
        self.timing_label = TIMING_LABEL + "".join(f",age_{d}" for d in self.devices)
        self.run_id = getattr(link, "run_id", 0)
        self.faults: list[dict] = []
        self._fault_devs: set = set()
        self.t_ns = 0
        self.k = 0
        # The parts of the loop, each with its own state.
        self.schedule = EventSchedule(scenario.events)
        self.policy = CommandPolicy(self.devices, scenario.on_timeout)
        self.deferred = DeferredRecords(recorder, self.devices)
        n_est = int(math.ceil(scenario.duration_ns / scenario.step_ns)) + len(scenario.events) + 2
        self.pacing = Pacing(scenario.realtime_factor, n_est)
        # Impaired links (bridge/impair.py), only when the scenario asks: otherwise nothing changes.
        self.links = ImpairedLinks(scenario.links, self.devices) if scenario.links.active else None
        self.links_label = "k" + "".join(f",{d}_sample,{d}_command" for d in self.devices)
        self._sent_cmd = {d: -1 for d in self.devices}
        self.roundtrip = np.zeros(n_est)   # per step: measurements out -> every command in, wall s
        self.busy = np.zeros(n_est)        # per step: its start -> doStep done, wall s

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

    def _record_step(self, t_ns: int, y, meas: dict) -> None:
        rec = self.rec
        if rec:
            rec.clock(t_ns)
            for topic, v in zip(self.sig_topics, y):
                rec.float64(topic, t_ns, v)
            for d, m in meas.items():
                rec.array(measurement_topic(d), t_ns, MEASUREMENT_LABEL, m)

    def _housekeeping(self, t_ns: int, k: int) -> None:
        """The link's once-a-second work; what it returns is recorded."""
        for topic, msgtype, msg in self.link.housekeeping(t_ns, self._status(k)):
            if self.rec:
                self.rec.message(topic, msgtype, t_ns, msg)

    def _status(self, k: int) -> dict:
        return {"step": k, "t": self.t_ns / 1e9, "faults": len(self.faults),
                "fault_devices": ",".join(sorted(self._fault_devs))}

    # -- the loop -------------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Run the scenario to its end; faults of controllers never stop it.

        Raises
        ------
        UserError
            When the FMU refuses an event or a step (the recording is closed by the caller).
        """
        sc, link = self.sc, self.link
        read = self.plant.output_reader(self.signals)
        write = self.plant.input_writer([f"{d}.u_ss" for d in DEVICES])
        self.deferred.rec = self.rec  # a recorder may be attached after construction (bridge.run does)
        progress = Progress(sc, link.mode, self.progress)
        link.start()
        wall0 = time.perf_counter()
        self.pacing.begin(wall0)
        next_house = wall0
        k = 0
        try:
            while True:
                self.k = k
                for ev in self.schedule.due(self.t_ns):
                    self._apply_event(ev)
                start = self.pacing.start_step(k, self.t_ns, link)
                y = read()
                if self.t_ns >= sc.duration_ns:
                    self._final_instant(k, y)
                    break
                next_t_ns = min(self.t_ns + sc.step_ns, sc.duration_ns, self.schedule.next_t_ns(sc.duration_ns))
                done = self._step(k, next_t_ns, y, write, start)
                if done >= next_house:
                    self._housekeeping(self.t_ns, k)
                    next_house = done + 1.0
                self.t_ns = next_t_ns
                k += 1
                progress.update(next_t_ns)
        finally:
            self.deferred.flush()  # also when the FMU failed: what was computed is recorded
            progress.close()
        return self._result(k, time.perf_counter() - wall0)

    def _apply_event(self, ev) -> None:
        self.deferred.flush()
        self.plant.apply_event(ev)
        self._event(ev)

    def _step(self, k: int, next_t_ns: int, y, write, start: float) -> float:
        """Step k, from publishing its measurements ``y`` to ``doStep``; returns when it was done, wall s."""
        link, t_ns = self.link, self.t_ns
        t, h_ns = t_ns / 1e9, next_t_ns - t_ns
        h = h_ns / 1e9
        links = self.links
        if links is None:
            meas = {d: (k, t, h, y[self.dev_index[d]], self.run_id) for d in self.devices}
        else:
            got = {d: links.measurement(d, k, t_ns, y[self.dev_index[d]]) for d in self.devices}
            meas = {d: (k, t, h, got[d][0], self.run_id) for d in self.devices}
        t_pub = time.perf_counter()
        link.publish_step(k, t_ns, h_ns, y, meas)
        # Recording while the nodes compute: the bridge's own work overlaps the round trip.
        self.deferred.flush()
        self._record_step(t_ns, y, meas)
        answers, notes = link.collect(k)
        self.roundtrip[k] = link.last_arrival(t_pub) - t_pub
        for note in notes:
            self._fault(note.device, note.kind, note.detail)
        applied_from = answers if links is None else self._through_links(k, t_ns, t, answers, got)
        for device, detail in self.policy.apply(k, applied_from):
            self._fault(device, "invalid", detail)
        self.deferred.commands(t_ns, answers)
        write(self.policy.inputs())
        link.publish_inputs(t_ns, self.policy.applied)
        self.deferred.inputs(t_ns, self.policy.applied)
        self.plant.do_step(t, h)
        done = time.perf_counter()
        self.busy[k] = done - start
        self.pacing.end_step(next_t_ns, done)
        ages = [float(k - answers[d].k) if d in answers else math.nan for d in self.devices]
        self.deferred.timing(t_ns, self.timing_label,
                              [k, t, self.pacing.lateness_of(k), self.busy[k], self.roundtrip[k]] + ages)
        return done

    def _through_links(self, k: int, t_ns: int, t: float, answers: dict, got: dict) -> dict:
        """The commands the devices receive at step k over the impaired links (held when none is new).

        A node's answer enters its command link once (in real time the latest answer can be the
        same over several steps); a non-finite one does not (the policy reports it). A device
        without an answer and ``on_timeout: zero`` is left out, so the policy zeroes it. Each
        step's sample and command steps are recorded on ``/bridge/links``.
        """
        out, row = {}, [float(k)]
        for d in self.devices:
            a = answers.get(d)
            u_new = None
            if a is not None and a.k > self._sent_cmd[d]:
                self._sent_cmd[d] = a.k
                if math.isfinite(a.u):
                    u_new = a.u
                else:
                    out[d] = a                   # reported as invalid; the input is held
            u, j = self.links.command(d, k, t_ns, u_new)
            row += [float(got[d][1]), float(j)]
            if d in out or (a is None and self.sc.on_timeout == "zero"):
                continue
            out[d] = Answer(k, t, u, a.flags if a is not None else 0, self.run_id)
        if self.rec:
            self.rec.array(LINKS_TOPIC, t_ns, self.links_label, row)
        return out

    def _final_instant(self, k: int, y) -> None:
        """The end time: published and recorded, no command."""
        self.link.publish_signals(self.t_ns, y)
        self.deferred.flush()
        self._record_step(self.t_ns, y, {})
        self._housekeeping(self.t_ns, k)

    def _result(self, n: int, wall: float) -> RunResult:
        paced = bool(self.sc.realtime_factor)
        return RunResult(steps=n, faults=list(self.faults),
                         fault_devices=[d for d in DEVICES if d in self._fault_devs], wall_s=wall,
                         sim_s=self.t_ns / 1e9, roundtrip_s=self.roundtrip[:n], step_wall_s=self.busy[:n],
                         lateness_s=self.pacing.lateness[:n] if paced else np.zeros(0),
                         missed_deadlines=self.pacing.missed, max_age_steps=self.policy.max_age if paced else {},
                         crosstalk=[f["detail"] for f in self.faults if f["kind"] == "crosstalk"],
                         links=self.links.summary() if self.links is not None else {})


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
