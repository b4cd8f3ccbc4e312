"""The robustness sweep's summary and report: the criteria counted, the distributions, the worst cases, figures.

Everything here is read from the sweep document that ``interarea.sweep.engine.run_sweep``
returns (and ``interarea robustness --json`` writes): nothing is recomputed from the
model, and nothing is shown that the document does not hold. :func:`summarize` counts the
criteria of issue 14 over the document; :func:`write_report` writes ``report.md`` and the
PNG figures beside it.
"""

# matplotlib: imported inside _pyplot, for start-up time (a sweep that writes no report,
# and the workers, never load it).
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from interarea.core.fileio import write_atomic

#: Modes 1-3 must reach this closed-loop damping ratio (L1).
ZETA_MIN = 0.10
#: No 0.1-2 Hz mode may lose more than this of its open-loop damping ratio (L3).
MAX_DAMPING_LOSS = 0.01
#: A fault must settle within this time after the clearing, with control (F2), s.
SETTLE_WITHIN_S = 15.0
#: No device may sit at a limit longer than this in one stretch after the first 5 s (F4), s.
MAX_STRETCH_AT_LIMIT_S = 3.0
#: L4 compares two eigenvalue computations of the same unstable mode; a real part the controllers
#: leave where it was comes out equal only to rounding, so "larger" means larger by more than this (1/s).
REAL_PART_ROUNDING = 1e-9
#: How many worst points and faults the report lists.
WORST_N = 10
#: Rows of the criteria figure at most (report.md lists every one).
FIGURE_MAX_ROWS = 60

POINT_CLASSES = ("no_power_flow", "open_loop_unstable", "evaluated")
#: The sets of the design/validation split (sweep/split.py), when the points carry one.
POINT_SETS = ("design", "validation")
FAULT_CLASSES = ("no_power_flow", "open_loop_loses_synchronism", "control_loses_synchronism", "evaluated")
#: Faults the open loop survives in synchronism: the ones the F criteria judge.
FAULTS_JUDGED = ("control_loses_synchronism", "evaluated")

FIGURE_DAMPING = "damping_by_mode.png"
FIGURE_SETTLING = "settling.png"
FIGURE_BREAKS = "criteria_breaks.png"


# --- the criteria ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Criterion:
    """One criterion of issue 14: to which items it applies, and whether an item meets it.

    ``verdict(item)`` returns (True, why) or (False, why) with ``why`` the value that decided it
    in words, or (None, why) when the document does not hold what the criterion needs.
    """

    id: str
    scope: str                     # "points" | "faults"
    text: str
    goal: float | None             # the share to reach; None: issue 14 gives none
    applies: Callable[[dict], bool]
    verdict: Callable[[dict], tuple[bool | None, str]]


def _mode(point: dict, number: int) -> dict | None:
    return next((m for m in point.get("modes") or [] if m.get("number") == number), None)


def _l1(point: dict) -> tuple[bool | None, str]:
    worst = least_damped_1_3(point)
    if worst is None:
        missing = [n for n in (1, 2, 3) if (_mode(point, n) or {}).get("damping_ratio") is None]
        return None, f"mode {missing[0]} not tracked"
    number, zeta = worst
    return zeta >= ZETA_MIN, f"mode {number} ζ {zeta:.4f}"


def _l2(point: dict) -> tuple[bool | None, str]:
    stable, sampled = point.get("stable"), point.get("sampled_stable")
    if stable is False:
        return False, f"unstable (largest real part {_fmt(point.get('closed_loop_max_real'), '.4g')} 1/s)"
    if sampled is False:
        return False, f"unstable sampled (largest |z| {_fmt(point.get('sampled_max_abs_z'), '.6f')})"
    if stable is None or sampled is None:
        return None, "stability not computed"
    return True, "stable, also sampled"


def _largest_loss_mode(point: dict) -> dict | None:
    """The 0.1-2 Hz mode (inter-area or other) that loses the most damping, from the document's modes."""
    modes = [m for m in (point.get("modes") or []) + (point.get("other_modes") or [])
             if m.get("damping_ratio") is not None and m.get("open_loop_damping_ratio") is not None]
    return max(modes, key=lambda m: m["open_loop_damping_ratio"] - m["damping_ratio"], default=None)


def _l3(point: dict) -> tuple[bool | None, str]:
    loss = point.get("max_damping_loss")
    if loss is None:
        return None, "damping loss not computed"
    why = f"loses {loss:.4f} of ζ"
    m = _largest_loss_mode(point)
    if m is not None and math.isclose(m["open_loop_damping_ratio"] - m["damping_ratio"], loss, abs_tol=1e-12):
        why += f" ({m['freq_hz']:.3f} Hz: {m['open_loop_damping_ratio']:.4f} → {m['damping_ratio']:.4f})"
    return loss <= MAX_DAMPING_LOSS, why


