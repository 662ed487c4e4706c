"""Every corpus recording through read_hid_recording + make_hid_decoder ("Done when")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fwd.drivers.hid.hidrecorder import RecordedHidDevice, read_hid_recording
from test_hid_support import KERNEL_SN_MOVE, Replayed, collapse, kernel_defuzz, read_evemu_touches, replay_device

from fwd.drivers.hid.quirks import class_for

RECORDINGS = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
FILES = sorted(str(p.relative_to(RECORDINGS)) for p in RECORDINGS.rglob("*.hid")) if RECORDINGS.is_dir() else []
_CACHE: dict[str, list[tuple[RecordedHidDevice, Replayed]]] = {}


def replayed(rel: str) -> list[tuple[RecordedHidDevice, Replayed]]:
    if rel not in _CACHE:
        devices = read_hid_recording(RECORDINGS / rel)
        _CACHE[rel] = [(device, replay_device(device)) for device in devices]
    return _CACHE[rel]


@pytest.fixture(scope="module")
def index(corpus: Path) -> dict[str, dict]:
    entries = json.loads((corpus / "hid" / "recordings" / "INDEX.json").read_text())
    return {e["file"]: e for e in entries}


def _finger_counts(result: Replayed) -> list[int]:
    return [sum(1 for c in f.contacts if c.kind == "finger") for f in result.frames]


@pytest.mark.parametrize("rel", FILES)
def test_recording_replays_with_sound_touches(rel: str, index: dict[str, dict]) -> None:
    entry = index.get(rel)
    for device, result in replayed(rel):
        assert result.parse_errors == 0
        frames = result.frames
        if not frames:  # a touchpad left in mouse mode: its reports are counted, not decoded
            assert entry is not None and entry["max_tips_in_one_report"] == 0
            assert sum(result.decoder.stats.other_reports.values()) == len(device.reports)
            continue
        times = [f.t for f in frames]
        assert all(b >= a for a, b in zip(times, times[1:], strict=False)), "time never goes backwards"
        # every down has an up: the last frame is empty once the decoder has timed out
        assert frames[-1].contacts == ()
        ids_seen: set[int] = set()
        live: set[int] = set()
        for frame in frames:
            ids = {c.id for c in frame.contacts}
            assert len(ids) == len(frame.contacts)
            reappeared = (ids - live) & ids_seen
            assert not reappeared, "a released touch id never comes back"
            ids_seen |= ids
            live = ids
        counts = _finger_counts(result)
        # the device's maximum: Contact Count Maximum, raised only by Contact Count values the
        # device itself sends (CVTouch 1ff7:0013 declares 6 and reports 10 fingers)
        assert device.info.max_contacts <= result.decoder.max_contacts
        assert max(counts) <= result.decoder.max_contacts
        width, height = device.info.width_mm, device.info.height_mm
        for frame in frames:
            for c in frame.contacts:
                assert 0.0 <= c.x <= width and 0.0 <= c.y <= height
        if entry is not None and entry["max_contact_count"]:
            # simultaneous contacts reach what the recording holds (ten where ten were recorded)
            assert max(counts) >= entry["max_contact_count"]


def test_ten_fingers_on_hybrid_devices(index: dict[str, dict]) -> None:
    hybrid = [rel for rel in FILES if rel in index and index[rel]["reports_with_cc_gt_slots"] and index[rel]["max_contact_count"] == 10]
    assert len(hybrid) >= 10
    for rel in hybrid:
        (_, result), *_ = replayed(rel)
        assert max(_finger_counts(result)) == 10, rel
        assert result.decoder.stats.continued_frames > 0, rel


def test_scan_time_wraps_keep_time_monotonic(index: dict[str, dict]) -> None:
    wrapped = [rel for rel in FILES if rel in index and index[rel]["scan_time_wraps"] >= 2]
    assert len(wrapped) >= 10
    for rel in wrapped:
        for device, result in replayed(rel):
            times = [f.t for f in result.frames]
            assert times == sorted(times), rel
            # the frame clock stays with the host clock across wraps
            assert times[-1] - device.reports[-1][0] < 10.2


def test_undecodable_reports_are_counted_by_report_id(index: dict[str, dict]) -> None:
    rel = "multitouch/win7/rafi_05bd_0107.hid"
    (_, result), *_ = replayed(rel)
    assert dict(result.decoder.stats.undecodable) == {204: index[rel]["undecoded"]}


def test_multi_device_file_yields_every_device(corpus: Path) -> None:
    rel = "multitouch/win8/elan_04f3_300b.hid"
    devices = read_hid_recording(RECORDINGS / rel)
    assert len(devices) >= 1
    assert sum(len(d.reports) for d in devices) == 1278


KERNEL_FILES = sorted(p.name for p in (RECORDINGS / "expected_evemu_3.10.x").glob("*.ev")) if RECORDINGS.is_dir() else []


def _recording_for(evemu_name: str) -> str:
    stem = evemu_name.removesuffix("_0.ev")
    return next(rel for rel in FILES if Path(rel).stem == stem)


@pytest.mark.parametrize("ev_name", KERNEL_FILES)
def test_touches_match_the_kernel(ev_name: str) -> None:
    kernel = read_evemu_touches(RECORDINGS / "expected_evemu_3.10.x" / ev_name)
    (device, result), *_ = replayed(_recording_for(ev_name))
    geometry = result.decoder.geometry
    touches: dict[int, list] = {}
    for frame in result.frames:
        for c in frame.contacts:
            touches.setdefault(c.id, []).append(c)
    device_class = class_for(result.decoder.digitizer, 3, device.info.vendor_id, device.info.product_id)
    sn_move = KERNEL_SN_MOVE.get(device_class, 0)
    fuzz_x = (geometry.x_max - geometry.x_min) // sn_move if sn_move else 0
    fuzz_y = (geometry.y_max - geometry.y_min) // sn_move if sn_move else 0

    def logical_track(samples) -> tuple[float, float, float, float]:
        xs = [round(geometry.x_min + c.x / geometry.width_mm * (geometry.x_max - geometry.x_min)) for c in samples]
        ys = [round(geometry.y_min + c.y / geometry.height_mm * (geometry.y_max - geometry.y_min)) for c in samples]
        # the kernel's positions went through the input core's fuzz filter; so do ours here
        xs, ys = kernel_defuzz(xs, fuzz_x), kernel_defuzz(ys, fuzz_y)
        return xs[0], ys[0], xs[-1], ys[-1]

    assert len(touches) == len(kernel.touches)
    # touches landing in the same frame come in slot order from the kernel, in report
    # order from fwd: compare the two sets of (down, up) positions sorted the same way
    mine = sorted(logical_track(samples) for samples in touches.values())
    theirs = sorted((*t.down, *t.up) for t in kernel.touches)
    for a, b in zip(mine, theirs, strict=True):
        assert max(abs(p - q) for p, q in zip(a, b, strict=True)) <= 1.0, (a, b)
    assert collapse(_finger_counts(result)) == collapse(kernel.counts)
