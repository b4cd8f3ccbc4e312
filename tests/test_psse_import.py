"""The PSS/E import (design/grid/psse.py, `interarea case-import`), with ANDES as the oracle.

The expected numbers come from ANDES itself: its power flow (``PFlow``, solved
here to 1e-12) on the same RAW + DYR files, and its own model tables of what it
read. The NPCC files are ANDES' copies (``andes/cases/npcc/``). ANDES is loaded
once per module for the oracle; each import loads it again (about 1.5 s each,
after a first use that generates its code under ~/.andes).

Also here: the refusals (an unsupported DYR model, a record without generator, a
generator without machine model, missing files), the new case-format fields'
checks, and that the 68-bus case and its power flow are what the committed
design was made from.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from interarea.core.errors import UserError
from interarea.core.resources import committed_design_dir
from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point, solve_power_flow
from interarea.design.grid.psse import (
    NPCC_CASE,
    NPCC_DYR,
    NPCC_FACTS,
    NPCC_NAME,
    NPCC_RAW,
    NPCC_SOURCE,
    import_psse,
    source_network,
)
from interarea.main import main

#: ANDES' PFlow regularizes every series impedance in its line equations, y = 1 / ((r + 1e-8) + j (x + 1e-8))
#: (andes/models/line/line.py): the one modelling difference from the project's power flow.
ANDES_LINE_OFFSET = 1e-8


@pytest.fixture(scope="module")
def andes():
    return pytest.importorskip("andes", reason="andes (PSS/E reader, power-flow oracle) is not installed")


@pytest.fixture(scope="module")
def npcc_files(andes):
    from andes.utils.paths import get_case
    return Path(get_case(NPCC_RAW)), Path(get_case(NPCC_DYR))


def andes_pflow(andes, raw: Path, dyr: Path):
    """ANDES' own power flow of the files, to 1e-12 (its default stops at 1e-6)."""
    ss = andes.load(str(raw), addfile=str(dyr), no_output=True, default_config=True)
    ss.PFlow.config.tol = 1e-12
    ss.PFlow.config.max_iter = 50
    ss.PFlow.run()
    assert ss.PFlow.converged
    return ss


@pytest.fixture(scope="module")
def oracle(andes, npcc_files):
    return andes_pflow(andes, *npcc_files)


@pytest.fixture(scope="module")
def npcc():
    """The shipped NPCC case without the study's FACTS devices: the network the source files hold."""
    return source_network(load_case(NPCC_CASE))


def deviations(case, ss) -> tuple[float, float]:
    """Largest |V| (pu) and angle (rad) difference between the project's power flow and ANDES', every bus."""
    res = solve_power_flow(case)
    assert sorted(ss.Bus.idx.v) == sorted(b.number for b in case.buses)
    # ANDES converts a PQ load to constant impedance outside [vmin, vmax]: the comparison holds inside.
    vm = dict(zip(ss.Bus.idx.v, ss.Bus.v.v))
    assert all(lo <= vm[b] <= hi for b, lo, hi in zip(ss.PQ.bus.v, ss.PQ.vmin.v, ss.PQ.vmax.v))
    va = dict(zip(ss.Bus.idx.v, ss.Bus.a.v))
    dv = max(abs(res.vm[i] - vm[b.number]) for i, b in enumerate(case.buses))
    da = max(abs(np.angle(res.v[i]) - va[b.number]) for i, b in enumerate(case.buses))
    return dv, da


def with_andes_line_offset(case):
    new = copy.deepcopy(case)
    for br in new.branches:
        br.r_pu += ANDES_LINE_OFFSET
        br.x_pu += ANDES_LINE_OFFSET
    return new


# ---------------------------------------------------------------------------
# The NPCC case against ANDES
# ---------------------------------------------------------------------------

def test_power_flow_of_the_imported_npcc_case_equals_andes(npcc, oracle):
    dv, da = deviations(npcc, oracle)
    assert dv < 1e-6, f"|V| differs from ANDES' PFlow by {dv:.2e} pu"
    assert da < 1e-6, f"angles differ from ANDES' PFlow by {da:.2e} rad"


