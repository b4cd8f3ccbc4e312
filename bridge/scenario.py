"""Scenario files: what a co-simulation run does.

Format (YAML, ``version: 1``; every key but ``format``/``version`` optional,
defaults are the paper's run)::

    format: interarea-scenario
    version: 1
    name: paper_fault
    description: ...
    operating_point:            # the power flow the FMU starts from
      tie_flow_mw: 700          #   NETS->NYPS interchange (G1..G9 scaled)
      csc_flow_mw: null         #   optional line-flow targets
      cps_flow_mw: null
      outages: []               #   e.g. ["8-9", "1-2:1"] before the run
      load_model: null          #   ci | cc | cp
    fmu: null                   # a prebuilt plant FMU; null = built for the operating point (cached)
    step_size: 0.01             # communication step h, s
    duration: 30.0              # s of simulated time
    mode: lockstep              # lockstep | realtime
    realtime_factor: null       # realtime: simulated s per wall s (1.0 = real time);
                                # lockstep: null = as fast as the nodes allow, or a pace
    devices: [csc, svc, cps]    # controllers in the loop (others: supplementary signal 0)
    controllers: null           # controller file; null = the committed design; the names
                                # committed / placeholder = those shipped files
    command_timeout: 2.0        # wall s: lockstep wait for a step's command / realtime command age
    on_timeout: hold            # hold | zero: what a missing command becomes
    events:                     # applied at the start of the step at `time` (a step is shortened
      - {time: 1.0, action: fault_on, bus: 1}     # to land on it exactly)
      - {time: 1.08, action: fault_off}
      - {time: 1.08, action: open, line: line_1_2_1}   # open | close a circuit
    record: [G1.delta, ...]     # FMU outputs published and recorded besides the controller inputs
    links:                      # impaired links, applied by the bridge in simulated time (bridge/impair.py)
      seed: 1                   #   seed of the loss and jitter draws
      measurement: {delay: 0.02, jitter: 0.005, loss: 0.05}   # bridge -> node, s, s, probability
      command: {delay: 0.02, jitter: 0.005, loss: 0.05}       # node -> bridge
      csc: {command: {delay: 0.05}}                            # per-device overrides

Relative paths (``fmu``, ``controllers``) are relative to the scenario file.
"""

# yaml: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from interarea.bridge.impair import Impairments, parse_links
from interarea.controllers.spec import COMMITTED_NAME, PLACEHOLDER_NAME
from interarea.core.errors import UserError
from interarea.wire.topics import DEVICES, is_fmu_variable_name

FORMAT = "interarea-scenario"
VERSION = 1

#: Signals recorded by default besides the controller inputs: the machines of the
#: paper's Fig. 10 (angles relative to G13), the three NETS-NYPS ties and the device outputs.
DEFAULT_RECORD = ["G1.delta", "G14.delta", "G15.delta", "G16.delta", "line_1_2_2.P", "line_1_27.P",
                  "line_8_9.P", "csc.kc", "svc.B", "cps.phi"]

_ACTIONS = {"fault_on": {"bus"}, "fault_off": set(), "open": {"line"}, "close": {"line"}}
_KEYS = {"format", "version", "name", "description", "operating_point", "fmu", "step_size", "duration",
         "mode", "realtime_factor", "devices", "controllers", "command_timeout", "on_timeout", "events",
         "record", "links"}
_OP_KEYS = {"tie_flow_mw", "csc_flow_mw", "cps_flow_mw", "outages", "load_model"}
_LINE_RE = re.compile(r"^line_\d+_\d+(_\d+)?$")