def _l4(point: dict) -> tuple[bool | None, str]:
    before, after = point.get("open_loop_max_real"), point.get("closed_loop_max_real")
    if before is None or after is None:
        return None, "closed-loop eigenvalues not computed"
    return after <= before + REAL_PART_ROUNDING, f"largest real part {before:.4g} → {after:.4g} 1/s"


def _f1(fault: dict) -> tuple[bool | None, str]:
    if fault["class"] == "control_loses_synchronism":
        return False, "loses synchronism with control"
    return True, "survived with control"


def _f2(fault: dict) -> tuple[bool | None, str]:
    t = (fault.get("settling_s") or {}).get("with")
    if t is None:
        return False, "not settled within the run"
    return t <= SETTLE_WITHIN_S, f"settles in {t:.1f} s"


def _f3(fault: dict) -> tuple[bool | None, str]:
    worse = fault.get("worse_than_open_loop")
    if worse is None:
        return None, "oscillation at 15 s not computed"
    osc = fault.get("oscillation_at_15s") or {}
    why = (f"at 15 s: {_fmt(osc.get('with'), '.3f')} with, {_fmt(osc.get('without'), '.3f')} without control"
           " (of the peak without control)")
    return not worse, why


def _f4(fault: dict) -> tuple[bool | None, str]:
    stretches = fault.get("device_longest_at_limit_after_5s")
    if not stretches:
        return None, "time at the limits not computed"
    device, longest = max(stretches.items(), key=lambda kv: kv[1])
    return longest <= MAX_STRETCH_AT_LIMIT_S, f"{device} at a limit {longest:.1f} s in a row after 5 s"


def _evaluated(item: dict) -> bool:
    return item["class"] == "evaluated"


def _open_loop_unstable(item: dict) -> bool:
    return item["class"] == "open_loop_unstable"


def _fault_judged(item: dict) -> bool:
    return item["class"] in FAULTS_JUDGED


CRITERIA: tuple[Criterion, ...] = (
    Criterion("L1", "points", f"modes 1–3 ζ ≥ {ZETA_MIN:.2f}", 0.95, _evaluated, _l1),
    Criterion("L2", "points", "closed loop stable, continuous and sampled at the co-simulation step", 1.0,
              _evaluated, _l2),
    Criterion("L3", "points", f"no 0.1–2 Hz mode loses more than {MAX_DAMPING_LOSS:.2f} of its open-loop ζ", None,
              _evaluated, _l3),
    Criterion("L4", "points", "open loop unstable: the controllers do not make the largest real part larger", None,
              _open_loop_unstable, _l4),
    Criterion("F1", "faults", "survived with control", None, _fault_judged, _f1),
    Criterion("F2", "faults", f"settles (0.15–1.5 Hz, 2 % band) within {SETTLE_WITHIN_S:g} s of the clearing, "
              "with control", 0.90, _fault_judged, _f2),
    Criterion("F3", "faults", "control does not leave a larger oscillation at 15 s than no control", None,
              _fault_judged, _f3),
    Criterion("F4", "faults", f"no device at a limit more than {MAX_STRETCH_AT_LIMIT_S:g} s in a row after the "
              "first 5 s", None, _fault_judged, _f4),
)


# --- the summary -----------------------------------------------------------------------------

def _check_doc(doc: dict) -> None:
    if doc.get("format") != "interarea-robustness":
        raise ValueError(f"not a robustness sweep document (format {doc.get('format')!r})")
    for scope, classes in (("points", POINT_CLASSES), ("faults", FAULT_CLASSES)):
        for item in doc.get(scope) or []:
            if item.get("class") not in classes:
                raise ValueError(f"{scope[:-1]} {item.get('name')!r}: unknown class {item.get('class')!r}")


def least_damped_1_3(point: dict) -> tuple[int, float] | None:
    """(mode number, ζ) of the least damped of modes 1-3; None when one of them is not in the document."""
    zetas = [(n, (_mode(point, n) or {}).get("damping_ratio")) for n in (1, 2, 3)]
    if any(z is None for _, z in zetas):
        return None
    return min(zetas, key=lambda nz: nz[1])


def _stats(values: list[float]) -> dict:
    """min, 5th percentile and median (numpy's default linear interpolation); None for no values."""
    if not values:
        return {"min": None, "p5": None, "median": None}
    v = np.asarray(values, dtype=float)
    return {"min": float(v.min()), "p5": float(np.percentile(v, 5)), "median": float(np.median(v))}


def _damping_distributions(points: list[dict]) -> list[dict]:
    out = []
    for number in (1, 2, 3, 4):
        closed, opened = [], []
        for p in points:
            m = _mode(p, number)
            if m is not None and m.get("damping_ratio") is not None:
                closed.append(m["damping_ratio"])
            if m is not None and m.get("open_loop_damping_ratio") is not None:
                opened.append(m["open_loop_damping_ratio"])
        out.append({"mode": number, "points": len(closed), "below_zeta_min": sum(z < ZETA_MIN for z in closed),
                    "closed_loop": _stats(closed), "open_loop": _stats(opened)})
    return out