def test_the_one_modelling_difference_is_andes_impedance_offset(npcc, oracle):
    """With ANDES' 1e-8 added to every r and x the two power flows agree to rounding."""
    dv, da = deviations(with_andes_line_offset(npcc), oracle)
    assert dv < 1e-11 and da < 1e-11, (dv, da)


def test_the_case_keeps_the_source_numbers_names_bases_and_dynamic_data(npcc, oracle):
    ss = oracle
    bus = {b.number: b for b in npcc.buses}
    for n, name, kv, area in zip(ss.Bus.idx.v, ss.Bus.name.v, ss.Bus.Vn.v, ss.Bus.area.v):
        assert (bus[n].name, bus[n].base_kv, bus[n].area) == (name.strip(), kv, area)
    assert npcc.slack_bus().number == ss.Slack.bus.v[0] == 78
    assert npcc.base_mva == ss.config.mva == 100.0
    assert npcc.csc is npcc.svc is npcc.cps is npcc.motor is None and npcc.dispatch_buses == []
    shipped = load_case(NPCC_CASE)   # with the study's devices of NPCC_FACTS, as that file states them
    assert (shipped.csc.from_bus, shipped.csc.to_bus, shipped.csc.kc) == (54, 103, 0.3)
    assert (shipped.svc.bus, shipped.svc.q_mvar, shipped.cps.from_bus, shipped.cps.to_bus) == (35, 0.0, 29, 37)
    machines = {m["machine"]: m for m in npcc.machines}
    assert len(machines) == ss.PV.n + ss.Slack.n == 48
    assert [m["id"] for m in npcc.machines if m["bus"] == 23] == ["1", "2"]   # two machines, one bus
    for gen in (ss.PV, ss.Slack):
        for idx, sn, p0 in zip(gen.idx.v, gen.Sn.v, gen.p0.v):
            assert (machines[idx]["base_mva"], machines[idx]["p_gen_pu"]) == (sn, p0)
    # ANDES' GENROU and GENCLS hold the DYR data as inputs (vin, machine base); M = 2 H.
    genrou = [m for m in npcc.machines if m["model"] == "genrou"]
    assert len(genrou) == ss.GENROU.n == 27 and ss.GENCLS.n == 21
    for k, gen in enumerate(ss.GENROU.gen.v):
        m = machines[gen]
        for ours, theirs in (("xd", "xd"), ("xq", "xq"), ("xd1", "xd1"), ("xq1", "xq1"), ("xd2", "xd2"),
                             ("xl", "xl"), ("ra", "ra"), ("D", "D"), ("Td10", "Td10"), ("Tq10", "Tq10"),
                             ("Td20", "Td20"), ("Tq20", "Tq20"), ("S10", "S10"), ("S12", "S12")):
            assert m[ours] == getattr(ss.GENROU, theirs).vin[k], (gen, ours)
        assert 2 * m["H"] == pytest.approx(ss.GENROU.M.vin[k], rel=1e-15)
        assert ss.GENROU.xq2.vin[k] == m["xd2"]      # GENROU: x''q = x''d
    for k, gen in enumerate(ss.GENCLS.gen.v):
        assert machines[gen]["xd1"] == ss.GENCLS.xd1.vin[k]
    syn = {idx: gen for mdl in (ss.GENROU, ss.GENCLS) for idx, gen in zip(mdl.idx.v, mdl.gen.v)}
    exc = {e["machine"]: e for e in npcc.exciters}
    assert len(exc) == ss.IEEEX1.n == 24
    for k, s in enumerate(ss.IEEEX1.syn.v):
        for key in ("KA", "TA", "KE", "TE", "KF1", "TF1", "VRMAX", "VRMIN", "E1", "SE1", "E2", "SE2"):
            assert exc[syn[s]][key] == getattr(ss.IEEEX1, key).vin[k], (s, key)
    gov = {g["machine"]: g for g in npcc.governors}
    assert len(gov) == ss.TGOV1.n == 29
    for k, s in enumerate(ss.TGOV1.syn.v):
        for key in ("R", "T1", "VMAX", "VMIN", "T2", "T3", "Dt"):
            assert gov[syn[s]][key] == getattr(ss.TGOV1, key).vin[k], (s, key)


