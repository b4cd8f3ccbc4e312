"""The controller file: one versioned YAML file per design run, read by every node.

Format (``version: 1``)::

    format: interarea-controllers
    version: 1
    created: 2026-12-13T10:00:00Z        # ISO 8601 (a string or a YAML timestamp)
    provenance:                           # how it was made; free-form mapping, e.g.
      method: ...                         #   case_hash, fmu_hash, weights, gamma, orders
    controllers:
      csc:                                # one entry per device: csc, svc, cps
        input: line_50_51.P               # FMU output the controller measures (pu)
        output: csc.u_ss                  # FMU input it drives (must be <device>.u_ss)
        A: [[...], ...]                   # continuous-time SISO state space, n x n
        B: [[...], ...]                   # n x 1
        C: [[...]]                        # 1 x n
        D: [[...]]                        # 1 x 1
        input_bias: first                 # steady-state value subtracted from the input (pu),
                                          # or 'first' = the first finite sample received
        limits: {min: -0.1, max: 0.1}     # on the supplementary output, min <= 0 <= max
        sample_time: 0.01                 # s, the step it was meant for (a hint)
        made_by: "..."                    # what produced this entry
        fast_poles: refuse                # optional: refuse | warn | residualize, what to do with
                                          # poles the running step cannot represent (see discrete)

``n = 0`` (a static gain) is written ``A: []``, ``B: []``, ``C: []``.
The controller acts on the perturbation ``y - input_bias`` and its output is
the supplementary signal added to the device's reference; the device's own
limits are enforced inside the FMU.

:func:`load_controller_file` checks everything and raises
:class:`ControllerFileError` whose message has one line per problem, each
naming the file, the item and the value.
"""

# yaml: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import datetime as _dt
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from interarea.core.errors import UserError
from interarea.core.resources import committed_design_dir
from interarea.wire.topics import DEVICES, is_fmu_variable_name

FORMAT = "interarea-controllers"
VERSION = 1

_REQUIRED = ("input", "output", "A", "B", "C", "D", "input_bias", "limits", "sample_time", "made_by")
_OPTIONAL = ("fast_poles",)
FAST_POLE_POLICIES = ("refuse", "warn", "residualize")
_TOP_KEYS = {"format", "version", "created", "provenance", "controllers"}


class ControllerFileError(UserError):
    """A controller file that cannot be used; ``problems`` lists one line each."""

    def __init__(self, path, problems: list[str]):
        self.path = str(path)
        self.problems = list(problems)
        super().__init__("\n".join(f"{self.path}: {p}" for p in self.problems))


@dataclass(frozen=True)
class ControllerSpec:
    """One device's controller, as read from the file.

    Attributes
    ----------
    device : str
        ``csc``, ``svc`` or ``cps``.
    input, output : str
        FMU output measured and FMU input driven.
    A, B, C, D : numpy.ndarray
        Continuous-time state space, shapes (n, n), (n, 1), (1, n), (1, 1).
    input_bias : float or None
        Subtracted from the measurement; None means "the first finite sample".
    u_min, u_max : float
        Limits on the supplementary output.
    sample_time : float
        Step size the design intended, s.
    made_by : str
    fast_poles : str
        ``refuse`` (default), ``warn`` or ``residualize`` (see
        :mod:`interarea.controllers.discrete`).
    """

    device: str
    input: str
    output: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    input_bias: float | None
    u_min: float
    u_max: float
    sample_time: float
    made_by: str
    fast_poles: str = "refuse"

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def pole_warnings(self) -> list[str]:
        """One line per pole of the controller in the closed right half-plane.

        A damping controller is normally stable on its own (its output must not
        drift while the loop is open, e.g. when the device saturates or the link
        is lost); an unstable one can still stabilize a loop, so this warns and
        does not refuse. A pole counts as on the imaginary axis when
        ``|Re p| <= 1e-9 max(1, |p|)`` (rounding of the file's decimals).
        """
        if not self.order:
            return []
        out = []
        for p in np.linalg.eigvals(self.A):
            tol = 1e-9 * max(1.0, abs(p))
            where = f"controllers.{self.device}: pole {p.real:.4g}{p.imag:+.4g}j 1/s"
            if p.real > tol:
                out.append(f"{where} is unstable (real part > 0): the controller alone diverges when the "
                           f"loop is open (saturation, a lost link); check the loop with interarea evaluate")
            elif p.real >= -tol and p.imag >= 0:
                out.append(f"{where} lies on the imaginary axis (an integrator or an undamped resonance): "
                           f"its output drifts or rings when the loop is open")
        return out