def _count_criterion(c: Criterion, items: list[dict]) -> tuple[dict, dict[str, str]]:
    """The counts of one criterion over ``items``, and name -> why for the items that break it."""
    applies = meets = not_judged = 0
    breaks: dict[str, str] = {}
    for item in items:
        if not c.applies(item):
            continue
        applies += 1
        ok, why = c.verdict(item)
        if ok is None:
            not_judged += 1
        elif ok:
            meets += 1
        else:
            breaks[item["name"]] = why
    share = meets / applies if applies else None
    row = {"id": c.id, "scope": c.scope, "text": c.text, "goal": c.goal, "applies": applies, "meets": meets,
           "breaks": len(breaks), "not_judged": not_judged, "share": share,
           "goal_met": None if c.goal is None or share is None else share >= c.goal}
    return row, breaks


def _breaking(items: list[dict], broken: dict[str, dict[str, str]], fields: tuple[str, ...]) -> list[dict]:
    """The items that break at least one criterion, in the document's order, with what they break."""
    out = []
    for item in items:
        what = {cid: why[item["name"]] for cid, why in broken.items() if item["name"] in why}
        if what:
            out.append({**{k: item.get(k) for k in ("name", *fields)}, "breaks": what})
    return out


def _kind(p: dict) -> str | None:
    """The point's kind, and its set of the split when it has one (``outage, validation``)."""
    return f"{p.get('kind')}, {p['set']}" if p.get("set") else p.get("kind")


def _worst_points(evaluated: list[dict]) -> tuple[list[dict], list[dict]]:
    by_margin = []
    for p in evaluated:
        worst = least_damped_1_3(p)
        if worst is not None:
            by_margin.append({"name": p["name"], "kind": _kind(p), "mode": worst[0],
                              "damping_ratio": worst[1], "margin": worst[1] - ZETA_MIN})
    by_margin.sort(key=lambda r: r["margin"])          # stable: ties keep the document's order
    by_loss = []
    for p in evaluated:
        if p.get("max_damping_loss") is not None:
            m = _largest_loss_mode(p)
            by_loss.append({"name": p["name"], "kind": _kind(p), "max_damping_loss": p["max_damping_loss"],
                            "freq_hz": None if m is None else m.get("freq_hz")})
    by_loss.sort(key=lambda r: -r["max_damping_loss"])
    return by_margin[:WORST_N], by_loss[:WORST_N]


def _worst_faults(judged: list[dict]) -> tuple[list[dict], list[dict]]:
    def settling(f):
        s = f.get("settling_s") or {}
        return s.get("with"), s.get("without")

    by_settling = [{"name": f["name"], "class": f["class"], "settling_with": settling(f)[0],
                    "settling_without": settling(f)[1]} for f in judged]
    # Losing synchronism first, then not settled within the run, then the slowest.
    by_settling.sort(key=lambda r: (r["class"] != "control_loses_synchronism", r["settling_with"] is not None,
                                    -(r["settling_with"] or 0.0)))
    by_osc = []
    for f in judged:
        osc = f.get("oscillation_at_15s") or {}
        if osc.get("with") is not None:
            by_osc.append({"name": f["name"], "oscillation_with": osc["with"],
                           "oscillation_without": osc.get("without"),
                           "worse_than_open_loop": f.get("worse_than_open_loop")})
    by_osc.sort(key=lambda r: -r["oscillation_with"])
    return by_settling[:WORST_N], by_osc[:WORST_N]


