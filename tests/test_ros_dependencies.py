"""Every distribution the package imports is declared in pyproject.toml [project].dependencies.

The ROS 2 message and support packages come as ``ros-<pkg>`` wheels behind
``ros-jazzy-<pkg>`` meta wheels; a module provided by the wheel a declared
meta wheel requires counts as declared. The whole package is scanned (every
import, function-local ones included), not only its ROS layer.
"""

from __future__ import annotations

import ast
import importlib.metadata as md
import re
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(req: str) -> str:
    return _norm(re.match(r"[A-Za-z0-9._-]+", req).group(0))


def _imported_top_level_modules(folders) -> dict[str, set[str]]:
    """Top-level module -> files importing it (absolute imports only)."""
    out: dict[str, set[str]] = {}
    for folder in folders:
        for path in (REPO / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                for n in names:
                    out.setdefault(n.split(".")[0], set()).add(str(path.relative_to(REPO)))
    return out


def test_every_imported_distribution_is_declared():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    declared = {_requirement_name(r) for r in project["project"]["dependencies"]}
    # a ros-jazzy-<pkg> meta wheel stands for the wheels it requires directly
    covered = set(declared)
    for name in declared:
        if name.startswith("ros-jazzy-"):
            covered |= {_requirement_name(r) for r in md.requires(name) or []}
    folders = sorted({d for d in project["tool"]["setuptools"]["package-dir"].values() if d != "docs/design"})
    providers = md.packages_distributions()
    missing = {}
    for module, files in sorted(_imported_top_level_modules(folders).items()):
        if module in sys.stdlib_module_names or module in ("interarea", "__future__"):
            continue
        dists = {_norm(d) for d in providers.get(module, [])}
        assert dists, f"{module} (imported by {sorted(files)}) is installed by no distribution"
        if not dists & covered:
            missing[module] = (sorted(dists), sorted(files))
    assert not missing, f"imported but not declared in [project].dependencies: {missing}"
