"""A wheel installed in a fresh venv outside the repository works: run, evaluate, the committed design.

The wheel is built with pip from a copy of the tree (setuptools writes
``build/`` into the folder it builds), installed without dependencies into a
new venv, and the dependencies are borrowed from the test's own environment
through a ``.pth`` line (installing numpy, cvxpy, rclpy ... afresh would take
minutes and the network; what is checked is the package itself). A path
added by a ``.pth`` line is not a site folder, so the project's editable
install there is not active: ``interarea`` comes from the wheel alone.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COMMITTED = REPO / "docs" / "design" / "controllers.yaml"


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "out", "*.egg-info",
                                                             "__pycache__", ".pytest_cache", "recordings"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp / "w"),
                        str(src)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    (wheel,) = (tmp / "w").glob("interarea-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "borrowed_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--quiet",
                        str(wheel)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp / "elsewhere"           # a folder with nothing of the repository in it
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    # the borrowed ROS 2 wheels keep their message definitions under the borrowed prefix's share/
    env.update(PATH=f"{env_dir / 'bin'}:/usr/bin:/bin", INTERAREA_CACHE=str(tmp / "cache"),
               AMENT_PREFIX_PATH=sys.prefix)
    return py, env_dir / "bin" / "interarea", work, env


def test_the_installed_package_is_the_wheel(wheel_env):
    py, _exe, work, env = wheel_env
    r = subprocess.run([str(py), "-c", "import interarea, interarea.design.grid.case as c; "
                        "print(interarea.__file__); print(c.__file__)"], cwd=work, env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    for line in r.stdout.split():
        assert not Path(line).resolve().is_relative_to(REPO), line


def test_run_finds_the_committed_design_by_default(wheel_env, tmp_path):
    _py, exe, work, env = wheel_env
    scenario = work / "short.yaml"
    scenario.write_text("format: interarea-scenario\nversion: 1\nname: short\nduration: 0.2\n"
                        "operating_point: {tie_flow_mw: 700}\n")
    out = tmp_path / "short.mcap"
    r = subprocess.run([str(exe), "run", str(scenario), "--no-ros", "-o", str(out), "--no-progress"], cwd=work,
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    from interarea.bridge.recording import read_recording

    run = read_recording(out).metadata["run"]
    assert run["controllers_sha256"] == hashlib.sha256(COMMITTED.read_bytes()).hexdigest()
    assert run["controllers_placeholder"] == "False"
    assert not Path(run["controllers_file"]).resolve().is_relative_to(REPO)


def test_evaluate_runs_from_the_wheel(wheel_env, tmp_path):
    _py, exe, work, env = wheel_env
    out = tmp_path / "ev.json"
    r = subprocess.run([str(exe), "evaluate", "--tables", "V", "--scenario", "700 MW", "--step", "0", "--json",
                        str(out)], cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["controllers"]["sha256"] == hashlib.sha256(COMMITTED.read_bytes()).hexdigest()
    assert len(doc["rows"]) == 1 and doc["rows"][0]["scenario"] == "700 MW"


def test_a_run_through_the_ros_nodes_from_the_wheel(wheel_env, tmp_path):
    from ros_helpers import domain_id

    _py, exe, work, env = wheel_env
    scenario = work / "short_ros.yaml"
    scenario.write_text("format: interarea-scenario\nversion: 1\nname: short_ros\nduration: 0.2\n"
                        "operating_point: {tie_flow_mw: 700}\n")
    env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_id()))
    r = subprocess.run([str(exe), "run", str(scenario), "-o", str(tmp_path / "ros.mcap"), "--no-progress"],
                       cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "nodes answering: csc_controller, svc_controller, cps_controller" in r.stderr
