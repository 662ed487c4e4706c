"""Live motion through the daemon: how soon the character's foot is down, and how well it moves.

    python bench/live_latency.py [--types walk run ...] [--count 2] [--seed 11] [--corpus ../shared/corpus] [--unpaced]
    python bench/live_latency.py --unpaced --count 3 --seeds 1-10,40,70 [--types ...]

For each type, ``fwd run`` serves the simulator in real time (``realtime=1``) and this
process subscribes to everything it publishes. Per footprint (every finger landing, the
``footprint`` message's ``t_down``): the time to the first pose with a foot planted on it —
within 0.25 finger lengths, lower than 0.05 finger lengths and slower than the corpus contact
rule's 1.22 leg lengths/s — in stream time and as received (the pose's own delay added).
Per pose: its wall-clock delay (received minus stream time; the simulator's clock is this
machine's monotonic clock), the live root's distance to the final path (finger lengths).
Per stance: foot skate, the horizontal slide of planted markers, at human scale, the measure
``bench/motion_quality.py`` reports, beside the corpus motion capture of the same type. Per
frame: the largest joint angular speed, beside the canonical clip's own maximum. The last
rows repeat a walk with two performers at once (``performers=2``): pose rate and delay each.
For comparison, "clip after lift" is when the whole-clip ``animation`` message arrived after
the last finger lifted (the only motion before live poses; the paper's is offline), for the
performances that ended by their idle gap (the last of a run ends as the simulator closes).
Medians and 95th percentiles; one run on a shared machine, so timings are noisy.
With ``--seeds`` each seed runs in turn (its rows labelled with it) and a summary per type
follows: footprints planted and missed, the per-seed skate mean (its mean, its worst and in
how many seeds it is above the mocap), the worst joint speed ratio and in how many seeds it
is above 1.5, the worst 95th percentile touch-down to planted and the worst root median.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import zmq

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fwd import wire  # noqa: E402
from fwd.motion.bvh import read_bvh  # noqa: E402
from fwd.motion.contacts import ClipGeometry  # noqa: E402
from fwd.motion.gaits import LOCOMOTION_TYPES, canonical_clip  # noqa: E402
from fwd.motion.live_measures import first_planted, stance_skate_cm  # noqa: E402
from fwd.motion.metrics import distance_to_polyline, joint_speeds, stance_slides  # noqa: E402
from fwd.segment import SegmenterOptions  # noqa: E402

FINGER_MM = 75.0
RATE_HZ = 60.0  # the daemon's default pose rate
IDLE_GAP_S = SegmenterOptions().idle_gap
WAIT_S = 1.0  # a footprint without a planted foot this long after it landed counts as missed
HUMAN_LEG_M = 0.82


@dataclass
class Capture:
    """Everything one daemon run published, with arrival times."""

    landings: list[dict] = field(default_factory=list)
    poses: dict[int, list[tuple[float, dict]]] = field(default_factory=dict)
    skeletons: dict[int, dict] = field(default_factory=dict)
    paths: dict[int, np.ndarray] = field(default_factory=dict)
    lifts: dict[int, float] = field(default_factory=dict)
    clip_after_lift: list[float] = field(default_factory=list)
    problems: int = 0


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"


def capture(uri: str) -> Capture:
    endpoint = free_endpoint()
    context = zmq.Context.instance()
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
    sub.setsockopt(zmq.RCVHWM, 0)
    sub.connect(endpoint)
    daemon = subprocess.Popen([sys.executable, "-m", "fwd", "run", "--device", uri, "--publish", endpoint,
                               "--once", "--quiet", "--finger-mm", str(FINGER_MM)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    got = Capture()
    try:
        while True:
            if sub.poll(200):
                topic, payload = sub.recv_multipart()
                record(got, time.monotonic(), topic, payload)
            elif daemon.poll() is not None:
                break
    finally:
        if daemon.poll() is None:
            daemon.terminate()
            daemon.wait(10)
        sub.close(0)
    return got


def capture_unpaced(uri: str) -> Capture:
    """The same messages from a daemon in this process reading the simulator as fast as it
    can: stream-time figures only (no delays, no clip timing), in seconds instead of minutes."""
    from fwd.analyzing import make_analyzer
    from fwd.daemon import Daemon
    from fwd.live import LiveStage

    got = Capture()

    def seen(kind: str, device: str, body: dict) -> None:
        record_body(got, body["t"], kind, {"v": wire.MINOR, "seq": 1, "device": device, **body})

    Daemon([uri], None, live=LiveStage(RATE_HZ, finger_mm=FINGER_MM), on_performance=make_analyzer(animate=False),
           clock=lambda: 0.0, on_event=seen).run()
    return got


def record(got: Capture, received: float, topic: bytes, payload: bytes) -> None:
    import json

    kind, _ = wire.parse_topic(topic)
    record_body(got, received, kind, json.loads(payload))


def record_body(got: Capture, received: float, kind: str, body: dict) -> None:
    got.problems += len(wire.validate(kind, body))
    perf = body.get("performance")
    if kind == "footprint" and not body["final"] and not body["merged"]:
        got.landings.append(body)
    elif kind == "pose":
        got.poses.setdefault(perf, []).append((received, body))
    elif kind == "skeleton":
        got.skeletons[perf] = body
    elif kind == "path":
        got.paths[perf] = np.asarray(body["points"], dtype=float).reshape(-1, 2)
    elif kind == "performance" and body["state"] == "end" and body["footprints"]:
        lift = max(f["t_up"] for f in body["footprints"])
        # the last performance of a run ends when the simulator closes, right after its
        # last lift, not when the idle gap has passed: it says nothing of the wait
        if body["t"] - lift >= IDLE_GAP_S - 1e-3:
            got.lifts[perf] = lift
    elif kind == "animation" and perf in got.lifts:
        got.clip_after_lift.append(received - got.lifts[perf])


def pose_arrays(stream: list[tuple[float, dict]]) -> dict[str, np.ndarray]:
    stream = [(r, b) for r, b in stream if b["provisional"]]
    return {
        "received": np.array([r for r, _ in stream]),
        "t": np.array([b["t"] for _, b in stream]),
        "frame": np.array([b["frame"] for _, b in stream]),
        "feet": np.array([[b["feet"]["left"], b["feet"]["right"]] for _, b in stream]).reshape(-1, 2, 3),
        "root": np.array([b["root"] for _, b in stream]).reshape(-1, 3),
        "joints": np.array([b["joints"] for _, b in stream]),
    }


def planted_latencies(got: Capture) -> tuple[list[float], list[float], int]:
    """(stream-time latencies, as-received latencies, footprints never planted)."""
    stream_lat, wall_lat, missed = [], [], 0
    arrays = {perf: pose_arrays(s) for perf, s in got.poses.items()}
    for landing in got.landings:
        a = arrays.get(landing["performance"])
        k = None if a is None else first_planted(a["t"], a["frame"], a["feet"], landing["x"], landing["y"],
                                                 landing["t_down"], FINGER_MM, WAIT_S)
        if k is None:
            missed += 1
            continue
        stream_lat.append(a["t"][k] - landing["t_down"])
        wall_lat.append(a["received"][k] - landing["t_down"])
    return stream_lat, wall_lat, missed


def live_skate_cm(got: Capture) -> list[float]:
    slides: list[float] = []
    for perf, stream in got.poses.items():
        a = pose_arrays(stream)
        skeleton = got.skeletons.get(perf)
        if skeleton is None or len(a["t"]) < 10:
            continue
        slides += list(stance_skate_cm(skeleton, a["root"], a["joints"], RATE_HZ))
    return slides


def live_angular_speeds(got: Capture) -> np.ndarray:
    """Degrees per second of the fastest joint per pose step (steps over a skipped pose left out)."""
    out = []
    for perf, stream in got.poses.items():
        a = pose_arrays(stream)
        skeleton = got.skeletons.get(perf)
        if skeleton is None or len(a["t"]) < 3:
            continue
        speeds = np.degrees(joint_speeds(a["joints"], RATE_HZ, skeleton["end_sites"]))
        out += list(speeds[np.diff(a["frame"]) == 1])
    return np.asarray(out)


def canonical_max_speed(kind: str) -> float:
    clip = canonical_clip(kind)
    return float(np.degrees(joint_speeds(clip.rotations, clip.fps, clip.skeleton.end_sites)).max())


def mocap_skate_cm(corpus: Path, kind: str) -> float | None:
    files = sorted((corpus / "mocap" / "bvh").glob(f"{kind}__*.bvh"))
    slides: list[float] = []
    for path in files:
        slides += list(stance_slides(ClipGeometry.of(read_bvh(path))) * 100.0)
    return float(np.mean(slides)) if slides else None


def root_path_fl(got: Capture) -> list[float]:
    out: list[float] = []
    for perf, stream in got.poses.items():
        path = got.paths.get(perf)
        if path is None or len(path) < 2:
            continue
        a = pose_arrays(stream)
        out += list(distance_to_polyline(a["root"][:, :2], path) / FINGER_MM)
    return out


def pose_rate(got: Capture) -> tuple[list[float], list[float]]:
    """Per performance: poses received per second of its stream; every pose's delay (s)."""
    rates, delays = [], []
    for stream in got.poses.values():
        a = pose_arrays(stream)
        if len(a["t"]) > 2:
            rates.append((len(a["t"]) - 1) / (a["t"][-1] - a["t"][0]))
            delays += list(a["received"] - a["t"])
    return rates, delays


