"""``fwd demo`` — the whole pipeline on the simulated device, no hardware, no config."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from fwd.analyzing import make_analyzer, performance_json
from fwd.drivers.registry import open_driver
from fwd.model import Performance
from fwd.pipeline import performances_from_source
from fwd.cli._common import StopFlag
from fwd.cli.record import record_fwdrec
from fwd.service.config import ProfileSettings, option_type

# one performance of each type; the cyclic ones on different path shapes
PROGRAMME: tuple[tuple[str, str], ...] = (
    ("walk", "turn90"), ("jog", "straight"), ("run", "turn45"), ("sneak", "straight"),
    ("march", "curve"), ("jump_up", "straight"), ("jump_short", "straight"), ("jump_long", "straight"),
    ("walk", "turn180"),
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="run the whole pipeline on the simulated finger walker",
        description="Simulate one finger-walking performance of each locomotion type (some turning), record each "
        "to a .fwdrec file, replay it through the pipeline (tracking, segmentation, path, features, "
        "classification, motion editing where available) and print a table. Outputs (recordings, JSON results, "
        "BVH animations at human scale in metres and previews when motion is available) go to ./fwd-demo/.",
        epilog="example:\n  fwd demo --finger-mm 80 --seed 3",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("fwd-demo"), help="output folder (default ./fwd-demo)")
    parser.add_argument("--finger-mm", type=option_type(ProfileSettings, "finger_mm"), default=75.0, help="the simulated performer's finger length (mm)")
    parser.add_argument("--seed", type=int, default=1, help="simulation seed (default 1)")
    parser.add_argument("--no-animation", action="store_true", help="skip motion editing and previews")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    analyze = make_analyzer(args.finger_mm, animate=not args.no_animation)
    rows: list[dict[str, Any]] = []
    started = time.monotonic()
    for n, (kind, path) in enumerate(PROGRAMME, 1):
        name = demo_recording_name(n, kind, path).removesuffix(".fwdrec")
        print(f"[{n}/{len(PROGRAMME)}] {kind} along {path} ...", file=sys.stderr, flush=True)
        recording = args.out / f"{name}.fwdrec"
        uri = f"sim:?type={kind}&path={path}&finger_mm={args.finger_mm}&seed={args.seed + n}&subject=demo"
        record(uri, recording)
        for perf in performances_from_source(f"replay:{recording}"):
            analyze(perf)
            outputs = write_outputs(perf, args.out, name)
            result = performance_json(perf)
            result["performed"] = {"type": kind, "path": path}
            result["outputs"] = outputs
            (args.out / f"{name}.json").write_text(json.dumps(result, indent=1) + "\n")
            rows.append(result)
    print_table(rows)
    summary = [{"performed": r["performed"], "type": r.get("type"), "footprints": len(r["footprints"])} for r in rows]
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"\n{len(rows)} performances in {time.monotonic() - started:.1f} s; outputs in {args.out}/", flush=True)
    return 0


def demo_recording_name(number: int, kind: str, path: str) -> str:
    """The file the demo records its ``number``-th performance to (from 1)."""
    return f"{number:02d}_{kind}_{path}.fwdrec"


def record(uri: str, path: Path) -> None:
    record_fwdrec(open_driver(uri), path, {}, StopFlag(), None)


def write_outputs(perf: Performance, out: Path, name: str) -> dict[str, str]:
    outputs: dict[str, str] = {"recording": f"{name}.fwdrec", "json": f"{name}.json"}
    animation = perf.analysis.animation
    if animation is None:
        return outputs
    (out / f"{name}.bvh").write_text(animation.to_bvh())
    outputs["bvh"] = f"{name}.bvh"
    try:
        from fwd.motion.preview import render_preview

        assert perf.analysis.path is not None  # an animation follows a path
        render_preview(animation, perf.analysis.path.points, perf.footprints, out / f"{name}.png", title=name)
        outputs["preview"] = f"{name}.png"
    except ImportError as exc:
        print(f"  (no preview: {exc})", file=sys.stderr)
    return outputs


def print_table(rows: list[dict[str, Any]]) -> None:
    header = (f"\n{'performed':<11} {'path':<9} {'footprints':>10} {'merged':>6} {'dur s':>6} "
              f"{'classified':<11} {'p':>5} {'path mm':>8} {'iter':>4} {'frames':>6}")
    print(header)
    print("-" * (len(header) - 1))
    for r in rows:
        merged = sum(f["merged"] for f in r["footprints"])
        duration = r["t_end"] - r["t_begin"]
        kind = r.get("type") or "-"
        prob = r.get("probabilities", {}).get(kind)
        path = r.get("path", {})
        frames = r.get("animation", {}).get("frames")
        print(f"{r['performed']['type']:<11} {r['performed']['path']:<9} {len(r['footprints']):>10} {merged:>6} "
              f"{duration:>6.2f} {kind:<11} {'-' if prob is None else f'{prob:.2f}':>5} "
              f"{'-' if not path else format(path['length_mm'], '.0f'):>8} {path.get('iterations', '-'):>4} "
              f"{'-' if frames is None else frames:>6}")