@dataclass(frozen=True)
class Event:
    """A timed scenario event.

    Attributes
    ----------
    t_ns : int
        Time, integer nanoseconds.
    action : str
        ``fault_on`` (bus), ``fault_off``, ``open`` / ``close`` (line).
    bus : int or None
    line : str or None
        Circuit name as in the FMU, e.g. ``line_1_2_1``.
    """

    t_ns: int
    action: str
    bus: int | None = None
    line: str | None = None

    def describe(self) -> dict:
        d = {"time": self.t_ns / 1e9, "action": self.action}
        if self.bus is not None:
            d["bus"] = self.bus
        if self.line is not None:
            d["line"] = self.line
        return d


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the fields)."""

    name: str
    description: str
    operating_point: dict
    fmu: Path | None
    step_ns: int
    duration_ns: int
    mode: str
    realtime_factor: float | None
    devices: tuple
    controllers: Path | None
    command_timeout: float
    on_timeout: str
    events: tuple
    record: tuple
    links: Impairments = field(default_factory=Impairments)
    text: str = ""
    path: str = "<default>"
    sha256: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def step_size(self) -> float:
        return self.step_ns / 1e9

    @property
    def duration(self) -> float:
        return self.duration_ns / 1e9

    def with_changes(self, **kw) -> "Scenario":

        return dataclasses.replace(self, **kw)


def default_scenario_file() -> Path:
    """The paper's scenario shipped with the package."""
    return Path(__file__).with_name("scenarios") / "paper_fault.yaml"


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read and validate a scenario file (default: :func:`default_scenario_file`).

    Raises
    ------
    UserError
        One line per problem, each naming the file and the key.
    """
    path = Path(path) if path is not None else default_scenario_file()
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UserError(f"cannot read scenario {path}: {exc.strerror or exc}") from None
    return parse_scenario(raw.decode("utf-8", errors="replace"), str(path), base=path.parent)


def _ns(x: float) -> int:
    return int(round(x * 1e9))


def parse_scenario(text: str, path: str = "<scenario>", base: Path | None = None) -> Scenario:
    """Validate scenario text; see :func:`load_scenario`."""
    import yaml

    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(doc, dict):
        raise UserError(f"{path}: a scenario is a mapping (format: {FORMAT}, version: {VERSION}, ...)")
    problems: list[str] = []
    if doc.get("format") != FORMAT:
        problems.append(f"format: expected {FORMAT!r}, found {doc.get('format')!r}")
    if doc.get("version") != VERSION:
        problems.append(f"version: this program reads version {VERSION}, found {doc.get('version')!r}")
    for k in sorted(set(doc) - _KEYS):
        problems.append(f"{k}: unknown key (expected {', '.join(sorted(_KEYS))})")

    def num(key, default, lo=None, allow_none=False):
        v = doc.get(key, default)
        if v is None and allow_none:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            problems.append(f"{key}: expected a finite number, found {v!r}")
            return default
        if lo is not None and v <= lo:
            problems.append(f"{key}: {v!r} must be greater than {lo:g}")
            return default
        return float(v)

    h = num("step_size", 0.01, 0.0)
    dur = num("duration", 30.0, 0.0)
    rtf = num("realtime_factor", None, 0.0, allow_none=True)
    timeout = num("command_timeout", 2.0, 0.0)
    mode = doc.get("mode", "lockstep")
    if mode not in ("lockstep", "realtime"):
        problems.append(f"mode: {mode!r} is not lockstep or realtime")
    if mode == "realtime" and rtf is None:
        rtf = 1.0
    on_to = doc.get("on_timeout", "hold")
    if on_to not in ("hold", "zero"):
        problems.append(f"on_timeout: {on_to!r} is not hold or zero")
    devs = doc.get("devices", list(DEVICES))
    if isinstance(devs, str):
        devs = [d.strip() for d in devs.split(",") if d.strip()]
    if not isinstance(devs, list) or any(d not in DEVICES for d in devs) or len(set(devs)) != len(devs):
        problems.append(f"devices: {devs!r} must be a list of distinct devices among {', '.join(DEVICES)}")
        devs = []
    op = doc.get("operating_point", {"tie_flow_mw": 700.0}) or {}
    if not isinstance(op, dict):
        problems.append(f"operating_point: expected a mapping, found {op!r}")
        op = {}
    for k in sorted(set(op) - _OP_KEYS):
        problems.append(f"operating_point.{k}: unknown key (expected {', '.join(sorted(_OP_KEYS))})")
    events = []
    evs = doc.get("events", [])
    if not isinstance(evs, list):
        problems.append("events: expected a list")
        evs = []
    for i, e in enumerate(evs):
        where = f"events[{i}]"
        if not isinstance(e, dict) or e.get("action") not in _ACTIONS:
            problems.append(f"{where}: expected {{time, action: {'|'.join(_ACTIONS)}, ...}}, found {e!r}")
            continue
        need = _ACTIONS[e["action"]]
        extra = set(e) - need - {"time", "action"}
        if extra or not need <= set(e):
            problems.append(f"{where}: action {e['action']} takes time{''.join(', ' + n for n in sorted(need))}"
                            f"; found {sorted(e)}")
            continue
        t = e.get("time")
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 <= t <= dur):
            problems.append(f"{where}.time: {t!r} must be a number within [0, duration = {dur:g}] s")
            continue
        bus = e.get("bus")
        if "bus" in need and (isinstance(bus, bool) or not isinstance(bus, int) or bus <= 0):
            problems.append(f"{where}.bus: {bus!r} is not a bus number")
            continue
        line = e.get("line")
        if "line" in need and (not isinstance(line, str) or not _LINE_RE.match(line)):
            problems.append(f"{where}.line: {line!r} is not a circuit name such as line_1_2_1")
            continue
        events.append(Event(_ns(t), e["action"], bus, line))
    events.sort(key=lambda ev: ev.t_ns)
    problems += _fault_sequence_problems(events)
    rec = doc.get("record", DEFAULT_RECORD)
    if not isinstance(rec, list) or any(not isinstance(r, str) or not is_fmu_variable_name(r) for r in rec):
        problems.append(f"record: {rec!r} must be a list of FMU output names such as G1.delta")
        rec = []
    links = parse_links(doc.get("links"), problems)
    if problems:
        raise UserError("\n".join(f"{path}: {p}" for p in problems))
    base = base or Path(".")

    def rel(v):
        if v is None:
            return None
        p = Path(str(v))
        return p if p.is_absolute() else (base / p)


    ctrl = doc.get("controllers")
    ctrl = ctrl if ctrl in (COMMITTED_NAME, PLACEHOLDER_NAME) else rel(ctrl)

    return Scenario(name=str(doc.get("name", Path(path).stem)), description=str(doc.get("description", "")),
                    operating_point=dict(op), fmu=rel(doc.get("fmu")), step_ns=_ns(h), duration_ns=_ns(dur),
                    mode=mode, realtime_factor=rtf, devices=tuple(d for d in DEVICES if d in devs),
                    controllers=ctrl, command_timeout=timeout, on_timeout=on_to,
                    events=tuple(events), record=tuple(rec), links=links, text=text, path=path,
                    sha256=hashlib.sha256(text.encode()).hexdigest())


def _fault_sequence_problems(events) -> list[str]:
    """The plant has one fault at a time: a fault_on at another bus while a fault is on is refused.

    (The FMU would otherwise move the fault to the new bus without a word.)
    """
    out, on = [], None
    for ev in events:
        if ev.action == "fault_on":
            if on is not None and on != ev.bus:
                out.append(f"events: fault_on at bus {ev.bus} at t = {ev.t_ns / 1e9:g} s while the fault at bus "
                           f"{on} is on; the plant has one fault at a time (add a fault_off before it)")
            on = ev.bus
        elif ev.action == "fault_off":
            on = None
    return out
