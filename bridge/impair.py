"""Impaired links: delay, jitter and loss on each measurement and command link (issue 15).

This kernel has no ``tc netem``, so the impairment is applied by the bridge,
in simulated time, the same in every mode and with or without ROS 2 (a run
through the nodes and its in-process reference stay equal). Each device has
two links, the measurement (bridge -> node) and the command (node -> bridge),
each with a :class:`LinkSpec`:

* the message sent at step j (simulated time t_j) is lost with probability
  ``loss``; otherwise it arrives at ``t_j + delay + jitter * (2 u - 1)``
  (``u`` uniform in [0, 1), the delay clipped at 0), in integer nanoseconds;
* at step k (time t_k) the receiver uses the newest message (by the step it
  was sent at) that has arrived by t_k; an older one that arrives later
  (reordered by jitter) is stale and dropped;
* **a missing sample is held**: when no newer message has arrived, the node
  gets the last measurement it received again, and the device keeps the last
  command it received: an input register and a sample-and-hold actuator. Before
  the first measurement arrives the node gets the one of step 0 (the run
  starts in steady state); before the first command arrives the device's
  supplementary input stays 0.

Delays are therefore quantized to the step: with h = 10 ms, 20 ms is two
steps. In a real-time run, the transport's own latency (the ROS round trip)
comes on top; in lockstep there is none.

The random draws come from one generator per device and direction, seeded by
``(seed, device, direction)`` (numpy's PCG64), two draws per step whatever
happens: a run is reproduced exactly by its seed, and a device's draws do not
depend on which other devices are in the loop.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from interarea.wire.topics import DEVICES

#: The two links of a device.
DIRECTIONS = ("measurement", "command")
_SPEC_KEYS = {"delay", "jitter", "loss"}


@dataclass(frozen=True)
class LinkSpec:
    """One link's impairment: ``delay`` and ``jitter`` in s, ``loss`` a probability in [0, 1)."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0

    @property
    def active(self) -> bool:
        return self.delay > 0 or self.jitter > 0 or self.loss > 0

    def describe(self) -> dict:
        return {"delay": self.delay, "jitter": self.jitter, "loss": self.loss}


@dataclass(frozen=True)
class Impairments:
    """Every device's two links and the seed of the draws."""

    seed: int = 0
    links: dict = field(default_factory=dict)     # device -> {direction: LinkSpec}

    def spec(self, device: str, direction: str) -> LinkSpec:
        return self.links.get(device, {}).get(direction, LinkSpec())

    @property
    def active(self) -> bool:
        return any(s.active for per in self.links.values() for s in per.values())

    def describe(self) -> dict:
        return {"seed": self.seed, **{d: {k: s.describe() for k, s in per.items()}
                                      for d, per in self.links.items()}}


def _spec(value, where: str, problems: list, base: LinkSpec) -> LinkSpec:
    if value is None:
        return base
    if not isinstance(value, dict):
        problems.append(f"{where}: expected a mapping with delay, jitter, loss; found {value!r}")
        return base
    for k in sorted(set(value) - _SPEC_KEYS):
        problems.append(f"{where}.{k}: unknown key (expected delay, jitter, loss)")
    out = {}
    for k in ("delay", "jitter", "loss"):
        v = value.get(k, getattr(base, k))
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            problems.append(f"{where}.{k}: expected a number >= 0, found {v!r}")
            v = getattr(base, k)
        out[k] = float(v)
    if out["loss"] >= 1.0:
        problems.append(f"{where}.loss: {out['loss']!r} must be below 1 (a probability)")
        out["loss"] = base.loss
    return LinkSpec(**out)


def parse_links(doc, problems: list, where: str = "links") -> Impairments:
    """The scenario's ``links`` block; problems are appended, one line each.

    Layout: ``seed`` (int), ``measurement`` and ``command`` (each ``{delay, jitter, loss}``, s and a
    probability) for every device, and per device (``csc: {measurement: ..., command: ...}``) overrides.
    """
    if doc is None:
        return Impairments()
    if not isinstance(doc, dict):
        problems.append(f"{where}: expected a mapping (seed, measurement, command, csc, svc, cps), found {doc!r}")
        return Impairments()
    known = {"seed", *DIRECTIONS, *DEVICES}
    for k in sorted(set(doc) - known):
        problems.append(f"{where}.{k}: unknown key (expected {', '.join(sorted(known))})")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f"{where}.seed: expected an integer >= 0, found {seed!r}")
        seed = 0
    every = {d: _spec(doc.get(d), f"{where}.{d}", problems, LinkSpec()) for d in DIRECTIONS}
    links = {}
    for dev in DEVICES:
        per = doc.get(dev) or {}
        if not isinstance(per, dict):
            problems.append(f"{where}.{dev}: expected a mapping with measurement, command; found {per!r}")
            per = {}
        for k in sorted(set(per) - set(DIRECTIONS)):
            problems.append(f"{where}.{dev}.{k}: unknown key (expected command, measurement)")
        links[dev] = {d: _spec(per.get(d), f"{where}.{dev}.{d}", problems, every[d]) for d in DIRECTIONS}
    return Impairments(seed=int(seed), links=links)