def summarize(doc: dict) -> dict:
    """Count the criteria of issue 14 over a sweep document, with the distributions and the worst cases.

    Parameters
    ----------
    doc : dict
        The sweep document (``format`` ``"interarea-robustness"``): ``points`` and ``faults``
        results as ``interarea.sweep.engine.run_sweep`` returns them.

    Returns
    -------
    dict
        JSON-ready: ``points`` and ``faults`` (count per class and in all), ``criteria`` (per
        criterion L1-L4, F1-F4: ``applies``, ``meets``, ``breaks``, ``not_judged`` -- the document
        lacks a value the criterion needs --, ``share``, ``goal``, ``goal_met``), ``damping`` (per
        mode 1-4 over the evaluated points: min, 5th percentile and median of the closed- and
        open-loop damping ratio), ``worst_points_damping`` (the least damped of modes 1-3 against
        0.10), ``worst_points_loss`` (the largest damping loss), ``worst_faults_settling`` (by the
        settling time with control; losing synchronism and not settling first),
        ``worst_faults_oscillation`` (by the oscillation left at 15 s with control), 10 each;
        ``breaking_points`` and ``breaking_faults`` (every item that breaks a criterion, with what
        it breaks, in the document's order) and ``ros_sample``.

    Raises
    ------
    ValueError
        ``doc`` is not a sweep document, or an item has a class the format does not know.
    """
    _check_doc(doc)
    points, faults = list(doc.get("points") or []), list(doc.get("faults") or [])
    criteria, broken = [], {"points": {}, "faults": {}}
    sets = [name for name in POINT_SETS if any(p.get("set") == name for p in points)]
    for c in CRITERIA:
        row, breaks = _count_criterion(c, points if c.scope == "points" else faults)
        if c.scope == "points" and sets:
            # per set of the design/validation split (sweep/split.py); the goal is judged on the
            # validation set, the points no optimizer saw
            row["by_set"] = {name: _count_criterion(c, [p for p in points if p.get("set") == name])[0]
                             for name in sets}
            if "validation" in row["by_set"]:
                row["goal_met"] = row["by_set"]["validation"]["goal_met"]
        criteria.append(row)
        broken[c.scope][c.id] = breaks
    evaluated = [p for p in points if _evaluated(p)]
    judged = [f for f in faults if _fault_judged(f)]
    worst_damping, worst_loss = _worst_points(evaluated)
    worst_settling, worst_osc = _worst_faults(judged)
    ros = list(doc.get("ros_sample") or [])
    return {
        "points": {"total": len(points), **{k: sum(p["class"] == k for p in points) for k in POINT_CLASSES}},
        "faults": {"total": len(faults), **{k: sum(f["class"] == k for f in faults) for k in FAULT_CLASSES}},
        "criteria": criteria,
        "damping": _damping_distributions(evaluated),
        "worst_points_damping": worst_damping,
        "worst_points_loss": worst_loss,
        "worst_faults_settling": worst_settling,
        "worst_faults_oscillation": worst_osc,
        "breaking_points": _breaking(points, broken["points"], ("kind", "class")),
        "breaking_faults": _breaking(faults, broken["faults"], ("class", "bus", "open", "tie_flow_mw")),
        "ros_sample": {"runs": len(ros), "agree": sum(bool(r.get("agrees")) for r in ros)},
    }


# --- the figures -----------------------------------------------------------------------------

