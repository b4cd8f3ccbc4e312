"""The layers hold: import-linter's contracts of pyproject.toml, run on the package as it installs.

Why a copy: the repository maps ``interarea.design`` onto ``design/`` and so
on (``package-dir``), and import-linter's graph builder (grimp) walks the
root package's folder -- here ``cli/`` -- so it would see none of the
subpackages. The test lays the files out as a wheel does (one folder per
package, from the same ``package-dir`` table) and lints that.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = REPO / "pyproject.toml"


def package_view(dest: Path) -> Path:
    """Copy the sources into ``dest/interarea/...`` as setuptools installs them; returns ``dest``."""
    cfg = tomllib.loads(PYPROJECT.read_text())["tool"]["setuptools"]
    for pkg in cfg["packages"]:
        src = REPO / cfg["package-dir"][pkg]
        out = dest.joinpath(*pkg.split("."))
        out.mkdir(parents=True, exist_ok=True)
        for f in src.glob("*.py"):
            shutil.copy2(f, out / f.name)
    return dest


def lint(view: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` with the project's contracts on a package view."""
    exe = Path(sys.executable).with_name("lint-imports")
    env = dict(os.environ, PYTHONPATH=str(view))
    return subprocess.run([str(exe), str(PYPROJECT), "--no-cache"], cwd=str(view), env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.fixture(scope="module")
def view(tmp_path_factory):
    return package_view(tmp_path_factory.mktemp("view"))


def test_the_contracts_hold(view):
    r = lint(view)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Contracts: 2 kept, 0 broken." in r.stdout


@pytest.mark.parametrize("module, line, contract", [
    ("core/errors.py", "import interarea.bridge.core\n", "layers"),                # core reaching up
    ("design/grid/case.py", "from interarea.design.linear import modal\n", "layers"),   # grid -> linear
    ("design/grid/case.py", "from interarea.cmd_run import run\n", "the command line on top"),
])
def test_an_upward_import_breaks_a_contract(tmp_path, module, line, contract):
    """The contracts are live: one added upward import, and lint-imports fails naming the contract."""
    cfg = tomllib.loads(PYPROJECT.read_text())["tool"]["setuptools"]
    view = package_view(tmp_path)
    folder, name = module.rsplit("/", 1)
    pkg = next(p for p, d in cfg["package-dir"].items() if d == folder)
    target = view.joinpath(*pkg.split("."), name)
    target.write_text(target.read_text() + line)
    r = lint(view)
    assert r.returncode == 1, r.stdout
    assert "0 broken" not in r.stdout and f"{contract}" in r.stdout.split("Broken contracts")[-1], r.stdout


def test_the_core_imports_nothing_of_the_project(view):
    """Checked on grimp's graph directly (the layers contract alone would allow the root package).

    In a child process: the graph is built from the view, whose ``interarea`` must not mix with
    the one this test session imported.
    """
    probe = (
        "import grimp\n"
        "g = grimp.build_graph('interarea', cache_dir=None)\n"
        "core = {m for m in g.modules if m == 'interarea.core' or m.startswith('interarea.core.')}\n"
        "print(len(core))\n"
        "for m in sorted(core):\n"
        "    for i in sorted(g.find_modules_directly_imported_by(m) - core):\n"
        "        print(m, '->', i)\n")
    r = subprocess.run([sys.executable, "-c", probe], cwd=str(view), env=dict(os.environ, PYTHONPATH=str(view)),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    n, *edges = r.stdout.splitlines()
    assert int(n) >= 8 and edges == []


def test_the_command_line_contract_names_every_cli_module():
    contracts = tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]
    (top,) = [c for c in contracts if c["type"] == "forbidden"]
    cli = {f"interarea.{p.stem}" for p in (REPO / "cli").glob("*.py") if p.stem != "__init__"}
    assert set(top["forbidden_modules"]) == cli
