"""The plant FMU's guards: largest stable step, divergence guard, communication-step bound and
time, the FMI 2.0 state machine, a moved fault, NULL components, and the bridge's error messages.

Expected values come from independent computations: the RK4 stability bound is recomputed here
from the eigenvalues of the FMU's linearization (design/linearize.py, through Model Exchange) and
the formula R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24; the limits themselves are the constants the
FMU states (src/model.h, parsed by plant_fmu/layout.py).
"""

from __future__ import annotations

import json
import math
import re
import struct
import subprocess
import sys
import zipfile
from ctypes import c_double, c_int, c_size_t, c_void_p

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime

from interarea.core.errors import UserError

from fmu_fixtures import FAULT, TIES, Instance, angle_outputs, fmu700, md700, op700  # noqa: F401  (fixtures)

#: A legal internal step with an exact binary value that nothing else in an FMU state equals,
#: so that its 8 bytes can be found in a serialized state.
H_SEED = 5.0 / 1024.0


def rk4_amplification(z):
    """|R(z)| of classical RK4, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24."""
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def rk4_stable_step(lam: complex, h_top: float = 1.0) -> float:
    """Largest h <= h_top with |R(s h lam)| <= 1 for every s in (0, 1] (inf if h_top is stable).

    A scan on a grid of 20000 points finds the first unstable step, bisection refines it.
    """
    hs = np.linspace(0.0, h_top, 20001)[1:]
    bad = rk4_amplification(hs * lam) > 1.0 + 1e-12
    if not bad.any():
        return math.inf
    k = int(np.argmax(bad))
    lo, hi = (hs[k - 1] if k else 0.0), hs[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if rk4_amplification(mid * lam) > 1.0 + 1e-12 else (mid, hi)
    return lo


def rk4_bound_of(fmu_path: str, start_values: dict | None = None) -> tuple[float, np.ndarray]:
    """RK4's largest stable step over the decaying eigenvalues of the FMU's Jacobian, and the eigenvalues."""
    from interarea.design.linear.linearize import linearize_fmu

    lin = linearize_fmu(fmu_path, outputs=[], start_values=start_values)
    ev = np.linalg.eigvals(lin.a)
    # The zero modes (common angle, common speed: no governors) and any physically growing mode
    # constrain no step: RK4 has |R| >= 1 there for every h, as the exact solution has.
    decaying = ev[ev.real < -1e-6]
    return min(rk4_stable_step(lam) for lam in decaying), ev


def declared_max(md) -> float:
    v = next(v for v in md.modelVariables if v.name == "solver.step_size")
    assert v.max is not None, "solver.step_size declares no max"
    return float(v.max)


def step_size_description(md) -> str:
    return next(v for v in md.modelVariables if v.name == "solver.step_size").description


def state_names(md) -> list[str]:
    return [u.variable.derivative.name for u in md.derivatives]


def blob_with(blob: bytes, old: bytes, new: bytes) -> bytes:
    """``blob`` with the one occurrence of ``old`` replaced by ``new`` (asserts it is unique)."""
    assert blob.count(old) == 1, f"pattern found {blob.count(old)} times in the serialized state"
    return blob.replace(old, new)


def restore_patched(inst: Instance, old: bytes, new: bytes) -> None:
    """Serialize inst's state, replace one byte pattern, restore it: a state with a wild value."""
    st = inst.fmu.getFMUstate()
    blob = inst.fmu.serializeFMUstate(st)
    inst.fmu.freeFMUstate(st)
    wild = inst.fmu.deSerializeFMUstate(blob_with(blob, old, new))
    inst.fmu.setFMUstate(wild)
    inst.fmu.freeFMUstate(wild)


# ---- 4a: the largest stable step ----------------------------------------------------------------

def test_declared_maximum_step_is_below_the_rk4_bound_of_the_linearization(fmu700, md700, op700):
    """The eigenvalues of the linearized plant, at the base case and with the paper's fault on
    (bus 1, bolted), put RK4's stability bound at about 27.6 ms; the declared maximum keeps the
    factor-2 margin (at least) the FMU states."""
    h_max = declared_max(md700)
    assert f"{h_max:g}" in step_size_description(md700) and "RK4" in step_size_description(md700)
    case = op700.case
    fastest_lag = min([case.svc.T_m, case.svc.T_svc] + [e["T_R"] for e in case.exciters if e.get("T_R", 0) > 0])
    for start in (None, {"fault.active": True, "fault.bus": 1}):
        bound, ev = rk4_bound_of(fmu700, start)
        # the fastest modes are the 10 ms lags (SVC measurement and thyristor, G9's transducer),
        # slightly moved by their loops
        assert abs(np.max(np.abs(ev)) * fastest_lag - 1.0) < 0.1, np.max(np.abs(ev))
        assert 2.0 * h_max <= bound, (start, h_max, bound)
        # and the bound is real: just above it the fastest mode grows under RK4
        lam = ev[np.argmax(np.abs(ev))]
        assert rk4_amplification(1.05 * bound * lam) > 1.0 or rk4_stable_step(lam) > 1.05 * bound


@pytest.mark.parametrize("variant", ["motor+cp", "outage 1-2:1"])
def test_declared_maximum_holds_at_other_operating_points(variant, md700, tmp_path):
    """Constant-power loads with the induction motor, and the post-fault topology (1-2:1 out)."""
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.plant_fmu.builder import build_fmu

    case = load_case()
    case = case.with_load_model("cp").with_motor(True) if variant == "motor+cp" else case.with_outages(["1-2:1"])
    path = build_fmu(solve_operating_point(case, FlowTargets(tie_flow_mw=700)), tmp_path / "v.fmu")
    bound, _ = rk4_bound_of(str(path))
    assert 2.0 * declared_max(md700) <= bound, (variant, bound)


@pytest.mark.parametrize("h", [0.5, 2.0])
def test_step_size_above_the_maximum_is_refused_at_initialization(fmu700, md700, h):
    inst = Instance(fmu700, "cs", {"solver.step_size": h}, init=False)
    try:
        with pytest.raises(FMICallException):
            inst.fmu.exitInitializationMode()
        msg = inst.last_error()
        assert "solver.step_size" in msg and f"{h:g}" in msg and f"{declared_max(md700):g}" in msg
    finally:
        inst.close()


def test_the_maximum_itself_is_accepted(fmu700, md700):
    inst = Instance(fmu700, "cs", {"solver.step_size": declared_max(md700)})
    try:
        inst.step(0.1, 0.02)
        assert np.all(np.isfinite(inst.get(TIES)))
    finally:
        inst.close()


def test_build_and_cli_refuse_a_step_above_the_maximum(op700, md700, tmp_path, capsys):
    from interarea.main import main
    from interarea.plant_fmu.builder import build_fmu

    h_max = declared_max(md700)
    with pytest.raises(UserError) as ei:
        build_fmu(op700, tmp_path / "a.fmu", step_size=0.5)
    assert "0.5" in str(ei.value) and f"{h_max:g}" in str(ei.value)
    assert not (tmp_path / "a.fmu").exists()
    capsys.readouterr()
    assert main(["fmu", "build", "--step-size", "0.5", "-o", str(tmp_path / "b.fmu")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "0.5" in err[0] and f"{h_max:g}" in err[0]
    assert not (tmp_path / "b.fmu").exists()


def test_fault_scenario_at_the_maximum_step_is_stable_and_close_to_a_small_step(fmu700, md700):
    """At the declared maximum the paper's contingency neither diverges nor drifts: within the
    accuracy standard of docs/plant.md (angles 0.01 deg, tie flows 1e-3 pu) of an eight times smaller step."""
    from fmpy import simulate_fmu

    from fmu_fixtures import post_event

    h_max = declared_max(md700)
    outs = angle_outputs(md700) + TIES
    runs = [post_event(simulate_fmu(fmu700, fmi_type="CoSimulation", stop_time=10.0, output_interval=0.02,
                                    start_values=dict(FAULT, **{"solver.step_size": h}), output=outs))
            for h in (h_max, h_max / 8)]
    n = min(len(r) for r in runs)
    a, b = runs[0][:n], runs[1][:n]
    assert a["time"][-1] >= 9.99
    assert max(np.max(np.abs(a[k] - b[k])) for k in angle_outputs(md700)) * 180 / math.pi < 0.01
    assert max(np.max(np.abs(a[k] - b[k])) for k in TIES) < 1e-3
    assert np.ptp(b["line_8_9.P"]) > 0.5   # the comparison means something: the ties swing


# ---- 4b: the divergence guard -------------------------------------------------------------------

def test_too_large_internal_step_ends_in_an_error_not_in_huge_numbers(fmu700, md700, op700):
    """The set-up refuses a 0.5 s step, so it is forced through a serialized state: the run with
    it must end in fmi2Error with the guard's reason, every value returned before it being finite
    and physical (no tie carries more than the whole system's generation), the last good state
    kept, and the instance usable again from a good state."""
    inst = Instance(fmu700, "cs", dict(FAULT, **{"solver.step_size": H_SEED}))
    try:
        names = state_names(md700)
        good0 = inst.fmu.getFMUstate()
        restore_patched(inst, struct.pack("<d", H_SEED), struct.pack("<d", 0.5))
        total_gen = float(np.sum(np.abs(op700.p_gen)))
        last_x = inst.get(names)
        failed = False
        for _ in range(20):
            try:
                inst.fmu.doStep(inst.t, 0.5)
            except FMICallException as exc:
                assert exc.status == 3
                failed = True
                break
            inst.t += 0.5
            p = inst.get(TIES)
            assert np.all(np.isfinite(p)) and np.max(np.abs(p)) < total_gen, (inst.t, p)
            last_x = inst.get(names)
        assert failed, "a 0.5 s internal step ran 10 s with every doStep OK"
        msg = inst.last_error()
        assert "divergence guard" in msg and "t = " in msg
        assert any(f" {n} = " in msg for n in names), msg          # names the state and its value
        # the state of the failed step's start is kept ...
        assert np.array_equal(inst.get(names), last_x)
        # ... in the error state: no further step until a good state is restored
        with pytest.raises(FMICallException):
            inst.fmu.doStep(inst.t, 0.5)
        assert "error state" in inst.last_error() and "fmi2SetFMUstate" in inst.last_error()
        inst.fmu.setFMUstate(good0)
        inst.t = 0.0
        inst.step(0.1)
        assert np.all(np.isfinite(inst.get(TIES)))
        inst.fmu.freeFMUstate(good0)
    finally:
        inst.close()


def test_divergence_guard_on_a_wild_rotor_speed(fmu700, md700):
    """A state restored with G5 at 2.5 pu speed (beyond the guard's 1 pu deviation) fails the
    first step with a message naming the time, the state and its value."""
    inst = Instance(fmu700, "cs")
    try:
        names = state_names(md700)
        x = inst.get(names)
        k = names.index("G5.omega")
        wild = x.copy()
        wild[k] = 2.5
        restore_patched(inst, struct.pack(f"<{len(x)}d", *x), struct.pack(f"<{len(x)}d", *wild))
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 0.01)
        msg = inst.last_error()
        assert "rotor speed" in msg and "t = 0.005 s" in msg     # the first internal step's end
        m = re.search(r"G5\.omega = ([-+0-9.e]+) pu", msg)
        assert m and abs(float(m.group(1)) - 2.5) < 0.05, msg
        assert inst.get(["G5.omega"])[0] == 2.5   # the state before the failed step
    finally:
        inst.close()


def test_a_failing_state_is_named_as_in_the_model_description(fmu700, md700):
    """Each state in turn restored as NaN: the failed step's message names it with its
    modelDescription name (the C model spells the names itself)."""
    inst = Instance(fmu700, "cs")
    try:
        names = state_names(md700)
        x = inst.get(names)
        st = inst.fmu.getFMUstate()
        blob = inst.fmu.serializeFMUstate(st)
        inst.fmu.freeFMUstate(st)
        old = struct.pack(f"<{len(x)}d", *x)
        for i, name in enumerate(names):
            wild = x.copy()
            wild[i] = math.nan
            bad = inst.fmu.deSerializeFMUstate(blob_with(blob, old, struct.pack(f"<{len(x)}d", *wild)))
            inst.fmu.setFMUstate(bad)
            inst.fmu.freeFMUstate(bad)
            with pytest.raises(FMICallException):
                inst.fmu.doStep(0.0, 0.01)
            assert f" {name} " in inst.last_error(), (name, inst.last_error())
    finally:
        inst.close()


# ---- 11: a second fault while one is on ---------------------------------------------------------

def test_moving_an_active_fault_to_another_bus_is_refused(fmu700):
    inst = Instance(fmu700, "cs")
    try:
        inst.set("fault.bus", 1)
        inst.set("fault.active", True)
        inst.step(0.02)
        with pytest.raises(FMICallException):
            inst.set("fault.bus", 2)
        msg = inst.last_error()
        assert "fault.bus = 2" in msg and "bus 1" in msg and "fault.active = false" in msg
        assert inst.fmu.getInteger([inst.vr("fault.bus")]) == [1]
        assert inst.get(["bus_1.V"])[0] == 0.0 and inst.get(["bus_2.V"])[0] > 0.0   # still at bus 1
        inst.set("fault.bus", 1)                # the same bus again is fine
        inst.step(0.02)
        inst.set("fault.active", False)         # cleared: now the bus may change
        inst.set("fault.bus", 2)
        inst.set("fault.active", True)
        assert inst.get(["bus_2.V"])[0] == 0.0 and inst.get(["bus_1.V"])[0] > 0.0
    finally:
        inst.close()


# ---- 12: the communication step's bound ---------------------------------------------------------

def test_communication_step_needing_too_many_internal_steps_is_refused(fmu700, md700):
    from interarea.plant_fmu.layout import COMM_MAX_SUBSTEPS

    assert str(COMM_MAX_SUBSTEPS) in step_size_description(md700)
    h = 1e-5
    inst = Instance(fmu700, "cs", {"solver.step_size": h})
    try:
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, (COMM_MAX_SUBSTEPS + 1) * h)
        msg = inst.last_error()
        assert str(COMM_MAX_SUBSTEPS) in msg and "split" in msg
        inst.fmu.doStep(0.0, COMM_MAX_SUBSTEPS * h)    # at the limit: accepted
        inst.t = COMM_MAX_SUBSTEPS * h
        with pytest.raises(FMICallException):           # and the 1e6 s step returns at once
            inst.fmu.doStep(inst.t, 1e6)
        assert str(COMM_MAX_SUBSTEPS) in inst.last_error() and "split" in inst.last_error()
        inst.step(0.01, 0.005)                          # refused steps changed nothing
        assert inst.fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(inst.t, abs=1e-12)
    finally:
        inst.close()


# ---- 13: the FMI 2.0 state machine --------------------------------------------------------------

@pytest.mark.parametrize("h", [0.0, 2.0])
def test_no_step_after_a_refused_initialization(fmu700, h):
    inst = Instance(fmu700, "cs", {"solver.step_size": h}, init=False)
    try:
        with pytest.raises(FMICallException):
            inst.fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 0.01)
        assert "fmi2DoStep" in inst.last_error() and "initialization mode" in inst.last_error()
        # the parameter can still be corrected and the initialization repeated
        inst.set("solver.step_size", 0.005)
        inst.fmu.exitInitializationMode()
        inst.step(0.02)
    finally:
        inst.close()