def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_damping(points: list[dict], path: Path) -> Path | None:
    """Box plots of the damping ratio of modes 1-4 over the evaluated points, open and closed loop.

    Boxes: quartiles; whiskers: 5th and 95th percentiles; dots beyond them: every other point.
    None (no figure) when no evaluated point has a mode.
    """
    evaluated = [p for p in points if _evaluated(p)]
    closed = [[m["damping_ratio"] for p in evaluated if (m := _mode(p, n)) and m.get("damping_ratio") is not None]
              for n in (1, 2, 3, 4)]
    opened = [[m["open_loop_damping_ratio"] for p in evaluated
               if (m := _mode(p, n)) and m.get("open_loop_damping_ratio") is not None] for n in (1, 2, 3, 4)]
    if not any(closed):
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for data, offset, color, label in ((opened, -0.18, "0.6", "open loop"), (closed, 0.18, "tab:blue",
                                                                                "with control")):
        pos = [n + offset for n, d in zip((1, 2, 3, 4), data) if d]
        kept = [d for d in data if d]
        if kept:
            bp = ax.boxplot(kept, positions=pos, widths=0.3, whis=(5, 95), patch_artist=True,
                            flierprops=dict(marker=".", markersize=4, markeredgecolor=color))
            for box in bp["boxes"]:
                box.set(facecolor=color, alpha=0.55)
            ax.plot([], [], "s", color=color, alpha=0.55, label=label)
    ax.axhline(ZETA_MIN, color="tab:red", ls="--", lw=1, label=f"ζ = {ZETA_MIN:.2f} (modes 1–3)")
    ax.set_xticks([1, 2, 3, 4], [f"mode {n}\n({len(c)} points)" for n, c in zip((1, 2, 3, 4), closed)])
    ax.set_ylabel("damping ratio ζ")
    ax.set_title("Inter-area modes over the evaluated points (whiskers: 5th–95th percentile)", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_settling(faults: list[dict], path: Path, run_s: float | None) -> Path | None:
    """Settling time with control against without, per fault the open loop survives; 15 s lines.

    A run that does not settle within its length is drawn on the far edge, at the tick
    "not settled". None (no figure) when no fault is judged.
    """
    judged = [f for f in faults if _fault_judged(f)]
    if not judged:
        return None
    values = [v for f in judged for v in (f.get("settling_s") or {}).values() if v is not None]
    longest = max([run_s or 0.0, SETTLE_WITHIN_S, *values])
    edge = longest * 1.12
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.6, 5.2))
    groups: dict[str, list] = {}
    for f in judged:
        s = f.get("settling_s") or {}
        x, y = s.get("without"), s.get("with")
        key = ("loses synchronism with control" if f["class"] == "control_loses_synchronism" else
               "not settled with control" if y is None else "settled with control")
        groups.setdefault(key, []).append((edge if x is None else x, edge if y is None else y))
    style = {"settled with control": dict(marker="o", color="tab:blue"),
             "not settled with control": dict(marker="o", mfc="none", color="tab:orange"),
             "loses synchronism with control": dict(marker="x", color="tab:red")}
    for key in style:
        if key in groups:
            xs, ys = zip(*groups[key])
            ax.plot(xs, ys, ls="none", markersize=5, label=f"{key} ({len(xs)})", **style[key])
    ax.plot([0, longest], [0, longest], color="0.7", lw=0.8, zorder=0)
    ax.axhline(SETTLE_WITHIN_S, color="tab:red", ls="--", lw=1)
    ax.axvline(SETTLE_WITHIN_S, color="0.4", ls=":", lw=1)
    ticks = [t for t in range(0, int(longest) + 1, 5)]
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_ticks([*ticks, edge], [*(str(t) for t in ticks), "not\nsettled"])
    ax.set_xlim(0, edge * 1.03)
    ax.set_ylim(0, edge * 1.03)
    ax.set_xlabel("settling without control (s after the clearing)")
    ax.set_ylabel("settling with control (s after the clearing)")
    ax.set_title(f"Faults: 0.15–1.5 Hz oscillation into its 2 % band (lines at {SETTLE_WITHIN_S:g} s)",
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_breaks(summary: dict, path: Path) -> Path | None:
    """The points and faults that break a criterion, as a table: one row each, a filled cell per criterion broken.

    At most ``FIGURE_MAX_ROWS`` rows (those breaking the most criteria); None when nothing breaks one.
    """
    rows = summary["breaking_points"] + summary["breaking_faults"]
    if not rows:
        return None
    ids = [c["id"] for c in summary["criteria"]]
    order = sorted(range(len(rows)), key=lambda i: -len(rows[i]["breaks"]))[:FIGURE_MAX_ROWS]
    shown = [rows[i] for i in sorted(order)]
    grid = np.array([[cid in r["breaks"] for cid in ids] for r in shown], dtype=float)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 1.2 + 0.22 * len(shown)))
    ax.imshow(grid, cmap="Reds", vmin=0, vmax=1.4, aspect="auto", interpolation="nearest")
    ax.set_xticks(range(len(ids)), ids)
    ax.xaxis.tick_top()
    ax.set_yticks(range(len(shown)), [r["name"] for r in shown], fontsize=7)
    ax.set_xticks(np.arange(-0.5, len(ids)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(shown)), minor=True)
    ax.grid(which="minor", color="white", lw=1)
    ax.tick_params(which="minor", length=0)
    more = f" ({len(shown)} of {len(rows)}, those breaking the most; report.md lists all)" \
        if len(shown) < len(rows) else ""
    ax.set_title(f"Points and faults that break a criterion{more}", fontsize=9, pad=18)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


# --- the Markdown report ---------------------------------------------------------------------

def _fmt(value, spec: str = ".4f", none: str = "—") -> str:
    return none if value is None else format(value, spec)


def _cell(value) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return lines + [""]


def _where_point(p: dict) -> str:
    parts = [f"{_fmt(p.get('tie_flow_mw'), '.0f')} MW", (p.get("load_model") or "").upper() or "case loads"]
    if p.get("motor"):
        parts.append("motor")
    if p.get("outages"):
        parts.append("out " + ", ".join(p["outages"]))
    return ", ".join(parts)


def _where_fault(f: dict) -> str:
    parts = [f"{_fmt(f.get('tie_flow_mw'), '.0f')} MW", f"bus {f.get('bus')}",
             f"{_fmt(None if f.get('duration_s') is None else 1000 * f['duration_s'], '.0f')} ms",
             "open " + ", ".join(f.get("open") or [])]
    if f.get("load_model"):
        parts.append(f["load_model"].upper())
    if f.get("outages"):
        parts.append("out " + ", ".join(f["outages"]))
    return ", ".join(parts)


def _share(row: dict) -> str:
    return "—" if row["share"] is None else f"{100 * row['share']:.1f} %"


def _goal(row: dict) -> str:
    if row["goal"] is None:
        return "—"
    verdict = "" if row["goal_met"] is None else (" met" if row["goal_met"] else " **not met**")
    return f"{100 * row['goal']:.0f} %{verdict}"