def mp(values: list[float] | np.ndarray, scale: float = 1.0, digits: int = 0) -> str:
    if len(values) == 0:
        return "-"
    v = np.asarray(values) * scale
    return f"{np.median(v):.{digits}f} / {np.percentile(v, 95):.{digits}f}"


@dataclass
class TypeFigures:
    """One type's figures from one daemon run."""

    total: int
    missed: int
    stream_lat: list[float]
    wall_lat: list[float]
    delays: list[float]
    rates: list[float]
    root: list[float]
    skate: list[float]
    mocap: float | None
    speeds: np.ndarray
    canonical: float
    clip: float
    problems: int

    @property
    def ratio(self) -> float:
        return float(self.speeds.max()) / self.canonical if len(self.speeds) else float("nan")

    @property
    def skate_mean(self) -> float:
        return float(np.mean(self.skate)) if self.skate else float("nan")


@lru_cache(maxsize=None)
def mocap_skate_cached(corpus: Path, kind: str) -> float | None:
    # every seed of a sweep compares with the same clips: read them once
    return mocap_skate_cm(corpus, kind) if corpus.exists() else None


def figures(kind: str, got: Capture, corpus: Path) -> TypeFigures:
    stream_lat, wall_lat, missed = planted_latencies(got)
    rates, delays = pose_rate(got)
    clip = float(np.median(got.clip_after_lift)) if got.clip_after_lift else float("nan")
    return TypeFigures(len(got.landings), missed, stream_lat, wall_lat, delays, rates, root_path_fl(got),
                       live_skate_cm(got), mocap_skate_cached(corpus, kind), live_angular_speeds(got),
                       canonical_max_speed(kind), clip, got.problems)


