"""interarea demo through ROS 2 (shortened), and the plot command's overlay and limit lines.

The demo runs as a child process with loopback discovery and a domain of its
own. What it reports is checked against the recordings read back by an
independent reader (rosbags): the settling times by a plain numpy
computation of the 2 % band, the device ranges by min/max.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from controller_files import washout_lag_file
from ros_helpers import domain_id, interarea, plant_fmu

SVC_FILE = washout_lag_file({"svc": 0.05}, method="test: washout 10 s + lag 0.05 s, K = 0.05")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    plant_fmu()  # compile the model once for the session's cache
    d = tmp_path_factory.mktemp("demo")
    c = d / "svc.yaml"
    c.write_text(SVC_FILE)
    out = d / "out"
    p = interarea("demo", "--out-dir", out, "--controllers", c, "--duration", "8", "--skip-evaluate",
                  dom=domain_id(), timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    return out, p


def series(path, topic):
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as ar:
        conns = [c for c in ar.connections if c.topic == topic]
        if not conns:
            return None, None
        rows = [(t * 1e-9, ar.deserialize(raw, c.msgtype).data) for c, t, raw in ar.messages(connections=conns)]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def settling(t, y, t_clear):
    """2 % settling after t_clear: the last sample outside 2 % of the peak deviation from the final
    value (mean of the last second), computed here from scratch."""
    m = t >= t_clear - 1e-9
    t, y = t[m], y[m]
    final = y[t >= t[-1] - 1.0].mean()
    dev = np.abs(y - final)
    out = np.nonzero(dev > 0.02 * dev.max())[0]
    return None if out[-1] == len(y) - 1 else t[out[-1] + 1] - t_clear


def oscillation_settling(t, y, t_clear):
    """The same after removing the trend below 0.15 Hz: zero-phase 4th-order Butterworth, ends
    padded by odd extension over 10 s or the whole record if shorter (core/metrics.py's
    definition), from scipy directly."""
    from scipy.signal import butter, filtfilt

    m = t >= t_clear - 1e-9
    t, y = t[m], y[m]
    dt = t[1] - t[0]
    b, a = butter(4, 0.15 / (0.5 / dt))
    return settling(t, y - filtfilt(b, a, y, padlen=min(len(y) - 1, int(round(10.0 / dt)))), t_clear)


def test_demo_writes_everything_through_ros(demo):
    out, p = demo
    for name in ("with_control.mcap", "without_control.mcap", "fig10_angles.png", "fig11_tie_and_devices.png",
                 "summary.json", "summary.md", "ringdown.json"):
        assert (out / name).is_file(), name
    for png in ("fig10_angles.png", "fig11_tie_and_devices.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = json.loads((out / "summary.json").read_text())
    assert s["controllers"]["placeholder"] is False and "given with --controllers" in s["controllers"]["how"]
    assert "[demo 4/7]" in p.stderr and "2 % settling" in p.stdout
    # the with-control run went through the ROS nodes: the recording holds the node's stamped commands
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "with_control.mcap"]) as ar:
        topics = {c.topic for c in ar.connections}
    assert "/svc/command_stamped" in topics and "/csc/command_stamped" not in topics
    with AnyReader([out / "without_control.mcap"]) as ar:
        assert not any(c.topic.endswith("/command_stamped") for c in ar.connections)
    t, _ = series(out / "with_control.mcap", "/plant/line_8_9/P")
    assert t[-1] == pytest.approx(8.0)


def test_demo_settling_and_ranges_agree_with_the_recordings(demo):
    out, _ = demo
    s = json.loads((out / "summary.json").read_text())
    t_clear = 1.08  # the paper's scenario: fault 1.0-1.08 s, then line_1_2_1 opens
    for key in ("with_control", "without_control"):
        for entry in s["settling"][key]:
            topic = "/plant/" + entry["signal"].replace(".", "/")
            t, y = series(out / f"{key}.mcap", topic)
            want = settling(t, y, t_clear)
            got = entry["settling_after_clearing_s"]
            assert (got is None) == (want is None), (key, entry)
            if want is not None:
                assert got == pytest.approx(want, abs=1e-9)
            want = oscillation_settling(t, y, t_clear)
            got = entry["oscillation_settling_after_clearing_s"]
            assert (got is None) == (want is None), (key, entry)
            if want is not None:
                assert got == pytest.approx(want, abs=1e-9)
        for d in s["device_ranges"][key]:
            _, y = series(out / f"{key}.mcap", "/plant/" + d["signal"].replace(".", "/"))
            assert d["min"] == pytest.approx(y.min()) and d["max"] == pytest.approx(y.max())
    # without control the SVC's susceptance still moves (its voltage regulator), the CSC's kc does not
    kc = next(d for d in s["device_ranges"]["without_control"] if d["signal"] == "csc.kc")
    assert kc["max"] - kc["min"] < 1e-9


def test_plot_overlays_recordings_with_limits(demo, tmp_path, capsys):
    from interarea.main import main

    out, _ = demo
    w, wo = str(out / "with_control.mcap"), str(out / "without_control.mcap")
    assert main(["plot", w, wo, "--signals", "line_8_9.P,svc.B,/svc/command", "-o", str(tmp_path / "a.svg"),
                 "--labels", "with,without", "--device-limits", "--limit", "line_8_9.P=0:6"]) == 0
    svg = (tmp_path / "a.svg").read_text()
    assert "with" in svg and "without" in svg and "limits" in svg
    # /svc/command exists only in the first recording: drawn there, noted for the other
    assert "is not in" in capsys.readouterr().err
    assert main(["plot", w, wo, "--signals", "line_8_9.P", "-o", str(tmp_path / "b.png"),
                 "--labels", "only-one"]) == 2
    assert "2 recordings" in capsys.readouterr().err
    assert main(["plot", w, "--signals", "line_8_9.P", "-o", str(tmp_path / "c.png"), "--limit", "x=3:1"]) == 2
    assert "MIN < MAX" in capsys.readouterr().err
    assert main(["plot", w, wo, "--signals", "G9.delta", "-o", str(tmp_path / "d.png")]) == 2
    assert "is not in the recording" in capsys.readouterr().err


def test_demo_refuses_a_bad_controller_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: nope\n")
    p = interarea("demo", "--out-dir", tmp_path / "o", "--controllers", bad, "--skip-evaluate",
                  dom=domain_id(), timeout=120)
    assert p.returncode == 2
    assert "interarea demo: error:" in p.stderr and "Traceback" not in p.stderr