def _header_section(doc: dict) -> list[str]:
    ctl = doc.get("controllers") or {}
    lines = ["# Robustness over the scenario space", "",
             "Written by `interarea robustness` from its sweep document (the JSON beside this file); every "
             "number here is read from it.", "",
             f"* Controller file: `{ctl.get('path')}` (sha256 `{ctl.get('sha256')}`"
             + (", the placeholder controllers" if ctl.get("placeholder") else "") + ")",
             f"* {len(doc.get('points') or [])} points and {len(doc.get('faults') or [])} faults, "
             f"{doc.get('workers')} worker(s), {_fmt(doc.get('seconds'), '.0f')} s wall time"
             + (f", {doc['cached']} item(s) from the cache" if doc.get("cached") else ""), ""]
    options = doc.get("options") or {}
    if options:
        lines += ["The options of the space:", ""]
        lines += _table(["option", "value"], [[f"`{k}`", _option_text(v)] for k, v in options.items()])
    return lines


def _option_text(value) -> str:
    if isinstance(value, list):
        return ", ".join(str(v) for v in value) if value else "—"
    return "—" if value is None else str(value)


def _classes_section(s: dict) -> list[str]:
    p, f = s["points"], s["faults"]
    return ["## Classes", ""] + _table(
        ["points", "count", "faults", "count"],
        [["no power flow", p["no_power_flow"], "no power flow", f["no_power_flow"]],
         ["open loop unstable", p["open_loop_unstable"], "open loop loses synchronism",
          f["open_loop_loses_synchronism"]],
         ["evaluated", p["evaluated"], "control loses synchronism", f["control_loses_synchronism"]],
         ["", "", "evaluated", f["evaluated"]],
         ["**all**", p["total"], "**all**", f["total"]]])


def _set_cell(c: dict, name: str) -> str:
    """A criterion's count over one set of the split: blank for the fault criteria (no split)."""
    if "by_set" not in c:
        return ""
    b = c["by_set"].get(name)
    return f"{b['meets']} of {b['applies']} ({_share(b)})" if b and b["applies"] else "—"


def _criteria_section(s: dict) -> list[str]:
    split = any("by_set" in x for x in s["criteria"])
    rows = []
    for c in s["criteria"]:
        scope = ("evaluated points" if c["id"] in ("L1", "L2", "L3") else "points with an unstable open loop"
                 if c["id"] == "L4" else "faults the open loop survives")
        judged = f" ({c['not_judged']} not judged: a value missing)" if c["not_judged"] else ""
        per_set = [_set_cell(c, name) for name in POINT_SETS] if split else []
        rows.append([c["id"], c["text"], f"{c['applies']} {scope}", f"{c['meets']}{judged}", c["breaks"],
                     _share(c), *per_set, _goal(c)])
    intro = ("Issue 14's criteria, each counted over the items it applies to; the linear ones also per "
             "set of the design/validation split (docs/robustness.md), the goal judged on the validation "
             "set:" if split else "Issue 14's criteria, each counted over the items it applies to:")
    head = ["", "criterion", "applies to", "meet it", "break it", "share"]
    head += ["design set", "validation set"] if split else []
    return ["## Criteria", "", intro, ""] + _table(head + ["goal"], rows)


def _damping_section(s: dict, figure: Path | None) -> list[str]:
    rows = [[d["mode"], d["points"], d["below_zeta_min"], *(_fmt(d["closed_loop"][k]) for k in ("min", "p5", "median")),
             *(_fmt(d["open_loop"][k]) for k in ("min", "p5", "median"))] for d in s["damping"]]
    lines = ["## Damping ratio per mode", "",
             "Over the evaluated points; modes numbered by open-loop frequency and followed into the closed loop "
             "(5th percentile: numpy's linear interpolation).", ""]
    lines += _table(["mode", "points", f"ζ < {ZETA_MIN:.2f}", "min", "5th pct", "median", "open loop: min",
                     "5th pct", "median"], rows)
    if figure:
        lines += [f"![Damping ratio of modes 1-4 over the evaluated points]({figure.name})", ""]
    return lines


def _worst_points_section(s: dict) -> list[str]:
    lines = [f"## The {WORST_N} worst points", "", f"Least damped of modes 1–3, against ζ = {ZETA_MIN:.2f}:", ""]
    lines += _table(["point", "kind", "mode", "ζ", f"ζ − {ZETA_MIN:.2f}"],
                    [[r["name"], r["kind"], r["mode"], _fmt(r["damping_ratio"]), _fmt(r["margin"], "+.4f")]
                     for r in s["worst_points_damping"]])
    lines += ["Largest loss of damping ratio, open loop minus closed loop, over the 0.1–2 Hz modes:", ""]
    lines += _table(["point", "kind", "loss", "mode (Hz)"],
                    [[r["name"], r["kind"], _fmt(r["max_damping_loss"]), _fmt(r["freq_hz"], ".3f")]
                     for r in s["worst_points_loss"]])
    return lines