@dataclass(frozen=True)
class ControllerFile:
    """A validated controller file.

    Attributes
    ----------
    path : str
    sha256 : str
        Hash of the file's bytes (recorded with every run).
    text : str
        The file as read (embedded in recordings so replay can rebuild it).
    created : str
    provenance : dict
    controllers : dict[str, ControllerSpec]
    """

    path: str
    sha256: str
    text: str
    created: str
    provenance: dict
    controllers: dict = field(default_factory=dict)

    @property
    def is_placeholder(self) -> bool:
        return "PLACEHOLDER" in str(self.provenance.get("method", "")).upper()

    def warnings(self) -> list[str]:
        """Doubtful but valid entries, one line each (see :meth:`ControllerSpec.pole_warnings`)."""
        return [f"{self.path}: {w}" for spec in self.controllers.values() for w in spec.pole_warnings()]

    def spec(self, device: str) -> ControllerSpec:
        """The entry of ``device``; UserError if the file has none."""
        if device not in self.controllers:
            raise ControllerFileError(self.path, [f"controllers: no entry for device {device!r} "
                                                  f"(the file has {', '.join(self.controllers) or 'none'})"])
        return self.controllers[device]


#: Names a controller option accepts besides a path: the committed design (the default) and the
#: shipped placeholder (only when asked for by this name).
COMMITTED_NAME = "committed"
PLACEHOLDER_NAME = "placeholder"


def committed_controller_file() -> Path:
    """The committed, verified design (``docs/design/controllers.yaml``), also from an installed wheel.

    See :func:`interarea.core.resources.committed_design_dir`.
    """

    path = committed_design_dir() / "controllers.yaml"
    if not path.is_file():
        raise ControllerFileError(path, ["the committed design is missing from this installation "
                                         "(give a controller file, or 'placeholder')"])
    return path


def placeholder_controller_file() -> Path:
    """The shipped placeholder file (washout + lead-lag per device; not a design)."""
    return Path(__file__).with_name("placeholder_controllers.yaml")


def default_controller_file() -> Path:
    """The controller file used when none is given: the committed design."""
    return committed_controller_file()


def resolve_controller_file(value: str | Path | None) -> Path:
    """The file a controller option names.

    Parameters
    ----------
    value : str, Path or None
        None or ``""``: the committed design (:func:`committed_controller_file`);
        ``committed`` or ``placeholder``: that shipped file by name; anything
        else: a path.

    Returns
    -------
    Path
    """
    if value is None or str(value) == "" or str(value) == COMMITTED_NAME:
        return committed_controller_file()
    if str(value) == PLACEHOLDER_NAME:
        return placeholder_controller_file()
    return Path(value)


def recorded_controller_file(metadata: dict) -> ControllerFile | None:
    """The controller file a recording ran with, from its MCAP metadata.

    The copy the recording embeds (``controllers.yaml``); for a recording
    that embeds none, the committed design when the recorded hash
    (``run.controllers_sha256``) is that file's; else None (the caller asks
    for a file).
    """
    ctrl = metadata.get("controllers", {})
    if ctrl.get("yaml"):
        return parse_controller_text(ctrl["yaml"], ctrl.get("path", "<recorded>"))
    sha = metadata.get("run", {}).get("controllers_sha256")
    committed = load_controller_file(committed_controller_file())
    return committed if sha and sha == committed.sha256 else None


#: Help text of every ``--controllers`` option.
CONTROLLERS_HELP = (f"controller file, or '{COMMITTED_NAME}' (the default: the committed design, "
                    f"docs/design/controllers.yaml) or '{PLACEHOLDER_NAME}' (the shipped PLACEHOLDER "
                    f"washout + lead-lag, not a design)")


