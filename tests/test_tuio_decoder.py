"""TuioDecoder semantics: alive-based removal, fseq order, restarts, sources, timeouts,
shapes, repairs of duplicate ids and out-of-range coordinates."""

from __future__ import annotations

import math

import pytest
from test_tuio_wire import blob_set, bundle, message, touches, tuio1_frame, tuio2_frame

from fwd.drivers.decoding import RawDecoder
from fwd.drivers.tuio import TuioDecoder
from fwd.drivers.tuio.osc import TuioDatagramError
from fwd.model import Frame

W, H = 400.0, 200.0
DEV = "tuio-tracker"
NTP_BASE = 3_960_000_000.0  # some NTP second in 2025


def make(**options: object) -> TuioDecoder:
    return TuioDecoder(W, H, **options)  # type: ignore[arg-type]


def feed_all(decoder: TuioDecoder, datagrams: list[bytes], step: float = 0.01) -> list[Frame]:
    frames: list[Frame] = []
    for i, data in enumerate(datagrams):
        frames += decoder.feed(i * step, data)
    return frames


def test_is_a_raw_decoder() -> None:
    decoder: RawDecoder = make()
    assert decoder.tick(0.0) == []


def test_positions_are_millimetres_and_flips_mirror_them() -> None:
    data = tuio1_frame(1, {7: (0.25, 0.75)}, source="tracker")
    (plain,) = make().feed(0.0, data)
    assert (plain.contacts[0].x, plain.contacts[0].y) == pytest.approx((100.0, 150.0))
    (flipped,) = make(flip_x=True, flip_y=True).feed(0.0, data)
    assert (flipped.contacts[0].x, flipped.contacts[0].y) == pytest.approx((300.0, 50.0))
    assert plain.device == DEV and plain.t == 0.0


def test_removal_comes_from_alive_not_from_missing_set() -> None:
    decoder = make()
    frames = feed_all(decoder, [
        tuio1_frame(1, {1: (0.1, 0.1), 2: (0.2, 0.2)}, source="tracker"),
        tuio1_frame(2, {1: (0.15, 0.1)}, alive=[1, 2], source="tracker"),  # no set for 2
        tuio1_frame(3, {}, alive=[1], source="tracker"),
    ])
    assert [[c.id for c in f.contacts] for f in frames] == [[1, 2], [1, 2], [1]]
    # session 2 kept its last position while alive without a set
    assert frames[1].contacts[1].x == pytest.approx(80.0)


def test_alive_session_without_any_set_is_not_a_contact_yet() -> None:
    frames = feed_all(make(), [
        tuio1_frame(1, {}, alive=[5], source="tracker"),
        tuio1_frame(2, {5: (0.5, 0.5)}, source="tracker"),
    ])
    assert [len(f.contacts) for f in frames] == [1]


def test_late_frames_are_dropped_and_counted() -> None:
    decoder = make()
    frames = feed_all(decoder, [
        tuio1_frame(10, {1: (0.1, 0.1)}, source="tracker"),
        tuio1_frame(12, {1: (0.3, 0.1)}, source="tracker"),
        tuio1_frame(11, {1: (0.2, 0.1)}, source="tracker"),  # arrived late
        tuio1_frame(12, {1: (0.3, 0.1)}, source="tracker"),  # same fseq: a split bundle, kept
    ])
    assert [round(f.contacts[0].x) for f in frames] == [40, 120, 120]
    assert decoder.counters["late_frames"] == 1
    assert decoder.counters["restarts"] == 0


def test_large_backward_jump_is_a_restart_with_new_touches() -> None:
    decoder = make()
    frames = feed_all(decoder, [
        tuio1_frame(5000, {0: (0.1, 0.1)}, source="tracker"),
        tuio1_frame(0, {0: (0.9, 0.9)}, source="tracker"),  # restarted server, session 0 again
    ])
    assert decoder.counters["restarts"] == 1
    samples, order = touches(frames)
    assert order == ["down0", "up0", "down1"]
    assert samples[DEV, 1][0][1] == pytest.approx(360.0)


