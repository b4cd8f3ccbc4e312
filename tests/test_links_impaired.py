"""Impaired links (issue 15): delay, jitter and loss applied by the bridge in simulated time.

The expected sequences come from the definitions in bridge/impair.py worked
out by hand (a pure delay is a shift by delay / h steps; a lost sample leaves
the previous one held), and from binomial bounds for the loss rate.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from interarea.bridge.impair import ImpairedLinks, Impairments, LinkSpec, parse_links, with_overrides
from interarea.bridge.recording import read_recording
from interarea.bridge.scenario import default_scenario_file, parse_scenario
from interarea.core.errors import UserError

from ros_helpers import domain_id, interarea, write_scenario

H_NS = 10_000_000   # 10 ms


def _imp(dev="csc", seed=0, **per_direction):
    return Impairments(seed=seed, links={dev: {d: per_direction.get(d, LinkSpec())
                                              for d in ("measurement", "command")}})


def _drive(links, dev, n, y=lambda k: float(k), u=lambda k: 100.0 + k):
    """Feed steps 0..n-1; the (value, step) the node gets and the device applies at each step."""
    got, applied = [], []
    for k in range(n):
        got.append(links.measurement(dev, k, k * H_NS, y(k)))
        applied.append(links.command(dev, k, k * H_NS, u(k)))
    return got, applied


def test_a_pure_delay_shifts_both_links_by_delay_over_h_steps():
    links = ImpairedLinks(_imp(measurement=LinkSpec(delay=0.02), command=LinkSpec(delay=0.03)), ["csc"])
    got, applied = _drive(links, "csc", 50)
    for k in range(50):
        # measurement: 2 steps late; before the first arrives, step 0's value (the steady state)
        assert got[k] == ((float(k - 2), k - 2) if k >= 2 else (0.0, -1))
        # command: 3 steps late; before the first arrives, the device's input stays 0
        assert applied[k] == ((100.0 + k - 3, k - 3) if k >= 3 else (0.0, -1))
    s = links.summary()["csc"]
    assert s["measurement_lost"] == s["command_lost"] == 0
    assert s["measurement_max_age_steps"] == 2 and s["command_max_age_steps"] == 3


def test_a_lost_sample_leaves_the_previous_one_held_and_losses_follow_the_rate():
    p, n = 0.2, 5000
    links = ImpairedLinks(_imp(measurement=LinkSpec(loss=p)), ["csc"])
    got, applied = _drive(links, "csc", n)
    steps = np.array([j for _v, j in got])
    fresh = steps == np.arange(n)
    # every step either has its own sample or holds the newest earlier one
    for k in range(1, n):
        assert fresh[k] or steps[k] == steps[k - 1]
    lost = links.summary()["csc"]["measurement_lost"]
    assert lost == int(np.sum(~fresh[1:])) + (0 if fresh[0] else 1)
    sigma = math.sqrt(n * p * (1 - p))
    assert abs(lost - n * p) < 5 * sigma
    # the command link has no impairment: every command is applied at its own step
    assert all(a == (100.0 + k, k) for k, a in enumerate(applied))


def test_jitter_keeps_the_age_within_its_bounds_and_never_goes_back():
    spec = LinkSpec(delay=0.02, jitter=0.012)
    links = ImpairedLinks(_imp(measurement=spec), ["csc"])
    got, _ = _drive(links, "csc", 3000)
    steps = np.array([j for _v, j in got])
    assert np.all(np.diff(steps) >= 0)                       # a stale (reordered) sample is dropped
    age = np.arange(3000)[steps >= 0] - steps[steps >= 0]
    lo, hi = math.ceil((0.02 - 0.012) / 0.01), math.ceil((0.02 + 0.012) / 0.01)
    assert age.min() >= lo and age.max() <= hi
    assert len(set(age.tolist())) > 1                         # the jitter does vary the delay


def test_the_seed_reproduces_the_draws_and_a_devices_draws_do_not_depend_on_the_others():
    spec = {"measurement": LinkSpec(delay=0.02, jitter=0.005, loss=0.1),
            "command": LinkSpec(delay=0.01, loss=0.1)}
    imp = Impairments(seed=7, links={"csc": spec, "svc": spec})
    both = ImpairedLinks(imp, ["csc", "svc"])
    alone = ImpairedLinks(imp, ["svc"])
    again = ImpairedLinks(imp, ["csc", "svc"])
    other_seed = ImpairedLinks(Impairments(seed=8, links=imp.links), ["svc"])
    a = [(both.measurement("svc", k, k * H_NS, k), both.command("svc", k, k * H_NS, -k)) for k in range(500)]
    for k in range(500):
        again.measurement("svc", k, k * H_NS, k)
        again.command("svc", k, k * H_NS, -k)
    b = [(alone.measurement("svc", k, k * H_NS, k), alone.command("svc", k, k * H_NS, -k)) for k in range(500)]
    c = [(other_seed.measurement("svc", k, k * H_NS, k), other_seed.command("svc", k, k * H_NS, -k))
         for k in range(500)]
    assert a == b
    assert again.summary()["svc"] == both.summary()["svc"]
    assert a != c


def test_the_scenario_block_is_validated_and_per_device_entries_override():
    problems: list = []
    imp = parse_links({"seed": 3, "measurement": {"delay": 0.02}, "csc": {"command": {"loss": 0.1}}}, problems)
    assert problems == []
    assert imp.seed == 3 and imp.active
    assert imp.spec("svc", "measurement") == LinkSpec(delay=0.02)
    assert imp.spec("csc", "command") == LinkSpec(loss=0.1)
    assert imp.spec("svc", "command") == LinkSpec()
    problems = []
    parse_links({"seed": -1, "measurement": {"delay": -0.1, "loss": 1.0, "drop": 1}, "tcp": 1}, problems)
    assert problems == ["links.tcp: unknown key (expected command, cps, csc, measurement, seed, svc)",
                        "links.seed: expected an integer >= 0, found -1",
                        "links.measurement.drop: unknown key (expected delay, jitter, loss)",
                        "links.measurement.delay: expected a number >= 0, found -0.1",
                        "links.measurement.loss: 1.0 must be below 1 (a probability)"]
    text = default_scenario_file().read_text() + "links: {measurement: {delay: x}}\n"
    with pytest.raises(UserError, match=r"links\.measurement\.delay: expected a number >= 0, found 'x'"):
        parse_scenario(text, "bad.yaml")
    assert not parse_scenario(default_scenario_file().read_text()).links.active
    over = with_overrides(imp, delay=0.05, seed=9)
    assert over.seed == 9 and over.spec("cps", "command") == LinkSpec(delay=0.05)
    assert over.spec("csc", "command") == LinkSpec(delay=0.05, loss=0.1)
    with pytest.raises(ValueError, match="below 1"):
        with_overrides(imp, loss=1.0)


def test_a_bad_link_option_is_refused_in_one_line(tmp_path):
    r = interarea("run", "--no-ros", "--link-loss", "1.5", "-o", tmp_path / "x.mcap", dom=domain_id())
    assert r.returncode == 2
    assert "--link-*: loss 1.5 must be below 1 (a probability)" in r.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_the_papers_fault_over_impaired_links_still_settles_within_15_s_inside_the_limits(tmp_path):
    """Issue 15's must-show: 20 ms +- 5 ms and 5 % loss on every link (the shipped scenario)."""
    from interarea.cmd_demo import SETTLING_LIMIT_S, device_ranges, fault_clearing_time, settling_record

    scenario = default_scenario_file().with_name("paper_fault_impaired.yaml")
    r = interarea("run", scenario, "--no-ros", "-o", tmp_path / "imp.mcap", "--no-progress", dom=domain_id())
    assert r.returncode == 0, r.stderr
    rec = read_recording(tmp_path / "imp.mcap")
    links = json.loads(rec.metadata["run"]["links"])
    assert links["seed"] == 1 and links["svc"]["command"] == {"delay": 0.02, "jitter": 0.005, "loss": 0.05}
    summary = json.loads(rec.metadata["run_result"]["links"])
    for dev in ("csc", "svc", "cps"):
        for direction in ("measurement", "command"):
            lost = summary[dev][f"{direction}_lost"]
            assert abs(lost - 150) < 5 * math.sqrt(3000 * 0.05 * 0.95), (dev, direction, lost)
    rows = rec.arrays("/bridge/links")
    assert rows.shape == (3000, 7)
    got = rows[:, 1] >= 0                         # from the first sample that arrived
    age = rows[got, 0] - rows[got, 1]             # the csc node's sample age, steps
    assert age.min() >= 2 and age.max() > 3       # 15-25 ms is 2-3 steps, and losses hold it longer
    tc = fault_clearing_time(rec)
    assert SETTLING_LIMIT_S == 15.0
    for sig in ("line_8_9.P", "G1.delta", "G14.delta", "G15.delta", "G16.delta"):
        s = settling_record(rec, sig, tc)
        assert s["oscillation_within_limit"], s
    assert all(d["within_limits"] for d in device_ranges(rec)), device_ranges(rec)


