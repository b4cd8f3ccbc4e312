"""The sweep on a Dask cluster: points and faults as tasks, cached, with a progress bar and the ROS 2 sample.

:func:`run_sweep` turns every point (:mod:`.points`) and every fault
(:mod:`.faults`) into one task -- a JSON-ready dict with the point or fault,
the controller file's text and the step -- and runs them on the cluster of
:func:`interarea.core.cluster.dask_client` (a local cluster of worker
processes, or the scheduler at an address) through
:func:`~interarea.core.cluster.map_ordered`: the results come back in the
order of the tasks, and each task is computed by itself, one BLAS thread, so
the document does not depend on the number of workers or on which finished
first (only the ``seconds`` fields and ``workers`` do).

**Cache** (:class:`TaskCache`): one JSON file per task, named by a hash of the
task's inputs (the task itself, the controller file's text in it) and of
everything that computes it: the code of the packages a task runs (sweep,
bridge, controllers, wire, design, plant_fmu, core: their Python token
streams, so comments and docstrings do not count, and their data files), the
plant's compiled-binary hash (compiler and flags) and the case file. A result
is written as soon as it arrives, so an interrupted sweep resumes where it
stopped; a changed line of code recomputes everything (the hash cannot know
which results the change touches).

**ROS 2 sample.** The in-process loop of the fault runs is the path proven
equal to the ROS 2 lockstep run (tests/test_bridge_determinism.py); to keep
that proof alive on the sweep's own faults, ``ros_sample`` of them (spread
over the list, among those with a power flow) run again in this process
through the ROS 2 controller nodes (``link = "ros"``), after the cluster is
closed, and their results are compared with the in-process ones
(:func:`~.faults.result_difference`).
"""

# tqdm: imported inside the function that uses it, for start-up time (a Dask worker that
# unpickles this module's task function does not load it).
from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from interarea.core.cluster import dask_client, default_worker_count, map_ordered
from interarea.core.errors import UserError
from interarea.core.fileio import write_json
from interarea.design.grid.case import load_case
from interarea.design.procedure.codehash import code_fingerprint
from interarea.plant_fmu.builder import binary_hash, compile_model
from interarea.plant_fmu.fmucache import cache_root
from interarea.sweep import faults as fault_sweep
from interarea.sweep import points as point_sweep
from interarea.sweep.split import Split

#: Format and version of the sweep document.
FORMAT = "interarea-robustness"
VERSION = 1
#: The packages whose code computes a task (their files enter the cache key).
CODE_PACKAGES = ("interarea.sweep", "interarea.bridge", "interarea.controllers", "interarea.wire",
                 "interarea.design", "interarea.plant_fmu", "interarea.core")
#: A ROS 2 run agrees with the in-process run when no number differs by more than this.
ROS_TOLERANCE = 1e-9
#: How long a sweep on a running scheduler waits for its first worker, s.
WORKER_WAIT_S = 60.0


def default_cache_dir() -> Path:
    """``$INTERAREA_CACHE/robustness`` (default ``~/.cache/interarea/robustness``)."""
    return cache_root() / "robustness"


def code_hash() -> str:
    """SHA-256 over what computes a task: the code and data of :data:`CODE_PACKAGES`, the plant's
    binary hash and the case file (see the module docstring)."""
    import importlib

    h = hashlib.sha256()
    for name in CODE_PACKAGES:
        root = Path(importlib.import_module(name).__file__).parent
        for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            rel = f"{name}/{path.relative_to(root).as_posix()}"
            data = code_fingerprint(path) if path.suffix == ".py" else path.read_bytes()
            h.update(rel.encode() + b"\0" + hashlib.sha256(data).digest())
    h.update(binary_hash().encode() + b"\0" + load_case().sha256.encode())
    return h.hexdigest()


