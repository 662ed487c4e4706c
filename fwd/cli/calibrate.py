"""``fwd calibrate`` — measure a user's finger length and store it in their profile."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fwd.analysis.profiles import Profile, profile_path, save_profile
from fwd.cli._common import StopFlag, add_seconds_argument, frames, open_source
from fwd.errors import AnalysisError, ConfigError
from fwd.model import Touch
from fwd.service.config import ProfileSettings, option_type
from fwd.tracker import Tracker


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "calibrate", help="measure a user's finger length (two touches or a hand image) into their profile",
        description="Measure the finger length analysis normalises by (section 4.2) and store it in the user's "
        "profile ($XDG_CONFIG_HOME/fwd/profiles/USER.json). Either touch the table twice with the same finger, "
        "first with the fingertip, then with the base of the finger where it meets the palm; or give a hand "
        "intensity image (--image) with its scale (--mm-per-pixel); or set the length (--finger-mm).",
        epilog="examples:\n  fwd calibrate --user ana hidraw:/dev/hidraw0\n  fwd calibrate --user ana taps.fwdrec\n"
        "  fwd calibrate --user ana --image hand.png --mm-per-pixel 0.5\n  fwd calibrate --user ana --finger-mm 78",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", nargs="?", metavar="SOURCE", help="device URI or recording with the two touches")
    parser.add_argument("--user", required=True, help="profile name (letters, digits, . _ -)")
    parser.add_argument("--image", type=Path, metavar="FILE.png", help="hand intensity image (bright hand on dark)")
    parser.add_argument("--mm-per-pixel", type=float, metavar="F", help="scale of --image")
    parser.add_argument("--threshold", type=float, metavar="T", help="intensity threshold 0-1 for --image (default Otsu)")
    parser.add_argument("--finger-mm", type=option_type(ProfileSettings, "finger_mm"), metavar="F", help="set the length directly")
    parser.add_argument("--profile-dir", type=Path, metavar="DIR", help="profiles folder (default $XDG_CONFIG_HOME/fwd/profiles)")
    parser.add_argument("--json", action="store_true", help="print the stored profile as JSON")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fwd.analysis.calibrate import checked_length, finger_from_touches

    chosen = [x is not None for x in (args.source, args.image, args.finger_mm)]
    if sum(chosen) != 1:
        raise ConfigError("give exactly one of SOURCE (two touches), --image FILE.png or --finger-mm F")
    profile_path(args.user, args.profile_dir)  # reject a bad user name before measuring
    if args.image is not None:
        profile = measure_image(args)
    elif args.finger_mm is not None:
        profile = Profile(args.user, checked_length(args.finger_mm, "--finger-mm"), "manual")
    else:
        if sys.stdin.isatty() and not args.json:
            print("touch with the fingertip, lift, then touch with the base of the same finger", file=sys.stderr)
        profile = Profile(args.user, finger_from_touches(first_touches(args.source, 2, args.seconds)), "touch",
                          {"source": args.source})
    path = save_profile(profile, args.profile_dir)
    if args.json:
        print(json.dumps(json.loads(path.read_text())))
    else:
        print(f"{args.user}: finger length {profile.finger_mm:.1f} mm ({profile.method}); saved {path}")
    return 0


def measure_image(args: argparse.Namespace) -> Profile:
    from fwd.analysis.calibrate import finger_from_image
    from fwd.analysis.png import read_png_intensity

    if args.mm_per_pixel is None:
        raise ConfigError("--image needs --mm-per-pixel (the image's scale)")
    hand = finger_from_image(read_png_intensity(args.image), args.mm_per_pixel, args.threshold)
    details = {"image": str(args.image), "index_mm": round(hand.index_mm, 2), "middle_mm": round(hand.middle_mm, 2),
               "threshold": round(hand.threshold, 4)}
    return Profile(args.user, hand.finger_mm, "image", details)


def first_touches(source: str, count: int, seconds: float | None) -> list[Touch]:
    """The first ``count`` touches that went down and came up again on the source."""
    driver = open_source(source)
    tracker = Tracker()
    live: dict[int, Touch] = {}
    done: list[Touch] = []
    stop = StopFlag().install()

    def take(events: list) -> None:
        for event in events:
            contact = event.contact
            if event.kind == "down":
                live[contact.id] = Touch(contact.id, event.device, [contact])
            elif contact.id in live:
                live[contact.id].samples.append(contact)
                if event.kind == "up":
                    done.append(live.pop(contact.id))

    for frame in frames(driver, stop, seconds):
        take(tracker.feed(frame))
        # a recording is read to its end: more touches than asked for mean it holds a
        # performance, not a calibration (a live table stops at the asked-for touches)
        if len(done) >= count and driver.paced:
            break
    take(tracker.flush())
    if len(done) > count:
        raise AnalysisError(f"{source}: {len(done)} touches, where a calibration is exactly {count} (fingertip, "
                            "then finger base): this looks like a performance; record the two touches alone")
    return sorted(done, key=lambda t: t.t_down)[:count]
