"""The bound on a node's middleware teardown (controllers/teardown.py), against a real native hang.

The hang is made as the Fast DDS deadlock makes it: a C function that blocks
while holding the GIL (ctypes.PyDLL calls do not release it), so no Python
thread of the process can run. The process must still end, with the
documented status, and with its Python stacks on stderr.
"""

import subprocess
import sys

import pytest

from interarea.controllers.teardown import TEARDOWN_CUT_STATUS, bound_teardown, stopped_on_request

PYTHON = sys.executable


def _run(code: str) -> subprocess.CompletedProcess:
    # timeout: a bound that does not fire would leave the child asleep for 60 s
    return subprocess.run([PYTHON, "-c", code], capture_output=True, text=True, timeout=40)


def test_a_teardown_that_hangs_holding_the_gil_is_cut_with_its_stacks_on_record():
    p = _run("import ctypes\n"
             "from interarea.controllers.teardown import bound_teardown\n"
             "assert bound_teardown(0.5)\n"
             "def teardown():\n"
             "    ctypes.PyDLL(None).sleep(60)\n"     # native, GIL held: like rcl_node_fini deadlocked
             "teardown()\n")
    assert p.returncode == TEARDOWN_CUT_STATUS, p.stderr
    assert "Timeout" in p.stderr and "in teardown" in p.stderr


def test_a_teardown_that_finishes_leaves_the_exit_status_alone():
    p = _run("from interarea.controllers.teardown import bound_teardown\n"
             "assert bound_teardown(5.0)\n"
             "raise SystemExit(0)\n")
    assert p.returncode == 0 and "Timeout" not in p.stderr
    p = _run("from interarea.controllers.teardown import bound_teardown\n"
             "assert bound_teardown(5.0)\n"
             "raise SystemExit(2)\n")
    assert p.returncode == 2


def test_the_bound_must_be_positive():
    with pytest.raises(ValueError, match="positive"):
        bound_teardown(0.0)


def test_which_exit_statuses_are_a_stop_on_request():
    assert stopped_on_request(0) and stopped_on_request(TEARDOWN_CUT_STATUS)
    assert not any(stopped_on_request(s) for s in (1, 2, -9, -15, 12))


def test_the_launcher_names_a_cut_teardown_and_returns_its_status():
    """Launcher.stop on a process that ends as a cut teardown does (exit 14 on SIGINT)."""
    from interarea.controllers.launcher import Launcher, NodeProcess

    child = subprocess.Popen([PYTHON, "-c", "import os, signal, sys, time\n"
                              f"signal.signal(signal.SIGINT, lambda *a: os._exit({TEARDOWN_CUT_STATUS}))\n"
                              "print('ready', flush=True)\n"
                              "time.sleep(30)\n"], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        lines = []
        launcher = Launcher(["csc"], domain_id=1, log=lines.append)
        launcher.nodes.append(NodeProcess("csc", child))
        assert launcher.stop(grace=20) == {"csc": TEARDOWN_CUT_STATUS}
        assert any("csc_controller stopped, but its middleware teardown" in line for line in lines), lines
    finally:
        child.kill()
        child.wait()
