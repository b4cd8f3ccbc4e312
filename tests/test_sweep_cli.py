"""``interarea robustness`` and its engine: a user's points file read back, the sweep on a local Dask
cluster with 1 and 2 workers (the same results), on a separately started ``dask scheduler`` and
``dask worker`` pair, the per-item cache.

The report (interarea.sweep.report) and the fault sweep are tested in their own files: here the
command runs without faults and with a stand-in report, so that these tests say only whether the
points arrive, in order, with the keys of issue 13, whatever cluster computes them.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from interarea.controllers.spec import load_controller_file
from interarea.main import main
from interarea.sweep.engine import SweepConfig, TaskCache, run_sweep
from interarea.sweep.points import load_points_file

VENV_BIN = Path(sys.executable).parent

POINTS_YAML = """\
- {name: base, tie_flow_mw: 700}
- {name: "41-40 out", tie_flow_mw: 700, outages: ["41-40"]}
- {name: "G16 cut off", tie_flow_mw: 700, outages: ["52-68"]}
- {name: "two circuits out, CP, motor", tie_flow_mw: 500, load_model: cp, motor: true, outages: ["1-2:1", "8-9"]}
"""
NAMES = ["base", "41-40 out", "G16 cut off", "two circuits out, CP, motor"]
#: Fields that say how long or on what the sweep ran.
TIMING = ("seconds", "workers")


def without_timing(doc: dict) -> dict:
    out = {k: v for k, v in doc.items() if k not in TIMING}
    for key in ("points", "faults", "ros_sample"):
        out[key] = [{k: v for k, v in item.items() if k != "seconds"} for item in doc[key]]
    return out


def stand_in_report_module(seen: dict) -> types.ModuleType:
    """A module standing in for interarea.sweep.report: it writes nothing and records the document."""
    stub = types.ModuleType("interarea.sweep.report")
    stub.summarize = lambda doc: {}

    def write_report(doc, out_dir):
        seen["doc"], seen["out_dir"] = doc, Path(out_dir)
        return []

    stub.write_report = write_report
    return stub


@pytest.fixture
def stand_in_report(monkeypatch):
    seen = {}
    monkeypatch.setitem(sys.modules, "interarea.sweep.report", stand_in_report_module(seen))
    return seen


@pytest.fixture(scope="module")
def points_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("points") / "points.yaml"
    f.write_text(POINTS_YAML)
    return f


@pytest.fixture(scope="module")
def one_worker_doc(points_file, tmp_path_factory):
    """The command on the points file, one worker, no cache: (the JSON read back, the cache folder)."""
    out = tmp_path_factory.mktemp("out")
    seen = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(sys.modules, "interarea.sweep.report", stand_in_report_module(seen))
        rc = main(["robustness", "--points", str(points_file), "--json", str(out / "r.json"), "--out-dir",
                   str(out / "report"), "--workers", "1", "--no-cache", "--cache-dir", str(out / "cache"),
                   "--no-progress"])
    assert rc == 0
    doc = json.loads((out / "r.json").read_text())
    assert seen["doc"] == doc and seen["out_dir"] == out / "report"      # the report is made of the JSON
    return doc, out / "cache"


def config(points, **kw) -> SweepConfig:
    """The engine's configuration as the command makes it for ``--points FILE`` (no faults)."""
    return SweepConfig(controllers=load_controller_file(None), points=points, ros_sample=0, progress=False,
                       options={"points_file": kw.pop("points_file", None), "faults_file": None}, **kw)


def test_a_points_file_gives_exactly_those_points_with_the_keys_of_the_issue(one_worker_doc):
    doc, cache = one_worker_doc
    assert doc["format"] == "interarea-robustness" and doc["faults"] == [] and doc["workers"] == 1
    assert [p["name"] for p in doc["points"]] == NAMES
    for p in doc["points"]:
        assert {"name", "class", "stable", "sampled_stable", "modes"} <= set(p)
        for m in p["modes"]:
            assert {"freq_hz", "damping_ratio", "open_loop_damping_ratio"} <= set(m)
        # the paper's order: modes numbered 1.. by their open-loop frequency
        assert [m["number"] for m in p["modes"]] == list(range(1, len(p["modes"]) + 1))
        assert [m["open_loop_freq_hz"] for m in p["modes"]] == sorted(m["open_loop_freq_hz"] for m in p["modes"])
    base, unstable, cut, double = doc["points"]
    assert base["class"] == "evaluated" and len(base["modes"]) == 4 and base["stable"] is True
    assert base["set"] == "design" and all(p["set"] in ("design", "validation") for p in doc["points"])
    assert unstable["class"] == "open_loop_unstable" and unstable["unstable"]["eigenvalue"][0] > 0
    assert cut["class"] == "no_power_flow" and "islands the network: bus(es) 68" in cut["reason"]
    assert cut["modes"] == [] and cut["stable"] is None
    assert double["outages"] == ["1-2:1", "8-9"] and double["load_model"] == "cp" and double["motor"] is True
    assert double["tie_flow_mw"] == 500.0 and double["class"] in ("evaluated", "open_loop_unstable")
    assert not cache.exists()                                           # --no-cache writes nothing