class TaskCache:
    """Task results as JSON files in a folder, named by the hash of the task and of the code.

    Parameters
    ----------
    folder : Path
        Created when missing.
    code : str
        :func:`code_hash`.
    """

    def __init__(self, folder: Path, code: str):
        self.folder = Path(folder)
        self.code = code
        self.folder.mkdir(parents=True, exist_ok=True)

    def key(self, kind: str, task: dict) -> str:
        """The hash naming a task's file."""
        blob = json.dumps({"kind": kind, "task": task, "code": self.code}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def path(self, kind: str, task: dict) -> Path:
        return self.folder / f"{kind}-{self.key(kind, task)[:32]}.json"

    def get(self, kind: str, task: dict) -> dict | None:
        """The cached result, or None (none, or a file that is not a result of this key)."""
        path = self.path(kind, task)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or doc.get("key") != self.key(kind, task):
            return None
        return doc.get("result")

    def put(self, kind: str, task: dict, result: dict) -> None:
        write_json(self.path(kind, task), {"key": self.key(kind, task), "kind": kind, "result": result})


def run_task(item: tuple[str, dict]) -> dict:
    """The Dask task: ``("point", task)`` -> :func:`.points.evaluate_point`, ``("fault", task)`` ->
    :func:`.faults.evaluate_fault`."""
    kind, task = item
    if kind == "point":
        return point_sweep.evaluate_point(task)
    if kind == "fault":
        return fault_sweep.evaluate_fault(task)
    raise ValueError(f"unknown task kind {kind!r}")


@dataclass
class SweepConfig:
    """What :func:`run_sweep` runs, and where.

    Attributes
    ----------
    controllers : ControllerFile
    points, faults : list of dict
        The linear space and the fault space (:mod:`.points`, :mod:`.faults`), in order.
    options : dict
        Everything else that defines the space (written to the document as it is).
    step : float
        Co-simulation step: the sampled-loop check and the fault runs, s.
    run_s : float
        Length of each fault run, s.
    ros_sample : int
        Faults run again through the ROS 2 nodes.
    workers : int, optional
        Worker processes of the local cluster (default: the CPU count).
    scheduler : str, optional
        Address of a running Dask scheduler instead of a local cluster.
    cache_dir : Path, optional
        Folder of the per-task cache; None: no cache.
    progress : bool
        A progress bar on stderr.
    delay_s : float
        A transport delay on every link of the sampled loop, s (0: none): each point also gets
        ``delayed`` (:func:`interarea.sweep.points.evaluate_point`).
    """

    controllers: object
    points: list = field(default_factory=list)
    faults: list = field(default_factory=list)
    options: dict = field(default_factory=dict)
    step: float = 0.01
    run_s: float = 30.0
    ros_sample: int = 2
    workers: int | None = None
    scheduler: str | None = None
    cache_dir: Path | None = None
    progress: bool = True
    delay_s: float = 0.0


def _tasks(config: SweepConfig) -> list[tuple[str, dict]]:
    text = config.controllers.text
    items = [("fault", {"fault": f, "controllers_yaml": text, "run_s": float(config.run_s),
                        "step": float(config.step), "link": "local"}) for f in config.faults]
    # the delay only when asked: a task without it keeps its cache key
    extra = {"delay_s": float(config.delay_s)} if config.delay_s else {}
    items += [("point", {"point": p, "controllers_yaml": text, "step": float(config.step), **extra})
              for p in config.points]
    return items


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc="robustness", unit="task", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True)


def _compute(config: SweepConfig, items: list, cache: TaskCache | None, bar) -> tuple[list, int, int]:
    """Results of ``items`` in order: from the cache, the rest on the cluster; (results, cached, workers)."""
    results: list = [None] * len(items)
    todo = []
    for i, (kind, task) in enumerate(items):
        hit = cache.get(kind, task) if cache is not None else None
        if hit is not None:
            results[i] = hit
            bar.update(1)
        else:
            todo.append(i)
    cached = len(items) - len(todo)
    workers = config.workers if config.workers is not None else default_worker_count()
    if not todo:
        return results, cached, 0 if config.scheduler else workers
    if config.scheduler is None:
        compile_model()   # once here, not by every worker at once on its first task

    def done(j: int, result: dict) -> None:
        kind, task = items[todo[j]]
        if cache is not None:
            cache.put(kind, task, result)
        bar.update(1)
        bar.set_postfix_str(f"{kind} {result.get('name', '')}"[:40], refresh=False)

    with dask_client(config.workers, config.scheduler) as client:
        if config.scheduler:
            workers = _wait_for_workers(client, config.scheduler)
        computed = map_ordered(client, run_task, [items[i] for i in todo], done=done)
    for j, i in enumerate(todo):
        results[i] = computed[j]
    return results, cached, workers