def test_co_simulation_calls_outside_their_modes_are_refused(fmu700):
    inst = Instance(fmu700, "cs", init=False)
    try:
        with pytest.raises(FMICallException):
            inst.fmu.setupExperiment(startTime=0.0)     # in initialization mode
        inst.fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            inst.fmu.enterInitializationMode()          # initialized already
        inst.step(0.05)
        inst.fmu.terminate()
        with pytest.raises(FMICallException):
            inst.fmu.doStep(inst.t, 0.01)
        assert "fmi2Terminate" in inst.last_error()
        for call in (lambda: inst.set("csc.u_ss", 0.1), lambda: inst.set("fault.active", True),
                     lambda: inst.fmu.terminate()):
            with pytest.raises(FMICallException):
                call()
        assert np.isfinite(inst.get(["G1.delta"])[0])    # getters still answer
        inst.fmu.reset()                                 # and fmi2Reset goes back to instantiated
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 0.01)
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        inst.t = 0.0
        inst.step(0.05)
    finally:
        inst.close()


def test_model_exchange_calls_only_after_initialization(fmu700):
    inst = Instance(fmu700, "me", init=False)
    try:
        nx = inst.md.numberOfContinuousStates
        x, dx = (c_double * nx)(), (c_double * nx)()
        for call in (lambda: inst.fmu.setTime(0.0), lambda: inst.fmu.getDerivatives(dx, nx),
                     lambda: inst.fmu.getContinuousStates(x, nx), lambda: inst.fmu.setContinuousStates(x, nx),
                     lambda: inst.fmu.enterContinuousTimeMode()):
            with pytest.raises(FMICallException):
                call()
        assert "initialization mode" in inst.last_error()
        inst.fmu.exitInitializationMode()
        inst.fmu.newDiscreteStates()
        inst.fmu.enterContinuousTimeMode()
        inst.fmu.setTime(0.0)
        inst.fmu.getContinuousStates(x, nx)
        inst.fmu.setContinuousStates(x, nx)
        inst.fmu.getDerivatives(dx, nx)
        with pytest.raises(FMICallException):           # a discrete input needs event mode
            inst.set("fault.active", True)
        with pytest.raises(FMICallException):
            inst.fmu.newDiscreteStates()
        inst.fmu.enterEventMode()
        inst.set("fault.active", True)
        inst.fmu.terminate()
        with pytest.raises(FMICallException):
            inst.fmu.setTime(1.0)
        inst.fmu.getDerivatives(dx, nx)                  # a getter: still allowed
    finally:
        inst.close()