def test_committed_npcc_case_is_what_case_import_writes(npcc_files, tmp_path, capsys):
    out = tmp_path / "npcc.toml"
    raw, dyr = npcc_files
    assert main(["case-import", str(raw), str(dyr), "-o", str(out), "--name", NPCC_NAME,
                 "--source", NPCC_SOURCE, "--facts", str(NPCC_FACTS)]) == 0
    assert out.read_text() == NPCC_CASE.read_text(), \
        "design/grid/cases/npcc_140.toml is stale: run python -m interarea.design.grid.psse"
    cap = capsys.readouterr()
    assert "140 buses, 233 branches, 48 machines, 24 exciters, 29 governors" in cap.out
    assert "reading npcc.raw + npcc_full.dyr with ANDES" in cap.err


def _edited_raw(raw: Path, out: Path) -> Path:
    """The NPCC RAW with a tap and a phase shift on transformer 3-2, a fixed shunt at bus 3 and circuit
    2 of 39-73 out of service (text edits of the records, the layout of PSS/E's v32 manual)."""
    lines = raw.read_text().splitlines(keepends=True)
    new, i = [], 0
    while i < len(lines):
        line = lines[i]
        if re.match(r"\s*39,\s*73,'2 '", line):
            line = line.replace("0.00000,1,2,", "0.00000,0,2,", 1)        # ST = 0
        if re.match(r"\s*3,\s*2,\s*0,'1 '", line):                          # WINDV1 = 1.05, ANG1 = 5 deg
            new += [line, lines[i + 1], lines[i + 2].replace("1.00000,   0.000,   0.000,",
                                                             "1.05000,   0.000,   5.000,", 1)]
            i += 3
            continue
        new.append(line)
        if line.startswith(" 0 /End of Load data"):
            new.append("     3,'1 ',1,    5.000,    50.000\n")              # GL = 5 MW, BL = 50 MVAr
        i += 1
    out.write_text("".join(new))
    return out


def test_taps_phase_shifts_shunts_and_outages_as_andes_reads_them(andes, npcc_files, oracle, tmp_path):
    raw = _edited_raw(npcc_files[0], tmp_path / "edited.raw")
    case = import_psse(raw, npcc_files[1]).case
    assert case.bus(3).g_shunt_pu == 0.05 and case.bus(3).b_shunt_pu == 0.5
    (tx,) = [case.branches[i] for i in case.circuits(3, 2)]
    assert (tx.tap, tx.shift_deg) == (1.05, pytest.approx(5.0, abs=1e-12))
    assert [br.label for br in case.branches if not br.in_service] == ["39-73:2"]
    ss = andes_pflow(andes, raw, npcc_files[1])
    moved = np.max(np.abs(ss.Bus.v.v - oracle.Bus.v.v))
    assert moved > 0.01  # the edits matter to the answer
    dv, da = deviations(case, ss)
    assert dv < 1e-6 and da < 1e-6, (dv, da)
    dv, da = deviations(with_andes_line_offset(case), ss)
    assert dv < 1e-11 and da < 1e-11, (dv, da)


# ---------------------------------------------------------------------------
# Refusals
# ---------------------------------------------------------------------------

#: An ESST3A record for the generator at bus 21 (its 21 parameters, typical values).
ESST3A = ("     21 'ESST3A' 1  0.0  0.2 -0.2  0.0  1.0  10.0  200.0  0.0  10.0  -10.0  1.0  3.67  0.435  "
          "5.0  0.0  0.0  10.0  0.0  0.0  1.0  0.0 /\n")
GENROU_999 = ("    999 'GENROU' 1  5.7  0.03  0.35  0.05  4.64  0.0  1.905  1.8075  0.36  0.36  0.2327  "
              "0.2027  0.0  0.0 /\n")


def test_an_unsupported_dynamic_model_is_refused_naming_it_and_the_generator(npcc_files, tmp_path):
    dyr = tmp_path / "npcc_full.dyr"
    dyr.write_text(ESST3A)
    with pytest.raises(UserError) as err:
        import_psse(npcc_files[0], dyr)
    assert str(err.value) == ("npcc_full.dyr: generator at bus 21 (id 1): model ESST3A is not supported "
                              "(supported: GENROU, GENCLS, IEEEX1, TGOV1)")