def _wait_for_workers(client, address: str) -> int:
    """The workers of a running scheduler, once there is one (a clear error after :data:`WORKER_WAIT_S`)."""
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except TimeoutError:
        raise UserError(f"the Dask scheduler at {address} has no worker after {WORKER_WAIT_S:g} s: start one "
                        f"with 'dask worker {address} --nthreads 1'") from None
    return len(client.scheduler_info().get("workers", {}))


def _ros_indices(faults: list[dict], n: int) -> list[int]:
    """``n`` faults spread evenly over those with a power flow (first, last and between)."""
    eligible = [i for i, f in enumerate(faults) if f.get("class") != "no_power_flow"]
    if n <= 0 or not eligible:
        return []
    if n >= len(eligible):
        return eligible
    if n == 1:
        return [eligible[0]]
    return sorted({eligible[round(k * (len(eligible) - 1) / (n - 1))] for k in range(n)})


def _ros_sample(config: SweepConfig, fault_results: list[dict], cache: TaskCache | None, bar) -> list[dict]:
    out = []
    chosen = _ros_indices(fault_results, config.ros_sample)
    bar.total += len(chosen)
    bar.refresh()
    for i in chosen:
        task = {"fault": config.faults[i], "controllers_yaml": config.controllers.text,
                "run_s": float(config.run_s), "step": float(config.step), "link": "ros"}
        ros = cache.get("fault", task) if cache is not None else None
        if ros is None:
            bar.set_postfix_str(f"ROS 2 {config.faults[i]['name']}"[:40])
            ros = fault_sweep.evaluate_fault(task)
            if cache is not None:
                cache.put("fault", task, ros)
        bar.update(1)
        diff = fault_sweep.result_difference(fault_results[i], ros)
        out.append({"name": config.faults[i]["name"], "class": ros.get("class"), "link": ros.get("link"),
                    "max_abs_difference": None if math.isinf(diff) else float(diff),
                    "agrees": bool(diff <= ROS_TOLERANCE), "seconds": ros.get("seconds")})
    return out


def _shown_path(path) -> str:
    """``path`` relative to the working directory when it lies below it (a report committed with the
    repository then names no machine's folders), else as it is."""
    p = Path(path)
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return str(p)


def run_sweep(config: SweepConfig) -> dict:
    """Run the points and faults of ``config`` on the cluster, then the ROS 2 sample.

    Parameters
    ----------
    config : SweepConfig

    Returns
    -------
    dict
        The sweep document: ``format``, ``version``, ``controllers`` (``path``, ``sha256``,
        ``placeholder``), ``options`` (``config.options`` with the step, the run length, the
        ROS sample and the split's seed and fraction), ``points`` (the results, in the order of
        the config, each with its ``set``: ``design`` or ``validation``, :mod:`.split`) and
        ``faults`` (the results, in order),
        ``ros_sample`` (per fault run through ROS 2: ``name``, ``max_abs_difference`` -- None
        when the two results differ in class or shape --, ``agrees``), ``workers``, ``cached``
        (tasks taken from the cache) and ``seconds``.

    Raises
    ------
    UserError
        A scheduler that cannot be reached, a bad worker count, and whatever a task raises
        (a bad controller file; a bug keeps its traceback).
    """
    t0 = time.perf_counter()
    cache = TaskCache(config.cache_dir, code_hash()) if config.cache_dir is not None else None
    items = _tasks(config)
    bar = _progress_bar(len(items), config.progress)
    try:
        results, cached, workers = _compute(config, items, cache, bar)
        fault_results = results[:len(config.faults)]
        split = Split()
        # the set is a property of the point's definition, not of its result: added here, outside
        # the task and its cache key
        point_results = [dict(r, set=split.set_of(r)) for r in results[len(config.faults):]]
        ros = _ros_sample(config, fault_results, cache, bar) if config.ros_sample else []
    finally:
        bar.close()
    cf = config.controllers
    options = dict(config.options, step=float(config.step), run_s=float(config.run_s),
                   ros_sample=int(config.ros_sample), split_seed=split.seed,
                   validation_fraction=split.validation_fraction)
    return {"format": FORMAT, "version": VERSION,
            "controllers": {"path": _shown_path(cf.path), "sha256": cf.sha256,
                            "placeholder": bool(cf.is_placeholder)},
            "options": options, "points": point_results, "faults": fault_results, "ros_sample": ros,
            "workers": int(workers), "cached": int(cached), "seconds": round(time.perf_counter() - t0, 2)}
