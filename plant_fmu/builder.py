"""Build the plant FMU: compile the C model (cached by source hash) and pack the .fmu.

The binary depends only on the C sources, the compiler and the flags, not on
the operating point (the case data travels in ``resources/``), so one
compiled library serves every operating point. It is cached under
``$INTERAREA_CACHE`` (default ``~/.cache/interarea``) in ``plant_fmu/<hash>/``,
with the builder's copy that also exports the state-table hook (the FMU's
library exports the FMI 2.0 functions only: :func:`compile_model`).
"""

# fmpy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import datetime as _dt
import hashlib
import math
import os
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

from interarea.core.errors import UserError
from interarea.core.fileio import umask_mode
from interarea.core.version import __version__
from interarea.plant_fmu.layout import (
    MODEL_IDENTIFIER,
    SRC,
    STEP_SIZE_MAX,
    State,
    _model_h_constant,
    hook_library,
    model_description,
    state_table,
)
from interarea.plant_fmu.opfile import write_operating_point

#: Default co-simulation step (s): from the step-halving study in docs/plant.md
#: ("The plant FMU"): at 5 ms the fault scenario's angles are within 1e-4 deg
#: of the 2.5 ms run and of CVode at rtol 1e-8.
DEFAULT_STEP_SIZE = 0.005
#: Compiler flags. ``-fvisibility=hidden``: only what the sources mark for export leaves the
#: library -- the FMI 2.0 functions (``FMI2_Export`` in fmpy's ``fmi2Functions.h`` is
#: ``visibility("default")`` under GCC and clang) and the builder's state-table hook
#: (``MODEL_EXPORT`` in ``src/states.c``) -- so two FMUs in one process cannot bind each other's
#: internal functions (``clu_solve``, ``csc_deriv``, ...).
CFLAGS = ["-std=c99", "-fPIC", "-Wall", "-fvisibility=hidden"]
#: Linker flags of both libraries (the FMU's and the builder's, :func:`compile_model`).
LDFLAGS = ["-shared"]
#: GNU ld version script of the FMU's library (Linux): the FMI 2.0 API is its only export, so
#: the state-table hook stays in the builder's copy. Anonymous (no version tag): an FMI master
#: looks the functions up by their plain names.
VERSION_SCRIPT = "{\n  global: fmi2*;\n  local: *;\n};\n"
#: Optimization flags of the shipped build.
OPT_FLAGS = ["-O2"]
#: Safe speed-ups, dropped if the compiler rejects them: no errno from sqrt
#: (so it inlines), and textbook complex products/quotients (the model's
#: values are far from overflow; C99's NaN-recovery paths cost ~8 %).
CFLAGS_OPTIONAL = ["-fno-math-errno", "-fcx-limited-range"]
#: Environment variable that replaces :data:`OPT_FLAGS` (e.g. ``-O0`` or ``-O3 -march=native
#: -ffp-contract=fast``): a build whose rounding differs from the shipped one, to check that the
#: project's tolerances hold on "another machine" (see docs/reliability.md).
OPT_FLAGS_ENV = "INTERAREA_PLANT_OPT_FLAGS"


#: The capacities of src/model.h a build can be sized by (``-D``), and the largest each may be:
#: the value references of src/vrefs.h leave room for 2000 states (VR_STATE0 .. VR_DER0), 1000
#: buses (VR_BUSV0 .. VR_BUSA0), 5000 branches (VR_LINE0 .. VR_BUSV0) and 1000 machines.
CAPACITY_LIMITS = {"MAX_BUS": 1000, "MAX_BR": 5000, "MAX_MACH": 1000, "MAX_X": 2000}


def default_capacity() -> dict[str, int]:
    """The capacities of a build without ``-D`` (the defaults in src/model.h)."""
    return {name: int(_model_h_constant(name)) for name in CAPACITY_LIMITS}