def test_a_run_through_the_nodes_over_impaired_links_equals_its_in_process_reference(tmp_path):
    sc = write_scenario(tmp_path / "imp.yaml", duration=3.0,
                        links={"seed": 4, "measurement": {"delay": 0.02, "jitter": 0.008, "loss": 0.1},
                               "command": {"delay": 0.01, "jitter": 0.004, "loss": 0.1}})
    dom = domain_id()
    ros = interarea("run", sc, "-o", tmp_path / "ros.mcap", "--domain-id", dom, "--no-progress", dom=dom)
    assert ros.returncode == 0, ros.stderr
    ref = interarea("run", sc, "--no-ros", "-o", tmp_path / "ref.mcap", "--no-progress", dom=dom)
    assert ref.returncode == 0, ref.stderr
    a, b = read_recording(tmp_path / "ros.mcap"), read_recording(tmp_path / "ref.mcap")
    assert a.metadata["run_result"]["links"] == b.metadata["run_result"]["links"]
    assert np.array_equal(a.arrays("/bridge/links"), b.arrays("/bridge/links"))
    for t in a.topics():
        if t.startswith("/plant/"):
            va, vb = a.series(t)[1], b.series(t)[1]
        elif t.endswith(("/measurement", "/command_stamped")):
            va, vb = a.arrays(t)[:, :4], b.arrays(t)[:, :4]
        else:
            continue
        assert va.shape == vb.shape and va.size, t
        assert np.max(np.abs(va - vb)) <= 1e-12, t


