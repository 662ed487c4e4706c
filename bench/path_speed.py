"""Time of the default path estimator for 5 to 200 footprints (a curving alternating walk),
with the previous default (cpa_lean) and the paper's literal method timed in the same run.

Run: python bench/path_speed.py   (CPU and best wall time per call, and per footprint)
"""

from __future__ import annotations

import math
import time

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


def per_call_seconds(footprints: list[Footprint], method: str, calls: int) -> tuple[float, float, int]:
    """Median CPU time and best wall time of single calls.

    CPU time (time.process_time) leaves out the time the process waits for a core, so it
    stays meaningful on a busy machine; the best wall time is the undisturbed case.
    """
    cpu, wall = [], []
    iterations = 0
    for _ in range(calls):
        c0, w0 = time.process_time(), time.perf_counter()
        estimate = estimate_path(footprints, method)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        iterations = estimate.iterations
    return float(np.median(cpu)), float(np.min(wall)), iterations


def main() -> int:
    print(f"{'footprints':>10} {'default cpu ms':>15} {'best wall ms':>13} {'iters':>6} "
          f"{'cpa_lean cpu ms':>16} {'cpa_paper cpu ms':>17} {'us/footprint':>13}")
    for count in SIZES:
        footprints = curving_walk(count)
        calls = 300 if count <= 50 else 60
        per_call_seconds(footprints, "default", 5)  # warm-up
        cpu, wall, iterations = per_call_seconds(footprints, "default", calls)
        previous, _, _ = per_call_seconds(footprints, "cpa_lean", calls)
        paper, _, _ = per_call_seconds(footprints, "cpa_paper", max(calls // 10, 5))
        print(f"{count:10d} {cpu * 1e3:15.3f} {wall * 1e3:13.3f} {iterations:6d} {previous * 1e3:16.3f} "
              f"{paper * 1e3:17.3f} {cpu * 1e6 / count:13.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