def _worst_faults_section(s: dict, figure: Path | None) -> list[str]:
    lines = [f"## The {WORST_N} worst faults", ""]
    if figure:
        lines += [f"![Settling time with control against without, per fault]({figure.name})", ""]
    if not s["worst_faults_settling"]:
        return lines + ["No fault that the open loop survives.", ""]
    lines += ["Slowest to settle with control (s after the clearing; — : not within the run):", ""]
    lines += _table(["fault", "class", "with control", "without"],
                    [[r["name"], r["class"].replace("_", " "), _fmt(r["settling_with"], ".1f"),
                      _fmt(r["settling_without"], ".1f")] for r in s["worst_faults_settling"]])
    lines += ["Largest oscillation left 15 s after the clearing with control (relative to its peak without "
              "control):", ""]
    lines += _table(["fault", "with control", "without", "worse than no control"],
                    [[r["name"], _fmt(r["oscillation_with"], ".3f"), _fmt(r["oscillation_without"], ".3f"),
                      {True: "yes", False: "no", None: "—"}[r["worse_than_open_loop"]]]
                     for r in s["worst_faults_oscillation"]])
    return lines


def _ros_section(doc: dict, s: dict) -> list[str]:
    runs = doc.get("ros_sample") or []
    if not runs:
        return []
    lines = ["## Through the ROS 2 nodes", "",
             f"{s['ros_sample']['runs']} faults run again through the ROS 2 nodes in lockstep and compared "
             f"with their in-process runs: {s['ros_sample']['agree']} of {s['ros_sample']['runs']} agree.", ""]
    return lines + _table(["fault", "largest difference", "agrees"],
                          [[r.get("name"), _fmt(r.get("max_abs_difference"), ".3g"),
                            "yes" if r.get("agrees") else "**no**"] for r in runs])


def _breaks_section(doc: dict, s: dict, figure: Path | None) -> list[str]:
    lines = ["## What breaks a criterion", ""]
    if not s["breaking_points"] and not s["breaking_faults"]:
        return lines + ["Every point and fault meets every criterion that applies to it.", ""]
    if figure:
        lines += [f"![The points and faults that break a criterion]({figure.name})", ""]
    by_name = {p["name"]: p for p in doc.get("points") or []}
    if s["breaking_points"]:
        lines += [f"{len(s['breaking_points'])} points:", ""]
        lines += _table(["point", "kind", "operating point", "breaks"],
                        [[r["name"], r["kind"], _where_point(by_name[r["name"]]),
                          "; ".join(f"{cid}: {why}" for cid, why in r["breaks"].items())]
                         for r in s["breaking_points"]])
    fault_by_name = {f["name"]: f for f in doc.get("faults") or []}
    if s["breaking_faults"]:
        lines += [f"{len(s['breaking_faults'])} faults:", ""]
        lines += _table(["fault", "fault and clearing", "breaks"],
                        [[r["name"], _where_fault(fault_by_name[r["name"]]),
                          "; ".join(f"{cid}: {why}" for cid, why in r["breaks"].items())]
                         for r in s["breaking_faults"]])
    return lines


def _not_evaluated_section(doc: dict) -> list[str]:
    points, faults = doc.get("points") or [], doc.get("faults") or []
    lines = []
    no_pf = [p for p in points if p["class"] == "no_power_flow"]
    if no_pf:
        lines += ["## Points without a power flow", ""]
        lines += _table(["point", "operating point", "cause", "reason"],
                        [[p["name"], _where_point(p), p.get("cause") or "—", p.get("reason") or "—"]
                         for p in no_pf])
    unstable = [p for p in points if p["class"] == "open_loop_unstable"]
    if unstable:
        lines += ["## Points whose open loop is unstable", ""]
        rows = []
        for p in unstable:
            u = p.get("unstable") or {}
            eig = u.get("eigenvalue")
            ok, why = _l4(p)
            rows.append([p["name"], _where_point(p),
                         "—" if eig is None else f"{eig[0]:.4g} {'+' if eig[1] >= 0 else '−'} {abs(eig[1]):.4g}j",
                         ", ".join(u.get("states") or []) or "—",
                         f"{'meets' if ok else 'breaks' if ok is False else 'not judged'} L4: {why}"])
        lines += _table(["point", "operating point", "eigenvalue (1/s)", "states taking part most", "with control"],
                        rows)
    for cls, title in (("open_loop_loses_synchronism", "Faults the open loop does not survive"),
                       ("no_power_flow", "Faults without a power flow")):
        chosen = [f for f in faults if f["class"] == cls]
        if chosen:
            lines += [f"## {title}", ""]
            lines += _table(["fault", "fault and clearing", "reason"],
                            [[f["name"], _where_fault(f), f.get("reason") or "—"] for f in chosen])
    return lines


