"""Time of the default path estimator for 5 to 200 footprints (a curving alternating walk),
with the previous default (cpa_lean) and the paper's literal method timed in the same run.

Run: python bench/path_speed.py   (CPU and wall time per call, and per footprint)

Each size is timed over many single calls. The best (minimum) CPU and wall times are the
undisturbed cost of a call, and the figures to compare on a shared machine: other jobs only
ever add to a call's time. The median CPU time is what a call typically cost in this run.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from fwd.analysis.path import estimate_path
from fwd.model import Footprint

SIZES = (5, 10, 20, 50, 100, 200)


def curving_walk(count: int, seed: int = 1) -> list[Footprint]:
    """Alternating footprints along a gently curving path, with noise (mm, s)."""
    rng = np.random.default_rng(seed)
    footprints = []
    heading, x, y = 0.0, 0.0, 0.0
    for i in range(count):
        heading += 0.15 * math.sin(i / 7.0)
        x += 40.0 * math.cos(heading)
        y += 40.0 * math.sin(heading)
        side = 1.0 if i % 2 else -1.0
        lx, ly = -math.sin(heading) * 8.0 * side, math.cos(heading) * 8.0 * side
        footprints.append(
            Footprint(x + lx + rng.normal(0, 1.5), y + ly + rng.normal(0, 1.5), 0.3 * i, 0.3 * i + 0.35, (i,))
        )
    return footprints


@dataclass(frozen=True)
class CallTimes:
    """Seconds per single call over a run of calls."""

    median_cpu: float
    best_cpu: float
    best_wall: float
    iterations: int


def per_call_seconds(footprints: list[Footprint], method: str, calls: int) -> CallTimes:
    """Median and best CPU time, and best wall time, of single calls.

    CPU time (time.process_time) leaves out the time the process waits for a core, so it
    stays meaningful on a busy machine; the best of each is the undisturbed case.
    """
    cpu, wall = [], []
    iterations = 0
    for _ in range(calls):
        c0, w0 = time.process_time(), time.perf_counter()
        estimate = estimate_path(footprints, method)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        iterations = estimate.iterations
    return CallTimes(float(np.median(cpu)), float(np.min(cpu)), float(np.min(wall)), iterations)


def main() -> int:
    print(f"{'footprints':>10} {'default cpu ms':>15} {'best cpu ms':>12} {'best wall ms':>13} {'iters':>6} "
          f"{'cpa_lean cpu ms':>16} {'cpa_lean best':>14} {'cpa_paper cpu ms':>17} {'us/footprint':>13}")
    for count in SIZES:
        footprints = curving_walk(count)
        calls = 300 if count <= 50 else 60
        per_call_seconds(footprints, "default", 5)  # warm-up
        default = per_call_seconds(footprints, "default", calls)
        previous = per_call_seconds(footprints, "cpa_lean", calls)
        paper = per_call_seconds(footprints, "cpa_paper", max(calls // 10, 5))
        print(f"{count:10d} {default.median_cpu * 1e3:15.3f} {default.best_cpu * 1e3:12.3f} "
              f"{default.best_wall * 1e3:13.3f} {default.iterations:6d} {previous.median_cpu * 1e3:16.3f} "
              f"{previous.best_cpu * 1e3:14.3f} {paper.median_cpu * 1e3:17.3f} "
              f"{default.median_cpu * 1e6 / count:13.1f}")
    print("ms per call; 'best': the minimum over the calls (the undisturbed cost), 'cpu ms': the median "
          "CPU time (us/footprint from it)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
