"""Segmenter rules: the 50% merge boundary, idle-gap ends, exclusions, online == batch."""

from __future__ import annotations

from fwd.model import Contact, Touch, TouchEvent
from fwd.pipeline import Pipeline, ended_performances
from fwd.drivers.registry import open_driver
from fwd.segment import Segmenter, SegmenterOptions, run_segmenter, segment_touches, should_merge
from fwd.tracker import Tracker


def touch(tid: int, t_down: float, t_up: float, x: float, y: float = 100.0, confidence: bool = True) -> Touch:
    """A touch sampled every 1/64 s (exact binary fractions keep boundaries exact)."""
    samples = []
    t = t_down
    while t < t_up:
        samples.append(Contact(tid, t, x + (t - t_down) * 4, y, confidence=confidence))
        t += 1 / 64
    samples.append(Contact(tid, t_up, x + (t_up - t_down) * 4, y, confidence=confidence))
    return Touch(tid, "dev", samples)


def test_overlap_exactly_half_of_the_shorter_merges() -> None:
    a = touch(1, 0.0, 1.0, 100)  # duration 1.0
    b = touch(2, 0.75, 1.25, 120)  # duration 0.5, overlap 0.25 = 50% of b
    assert should_merge(a, b)
    [perf] = segment_touches([a, b, touch(3, 1.5, 2.0, 160), touch(4, 2.25, 2.75, 180)])
    first = perf.footprints[0]
    assert first.merged and first.touches == (1, 2)
    assert first.x == 110.0 and first.y == 100.0  # midpoint of the two first points of contact
    assert (first.t_down, first.t_up) == (0.0, 1.25)
    assert [f.merged for f in perf.footprints] == [True, False, False]


def test_overlap_just_under_half_does_not_merge() -> None:
    a = touch(1, 0.0, 1.0, 100)
    b = touch(2, 0.765625, 1.25, 120)  # overlap 0.234375 < 0.2421875 = 50% of b (0.484375)
    assert not should_merge(a, b)
    [perf] = segment_touches([a, b, touch(3, 1.5, 2.0, 160)])
    assert [f.merged for f in perf.footprints] == [False, False, False]
    assert [f.touches for f in perf.footprints] == [(1,), (2,), (3,)]


def test_half_of_either_contact_is_enough() -> None:
    long = touch(1, 0.0, 2.0, 100)
    short = touch(2, 1.5, 2.5, 120)  # overlap 0.5: 25% of long, 50% of short
    assert should_merge(long, short)
    assert should_merge(short, long)


def test_idle_gap_ends_a_performance() -> None:
    steps = [touch(1, 0.0, 0.5, 100), touch(2, 0.6, 1.0, 130)]
    later = [touch(3, 1.0 + 0.8, 2.2, 160), touch(4, 2.3, 2.6, 190)]  # exactly the idle gap after
    perfs = segment_touches(steps + later)
    assert [len(p.footprints) for p in perfs] == [2, 2]
    shorter = [touch(3, 1.0 + 0.78125, 2.2, 160), touch(4, 2.3, 2.6, 190)]
    assert [len(p.footprints) for p in segment_touches(steps + shorter)] == [4]


def test_configurable_idle_gap() -> None:
    steps = [touch(1, 0.0, 0.5, 100), touch(2, 0.6, 1.0, 130), touch(3, 2.0, 2.5, 160), touch(4, 2.6, 3.0, 190)]
    assert len(segment_touches(steps, SegmenterOptions(idle_gap=1.5))) == 1
    assert len(segment_touches(steps, SegmenterOptions(idle_gap=0.8))) == 2


def test_tick_ends_performance_without_new_events() -> None:
    segmenter = Segmenter()
    ended = run_segmenter([])
    assert ended == []
    a = Touch(1, "dev", [Contact(1, 0.0, 10, 10)])
    assert [e.kind for e in segmenter.feed(TouchEvent("down", a.samples[0], "dev", a))] == ["begin", "footprint"]
    a.samples.append(Contact(1, 0.5, 12, 10))
    segmenter.feed(TouchEvent("up", a.samples[-1], "dev", a))
    b = Touch(2, "dev", [Contact(2, 0.6, 40, 10)])
    segmenter.feed(TouchEvent("down", b.samples[0], "dev", b))
    b.samples.append(Contact(2, 1.0, 42, 10))
    segmenter.feed(TouchEvent("up", b.samples[-1], "dev", b))
    assert segmenter.tick(1.7) == []
    kinds = [e.kind for e in segmenter.tick(1.8)]
    assert kinds == ["end"]


