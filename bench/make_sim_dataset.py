"""Write a reproducible dataset of simulated, labelled recordings for fwd train / evaluate.

Ten simulated users (each with its own style and finger length), every locomotion type,
two recordings per user and type on different path shapes, two performances per recording.
Run: python bench/make_sim_dataset.py OUT_DIR [--subjects N] [--count K]
It is simulated data: accuracy on it says how well the features separate the simulator's
types across its simulated users, not how well fwd classifies real people.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from fwd.model import CYCLIC_TYPES, LOCOMOTION_TYPES
from fwd.cli import main as fwd_main
from fwd.cli._common import progress_line

SHAPES = ("straight", "turn45", "turn90", "turn180", "curve")


def subject_finger_mm(index: int) -> float:
    """Adult index/middle finger lengths spread around 75 mm (seeded, so reproducible)."""
    return float(np.round(np.random.default_rng(1000 + index).uniform(64.0, 88.0), 1))


def uris(subjects: int, count: int) -> list[tuple[str, str]]:
    out = []
    for s in range(subjects):
        subject = f"sim{s + 1:02d}"
        finger = subject_finger_mm(s)
        for t, kind in enumerate(LOCOMOTION_TYPES):
            for r in range(2):
                shape = SHAPES[(s + t + 2 * r) % len(SHAPES)] if kind in CYCLIC_TYPES else "straight"
                seed = 100 * s + 10 * t + r
                uri = (f"sim:?type={kind}&path={shape}&finger_mm={finger}&seed={seed}"
                       f"&count={count}&subject={subject}")
                out.append((f"{subject}_{kind}_{r}.fwdrec", uri))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="write simulated labelled recordings")
    parser.add_argument("out", type=Path)
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--count", type=int, default=2, help="performances per recording")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = uris(args.subjects, args.count)
    progress = progress_line("")  # None into a pipe or a file: no \r redraws kept there
    for number, (name, uri) in enumerate(jobs, 1):
        status = fwd_main(["record", uri, "-o", str(args.out / name)])
        if status:
            return status
        if progress is not None:
            progress(number, len(jobs), name)
    print(f"wrote {len(jobs)} recordings to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
