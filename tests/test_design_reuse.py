"""The design-reuse decision hashes the design's inputs, never the machine.

A fresh clone on another machine must reuse the committed design: its
compiler, its last bits of a dispatch factor and the way a number was typed
(700 or 700.0) are not inputs of the design.
"""

from __future__ import annotations

import dataclasses
import os
import stat
from pathlib import Path

from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
from interarea.design.procedure.design_run import design_input_hash
from interarea.design.procedure.sequential import DesignOptions


def test_the_hash_does_not_depend_on_how_the_targets_were_typed():
    case = load_case()
    a = solve_operating_point(case, FlowTargets(tie_flow_mw=700))
    b = solve_operating_point(case, FlowTargets(tie_flow_mw=700.0))
    assert design_input_hash(a, DesignOptions()) == design_input_hash(b, DesignOptions())
    c = solve_operating_point(case, FlowTargets(tie_flow_mw=701.0))      # ... but on their values
    assert design_input_hash(c, DesignOptions()) != design_input_hash(a, DesignOptions())


def test_the_hash_does_not_depend_on_the_last_bits_of_computed_values():
    """Another machine's Newton iterations stop elsewhere inside the 1e-10 pu tolerance: the dispatch
    factor may differ by ~1e-10 relative (it was hashed to 12 digits, which such a change can flip)."""
    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    nudged = dataclasses.replace(op, dispatch_scale=op.dispatch_scale * (1 + 1e-10),
                                 v=op.v * (1 + 1e-15), max_mismatch_pu=op.max_mismatch_pu * 3)
    assert design_input_hash(nudged, DesignOptions()) == design_input_hash(op, DesignOptions())


def _fake_compiler(folder: Path, version: str) -> Path:
    """A "compiler" that reports another version and otherwise is the machine's cc."""
    real = os.environ.get("CC") or "cc"
    path = folder / "cc"
    path.write_text(f'#!/bin/sh\nif [ "$1" = "--version" ]; then echo "{version}"; exit 0; fi\nexec {real} "$@"\n')
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return path


def test_another_compiler_changes_the_binary_cache_key_but_not_the_design_hash(tmp_path, monkeypatch):
    from interarea.plant_fmu import builder

    monkeypatch.delenv(builder.OPT_FLAGS_ENV, raising=False)          # the shipped flags as the baseline
    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    design, model, binary = design_input_hash(op, DesignOptions()), builder.source_hash(), builder.binary_hash()
    monkeypatch.setenv("CC", str(_fake_compiler(tmp_path, "othercc (Other Linux 99.1) 99.1.0")))
    assert builder.binary_hash() != binary                  # a new compiler: a new binary, never a stale one
    assert builder.source_hash() == model
    assert design_input_hash(op, DesignOptions()) == design
    monkeypatch.delenv("CC")
    monkeypatch.setenv(builder.OPT_FLAGS_ENV, "-O1 -fno-inline")
    assert builder.opt_flags() == ["-O1", "-fno-inline"] != builder.OPT_FLAGS
    assert builder.binary_hash() != binary                  # other flags: another binary
    assert design_input_hash(op, DesignOptions()) == design


def test_comments_and_docstrings_do_not_count_code_does():
    from interarea.design.procedure.codehash import code_tokens

    base = 'def f(x):\n    """Double."""\n    return 2 * x  # twice\n'
    assert code_tokens(base) == code_tokens('def f(x):\n    """Twice x, documented better."""\n\n    return 2 * x\n')
    assert code_tokens(base) == code_tokens('def f(x):\n        return 2 * x\n')           # other indentation
    assert code_tokens(base) != code_tokens('def f(x):\n    """Double."""\n    return 3 * x\n')
    assert code_tokens('y = f"{a} {b!r:>4}"\n') != code_tokens('y = f"{a} {b!r:>5}"\n')   # inside an f-string


_FINGERPRINT = """
import hashlib, importlib.util, sys
from pathlib import Path
spec = importlib.util.spec_from_file_location("codehash", sys.argv[1])
m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)
h = hashlib.sha256()
for p in sys.argv[2:]:
    h.update(m.code_fingerprint(Path(p)))
print(h.hexdigest())
"""


#: A module with a plain and a nested f-string, and its fingerprint written out by hand: each
#: f-string is one STRING token, the text of the source.
_FSTRING_SOURCE = 'x = f"a{b}c"\ny = f"{f\'{z}\'}"\n'
_FSTRING_TOKENS = "NAME x\nOP =\nSTRING f\"a{b}c\"\nNEWLINE \n\nNAME y\nOP =\nSTRING f\"{f\'{z}\'}\"\nNEWLINE \n"


def test_f_strings_are_one_token_on_this_interpreter():
    """Whatever this interpreter's tokenizer does with f-strings (one STRING token up to 3.11, parts from
    3.12), the fingerprint holds the hand-written text."""
    from interarea.design.procedure.codehash import code_tokens

    assert code_tokens(_FSTRING_SOURCE) == _FSTRING_TOKENS


