"""``fwd animate SOURCE -o OUT.bvh|OUT.json`` — full-body animation of each performance."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TYPE_CHECKING
import json
import math
from dataclasses import dataclass
from pathlib import Path

from fwd.cli._common import LazyChoices, print_json, read_text_argument, source_uri
from fwd.errors import ConfigError, FwdError, MotionError
from fwd.model import Performance, json_value
from fwd.model import LOCOMOTION_TYPES
from fwd.service.config import MotionSettings, ProfileSettings, option_type

if TYPE_CHECKING:
    from fwd.motion.world import WorldScale
    import numpy as np

    from fwd.motion.skeleton import Clip

DEFAULT_FINGER_MM = 75.0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "animate", help="edit a full-body animation along each performance's path",
        description="Estimate each performance's path, classify its locomotion type (or take --type), "
        "edit the canonical clip of that type along the path, and write BVH or a JSON clip (Y up; X = table x, "
        "Z = table y). By default the character has human scale (a 0.82 m leg, or --human-leg-m) and one table "
        "millimetre is leg / finger length metres, as engines and animation tools expect; --scale finger "
        "keeps the leg equal to the finger (one table mm = one mm), overlaying the table. BVH numbers are "
        "metres (--bvh-unit cm for tools that assume centimetres). "
        "SOURCE is a recording / device URI or a footprints JSON file {\"footprints\": [{x, y, t_down, t_up}]}. "
        "Performances are numbered as `fwd analyze` numbers them (from 0); with several, the first is "
        "written to OUT and performance N after it to OUT-N (walk.bvh, walk-1.bvh, ...).",
        epilog="examples:\n  fwd animate walk.fwdrec -o walk.bvh --preview walk.png\n"
        "  fwd animate steps.json --type jog --finger-mm 80 -o jog.json\n"
        "  fwd animate walk.fwdrec -o walk.bvh --bvh-unit cm          (MotionBuilder, Maya)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", metavar="SOURCE", help="recording, device URI or footprints JSON file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.bvh|OUT.json")
    parser.add_argument("--type", choices=LOCOMOTION_TYPES, help="locomotion type (default: classified)")
    parser.add_argument("--finger-mm", type=option_type(ProfileSettings, "finger_mm"), metavar="F", help="finger length in mm (default: recording label, else 75)")
    parser.add_argument("--scale", choices=LazyChoices("fwd.motion.world", "SCALES"), default="human", metavar="SCALE",
                        help="%(choices)s; human: a person's leg (default); finger: leg = finger length, table millimetres")
    parser.add_argument("--human-leg-m", type=option_type(MotionSettings, "human_leg_m"), metavar="M",
                        help="the character's leg at human scale (default: the clip's own, 0.82 m)")
    parser.add_argument("--bvh-unit", choices=LazyChoices("fwd.motion.world", "BVH_UNITS"),
                        default="m", metavar="UNIT", help="unit of BVH numbers: %(choices)s (default m)")
    parser.add_argument("--clip", type=Path, metavar="FILE.bvh", help="edit this BVH clip instead of the canonical one")
    parser.add_argument("--loop", metavar="START:STOP", help="loop frame range of --clip (default: searched)")
    parser.add_argument("--clips", type=Path, metavar="FOLDER", help="a clip library folder with clips.json")
    parser.add_argument("--retime", action="store_true", help="retime toward the performance's duration (within +-30%%)")
    parser.add_argument("--preview", type=Path, metavar="OUT.png", help="also draw a preview image (needs fwd[plot])")
    parser.add_argument("--json", action="store_true", help="print each animation's summary as JSON")
    parser.set_defaults(func=run)


@dataclass
class _Job:
    performance: Performance
    path: np.ndarray
    kind: str


def run(args: argparse.Namespace) -> int:
    if args.output.suffix.lower() not in (".bvh", ".json"):
        raise ConfigError(f"output {args.output} must end in .bvh or .json")
    world = _world(args)
    from fwd.motion.edit import animate_along_path

    performances = _performances(args.source)
    if not performances:
        raise MotionError(f"{args.source}: no performance with footprints found")
    library = _library(args)
    written = 0
    first = performances[0].index
    for perf in performances:
        number = perf.index  # as `fwd analyze` numbers it
        finger = args.finger_mm or (perf.finger_mm if math.isfinite(perf.finger_mm) else DEFAULT_FINGER_MM)
        job = _prepare(perf, args.type, finger)
        clip = library(job.kind)
        animation = animate_along_path(job.path, job.kind, finger, perf.footprints, clip=clip, retime=args.retime)
        out = _numbered(args.output, number, first)
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.suffix.lower() == ".bvh":
            out.write_text(animation.to_bvh(world, args.bvh_unit))
        else:
            out.write_text(json.dumps(json_value(animation.to_json(world))) + "\n")
        summary = animation.summary()
        preview = None
        if args.preview:
            from fwd.motion.preview import render_preview

            preview = render_preview(animation, job.path, perf.footprints, _numbered(args.preview, number, first),
                                     title=f"{Path(args.source).name} #{number}: {job.kind}")
        _report(number, job.kind, finger, out, preview, summary, args.json)
        written += 1
    return 0 if written else 1


def _world(args: argparse.Namespace) -> WorldScale:
    leg = args.human_leg_m  # checked as [motion] human_leg_m is, by its argparse type
    if leg is not None and args.scale == "finger":
        raise ConfigError("--human-leg-m applies to --scale human")
    from fwd.motion.world import WorldScale

    return WorldScale(args.scale, leg)


def _performances(source: str) -> list[Performance]:
    path = Path(source)
    if path.suffix.lower() == ".json":
        from fwd.analysis.footprints import footprints_from_json

        try:
            data = json.loads(read_text_argument(source, "a footprints JSON file"))
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}:{exc.lineno}: not valid JSON: {exc.msg}") from None
        footprints = footprints_from_json(data, str(path))
        if not footprints:
            return []
        finger = data.get("finger_mm") if isinstance(data, dict) else None
        perf = Performance(
            index=0, device=str(path), t_begin=min(f.t_down for f in footprints),
            t_end=max(f.t_up for f in footprints), footprints=list(footprints),
            finger_mm=float(finger) if isinstance(finger, (int, float)) and not isinstance(finger, bool) else math.nan,
        )
        return [perf]
    from fwd.pipeline import performances_from_source

    return [p for p in performances_from_source(source_uri(source)) if p.footprints]


def _prepare(perf: Performance, kind: str | None, finger_mm: float) -> _Job:
    from fwd.analysis.path import estimate_path

    path = estimate_path(perf.footprints).points
    if len(path) == 0:
        raise MotionError(f"performance {perf.index}: no path could be estimated")
    if kind is None:
        kind = _classify(perf, finger_mm)
    import numpy as np

    return _Job(perf, np.asarray(path, dtype=float), kind)


def _classify(perf: Performance, finger_mm: float) -> str:
    try:
        from fwd.analysis import analyze_performance
    except ImportError as exc:
        raise MotionError(f"no classifier available ({exc}); give --type") from None
    try:
        kind = analyze_performance(perf, finger_mm)["type"]
    except FwdError as exc:
        raise MotionError(f"performance {perf.index}: cannot classify ({exc}); give --type") from None
    if kind not in LOCOMOTION_TYPES:
        raise MotionError(f"performance {perf.index}: classifier returned unknown type {kind!r}; give --type")
    return kind


def _library(args: argparse.Namespace) -> Callable[[str], "Clip | None"]:
    if args.clip and args.clips:
        raise ConfigError("give either --clip or --clips, not both")
    if args.loop and not args.clip:
        raise ConfigError("--loop applies to --clip")
    if args.clip:
        from fwd.motion.library import load_user_clip

        loop = _parse_loop(args.loop) if args.loop else None
        return lambda kind: load_user_clip(args.clip, kind, loop)
    if args.clips:
        from fwd.motion.library import ClipLibrary

        library = ClipLibrary.from_folder(args.clips)
        return library.clip
    return lambda kind: None


def _parse_loop(text: str) -> tuple[int, int]:
    try:
        start, stop = (int(v) for v in text.split(":"))
    except ValueError:
        raise ConfigError(f"--loop must be START:STOP frame numbers, got {text!r}") from None
    return start, stop


def _numbered(path: Path, number: int, first: int) -> Path:
    """OUT for the first performance, OUT-N for performance N after it."""
    return path if number == first else path.with_name(f"{path.stem}-{number}{path.suffix}")


def _report(number: int, kind: str, finger: float, out: Path, preview: Path | None, summary: dict, as_json: bool) -> None:
    if as_json:
        print_json(json_value({"performance": number, "type": kind, "finger_mm": finger, "output": str(out),
                               "preview": str(preview) if preview else None, "animation": summary}))
        return
    adherence = summary["path_adherence"]
    skate = summary["foot_skate"]
    line = (f"#{number} {kind:<10} {summary['frames']:>5} frames {summary['duration_s']:5.1f} s  "
            f"root to path {adherence['mean_mm']:.1f} mm  foot skate {skate['max_cm_human']:.1f} cm  -> {out}")
    if preview:
        line += f", {preview}"
    print(line)