def type_row(label: str, f: TypeFigures) -> str:
    mocap = f.mocap if f.mocap is not None else float("nan")
    return (f"{label:<11}{f.total:>4} {100.0 * (f.total - f.missed) / max(f.total, 1):>6.0f}% "
            f"{mp(f.stream_lat, 1000):>11} {mp(f.wall_lat, 1000):>11} {mp(f.delays, 1000, 1):>11} "
            f"{np.median(f.rates) if f.rates else 0:>6.1f} {mp(f.root, 1, 3):>13} {f.skate_mean:>7.2f} "
            f"{mocap:>6.2f} {mp(f.speeds):>11} {f.canonical:>6.0f} {f.ratio:>5.2f} {f.clip:>6.2f} {f.problems:>4}")


HEADER = (f"{'type':<11}{'fps':>4} {'planted':>7} {'down->plant':>11} {'as recvd':>11} {'pose delay':>11} "
          f"{'rate':>6} {'root-path fl':>13} {'skate':>7} {'mocap':>6} {'joint deg/s':>11} {'canon':>6} "
          f"{'ratio':>5} {'clip s':>6} {'bad':>4}\n"
          f"{'':<11}{'':>4} {'':>7} {'ms med/p95':>11} {'ms med/p95':>11} {'ms med/p95':>11} {'Hz':>6} "
          f"{'med / p95':>13} {'cm':>7} {'cm':>6} {'med / p95':>11} {'max':>6} {'max':>5} {'lift':>6} {'msgs':>4}")


SWEEP_HEADER = (f"{'type':<11}{'seeds':>5} {'planted':>7} {'missed':>6} {'skate cm':>8} {'worst':>6} "
                f"{'>mocap':>6} {'mocap':>6} {'ratio':>5} {'>1.5':>4} {'p95 ms':>6} {'root fl':>7}\n"
                f"{'':<11}{'':>5} {'prints':>7} {'prints':>6} {'mean':>8} {'seed':>6} {'seeds':>6} {'cm':>6} "
                f"{'worst':>5} {'seeds':>4} {'worst':>6} {'med wst':>7}")


