"""Path-editing quality per clip and path: root adherence, stride length, foot skate.

    python bench/motion_quality.py [--corpus ../shared/corpus]

Rows 1: real straight walks from the corpus edited along the true (cycle-smoothed root)
paths of real turning clips, at human scale. Rows 2: every canonical clip along straight,
90-degree, 180-degree and curved paths. Figures: root-to-path distance in % of leg length
(mean / max), stride length along the path vs the original, stride chord (foot to foot),
foot skate per stance at human scale (mean / max cm), and the edit time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.ndimage import uniform_filter1d

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fwd.motion.bvh import read_bvh  # noqa: E402
from fwd.motion.contacts import ClipGeometry  # noqa: E402
from fwd.motion.edit import animate_along_path  # noqa: E402
from fwd.motion.gaits import CYCLIC_TYPES, GAITS, JUMPS, LEG, LOCOMOTION_TYPES  # noqa: E402
from fwd.motion.metrics import stance_slides, stride_lengths  # noqa: E402
from test_motion import test_paths  # noqa: E402

REAL_WALKS = ("walk__cmu16_15", "walk__cmu16_32", "walk__cmu69_03", "walk__snu_wd2_WalkForwardVFast00")
TURNING = (
    "turn45L_walk__cmu16_11", "turn45R_walk__cmu16_13", "turn90R_walk__cmu16_19", "turn90R_walk__cmu69_22",
    "turn90L_smooth_walk__cmu69_31", "turn90L_walk__snu_walk_left_90degree",
    "curve_walk__snu_woddy2_spiral_ffffast_left", "turn180_walk__snu_wd2_u-turn_1",
)
HEADER = (f"{'clip':<34} {'path':<40} {'frames':>6} {'adh mean%':>9} {'max%':>6} {'stride m':>8} "
          f"{'orig m':>7} {'d%':>5} {'chord m':>7} {'skate cm':>8} {'max':>5} {'src max':>7} {'ms':>5}")


def row(clip_name: str, path_name: str, animation, original_stride: float | None, source_skate: float | None, ms: float) -> str:
    s = animation.summary()
    adh = s["path_adherence"]
    skate = s["foot_skate"]
    stride = s["stride_m_human"]
    diff = (stride / original_stride - 1) * 100 if stride and original_stride else float("nan")
    fmt = lambda v, d=2: "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.{d}f}"  # noqa: E731
    return (f"{clip_name:<34} {path_name:<40} {s['frames']:>6} {adh['mean_leg'] * 100:>9.2f} {adh['max_leg'] * 100:>6.1f} "
            f"{fmt(stride):>8} {fmt(original_stride):>7} {fmt(diff, 1):>5} {fmt(s['stride_chord_m_human']):>7} "
            f"{skate['mean_cm_human']:>8.2f} {skate['max_cm_human']:>5.2f} {fmt(source_skate, 1):>7} {ms:>5.0f}")


def real_rows(corpus: Path) -> None:
    mocap = corpus / "mocap"
    for walk in REAL_WALKS:
        clip = read_bvh(mocap / "bvh" / f"{walk}.bvh")
        geometry = ClipGeometry.of(clip)
        stride = float(stride_lengths(geometry).mean())
        source_skate = float(stance_slides(geometry).max() * 100)
        for turning in TURNING:
            derived = np.load(mocap / "derived" / f"{turning}.npz")
            window = int(1.2 * float(derived["fps"]))
            path = uniform_filter1d(derived["root_xz"].astype(float), window, axis=0, mode="nearest") * 1000
            t = time.perf_counter()
            animation = animate_along_path(path, "walk", geometry.leg * 1000, clip=clip)
            ms = (time.perf_counter() - t) * 1000
            print(row(walk, turning, animation, stride, source_skate, ms))


def canonical_rows() -> None:
    for kind in LOCOMOTION_TYPES:
        stride = GAITS[kind].stride * LEG if kind in CYCLIC_TYPES else None
        for name, path in test_paths().items():
            t = time.perf_counter()
            animation = animate_along_path(path, kind, LEG * 1000)
            ms = (time.perf_counter() - t) * 1000
            label = name if kind in CYCLIC_TYPES else f"{name} (jump {JUMPS[kind].distance * LEG:.2f} m)"
            print(row(f"canonical {kind}", label, animation, stride, None, ms))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "corpus")
    args = parser.parse_args()
    print(HEADER)
    if (args.corpus / "mocap").is_dir():
        real_rows(args.corpus)
    else:
        print(f"(corpus not found at {args.corpus}: real-clip rows skipped)")
    canonical_rows()
    return 0


if __name__ == "__main__":
    sys.exit(main())
