"""Benchmark: ``interarea design`` from scratch (issue 7: within 3 minutes here).

Runs, in one run, the whole design (700 MW operating point, linearization,
the sequential CSC -> SVC -> CPS LMI design, the multi-model retuning, the
report) twice with ``--force``:

* the project as shipped: the W2 scales of each stage (one task each),
  the retuning's starts side by side and its continued search's objective
  terms split over Dask actors, on a local Dask cluster (core/parallel.py);
* the peer: the same work in one process (``INTERAREA_DESIGN_WORKERS=1``),

prints both wall times, their ratio, the 3-minute goal, and whether the two
runs wrote the same controllers (they must: the workers do not change what
is computed).

    .venv/bin/python bench/design.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from interarea.controllers.spec import load_controller_file

GOAL_S = 180.0
REPO = Path(__file__).resolve().parents[1]


def timed_design(out: Path, workers: str | None) -> float:
    env = dict(os.environ)
    env.pop("INTERAREA_DESIGN_WORKERS", None)
    if workers is not None:
        env["INTERAREA_DESIGN_WORKERS"] = workers
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "interarea", "design", "--force", "--out-dir", str(out)],
                       env=env, cwd=str(REPO), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"interarea design failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return wall


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="interarea-bench-design-") as tmp:
        ours = timed_design(Path(tmp) / "parallel", None)
        print(f"interarea design (workers: default, {os.cpu_count()} CPUs): {ours:.1f} s; goal {GOAL_S:g} s: "
              f"{'met' if ours < GOAL_S else 'NOT met'} ({ours / GOAL_S:.2f} of it)", flush=True)
        peer = timed_design(Path(tmp) / "serial", "1")
        print(f"peer, the same design in one process: {peer:.1f} s; ratio {peer / ours:.2f}x", flush=True)
        a = load_controller_file(Path(tmp) / "parallel" / "controllers.yaml")
        b = load_controller_file(Path(tmp) / "serial" / "controllers.yaml")
        diff = max(float(np.max(np.abs(np.asarray(getattr(a.spec(d), m)) - np.asarray(getattr(b.spec(d), m)))))
                   for d in a.controllers for m in ("A", "B", "C", "D"))
        print(f"same controllers from both runs: {'yes' if diff == 0.0 else 'NO'} (largest difference {diff:.3g})")
    return 0 if ours < GOAL_S and diff == 0.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