def test_small_backward_jump_after_silence_is_a_restart() -> None:
    decoder = make(release_timeout=0.5)
    decoder.feed(0.0, tuio1_frame(50, {0: (0.1, 0.1)}, source="tracker"))
    frames = decoder.feed(2.0, tuio1_frame(0, {0: (0.2, 0.2)}, source="tracker"))
    # the silent sender's contact was released first, then the restarted one landed
    assert [len(f.contacts) for f in frames] == [0, 1]
    assert decoder.counters["restarts"] == 1 and decoder.counters["late_frames"] == 0


def test_a_run_of_late_frames_is_a_restart() -> None:
    decoder = make()
    decoder.feed(0.0, tuio1_frame(60, {0: (0.1, 0.1)}, source="tracker"))
    datagrams = [tuio1_frame(i, {0: (0.2, 0.2)}, source="tracker") for i in range(8)]
    frames: list[Frame] = []
    for i, data in enumerate(datagrams):
        frames += decoder.feed(0.01 * (i + 1), data)
    assert decoder.counters["late_frames"] == 7
    assert decoder.counters["restarts"] == 1
    assert frames[-1].contacts[0].id == 2


def test_fseq_minus_one_frames_use_receive_time() -> None:
    decoder = make()
    receive_times = [0.0, 0.013, 0.031, 0.05]
    frames: list[Frame] = []
    for i, t in enumerate(receive_times):
        frames += decoder.feed(t, tuio1_frame(-1, {123: (0.5 + 0.01 * i, 0.5)}))
    assert [f.t for f in frames] == receive_times
    assert all(c.t == f.t for f in frames for c in f.contacts)


def test_sources_are_devices_and_filter_selects_one() -> None:
    a = tuio1_frame(1, {1: (0.1, 0.1)}, source="left@10.0.0.1")
    b = tuio1_frame(1, {1: (0.9, 0.9)}, source="right@10.0.0.2")
    b_up = tuio1_frame(2, {}, source="right@10.0.0.2")
    decoder = make()
    frames = feed_all(decoder, [a, b, b_up, a])
    assert [(f.device, len(f.contacts)) for f in frames] == [
        ("tuio-left-10-0-0-1", 1), ("tuio-right-10-0-0-2", 1), ("tuio-right-10-0-0-2", 0),
        ("tuio-left-10-0-0-1", 1),
    ]
    only_right = make(source_filter="right")
    frames = feed_all(only_right, [a, b, b_up])
    assert {f.device for f in frames} == {"tuio-right-10-0-0-2"}
    assert only_right.counters["filtered_sources"] == 1


def test_silent_sender_is_released_after_timeout_but_a_talking_one_is_not() -> None:
    decoder = make(release_timeout=0.2)
    decoder.feed(0.0, tuio1_frame(1, {1: (0.1, 0.1)}, source="quiet"))
    decoder.feed(0.0, tuio1_frame(1, {1: (0.5, 0.5)}, source="busy"))
    assert decoder.tick(0.1) == []
    decoder.feed(0.15, tuio1_frame(2, {1: (0.5, 0.5)}, source="busy"))
    released = decoder.tick(0.25)
    assert [(f.device, f.contacts, f.t) for f in released] == [("tuio-quiet", (), 0.25)]
    assert decoder.tick(1.0) == [Frame(1.0, "tuio-busy", ())]
    assert decoder.counters["timeout_releases"] == 2
    assert decoder.tick(2.0) == []
    # the same session coming back after the release is a new touch
    (back,) = decoder.feed(2.1, tuio1_frame(3, {1: (0.1, 0.1)}, source="quiet"))
    assert back.contacts[0].id == 2


