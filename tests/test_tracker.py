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


def test_no_timeout_when_the_tracker_is_told_the_driver_releases() -> None:
    tracker = Tracker(release_timeout=None)
    tracker.feed(frame(0.0, (0, 1.0)))
    assert tracker.tick(100.0) == [] and tracker.live_count == 1
    assert [e.kind for e in tracker.feed(frame(101.0, (0, 1.0)))] == ["move"]


def _resting_finger_panel(corpus, reports):
    """A Win7-class HID panel (no STICKY_FINGERS: it is silent while a finger rests) behind
    the hidapi driver, playing ``reports`` at the times given."""
    from dataclasses import replace

    from test_hid_backends import Clock, FakeHidapiDevice

    from fwd.drivers.hid.hidapi import HidapiDriver
    from fwd.drivers.hid.hidrecorder import read_hid_recording
    from fwd.drivers.uri import DeviceURI

    recorded = read_hid_recording(corpus / "hid/recordings/multitouch/win7/rafi_05bd_0107.hid")[0]
    played = replace(recorded, reports=reports(recorded.reports))
    clock = Clock()
    return HidapiDriver(DeviceURI.parse("hidapi:05bd:0107"), clock=clock,
                        device_factory=lambda: FakeHidapiDevice(played, clock))


def test_a_finger_resting_on_a_silent_panel_stays_one_touch(corpus) -> None:
    # fed at 0, ticked at 1.2, fed again at 3: the decoder still holds the contact (its own
    # silence rule), so the tracker must not have timed it out in between
    from fwd.pipeline import Pipeline

    driver = _resting_finger_panel(corpus, lambda reports: [(0.0, reports[0][1]), (3.0, reports[1][1])])
    pipeline = Pipeline()
    with driver:
        pipeline.adopt(driver)
        events = pipeline.feed(driver.read(0.1)).touch_events
        events += pipeline.tick(1.2).touch_events
        events += pipeline.feed(driver.read(0.1)).touch_events
    assert driver.releases_contacts
    assert [e.kind for e in events] == ["down", "move"]
    assert pipeline.tracker.timeout_releases == 0


def test_every_builtin_driver_releases_its_own_contacts() -> None:
    from fwd.drivers.registry import BUILTIN_DRIVERS, resolve_driver
    from fwd.pipeline import release_timeout_for

    for scheme in BUILTIN_DRIVERS:
        assert resolve_driver(scheme).releases_contacts, scheme


def test_a_driver_that_cannot_release_gets_the_trackers_timeout() -> None:
    from fwd.drivers.base import Driver
    from fwd.drivers.uri import DeviceURI
    from fwd.model import DeviceInfo
    from fwd.pipeline import Pipeline
    from fwd.tracker import RELEASE_TIMEOUT_S

    class Plugin(Driver):  # the default: a third-party driver that says nothing
        scheme = "plugin"
        info = DeviceInfo("plugin", "plugin:")

        def _read_internal(self, timeout):
            return None

    pipeline = Pipeline(release_timeout=None)
    pipeline.adopt(Plugin(DeviceURI.parse("plugin:")))
    pipeline.feed(frame(0.0, (0, 1.0)))
    assert [e.kind for e in pipeline.tick(RELEASE_TIMEOUT_S).touch_events] == ["up"]


def test_a_contact_already_under_its_touch_id_at_its_frame_time_is_the_sample_itself() -> None:
    tracker = Tracker()
    own = Contact(1, 0.0, 1.0, 0.0)
    (down,) = tracker.feed(Frame(0.0, "d", (own,)))
    assert down.contact is own and down.touch is not None and down.touch.samples == [own]
    earlier = Contact(1, 0.05, 2.0, 0.0)  # sampled before its frame: stamped with the frame's time
    (move,) = tracker.feed(Frame(0.1, "d", (earlier,)))
    assert move.contact is not earlier and (move.contact.id, move.contact.t, move.contact.x) == (1, 0.1, 2.0)
    renamed = Contact(5, 0.2, 3.0, 0.0)  # another device id: the tracker's own id, 2, in a copy
    events = tracker.feed(Frame(0.2, "d", (renamed,)))
    assert [(e.kind, e.contact.id, e.contact is renamed) for e in events] == [("down", 2, False), ("up", 1, False)]
