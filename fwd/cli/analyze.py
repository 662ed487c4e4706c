"""``fwd analyze SOURCE`` — one object per performance: footprints, exclusions and analysis."""

from __future__ import annotations

import argparse

from fwd.analyzing import make_analyzer, performance_json
from fwd.cli._common import StopFlag, add_model_argument, add_seconds_argument, chosen_model, add_source_argument, fmt, open_source, print_json, quiet_ticks
from fwd.model import Performance
from fwd.pipeline import Pipeline, finished_performances
from fwd.segment import SegmenterOptions
from fwd.service.config import ProfileSettings, SegmentationSettings, option_type


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "analyze", help="segment a source into performances and analyse each",
        description="Run the tracker and segmenter over a source and print one result per performance "
        "(footprints at first contact, merged double stances, excluded contacts, and the path, features, "
        "locomotion type and animation summary). Every performance that began is printed: one set aside "
        "instead of analysed (e.g. a stray tap with fewer than two footprints) says so, with the reason "
        "(\"discarded\" in --json). On a live source it prints each performance when it ends.",
        epilog="examples:\n  fwd analyze 'sim:?type=run&path=turn90&count=3' --json\n  fwd analyze session.fwdrec --finger-mm 78",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_source_argument(parser)
    parser.add_argument("--json", action="store_true", help="one JSON object per performance")
    parser.add_argument("--finger-mm", type=option_type(ProfileSettings, "finger_mm"), metavar="F",
                        help="the performer's finger length in mm (default: the recording's label, else 75)")
    parser.add_argument("--user", metavar="NAME",
                        help="take the finger length from this user's profile (made by `fwd calibrate --user NAME`)")
    parser.add_argument("--profile-dir", metavar="DIR", help="where profiles live (default ~/.config/fwd/profiles)")
    parser.add_argument("--idle-gap", type=option_type(SegmentationSettings, "idle_gap_s"),
                        default=SegmentationSettings().idle_gap_s, metavar="S",
                        help="seconds without contact that end a performance (default 0.8)")
    parser.add_argument("--animate", action="store_true", help="also edit a full-body animation per performance")
    add_model_argument(parser)
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    stop = StopFlag().install()
    driver = open_source(args.source)
    pipeline = Pipeline(SegmenterOptions(idle_gap=args.idle_gap))
    labels: dict = {}
    started = False
    finger_mm = args.finger_mm
    if finger_mm is None and args.user:
        from fwd.analysis.profiles import load_finger_mm

        finger_mm = load_finger_mm(args.user, args.profile_dir)
    analyze = make_analyzer(finger_mm, model=chosen_model(args), animate=args.animate)
    if not args.json:
        print(HEADER)
    for item in quiet_ticks(driver, stop, args.seconds):
        if isinstance(item, float):  # a quiet moment on a live source: let performances end
            for perf in finished_performances(pipeline.tick(item)):
                report(perf, labels, analyze, args.json)
            continue
        frame = item
        if not started:  # the driver knows its labels and size once it is open
            started = True
            labels = driver.labels
            pipeline.adopt(driver)
        for perf in finished_performances(pipeline.feed(frame)):
            report(perf, labels, analyze, args.json)
    for perf in finished_performances(pipeline.flush()):
        report(perf, labels or driver.labels, analyze, args.json)
    return 0


HEADER = f"{'perf':>4}  {'t_begin':>8}  {'dur s':>6}  {'footprints':>10}  {'merged':>6}  {'excluded':<14}  {'type':<16}  {'path mm':>7}"


def report(perf: Performance, labels: dict, analyze, as_json: bool) -> None:
    if labels.get("finger_mm"):
        perf.finger_mm = float(labels["finger_mm"])
    if not perf.discarded:
        analyze(perf)
    body = performance_json(perf)
    if as_json:
        print_json(body)
        return
    excluded = ",".join(f"{k}={v}" for k, v in sorted(perf.excluded.items())) or "-"
    merged = sum(f.merged for f in perf.footprints)
    kind = f"discarded:{perf.discarded}" if perf.discarded else body.get("type", "-")
    length = body.get("path", {}).get("length_mm")
    print(f"{perf.index:>4}  {perf.t_begin:>8.2f}  {perf.duration:>6.2f}  {len(perf.footprints):>10}  {merged:>6}  "
          f"{excluded:<14}  {kind:<16}  {fmt(length, 0):>7}", flush=True)
