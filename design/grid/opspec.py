"""An operating point named by a spec, and its post-fault variant: the one way to build either.

A spec names a power flow the way the scenarios, the paper's tables and the
recordings do: the NETS->NYPS interchange, line-flow targets on the CSC and
CPS branches, base-case outages, one load model for every load, the
induction-motor load. :meth:`OperatingPointSpec.solve` applies them to the
case in one fixed order (load model, motor, outages) and solves the flow
with its targets (:func:`~.powerflow.solve_operating_point`).

:func:`post_fault_point` is the steady state after circuits open: the same
generation schedule and device settings, those circuits out besides the base
case's own outages (the solved case carries them), the swing machine taking
up the change in losses.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields

from interarea.core.errors import UserError
from interarea.design.grid.case import Case, load_case
from interarea.design.grid.network import DeviceSettings
from interarea.design.grid.powerflow import FlowTargets, PowerFlowResult, solve_operating_point, solve_power_flow


@dataclass(frozen=True)
class OperatingPointSpec:
    """What names an operating point (MW; None = not imposed).

    Attributes
    ----------
    tie_flow_mw : float, optional
        NETS->NYPS interchange, reached by scaling G1..G9.
    csc_flow_mw, cps_flow_mw : float, optional
        Active power on the CSC / CPS branch at its from end, reached by kc / phi.
    outages : tuple of str
        Circuits out of service before the power flow (``"8-9"``, ``"1-2:1"``).
    load_model : str, optional
        ``ci``, ``cc`` or ``cp`` for every load; None keeps the case's mix.
    motor : bool
        The case's induction-motor load switched on (at its bus, 41).
    """

    tie_flow_mw: float | None = None
    csc_flow_mw: float | None = None
    cps_flow_mw: float | None = None
    outages: tuple[str, ...] = ()
    load_model: str | None = None
    motor: bool = False

    @classmethod
    def from_mapping(cls, block: Mapping) -> "OperatingPointSpec":
        """From a scenario's ``operating_point`` block (the field names as keys, each optional).

        Raises
        ------
        UserError
            For a key that is not a field.
        """
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(block) - set(names))
        if unknown:
            raise UserError(f"operating point: unknown key {unknown[0]!r} (expected {', '.join(names)})")
        return cls(tie_flow_mw=block.get("tie_flow_mw"), csc_flow_mw=block.get("csc_flow_mw"),
                   cps_flow_mw=block.get("cps_flow_mw"), outages=tuple(block.get("outages") or ()),
                   load_model=block.get("load_model") or None, motor=bool(block.get("motor", False)))

    def targets(self) -> FlowTargets:
        """The flow targets of :func:`~.powerflow.solve_operating_point`."""
        return FlowTargets(tie_flow_mw=self.tie_flow_mw, csc_flow_mw=self.csc_flow_mw,
                           cps_flow_mw=self.cps_flow_mw)

    def case(self, base: Case | None = None) -> Case:
        """``base`` (default: the shipped case) with the load model, the motor and the outages applied."""
        case = base if base is not None else load_case()
        if self.load_model:
            case = case.with_load_model(self.load_model)
        if self.motor:
            case = case.with_motor(True)
        if self.outages:
            case = case.with_outages(list(self.outages))
        return case

    def solve(self, base: Case | None = None, progress=None) -> PowerFlowResult:
        """Solve the operating point (:func:`~.powerflow.solve_operating_point` on :meth:`case`).

        Parameters
        ----------
        base : Case, optional
            Default: the shipped case.
        progress : callable, optional
            ``progress(iteration, max_error_mw)`` of the target iteration.

        Raises
        ------
        UserError
            A bad load model or outage, a target out of reach, a power flow that does not converge.
        """
        return solve_operating_point(self.case(base), self.targets(), progress=progress)


def post_fault_point(pre: PowerFlowResult, outages: Iterable[str]) -> PowerFlowResult:
    """The steady state after ``outages`` open: the same dispatch and device settings.

    The generation schedule is not re-dispatched (the swing machine takes up
    the change in losses), so the interchange moves slightly from the
    pre-fault target. The base case's outages stay out (``pre.case`` carries
    them).

    Parameters
    ----------
    pre : PowerFlowResult
        The pre-fault operating point.
    outages : iterable of str
        Circuits that open (``"1-2:1"``); none gives ``pre`` itself.
    """
    outages = list(outages)
    if not outages:
        return pre
    case = pre.case.with_outages(outages)
    return solve_power_flow(case, DeviceSettings(pre.devices.kc, pre.devices.phi_deg, pre.devices.svc_q_mvar),
                            gen_scale=pre.dispatch_scale, v_init=pre.v)
