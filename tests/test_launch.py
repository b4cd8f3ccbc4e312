"""``interarea launch``: nodes as separate processes, seen in the graph, stopped cleanly; a death is named."""

from __future__ import annotations

import os
import re
import signal
import time

import yaml

from interarea.bridge.recording import read_recording
from interarea.controllers.spec import default_controller_file

from ros_helpers import domain_id, interarea, pid_alive, ros_node, start_interarea, write_scenario


def test_launch_and_clean_shutdown(tmp_path):
    dom = domain_id()
    p = start_interarea("launch", "--devices", "csc,svc,cps", "--controllers", "placeholder", "--domain-id", dom,
                        dom=dom)
    try:
        p.wait_for(r"\[launch\] running", timeout=90)
        pids = p.node_pids()
        assert set(pids) == {"csc", "svc", "cps"} and len(set(pids.values())) == 3
        assert os.getpid() not in pids.values()
        with ros_node(dom) as node:           # an outside observer sees them in the graph
            t_end = time.monotonic() + 20
            while True:
                names = {n for n, _ in node.get_node_names_and_namespaces()}
                if {"csc_controller", "svc_controller", "cps_controller"} <= names:
                    break
                assert time.monotonic() < t_end, names
                time.sleep(0.2)
        # logs are forwarded with the node's name
        p.wait_for(r"^\[svc_controller\] .*svc: order 2, step 0.01 s")
        # two runs against the launched nodes (--no-launch): the nodes reset between runs
        sc = write_scenario(tmp_path / "reuse.yaml", duration=0.5)
        for i in (1, 2):
            r = interarea("run", sc, "--no-launch", "--controllers", "placeholder", "--domain-id", dom, "-o",
                          tmp_path / f"r{i}.mcap", "--no-progress", dom=dom)
            assert r.returncode == 0, r.stderr
        ids = [read_recording(tmp_path / f"r{i}.mcap").metadata["run"]["run_id"] for i in (1, 2)]
        p.wait_for(rf"run {ids[1]} after run {ids[0]}: controller state reset")
        one, two = (read_recording(tmp_path / f"r{i}.mcap") for i in (1, 2))
        # the same commands (the fifth value is each run's own id)
        assert one.arrays("/cps/command_stamped")[:, :4].tolist() == two.arrays("/cps/command_stamped")[:, :4].tolist()
        p.p.send_signal(signal.SIGINT)
        assert p.wait(timeout=30) == 0, p.text()
        assert re.search(r"stopped all nodes (cleanly|\(teardown cut: )", p.text())
        assert not any(pid_alive(pid) for pid in pids.values())
    finally:
        p.kill_all()


def test_a_dying_node_stops_the_others_and_is_named():
    dom = domain_id()
    p = start_interarea("launch", "--devices", "csc,svc", "--domain-id", dom, dom=dom)
    try:
        p.wait_for(r"\[launch\] running", timeout=90)
        pids = p.node_pids()
        os.kill(pids["svc"], signal.SIGKILL)
        assert p.wait(timeout=30) == 12                   # 10 + mask(svc = 2)
        assert "svc_controller exited with status -9" in p.text()
        assert "died: svc_controller (exit status 12)" in p.text()
        time.sleep(0.5)
        assert not pid_alive(pids["csc"])
    finally:
        p.kill_all()


def test_launch_refuses_a_malformed_controller_file(tmp_path):
    doc = yaml.safe_load(default_controller_file().read_text())
    doc["controllers"]["cps"]["limits"] = {"min": 0.5, "max": 1.0}
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc))
    dom = domain_id()
    r = interarea("launch", "--devices", "cps", "--controllers", bad, "--domain-id", dom, dom=dom, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"interarea launch: error: {bad}: controllers.cps.limits: min 0.5 and max 1 must satisfy min <= 0 <= max, "
        f"min < max (zero supplementary signal must be allowed)"]