def test_a_record_that_is_not_a_generators_is_refused_by_name(npcc_files, tmp_path):
    """ANDES' own DYR extension records (a line switching event: ``Line 'Toggle' Line_8 2.0 /``, as in
    ANDES' Kundur file) have no bus number: refused in one line, not a traceback."""
    dyr = tmp_path / "events.dyr"
    dyr.write_text("   Line 'Toggle' Line_8     2.0  /\n")
    with pytest.raises(UserError) as err:
        import_psse(npcc_files[0], dyr)
    assert str(err.value) == ("events.dyr: record 'Line Line_8' (not a generator's): model Toggle is not "
                              "supported (supported: GENROU, GENCLS, IEEEX1, TGOV1)")


@pytest.mark.parametrize("dyr_text, message", [
    (GENROU_999, r"^x.dyr: GENROU at bus 999 \(id 1\): the RAW file has no such generator$"),
    ("first-records", r"^x.dyr: generator at bus \d+ \(id \d\) has no machine model \(GENROU or GENCLS\)$"),
], ids=["record-without-generator", "generator-without-machine"])
def test_dyr_records_and_generators_must_match(npcc_files, tmp_path, dyr_text, message):
    dyr = tmp_path / "x.dyr"
    if dyr_text == "first-records":  # the first three GENROU records only
        dyr_text = "".join(npcc_files[1].read_text().splitlines(keepends=True)[:9])
    dyr.write_text(dyr_text)
    with pytest.raises(UserError, match=message):
        import_psse(npcc_files[0], dyr)