def capacity_defines(case) -> list[str]:
    """The ``-D`` flags that size a build for ``case``: none where the defaults hold it.

    A capacity the case needs beyond its default is raised to the next power of two (so that
    cases of about one size share a cached binary), up to :data:`CAPACITY_LIMITS`. The state
    count is bounded from the case's devices (six a machine, six an exciter, three a PSS, two a
    governor, eight for the FACTS devices and the motor) before the model lays them out.

    Raises
    ------
    UserError
        For a case beyond what the value references can address.
    """
    need = {"MAX_BUS": len(case.buses), "MAX_BR": len(case.branches),
            "MAX_MACH": max(len(case.machines), len(case.exciters), len(case.pss), len(case.governors)),
            "MAX_X": 6 * len(case.machines) + 6 * len(case.exciters) + 3 * len(case.pss)
            + 2 * len(case.governors) + 8}
    flags = []
    for name, default in default_capacity().items():
        if need[name] <= default:
            continue
        size = 1 << (need[name] - 1).bit_length()
        size = min(size, CAPACITY_LIMITS[name])
        if need[name] > size:
            raise UserError(f"case {case.name!r} needs {name} = {need[name]}, beyond the {CAPACITY_LIMITS[name]} "
                            f"the plant's value references address (plant_fmu/src/vrefs.h)")
        flags.append(f"-D{name}={size}")
    return flags


def opt_flags() -> list[str]:
    """The optimization flags of this build: ``$INTERAREA_PLANT_OPT_FLAGS`` or :data:`OPT_FLAGS`."""
    text = os.environ.get(OPT_FLAGS_ENV, "").strip()
    return text.split() if text else list(OPT_FLAGS)


def fmi2_headers() -> Path:
    """Folder of the FMI 2.0 headers shipped with the installed fmpy (``fmpy/c-code``)."""
    import fmpy

    path = Path(fmpy.__file__).with_name("c-code")
    if not (path / "fmi2Functions.h").is_file():
        raise UserError(f"fmpy at {path.parent} has no c-code/fmi2Functions.h: reinstall fmpy")
    return path


def source_files() -> list[Path]:
    """The C sources and headers of the model, sorted by name."""
    return sorted(p for p in SRC.iterdir() if p.suffix in (".c", ".h"))


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise UserError("no C compiler found (set CC or install gcc)")
    return cc


def _platform_dir() -> str:
    system = platform.system()
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    if system == "Linux":
        return f"linux{bits}"
    if system == "Darwin":
        return "darwin64"
    if system == "Windows":
        return f"win{bits}"
    raise UserError(f"unsupported platform {system}")


def _suffix() -> str:
    return {"Linux": ".so", "Darwin": ".dylib", "Windows": ".dll"}[platform.system()]


def source_hash() -> str:
    """SHA-256 over the model's C sources (names and bytes): what the model *is*.

    The same on every machine; the design's input hash and the FMU's GUID use
    it. The compiled binary's cache key is :func:`binary_hash`.
    """
    h = hashlib.sha256()
    for p in source_files():
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def binary_hash(cc: str | None = None, capacity: list[str] | None = None) -> str:
    """SHA-256 over the sources, the compiler's version line, the flags and the FMI headers.

    The key of the compiled-library cache: a new compiler or other flags give
    a new binary (whose rounding may differ), never a stale one.
    """
    cc = cc or _compiler()
    h = hashlib.sha256(source_hash().encode())
    try:
        ver = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout.splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        ver = []
    flags = " ".join(CFLAGS + opt_flags() + CFLAGS_OPTIONAL + LDFLAGS + list(capacity or []))
    h.update(("|".join(ver) + "|" + flags + "|" + VERSION_SCRIPT).encode())
    h.update((fmi2_headers() / "fmi2FunctionTypes.h").read_bytes())
    return h.hexdigest()


def cache_dir() -> Path:
    """Folder of the compiled-binary cache: ``$INTERAREA_CACHE`` or ``~/.cache/interarea``.

    Falls back to ``build/cache`` in the working folder when the home folder
    cannot be written (a read-only or missing home on some CI machines).
    """
    base = Path(os.environ.get("INTERAREA_CACHE", Path.home() / ".cache" / "interarea"))
    try:
        base.mkdir(parents=True, exist_ok=True)
        if os.access(base, os.W_OK):
            return base
    except OSError:
        pass
    return Path("build") / "cache"