def raw_call(inst: Instance, name: str, argtypes: list, *args) -> int:
    """Status of an FMI function called directly (fmpy wraps only those of the instance's interface)."""
    fn = getattr(inst.fmu.dll, name)
    fn.argtypes = [c_void_p, *argtypes]
    fn.restype = c_int
    return fn(inst.fmu.component, *args)


def test_calls_of_the_other_interface_and_null_arrays_are_refused(fmu700):
    """The functions of one interface refuse an instance of the other, naming both; a get or set of
    n > 0 values without the arrays is an error, not a crash; fmi2SetString too is refused after
    fmi2Terminate."""
    me = Instance(fmu700, "me")
    try:
        assert raw_call(me, "fmi2DoStep", [c_double, c_double, c_int], 0.0, 0.01, 0) == 3
        assert "fmi2DoStep is a Co-Simulation function; this is a Model Exchange instance" in me.last_error()
        assert raw_call(me, "fmi2GetReal", [c_void_p, c_size_t, c_void_p], None, 1, None) == 3
        assert "fmi2GetReal: null value-reference or value array" in me.last_error()
    finally:
        me.close()
    cs = Instance(fmu700, "cs")
    try:
        assert raw_call(cs, "fmi2SetTime", [c_double], 0.0) == 3
        assert "fmi2SetTime is a Model Exchange function; this is a co-simulation instance" in cs.last_error()
        for name in ("fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean",
                     "fmi2GetString", "fmi2SetString"):
            assert raw_call(cs, name, [c_void_p, c_size_t, c_void_p], None, 2, None) == 3, name
            assert f"{name}: null" in cs.last_error()
        cs.step(0.02)
        cs.fmu.terminate()
        with pytest.raises(FMICallException):
            cs.set("sched.trip_line", "")
        assert "fmi2SetString is not allowed in the terminated state" in cs.last_error()
    finally:
        cs.close()