def test_a_source_that_lands_after_every_release_is_released_in_its_turn() -> None:
    decoder = make(release_timeout=0.2)
    decoder.feed(0.0, tuio1_frame(1, {1: (0.1, 0.1)}, source="a"))
    assert decoder.tick(0.2) == [Frame(0.2, "tuio-a", ())]
    assert decoder.next_release() == math.inf  # nothing is down
    decoder.feed(0.5, tuio1_frame(1, {1: (0.5, 0.5)}, source="b"))
    assert decoder.next_release() == pytest.approx(0.7)
    assert decoder.tick(0.69) == []
    assert decoder.tick(0.75) == [Frame(0.75, "tuio-b", ())]
    assert decoder.counters["timeout_releases"] == 2


def test_a_release_due_when_a_datagram_is_refused_is_not_lost_with_it() -> None:
    """The datagram that comes after a source fell silent is refused as a whole: the release
    that fell due is still made, by the next tick."""
    decoder = make(release_timeout=0.2)
    decoder.feed(0.0, tuio1_frame(1, {1: (0.1, 0.1)}, source="quiet"))
    with pytest.raises(TuioDatagramError):
        decoder.feed(0.5, b"#bundle\x00junk")  # truncated: no datagram at all
    assert decoder.next_release() == pytest.approx(0.2)  # its contact is still down
    assert decoder.tick(0.5) == [Frame(0.5, "tuio-quiet", ())]
    assert decoder.counters["timeout_releases"] == 1


def test_duplicate_ids_and_out_of_range_coordinates_are_counted_and_repaired() -> None:
    address = "/tuio/2Dcur"
    data = bundle(
        message(address, "alive", 1, 1, 2),
        message(address, "set", 1, 0.1, 0.1, 0.0, 0.0, 0.0),
        message(address, "set", 1, 0.2, 0.1, 0.0, 0.0, 0.0),
        message(address, "set", 2, 1.25, -0.5, 0.0, 0.0, 0.0),
        message(address, "fseq", 1),
    )
    decoder = make()
    (frame,) = decoder.feed(0.0, data)
    assert [(c.id, c.x, c.y) for c in frame.contacts] == [(1, pytest.approx(80.0), pytest.approx(20.0)), (2, 400.0, 0.0)]
    assert decoder.counters["duplicate_ids"] == 2
    assert decoder.counters["out_of_range"] == 1


def test_non_finite_position_is_skipped_and_counted() -> None:
    decoder = make()
    data = tuio1_frame(1, {1: (math.nan, 0.5), 2: (0.5, 0.5)}, source="tracker")
    (frame,) = decoder.feed(0.0, data)
    assert [c.x for c in frame.contacts] == [200.0]
    assert decoder.counters["out_of_range"] == 1
    assert decoder.counters["malformed:tuio_args"] == 1


def test_blob_is_a_contact_ellipse() -> None:
    data = bundle(
        message("/tuio/2Dblb", "alive", 4),
        blob_set(4, 0.5, 0.5, 0.0, 0.05, 0.02),
        message("/tuio/2Dblb", "fseq", 1),
    )
    (frame,) = make().feed(0.0, data)
    contact = frame.contacts[0]
    assert (contact.major, contact.minor, contact.angle) == pytest.approx((20.0, 4.0, 0.0))
    rotated = bundle(
        message("/tuio/2Dblb", "alive", 4),
        blob_set(4, 0.5, 0.5, math.pi / 2, 0.05, 0.02),
        message("/tuio/2Dblb", "fseq", 2),
    )
    (frame,) = make().feed(0.0, rotated)
    # rotated a quarter turn: the box's width now runs along the 200 mm table side
    assert (frame.contacts[0].major, frame.contacts[0].minor) == pytest.approx((10.0, 8.0))
    assert frame.contacts[0].angle == pytest.approx(math.pi / 2)