def test_palm_outside_and_third_finger_are_excluded_and_counted() -> None:
    options = SegmenterOptions(area_mm=(500.0, 400.0))
    touches = [
        touch(1, 0.0, 0.5, 100), touch(2, 0.3, 1.0, 130),
        touch(3, 0.2, 0.9, 110, confidence=False),  # palm
        touch(4, 0.4, 0.6, 120),  # third finger while two are down
        touch(5, 0.4, 0.7, 700),  # outside the 500 mm wide area
        touch(6, 1.1, 1.5, 160),
    ]
    [perf] = segment_touches(touches, options)
    assert perf.excluded == {"palm": 1, "extra_finger": 1}
    assert [f.touches for f in perf.footprints] == [(1,), (2,), (6,)]


def test_outside_area_is_counted_globally() -> None:
    segmenter_options = SegmenterOptions(area_mm=(500.0, 400.0))
    perfs = segment_touches([touch(1, 0.0, 0.5, 100), touch(5, 0.1, 0.3, 900), touch(2, 0.6, 1.0, 130)], segmenter_options)
    assert len(perfs) == 1 and len(perfs[0].footprints) == 2


def test_far_apart_hands_are_separate_performers() -> None:
    left = [touch(1, 0.0, 0.5, 100), touch(2, 0.6, 1.0, 130), touch(3, 1.1, 1.5, 160)]
    right = [touch(11, 0.05, 0.5, 800), touch(12, 0.6, 1.1, 830)]
    perfs = segment_touches(left + right)
    assert sorted(len(p.footprints) for p in perfs) == [2, 3]
    xs = sorted(p.footprints[0].x for p in perfs)
    assert xs == [100.0, 800.0]


def test_lone_tap_is_discarded_as_stray() -> None:
    segmenter_options = SegmenterOptions()
    assert segment_touches([touch(1, 0.0, 0.2, 100)], segmenter_options) == []


def _online(uri: str) -> list[tuple]:
    pipeline = Pipeline()
    ended = []
    with open_driver(uri) as driver:
        while (frame := driver.read(None)) is not None:
            ended += ended_performances(pipeline.feed(frame))
    ended += ended_performances(pipeline.flush())
    return [(p.t_begin, p.t_end, [(f.x, f.y, f.t_down, f.t_up, f.merged) for f in p.footprints]) for p in ended]


def test_incremental_output_equals_batch_output() -> None:
    uri = "sim:?type=walk&path=turn90&count=3&seed=11"
    tracker = Tracker()
    touches: dict[int, Touch] = {}
    with open_driver(uri) as driver:
        while (frame := driver.read(None)) is not None:
            for event in tracker.feed(frame):
                touches[event.contact.id] = event.touch
    for event in tracker.flush():
        touches[event.contact.id] = event.touch
    batch = segment_touches(sorted(touches.values(), key=lambda t: t.t_down))
    batch_view = [(p.t_begin, p.t_end, [(f.x, f.y, f.t_down, f.t_up, f.merged) for f in p.footprints]) for p in batch]
    assert batch_view == _online(uri)
    assert len(batch_view) == 3


def test_provisional_merge_precedes_final_merge() -> None:
    segmenter = Segmenter()
    a = Touch(1, "dev", [Contact(1, 0.0, 10, 10)])
    b = Touch(2, "dev", [Contact(2, 0.1, 30, 10)])
    segmenter.feed(TouchEvent("down", a.samples[0], "dev", a))
    segmenter.feed(TouchEvent("down", b.samples[0], "dev", b))
    a.samples.append(Contact(1, 0.5, 11, 10))
    kinds = [(e.kind, e.final) for e in segmenter.feed(TouchEvent("move", a.samples[-1], "dev", a))]
    assert ("merge", False) in kinds
    assert not [e for e in segmenter.feed(TouchEvent("up", a.samples[-1], "dev", a)) if e.kind == "merge"]
    b.samples.append(Contact(2, 0.6, 31, 10))
    out = segmenter.feed(TouchEvent("up", b.samples[-1], "dev", b))
    finals = [e for e in out if e.kind == "merge" and e.final]
    assert finals and finals[0].footprint.x == 20.0 and finals[0].footprint.t_up == 0.6


def test_two_touches_landing_together_are_no_provisional_merge_until_time_passes() -> None:
    # zero-length so far: no overlap yet, so no double stance (the one rule: overlap > 0)
    segmenter = Segmenter()
    a = Touch(1, "dev", [Contact(1, 0.0, 10, 10)])
    b = Touch(2, "dev", [Contact(2, 0.0, 30, 10)])
    segmenter.feed(TouchEvent("down", a.samples[0], "dev", a))
    segmenter.feed(TouchEvent("down", b.samples[0], "dev", b))
    a.samples.append(Contact(1, 0.0, 10, 10))
    assert not [e for e in segmenter.feed(TouchEvent("move", a.samples[-1], "dev", a)) if e.kind == "merge"]
    a.samples.append(Contact(1, 0.25, 10, 10))
    merges = [e for e in segmenter.feed(TouchEvent("move", a.samples[-1], "dev", a)) if e.kind == "merge"]
    assert [(m.final, m.footprint.touches) for m in merges] == [(False, (1, 2))]


