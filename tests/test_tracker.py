from __future__ import annotations

from fwd.model import Contact, Frame
from fwd.tracker import Tracker


def frame(t: float, *ids_xy: tuple[int, float]) -> Frame:
    return Frame(t, "d", tuple(Contact(i, t, x, 0.0) for i, x in ids_xy))


def test_down_move_up_and_stable_ids_across_reused_device_ids() -> None:
    tracker = Tracker()
    e1 = tracker.feed(frame(0.0, (0, 1.0)))
    e2 = tracker.feed(frame(0.1, (0, 2.0), (1, 5.0)))
    e3 = tracker.feed(frame(0.2, (1, 6.0)))
    e4 = tracker.feed(frame(0.3, (0, 9.0), (1, 7.0)))  # device id 0 reused by a new touch
    assert [(e.kind, e.contact.id) for e in e1] == [("down", 1)]
    assert [(e.kind, e.contact.id) for e in e2] == [("move", 1), ("down", 2)]
    assert [(e.kind, e.contact.id, e.contact.t) for e in e3] == [("move", 2, 0.2), ("up", 1, 0.2)]
    assert [(e.kind, e.contact.id) for e in e4] == [("down", 3), ("move", 2)]
    up = e3[1]
    assert up.touch is not None and up.touch.t_down == 0.0 and up.touch.t_up == 0.2


def test_silent_device_releases_after_timeout() -> None:
    tracker = Tracker(release_timeout=0.1)
    tracker.feed(frame(0.0, (0, 1.0)))
    assert tracker.tick(0.05) == []
    events = tracker.tick(0.11)
    assert [(e.kind, e.contact.id) for e in events] == [("up", 1)]
    assert tracker.timeout_releases == 1 and tracker.live_count == 0


def test_duplicate_ids_keep_first_and_time_never_goes_back() -> None:
    tracker = Tracker()
    events = tracker.feed(Frame(1.0, "d", (Contact(0, 1.0, 1.0, 0), Contact(0, 1.0, 9.0, 0))))
    assert len(events) == 1 and events[0].contact.x == 1.0
    events = tracker.feed(frame(0.5, (0, 2.0)))
    assert events[0].contact.t == 1.0 and tracker.backwards_frames == 1


def test_restamped_copies_every_field_but_id_and_time() -> None:
    from dataclasses import fields, replace

    original = Contact(7, 0.5, 10.0, 20.0, 3.0, 2.0, 0.25, 0.75, False, "pen")
    copy = original.restamped(42, 1.5)
    assert copy == replace(original, id=42, t=1.5)
    assert copy is not original and original.id == 7 and original.t == 0.5
    for f in fields(Contact):  # a field added to the model and not copied would be unset here
        getattr(copy, f.name)