def test_missing_and_unreadable_files_are_refused_in_one_line(tmp_path, capsys):
    dyr = tmp_path / "a.dyr"
    dyr.write_text(GENROU_999)
    with pytest.raises(UserError, match=r"^RAW file .*nope.raw: No such file or directory$"):
        import_psse(tmp_path / "nope.raw", dyr)
    with pytest.raises(UserError, match=r"^DYR file .*nope.dyr: No such file or directory$"):
        import_psse(dyr, tmp_path / "nope.dyr")
    with pytest.raises(UserError, match=r"^RAW file .*: Is a directory$"):
        import_psse(tmp_path, dyr)
    assert main(["case-import", str(tmp_path / "nope.raw"), str(dyr), "-o", str(tmp_path / "o.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("interarea case-import: error: RAW file ") and not (tmp_path / "o.toml").exists()
    assert main(["case-import", str(dyr), str(dyr), "-o", str(tmp_path / "no" / "o.toml")]) == 2
    assert "folder" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# The case format's new fields, and a case without FACTS devices
# ---------------------------------------------------------------------------

def _edited_case(tmp_path, pattern, repl):
    text, n = re.subn(pattern, repl, NPCC_CASE.read_text(), count=1)
    assert n == 1, f"pattern {pattern!r} not found"
    path = tmp_path / "edited.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("pattern, repl, message", [
    (r'(machine = 1, bus = 21, id = "1", model = )"genrou"', r'\1"genrux"',
     r"#1: model = 'genrux' is not one of subtransient, genrou, gencls"),
    (r"xd2 = 0.2327,", "xd2 = 0.1,", r"#1: GENROU needs xl < xd2 <= xd1 <= xd, got xl = 0.2027, xd2 = 0.1"),
    (r"Td20 = 0.03,", "Td20 = 6.0,", r"#1: GENROU needs Td20 < Td10"),
    (r"S10 = 0.0, S12 = 0.0", "S10 = 0.1, S12 = 0.05", r"#1: saturation S12 = 0.05 is below S10 = 0.1"),
    (r"(model = \"genrou\", base_mva = 750.0)", r"\1, xq2 = 0.2", r"#1: 'xq2' is not a parameter of the genrou"),
    (r"base_mva = 750.0", "base_mva = 0.0", r"#1: 'base_mva' = 0.0 must be positive"),
    (r"\{ machine = 1, type = \"ieeex1\"", '{ machine = 15, type = "ieeex1"',
     r"\[\[exciter\]\] #1: machine 15 is a classical \(gencls\) machine"),
    (r"VRMAX = 1.0, VRMIN = -1.0", "VRMAX = -1.0, VRMIN = 1.0", r"\[\[exciter\]\] #1: VRMIN = 1 is above VRMAX = -1"),
    (r"\{ machine = 2, type = \"tgov1\"", '{ machine = 1, type = "tgov1"',
     r"\[\[governor\]\] #2: machine 1 has another one already"),
    (r"type = \"tgov1\", R = 0.03", 'type = "tgov1", R = 0.0', r"\[\[governor\]\] #1: 'R' = 0.0 must be positive"),
    (r"type = \"tgov1\", R = 0.03", 'type = "tgov2", R = 0.03', r"\[\[governor\]\] #1: type = 'tgov2' is not 'tgov1'"),
    (r"(type = \"tgov1\", R = 0.03)", r"\1, K = 1.0", r"\[\[governor\]\] #1: 'K' is not a parameter of TGOV1"),
    (r'(id = "1", model = "genrou", base_mva = 300.0, p_gen_pu = )[0-9.]+', r"\g<1>2.7",
     r"bus 23: its machines' p_gen_pu add up to 4.9635, the bus's p_gen_pu is 5.03"),
    (r'base_kv = 345.0', 'base_kv = "345"', r"bus 1: 'base_kv' = '345' is not a number"),
])
def test_bad_model_data_gives_one_clear_error(tmp_path, pattern, repl, message):
    with pytest.raises(UserError, match=message):
        load_case(_edited_case(tmp_path, pattern, repl))


def test_a_case_without_facts_devices_says_so_when_asked_for_them(npcc):
    with pytest.raises(UserError, match=r"has no \[facts.csc\] device"):
        solve_operating_point(npcc, FlowTargets(csc_flow_mw=100.0))
    with pytest.raises(UserError, match=r"has no \[induction_motor\]"):
        npcc.with_motor(True)
    with pytest.raises(UserError, match=r"--tie-flow needs \[dispatch\]"):
        solve_operating_point(npcc, FlowTargets(tie_flow_mw=100.0))
    with pytest.raises(UserError, match=r"has no \[facts.svc\] device"):
        _ = solve_power_flow(npcc).svc_b_pu


def test_interarea_powerflow_reports_a_case_without_facts_devices(capsys, tmp_path):
    bare = tmp_path / "npcc_bare.toml"   # the shipped case up to the appended FACTS tables
    bare.write_text(NPCC_CASE.read_text().split("\n# ---- from ")[0] + "\n")
    assert main(["powerflow", "--case", str(bare)]) == 0
    out = capsys.readouterr().out
    assert "Power flow: NPCC 140-bus, 48-machine system" in out and "NEPOOL -> NYISO interchange" in out
    assert "CSC" not in out and "dispatch scale" not in out
    assert main(["powerflow", "--case", str(NPCC_CASE)]) == 0
    assert "CSC" in capsys.readouterr().out


def test_the_68_bus_case_and_its_power_flow_are_what_the_committed_design_used():
    """Independent values: the committed controller file's provenance (case hash, 700 MW dispatch)."""
    provenance = yaml.safe_load((committed_design_dir() / "controllers.yaml").read_text())["provenance"]
    case = load_case()
    assert case.sha256 == provenance["case_sha256"]
    assert (case.csc.kc, case.svc.q_mvar, case.cps.phi_deg, case.motor.bus) == (0.5, 117.0, 10.0, 41)
    assert all("model" not in m for m in case.machines) and case.governors == []
    op = provenance["operating_point"]
    res = solve_operating_point(case, FlowTargets(tie_flow_mw=op["nets_to_nyps_mw"]))
    assert res.dispatch_scale == pytest.approx(op["dispatch_scale"], rel=1e-12)


def test_a_facts_file_holds_facts_tables_only(npcc_files, tmp_path):
    raw, dyr = npcc_files
    bad = tmp_path / "facts.toml"
    bad.write_text("[facts.csc]\nfrom = 54\n\n[dispatch]\nbuses = [1]\n")
    with pytest.raises(UserError, match=r"facts.toml: a FACTS file holds \[facts.csc\].*not 'dispatch'"):
        import_psse(raw, dyr, facts=bad)
    bad.write_text("[facts.upfc]\nbus = 3\n")
    with pytest.raises(UserError, match="not 'upfc'"):
        import_psse(raw, dyr, facts=bad)
