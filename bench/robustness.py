"""Benchmark: ``interarea robustness``, the default sweep, on 2 and on 1 worker (issue 13: under 10 minutes here).

Runs, in one run, the same sweep twice on a local Dask cluster:

* the project as shipped on this machine: 2 worker processes (``--workers 2``);
* the peer: the same sweep on 1 worker (``--workers 1``),

prints both wall times (the whole command: start-up, cluster, sweep, report), their
ratio and the 10-minute goal, and checks that the two JSON documents are equal apart
from the timing fields (the wall time of the sweep and of each item, and the worker
count): exit 1 when they differ, naming the first differences.

Each run starts from the same state: a fresh ``$INTERAREA_CACHE`` holding only the
compiled plant (built once before the runs), so neither reuses the other's per-item
results or per-point FMUs. The 2-worker run goes first.

Extra arguments go to both ``interarea robustness`` runs, for a smaller sweep
(e.g. ``--no-faults --sample 4``); the goal is then not judged.

    .venv/bin/python bench/robustness.py [ARGS FOR interarea robustness]
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from interarea.plant_fmu.builder import compile_model

GOAL_S = 600.0
REPO = Path(__file__).resolve().parents[1]
#: Fields that say how long or on what the sweep ran, not what it computed.
TIMING_TOP = ("seconds", "workers")
TIMING_ITEM = ("seconds",)


def without_timing(doc: dict) -> dict:
    """The sweep document without its timing fields (a copy)."""
    out = {k: v for k, v in doc.items() if k not in TIMING_TOP}
    for key in ("points", "faults", "ros_sample"):
        out[key] = [{k: v for k, v in item.items() if k not in TIMING_ITEM} for item in doc.get(key) or []]
    return out


def differences(a, b, where: str = "", limit: int = 5) -> list[str]:
    """Where two JSON values differ (at most ``limit``); NaN equals NaN, as it does in the files."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in one run" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differences(a[k], b[k], f"{where}.{k}", limit)
        return out[:limit]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} against {len(b)} entries"]
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += differences(x, y, f"{where}[{i}]", limit)
        return out[:limit]
    same = json.dumps(a) == json.dumps(b)
    return [] if same else [f"{where}: {a!r} against {b!r}"]


def timed_sweep(tmp: Path, compiled: Path, workers: int, extra: list[str]) -> tuple[float, dict]:
    cache = tmp / "cache"
    shutil.rmtree(cache, ignore_errors=True)
    shutil.copytree(compiled, cache)
    out = tmp / "out"
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ, INTERAREA_CACHE=str(cache))
    cmd = [sys.executable, "-m", "interarea", "robustness", "--workers", str(workers), "--out-dir", str(out),
           "--json", str(out / "robustness.json"), "--cache-dir", str(cache / "sweep"), "--no-progress", *extra]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=str(REPO), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"interarea robustness --workers {workers} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return wall, json.loads((out / "robustness.json").read_text())


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory(prefix="interarea-bench-robustness-") as tmp_name:
        tmp = Path(tmp_name)
        compiled = tmp / "compiled"
        os.environ["INTERAREA_CACHE"] = str(compiled)     # the compiled plant only, copied into each run's cache
        compile_model()
        ours, doc2 = timed_sweep(tmp, compiled, 2, argv)
        items = f"{len(doc2.get('points') or [])} points, {len(doc2.get('faults') or [])} faults"
        goal = (f"goal {GOAL_S:g} s: {'met' if ours < GOAL_S else 'NOT met'} ({ours / GOAL_S:.2f} of it)"
                if not argv else "a smaller sweep than the default: the goal is not judged")
        print(f"interarea robustness {' '.join(argv)} ({items}) on 2 workers: {ours:.1f} s; {goal}", flush=True)
        peer, doc1 = timed_sweep(tmp, compiled, 1, argv)
        print(f"peer, the same sweep on 1 worker: {peer:.1f} s; ratio {peer / ours:.2f}x", flush=True)
        diff = differences(without_timing(doc2), without_timing(doc1))
        print(f"same results from both runs, timing fields apart: {'yes' if not diff else 'NO'}")
        for d in diff:
            print(f"  {d}")
    return 0 if not diff else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