def _compile_objects(cc: str, folder: Path, capacity: list[str]) -> list[Path]:
    """Compile every C source to an object file in ``folder``; :data:`CFLAGS_OPTIONAL` dropped if rejected."""
    srcs = [p for p in source_files() if p.suffix == ".c"]
    for extra in (CFLAGS_OPTIONAL, []):
        cmd = [cc, "-c", *CFLAGS, *opt_flags(), *extra, *capacity, "-I", str(fmi2_headers()), *map(str, srcs)]
        res = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=600)
        if res.returncode == 0:
            return [folder / (p.stem + ".o") for p in srcs]
    raise UserError("compiling the plant FMU failed:\n" + res.stderr.strip())


def _export_flags(folder: Path) -> list[str]:
    """Linker flags that make the FMI 2.0 API the library's only export (the list written to ``folder``).

    Linux: :data:`VERSION_SCRIPT` (GNU ld, gold, lld). macOS: ld64's exported-symbols list (the
    same pattern; not exercised by the tests, which run on Linux). Windows: none -- a DLL exports
    only what is ``dllexport``, the FMI functions and the state-table hook.
    """
    system = platform.system()
    if system == "Linux":
        path = folder / "exports.map"
        path.write_text(VERSION_SCRIPT)
        return [f"-Wl,--version-script={path}"]
    if system == "Darwin":
        path = folder / "exports.txt"
        path.write_text("_fmi2*\n")
        return [f"-Wl,-exported_symbols_list,{path}"]
    return []


def _link(cc: str, objects: list[Path], out: Path, extra: list[str]) -> None:
    cmd = [cc, *LDFLAGS, "-o", str(out), *map(str, objects), "-lm", *extra]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if res.returncode != 0:
        raise UserError("linking the plant FMU failed:\n" + res.stderr.strip())


def compile_model(progress=None, capacity: list[str] | None = None) -> Path:
    """Compile the shared library, or reuse the cached one for the same sources.

    ``capacity``: the ``-D`` flags of :func:`capacity_defines` for a case bigger than the
    defaults (none: the default build, which every case of the default size shares).

    The sources are compiled once and linked twice, into the FMU's library (the FMI 2.0
    functions its only exports, :func:`_export_flags`) and, next to it, the builder's copy that
    also exports the state-table hook (:func:`~interarea.plant_fmu.layout.hook_library`, read by
    :func:`~interarea.plant_fmu.layout.state_table`): the same object files, so the same model.

    Returns
    -------
    Path
        The FMU's shared library.

    Raises
    ------
    UserError
        If the compiler or the linker fails (its messages are included).
    """
    cc = _compiler()
    capacity = list(capacity or [])
    digest = binary_hash(cc, capacity)
    out_dir = cache_dir() / "plant_fmu" / digest[:16]
    lib = out_dir / (MODEL_IDENTIFIER + _suffix())
    hook = hook_library(lib)
    if lib.is_file() and hook.is_file():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    if progress:
        progress(f"compiling the plant model ({cc}, {' '.join(opt_flags())})")
    # Built in a private folder of the cache folder, then moved in (same file system): a reader
    # never sees half a library, and the FMU's library, moved last, marks the pair complete.
    with tempfile.TemporaryDirectory(prefix=".build.", dir=out_dir) as tmp:
        folder = Path(tmp)
        objects = _compile_objects(cc, folder, capacity)
        _link(cc, objects, folder / hook.name, [])
        _link(cc, objects, folder / lib.name, _export_flags(folder))
        os.replace(folder / hook.name, hook)
        os.replace(folder / lib.name, lib)
    return lib