def test_blob_sharing_a_cursor_session_shapes_it_and_dies_with_it() -> None:
    cur, blb = "/tuio/2Dcur", "/tuio/2Dblb"
    decoder = make()
    frames = feed_all(decoder, [
        bundle(message(cur, "source", "t"), message(cur, "alive", 3),
               message(cur, "set", 3, 0.5, 0.5, 0.0, 0.0, 0.0), message(cur, "fseq", 1)),
        bundle(message(blb, "source", "t"), message(blb, "alive", 3),
               blob_set(3, 0.51, 0.5, 0.0, 0.05, 0.02), message(blb, "fseq", 1)),
        bundle(message(cur, "source", "t"), message(cur, "alive"), message(cur, "fseq", 2)),
        bundle(message(blb, "source", "t"), message(blb, "alive", 3),
               blob_set(3, 0.52, 0.5, 0.0, 0.05, 0.02), message(blb, "fseq", 2)),
    ])
    assert [len(f.contacts) for f in frames] == [1, 1, 0]
    shaped = frames[1].contacts[0]
    assert shaped.id == 1 and shaped.x == pytest.approx(200.0)  # position stays the cursor's
    assert shaped.major == pytest.approx(20.0)


def test_tuio2_bounds_shape_pointer_and_hover_is_not_contact() -> None:
    bnd = message("/tuio2/bnd", 1, 0.5, 0.5, 0.0, 0.05, 0.02, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0)
    (frame,) = make().feed(0.0, tuio2_frame(1, {1: (0.5, 0.5), 2: (0.2, 0.2)}, extra=[bnd]))
    by_id = {c.id: c for c in frame.contacts}
    assert by_id[1].major == pytest.approx(20.0) and by_id[1].minor == pytest.approx(4.0)
    assert by_id[2].major == pytest.approx(2 * 0.01 * math.sqrt(W * H))
    assert frame.device == "tuio2-tracker2"
    # negative pressure = hovering: not touching, so no contact (and no frame at all)
    assert make().feed(0.0, tuio2_frame(1, {1: (0.5, 0.5)}, press=-1.0)) == []


def test_tuio2_frame_times_follow_sender_clock_under_receive_jitter() -> None:
    decoder = make()
    jitter = [0.004, 0.0, 0.011, 0.002, 0.007, 0.001]
    frames: list[Frame] = []
    for i, delay in enumerate(jitter):
        sent = NTP_BASE + i * 0.02
        receive = 100.0 + i * 0.02 + delay
        frames += decoder.feed(receive, tuio2_frame(i, {1: (0.5, 0.5)}, sender_time=sent))
    times = [f.t for f in frames]
    # offset = least delayed frame (index 1); it may creep 1 ms per s (clock drift allowance)
    assert times[1:] == pytest.approx([100.0 + i * 0.02 for i in range(1, 6)], abs=2e-4)
    assert all(f.t <= 100.0 + i * 0.02 + d + 1e-9 for i, (f, d) in enumerate(zip(frames, jitter)))


def test_nested_bundles_decode_like_flat_ones() -> None:
    flat = tuio1_frame(1, {1: (0.3, 0.3)}, source="tracker")
    assert make().feed(0.0, bundle(bundle(flat))) == make().feed(0.0, flat)
    two_frames = bundle(tuio1_frame(1, {1: (0.3, 0.3)}, source="tracker"),
                        tuio1_frame(2, {1: (0.4, 0.3)}, source="tracker"))
    frames = make().feed(0.0, two_frames)
    assert [round(f.contacts[0].x) for f in frames] == [120, 160]


def test_sources_whose_ids_collide_stay_separate_devices() -> None:
    decoder = make()
    frames = feed_all(decoder, [
        tuio1_frame(1, {1: (0.1, 0.1)}, source="cam@a"),
        tuio1_frame(1, {1: (0.2, 0.2)}, source="cam-a"),
    ])
    assert [f.device for f in frames] == ["tuio-cam-a", "tuio-cam-a-2"]


def test_a_flood_of_contacts_is_capped_and_counted() -> None:
    from fwd.drivers.tuio.decoder import MAX_CONTACTS

    cursors = {s: (s / 100, 0.5) for s in range(MAX_CONTACTS + 10)}
    decoder = make()
    (frame,) = decoder.feed(0.0, tuio1_frame(1, cursors, source="flood"))
    assert [c.id for c in frame.contacts] == list(range(1, MAX_CONTACTS + 1))
    assert decoder.counters["too_many_contacts"] == 10