def test_every_entry_point_returns_an_error_for_a_null_component(fmu700):
    """Each FMI function with a component argument, called with NULL (and zeros for the rest):
    fmi2Error, no crash (in a child process, so that a crash cannot take the test run down)."""
    script = f"""
import ctypes, json
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
md = read_model_description({fmu700!r})
unzip = extract({fmu700!r})
seen, bad = set(), []
for cls in (FMU2Slave, FMU2Model):
    fmu = cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier="NetsNyps68", instanceName="null")
    for name, fun in fmu._functions.items():
        if name in seen or name in ("fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2Instantiate"):
            continue
        seen.add(name)
        args = []
        for t in fun.argtypes:
            simple = isinstance(t, type) and issubclass(t, ctypes._SimpleCData)
            args.append(0.0 if simple and t._type_ in "fd" else 0 if simple and t._type_ not in "zZPO" else None)
        r = fun(*args)
        if fun.restype is not None and r != 3:
            bad.append((name, r))
print(json.dumps({{"n": len(seen), "bad": bad}}))
"""
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"crashed (return code {res.returncode}): {res.stderr[-2000:]}"
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["bad"] == [] and out["n"] >= 40, out


# ---- 14: the communication point ----------------------------------------------------------------

def test_communication_point_must_be_the_instance_time(fmu700):
    inst = Instance(fmu700, "cs", FAULT)
    try:
        inst.step(0.01)
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 0.01)                   # backwards
        msg = inst.last_error()
        assert "currentCommunicationPoint = 0 s" in msg and "0.01" in msg
        # floating-point accumulation is fine: the master's k h against the instance's sum of steps
        for k in range(2, 90):
            inst.fmu.doStep(k * 0.01 - 0.01, 0.01)
        inst.t = 0.89
        saved = inst.fmu.getFMUstate()
        inst.step(0.05)
        inst.fmu.setFMUstate(saved)                       # rollback: the restored state's time counts
        with pytest.raises(FMICallException):
            inst.fmu.doStep(inst.t, 0.01)
        inst.t = 0.89
        inst.step(0.05)
        inst.fmu.freeFMUstate(saved)
    finally:
        inst.close()