def load_controller_file(path: str | Path | None = None) -> ControllerFile:
    """Read and validate a controller file.

    Parameters
    ----------
    path : str or Path, optional
        A path, or a name of :func:`resolve_controller_file` (default: the
        committed design).

    Returns
    -------
    ControllerFile

    Raises
    ------
    ControllerFileError
        One line per problem (missing file, YAML syntax, missing key, wrong
        shape, non-finite number, bad limits...).
    """
    path = resolve_controller_file(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ControllerFileError(path, [f"cannot read the file ({exc.strerror or exc})"]) from None
    return parse_controller_text(raw.decode("utf-8", errors="replace"), str(path),
                                 sha256=hashlib.sha256(raw).hexdigest())


def parse_controller_text(text: str, path: str = "<controllers>", sha256: str | None = None) -> ControllerFile:
    """Validate controller-file text (see :func:`load_controller_file`)."""
    import yaml

    if sha256 is None:
        sha256 = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ControllerFileError(path, [f"not valid YAML{where}: {problem}"]) from None
    problems: list[str] = []
    if not isinstance(doc, dict):
        raise ControllerFileError(path, ["the file must be a mapping with format, version, created, "
                                         "provenance and controllers"])
    if doc.get("format") != FORMAT:
        problems.append(f"format: expected {FORMAT!r}, found {doc.get('format')!r}")
    if doc.get("version") != VERSION:
        problems.append(f"version: this program reads version {VERSION}, found {doc.get('version')!r}")
    for key in sorted(set(doc) - _TOP_KEYS):
        problems.append(f"{key}: unknown top-level key (expected {', '.join(sorted(_TOP_KEYS))})")
    created = doc.get("created")
    if isinstance(created, (_dt.datetime, _dt.date)):
        created = created.isoformat()
    if not isinstance(created, str) or not created:
        problems.append(f"created: expected an ISO 8601 date-time, found {created!r}")
    prov = doc.get("provenance")
    if not isinstance(prov, dict):
        problems.append(f"provenance: expected a mapping (method, case_hash, fmu_hash, weights, gamma, "
                        f"orders ...), found {type(prov).__name__}")
        prov = {}
    ctrls = doc.get("controllers")
    specs: dict[str, ControllerSpec] = {}
    if not isinstance(ctrls, dict) or not ctrls:
        problems.append("controllers: expected a mapping with one entry per device (csc, svc, cps)")
    else:
        for dev, entry in ctrls.items():
            if dev not in DEVICES:
                problems.append(f"controllers.{dev}: unknown device (expected one of {', '.join(DEVICES)})")
                continue
            spec = _parse_entry(dev, entry, problems)
            if spec is not None:
                specs[dev] = spec
    if problems:
        raise ControllerFileError(path, problems)
    return ControllerFile(path=path, sha256=sha256, text=text, created=created,
                          provenance=dict(prov), controllers=specs)


def _matrix(where: str, value, problems: list[str]) -> np.ndarray | None:
    """A list of equal-length rows of finite numbers -> 2-D float array (``[]`` -> 0 x 0)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [[value]]
    if not isinstance(value, list):
        problems.append(f"{where}: expected a matrix (list of rows), found {value!r}")
        return None
    if not value:
        return np.zeros((0, 0))
    rows = []
    for i, row in enumerate(value):
        if not isinstance(row, list):
            problems.append(f"{where}: row {i + 1} is {row!r}, not a list of numbers")
            return None
        vals = []
        for j, x in enumerate(row):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                problems.append(f"{where}[{i + 1}][{j + 1}]: {x!r} is not a number")
                return None
            if not math.isfinite(x):
                problems.append(f"{where}[{i + 1}][{j + 1}]: {x!r} is not finite")
                return None
            vals.append(float(x))
        rows.append(vals)
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        problems.append(f"{where}: rows have different lengths {sorted(widths)}")
        return None
    return np.array(rows, dtype=float)


def _number(where: str, value, problems: list[str]) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        problems.append(f"{where}: expected a number, found {value!r}")
        return None
    if not math.isfinite(value):
        problems.append(f"{where}: {value!r} is not finite")
        return None
    return float(value)


def _parse_entry(dev: str, entry, problems: list[str]) -> ControllerSpec | None:
    where = f"controllers.{dev}"
    if not isinstance(entry, dict):
        problems.append(f"{where}: expected a mapping with {', '.join(_REQUIRED)}")
        return None
    n0 = len(problems)
    for key in _REQUIRED:
        if key not in entry:
            problems.append(f"{where}.{key}: missing")
    for key in sorted(set(entry) - set(_REQUIRED) - set(_OPTIONAL)):
        problems.append(f"{where}.{key}: unknown key (expected {', '.join(_REQUIRED + _OPTIONAL)})")
    fast = entry.get("fast_poles", "refuse")
    if fast not in FAST_POLE_POLICIES:
        problems.append(f"{where}.fast_poles: {fast!r} is not one of {', '.join(FAST_POLE_POLICIES)}")
    if len(problems) > n0:
        return None
    inp, out = entry["input"], entry["output"]
    if not isinstance(inp, str) or not is_fmu_variable_name(inp):
        problems.append(f"{where}.input: {inp!r} is not an FMU output name such as line_50_51.P")
    if out != f"{dev}.u_ss":
        problems.append(f"{where}.output: {out!r}; the {dev.upper()} controller drives {dev}.u_ss")
    mats = {k: _matrix(f"{where}.{k}", entry[k], problems) for k in "ABCD"}
    if all(m is not None for m in mats.values()):
        A, B, C, D = (mats[k] for k in "ABCD")
        n = A.shape[0]
        if n == 0:
            B, C = np.zeros((0, 1)), np.zeros((1, 0))
        if A.shape != (n, n):
            problems.append(f"{where}.A: shape {A.shape[0]}x{A.shape[1]} is not square")
        if n and B.shape != (n, 1):
            problems.append(f"{where}.B: shape {B.shape[0]}x{B.shape[1]}, expected {n}x1 (one input)")
        if n and C.shape != (1, n):
            problems.append(f"{where}.C: shape {C.shape[0]}x{C.shape[1]}, expected 1x{n} (one output)")
        if D.shape != (1, 1):
            problems.append(f"{where}.D: shape {D.shape[0]}x{D.shape[1]}, expected 1x1")
        mats = dict(A=A, B=B, C=C, D=D)
    bias_raw = entry["input_bias"]
    bias = None
    if bias_raw != "first":
        bias = _number(f"{where}.input_bias", bias_raw, problems)
        if bias is None:
            problems[-1] += " (or 'first')"
    lim = entry["limits"]
    u_min = u_max = None
    if not isinstance(lim, dict) or set(lim) != {"min", "max"}:
        problems.append(f"{where}.limits: expected {{min: ..., max: ...}}, found {lim!r}")
    else:
        u_min = _number(f"{where}.limits.min", lim["min"], problems)
        u_max = _number(f"{where}.limits.max", lim["max"], problems)
        if u_min is not None and u_max is not None and not (u_min <= 0.0 <= u_max and u_min < u_max):
            problems.append(f"{where}.limits: min {u_min:g} and max {u_max:g} must satisfy min <= 0 <= max, "
                            f"min < max (zero supplementary signal must be allowed)")
    ts = _number(f"{where}.sample_time", entry["sample_time"], problems)
    if ts is not None and ts <= 0:
        problems.append(f"{where}.sample_time: {ts:g} s must be positive")
    made_by = entry["made_by"]
    if not isinstance(made_by, str) or not made_by.strip():
        problems.append(f"{where}.made_by: expected a non-empty string, found {made_by!r}")
    if len(problems) > n0:
        return None
    return ControllerSpec(device=dev, input=inp, output=out, A=mats["A"], B=mats["B"], C=mats["C"],
                          D=mats["D"], input_bias=bias, u_min=u_min, u_max=u_max, sample_time=ts,
                          made_by=made_by, fast_poles=fast)