def sweep_row(kind: str, runs: list[TypeFigures]) -> str:
    """Over seeds: planted footprints, the per-seed skate mean (and how many seeds are above the
    mocap), the worst joint speed ratio, the worst p95 touch-down to planted and root median."""
    skates = np.array([f.skate_mean for f in runs])
    mocap = runs[0].mocap if runs[0].mocap is not None else float("nan")
    ratios = np.array([f.ratio for f in runs])
    p95 = [float(np.percentile(f.stream_lat, 95)) * 1000 for f in runs if f.stream_lat]
    roots = [float(np.median(f.root)) for f in runs if f.root]
    return (f"{kind:<11}{len(runs):>5} {sum(f.total for f in runs):>7} {sum(f.missed for f in runs):>6} "
            f"{np.nanmean(skates):>8.2f} {np.nanmax(skates):>6.2f} {int(np.sum(skates > mocap)):>6} {mocap:>6.2f} "
            f"{np.nanmax(ratios):>5.2f} {int(np.sum(ratios > 1.5)):>4} {max(p95, default=float('nan')):>6.0f} "
            f"{max(roots, default=float('nan')):>7.3f}")


def seed_list(text: str) -> list[int]:
    """"1-10,40,70" -> [1, 2, ..., 10, 40, 70]."""
    seeds: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        seeds += list(range(int(first), int(last or first) + 1))
    return seeds


def type_uri(kind: str, seed: int, args: argparse.Namespace) -> str:
    number = LOCOMOTION_TYPES.index(kind)  # the same seed per type whichever are chosen
    paced = "" if args.unpaced else "&realtime=1"
    return f"sim:?type={kind}&count={args.count}{paced}&seed={seed + number}&finger_mm={FINGER_MM:g}"


def run_types(seed: int, args: argparse.Namespace, label: str = "") -> dict[str, TypeFigures]:
    run = capture_unpaced if args.unpaced else capture
    out = {}
    for kind in args.types:
        out[kind] = figures(kind, run(type_uri(kind, seed, args)), args.corpus)
        print(type_row(kind + label, out[kind]), flush=True)
    return out


def two_performers(args: argparse.Namespace) -> None:
    run = capture_unpaced if args.unpaced else capture
    paced = "" if args.unpaced else "&realtime=1"
    two = run(f"sim:?type=walk&count={args.count}{paced}&seed=5&performers=2&finger_mm={FINGER_MM:g}")
    rates, delays = pose_rate(two)
    print(f"\ntwo performers (walk): {len(two.poses)} performances; pose rate per performance "
          f"{', '.join(f'{r:.1f}' for r in rates)} Hz; pose delay med/p95 {mp(delays, 1000, 1)} ms; "
          f"planted {mp(planted_latencies(two)[0], 1000)} ms")


def sweep(seeds: list[int], args: argparse.Namespace) -> None:
    """Every seed's rows as they come (the type labelled with its seed), then one summary row per type."""
    per_seed = [run_types(seed, args, f" s{seed}") for seed in seeds]
    print(f"\nover seeds {','.join(map(str, seeds))}\n{SWEEP_HEADER}")
    for kind in args.types:
        print(sweep_row(kind, [figs[kind] for figs in per_seed]), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--types", nargs="*", default=list(LOCOMOTION_TYPES), choices=LOCOMOTION_TYPES)
    parser.add_argument("--count", type=int, default=2, help="performances per type (default 2)")
    parser.add_argument("--seed", type=int, default=11, help="simulator seed of the first type, the others' "
                        "following in type order (default 11)")
    parser.add_argument("--seeds", type=seed_list, default=None,
                        help="a sweep, e.g. 1-10,40,70: each seed as --seed, then a summary per type over them "
                             "(no two-performer run)")
    parser.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "corpus")
    parser.add_argument("--unpaced", action="store_true",
                        help="run the daemon in this process on the simulator unpaced: the stream-time figures "
                             "(planted, root, skate, joint speed) in seconds; no delays or clip timing")
    args = parser.parse_args(argv)
    print(HEADER, flush=True)
    if args.seeds:
        sweep(args.seeds, args)
        return 0
    run_types(args.seed, args)
    two_performers(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