def test_a_fresh_instance_cannot_jump_ahead_over_a_scheduled_fault(fmu700):
    inst = Instance(fmu700, "cs", FAULT)
    try:
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.995, 0.01)                 # would fire the fault scheduled at 1.0 s
        assert "0.995" in inst.last_error()
        assert inst.get(["bus_1.V"])[0] > 0.8 and inst.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.0
    finally:
        inst.close()


# ---- 7: the bridge's FmuPlant surfaces the FMU's messages ---------------------------------------

def test_fmu_plant_errors_carry_the_fmu_message(fmu700, capsys):
    from interarea.bridge.plant import FmuPlant
    from interarea.bridge.scenario import Event

    plant = FmuPlant(fmu700)
    try:
        with pytest.raises(UserError) as ei:
            plant.apply_event(Event(t_ns=0, action="fault_on", bus=999))
        assert "999" in str(ei.value) and "not a bus of the case" in str(ei.value)
        plant.apply_event(Event(t_ns=0, action="fault_on", bus=1))
        with pytest.raises(UserError) as ei:
            plant.apply_event(Event(t_ns=0, action="fault_on", bus=2))
        assert "fault.bus = 2" in str(ei.value) and "bus 1" in str(ei.value)
        plant.do_step(0.0, 0.01)
        with pytest.raises(UserError) as ei:
            plant.do_step(0.0, 0.01)
        assert "currentCommunicationPoint" in str(ei.value)
        with pytest.raises(UserError) as ei:
            plant.do_step(0.01, 1e6)
        assert "split" in str(ei.value)
    finally:
        plant.close()
    assert capsys.readouterr().out == ""                  # nothing printed by default


