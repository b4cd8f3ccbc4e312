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

from interarea.design.case import load_case
from interarea.design.design_run import design_input_hash
from interarea.design.powerflow import FlowTargets, solve_operating_point
from interarea.design.sequential import DesignOptions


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