FAULTS_YAML = """\
- {name: "bus 52, 49-52 opened", tie_flow_mw: 700, bus: 52, duration_s: 0.08, open: [line_49_52]}
- {name: "bus 3, no opening, CP loads", tie_flow_mw: 500, bus: 3, duration_s: 0.05, open: [], load_model: cp}
"""


def test_a_faults_file_gives_exactly_those_faults_with_the_keys_of_the_issue(tmp_path, stand_in_report):
    (tmp_path / "faults.yaml").write_text(FAULTS_YAML)
    out = tmp_path / "out"
    rc = main(["robustness", "--faults", str(tmp_path / "faults.yaml"), "--json", str(out / "r.json"),
               "--out-dir", str(out), "--run-s", "8", "--ros-sample", "0", "--workers", "1", "--no-cache",
               "--no-progress"])
    assert rc == 0
    doc = json.loads((out / "r.json").read_text())          # --json inside the --out-dir it creates
    assert stand_in_report["doc"] == doc
    assert doc["points"] == [] and doc["ros_sample"] == []  # a faults file alone: no linear point
    assert [f["name"] for f in doc["faults"]] == ["bus 52, 49-52 opened", "bus 3, no opening, CP loads"]
    first, second = doc["faults"]
    assert (first["bus"], first["open"], first["duration_s"], first["tie_flow_mw"]) == (52, ["line_49_52"], 0.08, 700.0)
    assert (second["bus"], second["open"], second["load_model"]) == (3, [], "cp")
    for f in doc["faults"]:
        assert f["class"] in ("no_power_flow", "open_loop_loses_synchronism", "control_loses_synchronism",
                              "evaluated")
        assert set(f["settling_s"]) == {"with", "without"}
        assert set(f["device_seconds_at_limit"]) == {"csc.kc", "svc.B", "cps.phi"}
        assert "worse_than_open_loop" in f
    # the user's own report of the issue: the open loop survives this fault
    assert first["class"] in ("evaluated", "control_loses_synchronism")


def test_two_workers_give_the_results_of_one(one_worker_doc, points_file):
    doc1, _ = one_worker_doc
    doc2 = run_sweep(config(load_points_file(points_file), workers=2, points_file=str(points_file)))
    assert doc2["workers"] == 2
    assert without_timing(doc2) == without_timing(doc1)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def test_a_sweep_on_a_separately_started_scheduler_and_worker(one_worker_doc, points_file, tmp_path):
    doc1, _ = one_worker_doc
    address = f"tcp://127.0.0.1:{free_port()}"
    port = address.rsplit(":", 1)[1]
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("scheduler", "worker")}
    procs = []
    try:
        procs.append(subprocess.Popen([str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", port,
                                       "--no-dashboard"], stdout=logs["scheduler"], stderr=subprocess.STDOUT))
        procs.append(subprocess.Popen([str(VENV_BIN / "dask"), "worker", address, "--host", "127.0.0.1",
                                       "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                                      stdout=logs["worker"], stderr=subprocess.STDOUT, env=dict(os.environ)))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:            # the scheduler listens
            try:
                socket.create_connection(("127.0.0.1", int(port)), timeout=1).close()
                break
            except OSError:
                assert all(p.poll() is None for p in procs), (tmp_path / "scheduler.log").read_text()
                time.sleep(0.2)
        pts = load_points_file(points_file)[:2]
        doc = run_sweep(config(pts, scheduler=address, points_file=str(points_file)))
    finally:
        for p in reversed(procs):
            stop(p)
        for f in logs.values():
            f.close()
    assert doc["workers"] == 1
    assert without_timing(doc)["points"] == without_timing(doc1)["points"][:2]


def test_the_cache_gives_back_each_result_and_a_changed_input_misses_it(points_file, tmp_path):
    pts = load_points_file(points_file)[2:3]             # the islanding outage: no linearization, fast
    cfg = config(pts, workers=1, cache_dir=tmp_path / "cache")
    first = run_sweep(cfg)
    assert first["cached"] == 0 and len(list((tmp_path / "cache").glob("point-*.json"))) == 1
    again = run_sweep(cfg)
    assert again["cached"] == 1 and again["points"] == first["points"]   # the same result, its time too
    cache = TaskCache(tmp_path / "cache", "code")
    task = {"point": pts[0], "controllers_yaml": cfg.controllers.text, "step": 0.01}
    assert cache.key("point", task) != cache.key("point", dict(task, step=0.005))
    assert cache.key("point", task) != TaskCache(tmp_path / "cache", "other code").key("point", task)


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers 0: at least one worker"),
    (["--points", "missing.yaml"], "--points missing.yaml"),
    (["--points", "p.yaml", "--no-linear"], "contradict"),
    (["--sample", "-1"], "--sample -1: must not be negative"),
    (["--no-linear", "--no-faults"], "nothing to run"),
], ids=["workers", "missing-file", "contradiction", "sample", "nothing"])
def test_bad_options_are_refused_in_one_line(args, message, capsys, tmp_path, monkeypatch, stand_in_report):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.yaml").write_text(POINTS_YAML)
    assert main(["robustness", "--no-progress", "--no-cache", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("interarea robustness: error: ") and message in err
    assert "doc" not in stand_in_report