def check_step_size(step_size: float | None) -> float:
    """The FMU's default internal step: ``step_size`` checked, or :data:`DEFAULT_STEP_SIZE`.

    Parameters
    ----------
    step_size : float or None

    Returns
    -------
    float

    Raises
    ------
    UserError
        Unless ``0 < step_size <= STEP_SIZE_MAX`` (the largest stable RK4
        step, ``src/model.h``): the FMU would refuse it at initialization.
    """

    h = DEFAULT_STEP_SIZE if step_size is None else float(step_size)
    if not (math.isfinite(h) and 0.0 < h <= STEP_SIZE_MAX):
        raise UserError(f"step size {h:g} s is invalid: it must lie in (0, {STEP_SIZE_MAX:g}] s "
                        f"({STEP_SIZE_MAX:g} s is the largest stable step of the plant's RK4 integrator, "
                        f"see solver.step_size in the FMU's modelDescription.xml)")
    return h


def state_layout(op, progress=None) -> list[State]:
    """The continuous states of the plant FMU for an operating point, as the compiled model lays them out.

    Parameters
    ----------
    op : interarea.design.grid.powerflow.PowerFlowResult
        Solved operating point (its case decides the exciters' transducers, the PSS, the motor).
    progress : callable, optional
        Called with one-line messages (the compilation, if the binary is not cached).

    Returns
    -------
    list of State
        Name, unit and description of every state, in the order of the state vector.
    """
    return state_table(compile_model(progress, capacity_defines(op.case)),
                       write_operating_point(op, "{}", DEFAULT_STEP_SIZE, []))


def build_fmu(op, out_path, *, step_size: float | None = None, progress=None) -> Path:
    """Build ``NetsNyps68.fmu`` (FMI 2.0, Model Exchange and Co-Simulation) for an operating point.

    Parameters
    ----------
    op : interarea.design.grid.powerflow.PowerFlowResult
        Solved operating point; the FMU initializes its states from it (all
        derivatives at t = 0 vanish to the power flow's mismatch).
    out_path : str or Path
        The ``.fmu`` to write (atomically).
    step_size : float, optional
        Default of the co-simulation step parameter ``solver.step_size``, s
        (default :data:`DEFAULT_STEP_SIZE`); at most
        :data:`~interarea.plant_fmu.layout.STEP_SIZE_MAX`, the largest stable
        RK4 step of the plant (the FMU refuses larger ones too).
    progress : callable, optional
        Called with one-line messages.

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    UserError
        For a bad step size, a missing compiler or a failed compilation.
    """

    h = check_step_size(step_size)
    out_path = Path(out_path)
    if not out_path.parent.is_dir():
        raise UserError(f"cannot write {out_path}: folder {out_path.parent} does not exist")
    lib = compile_model(progress, capacity_defines(op.case))
    # The compiled model lays out the states (src/states.c); the resources list them by name,
    # and the FMU checks them against its layout at instantiation.
    states = state_table(lib, write_operating_point(op, "{}", h, []))
    names = [st.name for st in states]
    nstates = len(states)
    # The GUID names this exact model: sources + operating point + step.
    probe = write_operating_point(op, "{}", h, names)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "interarea:" + source_hash() + probe)) + "}"
    op_text = write_operating_point(op, guid, h, names)
    srcs = source_files()
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    case = op.case
    desc = (f"{case.name}: nonlinear plant at the operating point {', '.join(case.notes) or 'as scheduled'}, "
            f"NETS->NYPS {op.nets_to_nyps_mw:.1f} MW; {nstates} states")
    xml, _ = model_description(case, guid, h, states, [p.name for p in srcs], desc, f"interarea {__version__}",
                               stamp)
    fd, tmp = tempfile.mkstemp(prefix=f".{out_path.name}.", dir=out_path.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            z.write(lib, f"binaries/{_platform_dir()}/{MODEL_IDENTIFIER}{_suffix()}")
            for p in srcs:
                z.write(p, f"sources/{p.name}")
            z.writestr("resources/operating_point.txt", op_text)
        os.chmod(tmp, umask_mode())      # mkstemp's 0600 would keep the FMU from the user's colleagues
        os.replace(tmp, out_path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    if progress:
        progress(f"wrote {out_path} ({nstates} states)")
    return out_path