def _delay_section(doc: dict) -> list[str]:
    """The points' sampled loops with a transport delay on every link (``--delay``), per set."""
    pts = [p for p in doc.get("points") or [] if p.get("delayed") and p.get("class") == "evaluated"]
    if not pts:
        return []
    d = pts[0]["delayed"]
    rows = []
    for name in (*POINT_SETS, None):
        chosen = [p for p in pts if name is None or p.get("set") == name]
        if not chosen:
            continue
        stable = [p for p in chosen if p["delayed"]["stable"]]
        damped = [p for p in stable if all(z >= ZETA_MIN for z in p["delayed"]["modes_zeta"])]
        rows.append([name or "all", len(chosen), len(stable), len(damped)])
    return [f"## With {d['link_delay_s'] * 1e3:g} ms on every link", "",
            f"Each evaluated point's loop sampled at the step with that transport delay on every measurement and "
            f"command link ({d['steps_each_way']} step(s) each way; design/robustness/delay.py), modes 1-3 followed "
            f"from the undelayed loop:", ""] + _table(
        ["set", "evaluated points", "stable", f"modes 1–3 ζ ≥ {ZETA_MIN:g}"], rows)


def _notes_section(doc: dict) -> list[str]:
    """What the computation noted about a point (``notes``) or a controlled run (``link_faults``)."""
    rows = [[p["name"], "; ".join(p["notes"])] for p in doc.get("points") or [] if p.get("notes")]
    rows += [[f["name"], "; ".join(f["link_faults"])] for f in doc.get("faults") or [] if f.get("link_faults")]
    if not rows:
        return []
    return ["## Notes of the computation", ""] + _table(["point or fault", "note"], rows)


def report_markdown(doc: dict, summary: dict, figures: dict[str, Path | None]) -> str:
    """The report's Markdown text, the figures linked by file name (they sit beside it)."""
    lines = _header_section(doc)
    lines += _classes_section(summary)
    lines += _criteria_section(summary)
    if doc.get("points"):
        lines += _damping_section(summary, figures.get(FIGURE_DAMPING))
        lines += _worst_points_section(summary)
    if doc.get("faults"):
        lines += _worst_faults_section(summary, figures.get(FIGURE_SETTLING))
    lines += _ros_section(doc, summary)
    lines += _breaks_section(doc, summary, figures.get(FIGURE_BREAKS))
    lines += _not_evaluated_section(doc)
    lines += _delay_section(doc)
    lines += _notes_section(doc)
    return "\n".join(lines).rstrip("\n") + "\n"


def write_report(doc: dict, out_dir: str | Path) -> list[Path]:
    """Write ``report.md`` and its PNG figures into ``out_dir``.

    Parameters
    ----------
    doc : dict
        The sweep document.
    out_dir : str or Path
        Folder of the report (created when missing).

    Returns
    -------
    list of Path
        ``report.md`` first, then the figures written: the damping ratio per mode
        (``damping_by_mode.png``, when a point was evaluated), settling with against without
        control (``settling.png``, when a fault was judged) and the items that break a criterion
        (``criteria_breaks.png``, when one does).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(doc)
    points, faults = doc.get("points") or [], doc.get("faults") or []
    figures = {
        FIGURE_DAMPING: plot_damping(points, out / FIGURE_DAMPING),
        FIGURE_SETTLING: plot_settling(faults, out / FIGURE_SETTLING, (doc.get("options") or {}).get("run_s")),
        FIGURE_BREAKS: plot_breaks(summary, out / FIGURE_BREAKS),
    }
    for name, written in figures.items():
        if written is None:
            (out / name).unlink(missing_ok=True)      # not a figure of this sweep: a stale one would mislead
    report = write_atomic(out / "report.md", report_markdown(doc, summary, figures))
    return [report, *(p for p in figures.values() if p is not None)]


def split_markdown(doc: dict, heading: str = "##") -> str:
    """The linear criteria on the design set and on the validation set, side by side (issue 14: the
    design report shows both): a Markdown section, from a sweep document whose points carry their set.

    Parameters
    ----------
    doc : dict
        A sweep document (:func:`summarize` takes it) over the default linear space.
    heading : str
        The heading level of the section.
    """
    s = summarize(doc)
    rows = []
    for c in s["criteria"]:
        if c["scope"] != "points":
            continue
        by_set = c.get("by_set") or {}
        rows.append([c["id"], c["text"], *(_set_cell(c, name) if name in by_set else "—" for name in POINT_SETS),
                     _goal(c)])
    counts = {name: sum(p.get("set") == name for p in doc.get("points") or []) for name in POINT_SETS}
    lines = [f"{heading} The design set and the validation set", "",
             f"The controllers over the linear space of `interarea robustness` (docs/robustness.md), "
             f"{counts['design']} points in the design set (the retuning's own points among them) and "
             f"{counts['validation']} in the validation set, which no optimizer sees "
             f"(split seed {(doc.get('options') or {}).get('split_seed')}); each criterion counted over "
             f"the points it applies to, the goal judged on the validation set:", ""]
    lines += _table(["", "criterion", "design set", "validation set", "goal"], rows)
    return "\n".join(lines).rstrip("\n") + "\n"