def test_a_flood_of_sources_forgets_idle_ones_and_keeps_busy_ones() -> None:
    from fwd.drivers.tuio.decoder import MAX_SOURCES

    decoder = make()
    busy = [decoder.feed(0.0, tuio1_frame(1, {1: (0.5, 0.5)}, source=f"busy{i}")) for i in range(MAX_SOURCES)]
    assert all(len(frames) == 1 for frames in busy)
    # every tracked source has a finger down: a new source cannot displace any of them
    assert decoder.feed(0.01, tuio1_frame(1, {1: (0.5, 0.5)}, source="newcomer")) == []
    assert decoder.counters["too_many_sources"] == 1
    decoder.feed(0.02, tuio1_frame(2, {}, source="busy0"))  # busy0 lifts: now idle
    (frame,) = decoder.feed(0.03, tuio1_frame(2, {1: (0.5, 0.5)}, source="newcomer"))
    assert frame.device == "tuio-newcomer"


def test_a_session_sample_leaves_nothing_of_its_previous_one() -> None:
    """A session's placement is written over frame after frame: shape, pressure and hover
    come from the latest sample alone."""
    decoder = make()
    frames = feed_all(decoder, [
        tuio2_frame(1, {3: (0.5, 0.5)}, radius=0.01, press=0.5),
        tuio2_frame(2, {3: (0.25, 0.5)}, radius=0.0, press=0.0),  # no shape, no pressure
        tuio2_frame(3, {3: (0.25, 0.5)}, press=-1.0),  # hovering: no contact
        tuio2_frame(4, {3: (0.75, 0.5)}, radius=0.02, press=0.25),
    ])
    first, plain, hovering, back = frames
    assert first.contacts[0].major > 0 and first.contacts[0].pressure == 0.5
    (contact,) = plain.contacts
    assert contact.x == pytest.approx(100.0)
    assert math.isnan(contact.major) and math.isnan(contact.minor) and math.isnan(contact.pressure)
    assert hovering.contacts == ()
    assert back.contacts[0].x == pytest.approx(300.0) and back.contacts[0].pressure == 0.25
    assert back.contacts[0].major == pytest.approx(2 * first.contacts[0].major)


def test_the_same_alive_list_again_keeps_its_sessions_and_still_refuses_others() -> None:
    frames = feed_all(make(), [
        tuio1_frame(1, {1: (0.1, 0.1), 2: (0.2, 0.2)}, source="tracker"),
        tuio1_frame(2, {1: (0.15, 0.1), 9: (0.9, 0.9)}, alive=[1, 2], source="tracker"),  # 9: stale set
        tuio1_frame(3, {1: (0.2, 0.1)}, alive=[1, 2], source="tracker"),
        tuio1_frame(4, {2: (0.3, 0.2)}, alive=[2], source="tracker"),
        tuio1_frame(5, {1: (0.5, 0.5)}, alive=[1, 2], source="tracker"),  # session 1 again: a new contact
    ])
    assert [[c.id for c in f.contacts] for f in frames] == [[1, 2], [1, 2], [1, 2], [2], [2, 3]]
    assert [round(c.x) for c in frames[2].contacts] == [80, 80]
    assert round(frames[3].contacts[0].x) == 120


def test_a_single_sources_contacts_are_the_trackers_samples_as_they_come() -> None:
    from fwd.tracker import Tracker

    tracker = Tracker(release_timeout=None)
    frames = feed_all(make(), [tuio1_frame(i, {1: (0.1 + 0.01 * i, 0.1), 2: (0.5, 0.5)}, source="t") for i in range(1, 4)])
    for frame in frames:
        events = tracker.feed(frame)
        assert [e.contact for e in events] == list(frame.contacts)
        assert all(e.contact is c for e, c in zip(events, frame.contacts))  # no copy made