def with_overrides(imp: Impairments, *, delay=None, jitter=None, loss=None, seed=None) -> Impairments:
    """``imp`` with the given fields set on every link of every device (the command line's ``--link-*``).

    Raises
    ------
    ValueError
        A negative value, or a loss outside [0, 1).
    """
    for name, v in (("delay", delay), ("jitter", jitter), ("loss", loss), ("seed", seed)):
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} {v!r} must be a finite number >= 0")
    if loss is not None and loss >= 1:
        raise ValueError(f"loss {loss!r} must be below 1 (a probability)")
    set_ = {k: float(v) for k, v in (("delay", delay), ("jitter", jitter), ("loss", loss)) if v is not None}
    links = {dev: {d: LinkSpec(**{**imp.spec(dev, d).describe(), **set_}) for d in DIRECTIONS} for dev in DEVICES}
    return Impairments(seed=int(seed) if seed is not None else imp.seed, links=links)


class _Link:
    """One impaired link at run time."""

    def __init__(self, spec: LinkSpec, rng: np.random.Generator, initial):
        self.spec = spec
        self.rng = rng
        self.delay_ns = int(round(spec.delay * 1e9))
        self.jitter_ns = spec.jitter * 1e9
        self.in_flight: list = []          # heap of (arrival_ns, sent step, value)
        self.held = initial                # the value the receiver has
        self.held_step = -1                # the step it was sent at (-1: none yet)
        self.lost = 0
        self.max_age = 0

    def send(self, k: int, t_ns: int, value) -> None:
        u_loss, u_jit = self.rng.random(2)     # always two draws: the stream does not depend on outcomes
        if u_loss < self.spec.loss:
            self.lost += 1
            return
        arrival = t_ns + max(0, self.delay_ns + int(round(self.jitter_ns * (2.0 * u_jit - 1.0))))
        heapq.heappush(self.in_flight, (arrival, k, value))

    def receive(self, k: int, t_ns: int):
        """The value the receiver uses at step k (time t_ns) and the step it was sent at."""
        while self.in_flight and self.in_flight[0][0] <= t_ns:
            _arr, j, value = heapq.heappop(self.in_flight)
            if j > self.held_step:             # an older message arriving later is stale
                self.held, self.held_step = value, j
        if self.held_step >= 0:
            self.max_age = max(self.max_age, k - self.held_step)
        return self.held, self.held_step


class ImpairedLinks:
    """The links of the devices in a run.

    Parameters
    ----------
    impairments : Impairments
    devices : list of str
    """

    def __init__(self, impairments: Impairments, devices):
        self.impairments = impairments
        self.devices = list(devices)
        self._meas: dict[str, _Link] = {}
        self._cmd: dict[str, _Link] = {}
        for dev in self.devices:
            i = DEVICES.index(dev)
            for j, (direction, store) in enumerate(zip(DIRECTIONS, (self._meas, self._cmd))):
                rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([impairments.seed, i, j])))
                store[dev] = _Link(impairments.spec(dev, direction), rng, None if j == 0 else 0.0)

    def measurement(self, dev: str, k: int, t_ns: int, y: float) -> tuple[float, int]:
        """Send step k's measurement ``y``; the value the node gets at step k and the step it is of."""
        link = self._meas[dev]
        if link.held is None:                  # before anything arrives: the steady state of step 0
            link.held = y
        link.send(k, t_ns, y)
        return link.receive(k, t_ns)

    def command(self, dev: str, k: int, t_ns: int, u: float | None) -> tuple[float, int]:
        """Send the node's command of step k (None: none came); the input applied at step k and its step."""
        link = self._cmd[dev]
        if u is not None:
            link.send(k, t_ns, u)
        return link.receive(k, t_ns)

    def summary(self) -> dict:
        """Per device: messages lost and the largest age (steps) of what was used, per direction."""
        return {d: {"measurement_lost": self._meas[d].lost, "measurement_max_age_steps": self._meas[d].max_age,
                    "command_lost": self._cmd[d].lost, "command_max_age_steps": self._cmd[d].max_age}
                for d in self.devices}
