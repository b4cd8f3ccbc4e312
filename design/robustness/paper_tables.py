"""The paper's robustness tables, as printed, and the operating points they name.

Source: B. Chaudhuri, B. C. Pal, A. C. Zolotas, I. M. Jaimoukha and T. C.
Green, "Mixed-sensitivity approach to H-infinity control of power system
oscillations employing multiple FACTS devices", IEEE Trans. Power Systems
18(3), 2003, Section VI: Table V (levels of NETS->NYPS power flow), Table VI
(load characteristics), Table VII (tie-line outages); the values are copied
from the reference text (``shared/reference/paper.md``). Every entry is
(damping ratio, frequency in Hz) of the closed-loop inter-area modes 1..4
with all three controllers (CSC, SVC, CPS) in the loop.

Bus numbers: the paper numbers the buses of the 68-bus system differently
from the case file (the PST data). Its ties NETS-NYPS 60-61, 53-54 (double
circuit) and 27-53 are the case's 8-9, 1-2 and 1-27; its bus #41 of the
dynamic load is the case's bus 41 (see ``design/grid/cases/nets_nyps_68.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass

from interarea.design.grid.opspec import OperatingPointSpec

#: Where the numbers come from.
SOURCE = ("Chaudhuri et al., IEEE Trans. Power Systems 18(3), 2003, Section VI, "
          "Tables V-VII (closed loop, CSC + SVC + CPS)")


@dataclass(frozen=True)
class TableRow:
    """One row of a paper table and the operating point it describes.

    Attributes
    ----------
    table : str
        ``"V"``, ``"VI"`` or ``"VII"``.
    scenario : str
        Our name of the row (the key of the evaluation's JSON rows).
    paper_label : str
        The row's label in the paper (its bus numbers).
    tie_flow_mw : float
        NETS->NYPS interchange of the dispatch.
    load_model : str or None
        ``ci``/``cc``/``cp`` for every load, or None (the case's mix: all CI).
    motor : bool
        The induction-motor load at bus 41 (the rest keeps the case's loads).
    outage : str or None
        Branch taken out after the 700 MW dispatch (``8-9``, ``1-2:1``,
        ``1-27``), the generation schedule unchanged: the post-contingency
        steady state, as the paper's Table VII row 53-54 equals its Table IV
        post-fault column.
    paper : tuple of (zeta, f_hz)
        Modes 1..4 as printed.
    """

    table: str
    scenario: str
    paper_label: str
    tie_flow_mw: float
    load_model: str | None
    motor: bool
    outage: str | None
    paper: tuple

    def dispatch(self) -> OperatingPointSpec:
        """The operating point before the row's outage (the outage rows open theirs on this dispatch)."""
        return OperatingPointSpec(tie_flow_mw=self.tie_flow_mw, load_model=self.load_model, motor=self.motor)

    def describe(self) -> str:
        """The operating point in words."""
        parts = [f"NETS->NYPS {self.tie_flow_mw:g} MW"]
        if self.load_model:
            parts.append(f"all loads {self.load_model.upper()}")
        if self.motor:
            parts.append("induction motor at bus 41, other loads CI")
        if self.outage:
            parts.append(f"outage {self.outage} (same dispatch)")
        return ", ".join(parts)


def _row(table, scenario, label, paper, tie=700.0, load=None, motor=False, outage=None) -> TableRow:
    return TableRow(table, scenario, label, tie, load, motor, outage, tuple(paper))


#: Table V: damping ratios and frequencies at different NETS->NYPS power flows.
TABLE_V = (
    _row("V", "100 MW", "100", [(0.3362, 0.2610), (0.2066, 0.4545), (0.1184, 0.4904), (0.0602, 0.7858)], tie=100.0),
    _row("V", "500 MW", "500", [(0.3210, 0.2658), (0.2201, 0.4576), (0.1144, 0.4618), (0.0601, 0.7858)], tie=500.0),
    _row("V", "700 MW", "700", [(0.3140, 0.2682), (0.2266, 0.4444), (0.1105, 0.4585), (0.0600, 0.7858)], tie=700.0),
    _row("V", "900 MW", "900", [(0.3072, 0.2705), (0.2246, 0.4247), (0.1065, 0.4584), (0.0600, 0.7857)], tie=900.0),
)

#: Table VI: different load characteristics (700 MW).
TABLE_VI = (
    _row("VI", "CI", "CI", [(0.3140, 0.2682), (0.2266, 0.4444), (0.1105, 0.4585), (0.0600, 0.7858)], load="ci"),
    _row("VI", "CC", "CC", [(0.2950, 0.2664), (0.1864, 0.4774), (0.1114, 0.4859), (0.0598, 0.7885)], load="cc"),
    _row("VI", "CP", "CP", [(0.2212, 0.2671), (0.1858, 0.4214), (0.1028, 0.4721), (0.0582, 0.7916)], load="cp"),
    _row("VI", "motor at 41", "Dynamic",
         [(0.3120, 0.2682), (0.2274, 0.4436), (0.1288, 0.4582), (0.0639, 0.7856)], motor=True),
)

#: Table VII: outage of each NETS-NYPS tie (700 MW dispatch, then the outage).
TABLE_VII = (
    _row("VII", "outage 8-9", "60-61",
         [(0.2824, 0.2727), (0.1829, 0.4065), (0.1050, 0.4555), (0.0600, 0.7851)], outage="8-9"),
    _row("VII", "outage 1-2:1", "53-54",
         [(0.2784, 0.2709), (0.2060, 0.4091), (0.1076, 0.4539), (0.0601, 0.7848)], outage="1-2:1"),
    _row("VII", "outage 1-27", "27-53",
         [(0.3021, 0.2687), (0.2263, 0.4330), (0.1086, 0.4570), (0.0601, 0.7854)], outage="1-27"),
)

#: Every row, in the paper's order.
ALL_ROWS = TABLE_V + TABLE_VI + TABLE_VII

#: Table titles as the paper gives them.
TITLES = {"V": "different levels of power flow between NETS and NYPS",
          "VI": "different load characteristics",
          "VII": "different tie-line strengths (outage of a tie)"}