def test_the_link_options_impair_every_link_as_the_scenario_block_does(tmp_path):
    links = {"seed": 5, "measurement": {"delay": 0.03, "jitter": 0.01, "loss": 0.2},
             "command": {"delay": 0.03, "jitter": 0.01, "loss": 0.2}}
    by_file = write_scenario(tmp_path / "file.yaml", duration=2.0, links=links)
    plain = write_scenario(tmp_path / "plain.yaml", duration=2.0)
    dom = domain_id()
    a = interarea("run", by_file, "--no-ros", "-o", tmp_path / "a.mcap", "--no-progress", dom=dom)
    b = interarea("run", plain, "--no-ros", "-o", tmp_path / "b.mcap", "--no-progress", "--link-delay", "30",
                  "--link-jitter", "10", "--link-loss", "0.2", "--link-seed", "5", dom=dom)
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ra, rb = read_recording(tmp_path / "a.mcap"), read_recording(tmp_path / "b.mcap")
    assert json.loads(ra.metadata["run"]["links"]) == json.loads(rb.metadata["run"]["links"])
    assert np.array_equal(ra.arrays("/bridge/links"), rb.arrays("/bridge/links"))
    assert np.array_equal(ra.series("/plant/csc/u_ss")[1], rb.series("/plant/csc/u_ss")[1])