def _fmu_copy(src: str, dst, edit) -> str:
    """A copy of the FMU with ``edit(name, bytes) -> bytes`` applied to every member."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            zout.writestr(item, edit(item.filename, zin.read(item.filename)))
    return str(dst)


def test_fmu_plant_construction_errors_carry_the_fmu_message(fmu700, tmp_path, capsys):
    from interarea.bridge.plant import FmuPlant

    def step_half_second(name, data):
        if name != "resources/operating_point.txt":
            return data
        lines = [("step_size 0.5" if ln.startswith("step_size ") else ln) for ln in data.decode().splitlines()]
        return ("\n".join(lines) + "\n").encode()

    bad_step = _fmu_copy(fmu700, tmp_path / "step.fmu", step_half_second)
    with pytest.raises(UserError) as ei:
        FmuPlant(bad_step)
    assert "solver.step_size = 0.5" in str(ei.value)

    with zipfile.ZipFile(fmu700) as z:
        guid = z.read("resources/operating_point.txt").decode().split("guid ", 1)[1].split()[0]
    other = "{00000000-0000-0000-0000-000000000000}"
    bad_guid = _fmu_copy(fmu700, tmp_path / "guid.fmu",
                         lambda name, data: data.replace(guid.encode(), other.encode())
                         if name == "modelDescription.xml" else data)
    with pytest.raises(UserError) as ei:
        FmuPlant(bad_guid)
    assert "GUID" in str(ei.value) and other in str(ei.value)
    assert capsys.readouterr().out == ""