def test_segmenter_and_footprint_analysis_apply_the_same_rule() -> None:
    from itertools import product

    from fwd.analysis.footprints import merge_double_stances
    from fwd.model import Footprint

    times = (0.0, 0.25, 0.5, 1.0)
    decided = set()
    for a_down, a_up, b_down, b_up in product(times, repeat=4):
        if a_up < a_down or b_up < b_down or b_down < a_down:
            continue
        a, b = touch(1, a_down, a_up, 100), touch(2, b_down, b_up, 120)
        fa = Footprint(100, 100, a_down, a_up, (1,))
        fb = Footprint(120, 100, b_down, b_up, (2,))
        analysed = len(merge_double_stances([fa, fb])) == 1
        assert should_merge(a, b) == analysed, (a_down, a_up, b_down, b_up)
        decided.add(analysed)
        if a_down == a_up or b_down == b_up:
            assert not analysed  # a zero-length contact never merges
    assert decided == {True, False}


def test_a_performer_left_idle_ends_at_the_first_event_past_its_gap_even_at_a_time_checked_before() -> None:
    """Every event of a frame asks whether a performer went idle at the same time; a touch
    lifting (even one stamped earlier) makes it worth asking again."""
    segmenter = Segmenter(SegmenterOptions(min_footprints=1))
    far = Touch(1, "dev", [Contact(1, 0.0, 900.0, 100.0)])
    near = Touch(2, "dev", [Contact(2, 0.0, 100.0, 100.0)])
    finished = []

    def feed(kind: str, touch: Touch, t: float) -> None:
        if kind == "move":
            touch.samples.append(Contact(touch.id, t, touch.samples[-1].x, 100.0))
        events = segmenter.feed(TouchEvent(kind, touch.samples[-1], "dev", touch))
        finished.extend((e.kind, e.performance.index, t) for e in events if e.kind in ("end", "discard"))

    feed("down", far, 0.0)
    feed("down", near, 0.0)
    for t in (0.25, 0.5, 1.0, 1.0):
        feed("move", far, t)
    near.samples.append(Contact(2, 0.1, 100.0, 100.0))
    feed("up", near, 0.1)  # stamped before the time last checked: idle for 0.9 s by then
    assert finished == []
    feed("move", far, 1.0)
    assert finished == [("end", 1, 1.0)]


def _said(events: list) -> list[tuple]:
    return [(e.kind, e.performance.index, e.final, e.reason,
             None if e.footprint is None else (e.footprint.x, e.footprint.t_down, e.footprint.t_up, e.footprint.touches))
            for e in events]


def test_a_frames_events_at_once_say_what_they_say_one_by_one() -> None:
    # jumps and a sneak: both fingers down together, landings, lifts and provisional merges
    # among the moves of one frame
    tracker = Tracker()
    one_by_one, at_once = Segmenter(), Segmenter()
    said_one, said_all = [], []
    for uri in ("sim:?type=jump_up&path=straight&count=1&seed=3", "sim:?type=sneak&path=turn90&count=2&seed=5"):
        with open_driver(uri) as driver:
            while (frame := driver.read(None)) is not None:
                events = tracker.feed(frame)
                said_one += one_by_one.tick(frame.t)
                said_all += at_once.tick(frame.t)
                for event in events:
                    said_one += one_by_one.feed(event)
                said_all += at_once.feed_all(events)
    said_one += one_by_one.flush()
    said_all += at_once.flush()
    assert _said(said_all) == _said(said_one)
    assert {"merge", "footprint_final", "end"} <= {e.kind for e in said_all}


def test_pipeline_next_tick_follows_every_change() -> None:
    """The pipeline keeps what next_tick said until it is fed, ticked or flushed: each of
    those moves the time from which a tick decides something."""
    from fwd.model import Frame

    pipeline = Pipeline()  # the tracker's last resort: a silent device's touches go after 1 s
    down = [Frame(t, "d", (Contact(7, t, 10.0 + t, 20.0),)) for t in (0.0, 0.1, 0.2, 0.3)]
    for frame in down[:3]:
        pipeline.feed(frame)
    assert pipeline.next_tick() == 1.2  # the last frame, 0.2 s, and the release timeout
    assert pipeline.next_tick() == 1.2  # asked again: kept
    pipeline.feed(down[3])
    assert pipeline.next_tick() == 1.3
    pipeline.feed(Frame(0.5, "d", ()))  # the finger lifts: the performance's idle gap runs from then
    assert pipeline.next_tick() == 0.5 + 0.8
    pipeline.tick(1.0)
    assert pipeline.next_tick() == 0.5 + 0.8  # not idle long enough yet
    pipeline.tick(1.3)  # it ends (a stray tap, as it is too short, but ended all the same)
    assert pipeline.next_tick() == float("inf")
    pipeline.feed(Frame(2.0, "d", (Contact(8, 2.0, 1.0, 1.0),)))
    assert pipeline.next_tick() == 3.0
    pipeline.flush()
    assert pipeline.next_tick() == float("inf")