def test_f_string_parts_as_python_3_12_tokenizes_them_are_joined(monkeypatch):
    """The same module as Python 3.12's tokenizer gives it (FSTRING_START, parts, FSTRING_END, nested),
    fed to the fingerprint on any interpreter: the hand-written text again. This runs where no 3.12 is
    installed; the next test compares real interpreters when there are some."""
    import tokenize as tk

    from interarea.design.procedure import codehash

    START, MIDDLE, END = 1000, 1001, 1002          # 3.12's token kinds, faked where they do not exist
    line1, line2 = 'x = f"a{b}c"\n', 'y = f"{f\'{z}\'}"\n'

    def t(kind, text, row, c0, c1, line):
        return tk.TokenInfo(kind, text, (row, c0), (row, c1), line)

    stream = [t(tk.NAME, "x", 1, 0, 1, line1), t(tk.OP, "=", 1, 2, 3, line1), t(START, 'f"', 1, 4, 6, line1),
              t(MIDDLE, "a", 1, 6, 7, line1), t(tk.OP, "{", 1, 7, 8, line1), t(tk.NAME, "b", 1, 8, 9, line1),
              t(tk.OP, "}", 1, 9, 10, line1), t(MIDDLE, "c", 1, 10, 11, line1), t(END, '"', 1, 11, 12, line1),
              t(tk.NEWLINE, "\n", 1, 12, 13, line1),
              t(tk.NAME, "y", 2, 0, 1, line2), t(tk.OP, "=", 2, 2, 3, line2), t(START, 'f"', 2, 4, 6, line2),
              t(tk.OP, "{", 2, 6, 7, line2), t(START, "f'", 2, 7, 9, line2), t(tk.OP, "{", 2, 9, 10, line2),
              t(tk.NAME, "z", 2, 10, 11, line2), t(tk.OP, "}", 2, 11, 12, line2), t(END, "'", 2, 12, 13, line2),
              t(tk.OP, "}", 2, 13, 14, line2), t(END, '"', 2, 14, 15, line2), t(tk.NEWLINE, "\n", 2, 15, 16, line2),
              t(tk.ENDMARKER, "", 3, 0, 0, "")]
    monkeypatch.setattr(codehash, "_FSTRING_START", START)
    monkeypatch.setattr(codehash, "_FSTRING_END", END)
    monkeypatch.setattr(codehash.tokenize, "generate_tokens", lambda readline: iter(stream))
    assert codehash.code_tokens(_FSTRING_SOURCE) == _FSTRING_TOKENS


def test_the_code_fingerprint_is_the_same_on_other_python_versions():
    """3.12 tokenizes f-strings in parts; the fingerprint joins them, so 3.11-3.13 agree on every source."""
    import shutil
    import subprocess
    import sys

    import pytest

    from interarea.design.procedure import codehash
    from interarea.design.procedure.design_run import design_source_files

    def runs(exe):     # a pyenv shim exists for every version but runs only the selected ones
        return exe and subprocess.run([exe, "-c", "pass"], capture_output=True, timeout=60).returncode == 0

    # pyenv's interpreters wherever pyenv is: $PYENV_ROOT, the root of the pyenv on PATH, ~/.pyenv (a run
    # with another HOME, as a clean CI checkout may have, still finds the machine's pyenv).
    pyenv_bin = shutil.which("pyenv")
    roots = {Path(r) for r in (os.environ.get("PYENV_ROOT"), pyenv_bin and Path(pyenv_bin).resolve().parents[1],
                               Path.home() / ".pyenv") if r}
    pyenv = sorted(str(exe) for root in roots for exe in (root / "versions").glob("3.1[23]*/bin/python"))
    others = [exe for exe in dict.fromkeys((shutil.which("python3.12"), shutil.which("python3.13"), *pyenv))
              if runs(exe)]
    if not others:
        pytest.skip("no python3.12 or python3.13 to compare with: none on PATH, none under $PYENV_ROOT, the "
                    "pyenv on PATH or ~/.pyenv (the joining of 3.12's f-string parts is checked without one: "
                    "test_f_string_parts_as_python_3_12_tokenizes_them_are_joined)")
    files = [str(p) for _name, p in design_source_files()]
    args = ["-c", _FINGERPRINT, codehash.__file__, *files]
    mine = subprocess.run([sys.executable, *args], capture_output=True, text=True, check=True).stdout
    for exe in others:
        r = subprocess.run([exe, *args], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert r.stdout == mine, exe


def test_the_design_hash_covers_what_the_design_imports_and_nothing_else(tmp_path):
    """A module of the design package the design never imports (an importer of other grids, a solver the
    68-bus design does not call) does not stale the committed design; one it imports, even inside a
    function, through a package or another module, does, and so do the packages' __init__ files."""
    from interarea.design.procedure.design_run import imported_closure

    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (tmp_path / "lib").mkdir()
    files = {
        "pkg/__init__.py": "",
        "pkg/entry.py": "import os\nfrom pkg.sub import used\n\ndef f():\n    from pkg import lazy\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/used.py": "import pkg.sub.deeper\nfrom lib import helper\n",
        "pkg/sub/deeper.py": "x = 1\n",
        "pkg/lazy.py": "y = 2\n",
        "pkg/sub/unused.py": "import pkg.sub.deeper\n",
        "lib/__init__.py": "",
        "lib/helper.py": "",
        "lib/other.py": "",
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    got = {p.relative_to(tmp_path).as_posix()
           for p in imported_closure(pkg / "entry.py", {"pkg": pkg, "lib": tmp_path / "lib"})}
    assert got == {"pkg/__init__.py", "pkg/entry.py", "pkg/sub/__init__.py", "pkg/sub/used.py",
                   "pkg/sub/deeper.py", "pkg/lazy.py", "lib/__init__.py", "lib/helper.py"}


def test_the_design_hash_covers_the_procedure_and_its_numerics():
    """The real list: the design's entry, its synthesis and linear analysis, the case and power flow."""
    from interarea.design.procedure.design_run import design_source_files

    names = {n for n, _p in design_source_files()}
    for must in ("design/procedure/design_run.py", "design/procedure/retune.py", "design/synthesis/lmi_hinf.py",
                 "design/linear/linearize.py", "design/grid/case.py", "design/grid/powerflow.py",
                 "core/perturbation.py", "design/__init__.py"):
        assert must in names, must
