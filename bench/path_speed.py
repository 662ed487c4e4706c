"""Time of the default path estimator for 5 to 200 footprints (a curving alternating walk).

Run: python bench/path_speed.py   (prints median time per call and growth per footprint)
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


def median_seconds(footprints: list[Footprint], method: str, repeats: int) -> tuple[float, int]:
    times = []
    iterations = 0
    for _ in range(repeats):
        start = time.perf_counter()
        estimate = estimate_path(footprints, method)
        times.append(time.perf_counter() - start)
        iterations = estimate.iterations
    return float(np.median(times)), iterations


def main() -> int:
    print(f"{'footprints':>10} {'default ms':>11} {'iters':>6} {'cpa_paper ms':>13} {'us/footprint':>13}")
    for count in SIZES:
        footprints = curving_walk(count)
        repeats = 200 if count <= 50 else 50
        median_seconds(footprints, "default", 5)  # warm-up
        default, iterations = median_seconds(footprints, "default", repeats)
        paper, _ = median_seconds(footprints, "cpa_paper", repeats)
        print(f"{count:10d} {default * 1e3:11.3f} {iterations:6d} {paper * 1e3:13.3f} {default * 1e6 / count:13.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
