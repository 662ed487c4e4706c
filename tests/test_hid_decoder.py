"""The report decoder on hand-made reports: frames, ids, quirks, time, overrides, files."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

from fwd.drivers.hid.decoder import make_hid_decoder
from fwd.drivers.hid.descriptor import parse_hex
from fwd.drivers.hid.hidrecorder import RecordedHidDevice, format_hid_recording, read_hid_recording, write_hid_recording
from fwd.errors import ConfigError, DescriptorError, RecordingError, ReportError
from fwd.model import DeviceInfo

# Touch Screen, report 3: two finger slots (tip, contact id, X 0..4095 over 120.5 mm,
# Y 0..4095 over 90.6 mm), Scan Time (16 bit), Contact Count; report 4: a pen.
DESCRIPTOR = parse_hex(
    """
    05 0d 09 04 a1 01 85 03
      09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 95 07 81 03
        09 51 75 08 95 01 26 ff 00 81 02
        05 01 26 ff 0f 75 10 55 0e 65 11 09 30 35 00 46 b5 04 81 02
        46 8a 03 09 31 81 02 c0
      05 0d 09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 95 07 81 03
        09 51 75 08 95 01 26 ff 00 81 02
        05 01 26 ff 0f 75 10 55 0e 65 11 09 30 35 00 46 b5 04 81 02
        46 8a 03 09 31 81 02 c0
      05 0d 09 56 27 ff ff 00 00 75 10 95 01 81 02
      09 54 25 7f 95 01 75 08 81 02
      85 05 09 55 25 0a b1 02
    c0
    05 0d 09 02 a1 01 85 04 09 20 a1 00 09 42 09 32 15 00 25 01 75 01 95 02 81 02 95 06 81 03
      05 01 26 ff 0f 75 10 95 01 55 0e 65 11 35 00 46 b5 04 09 30 81 02 46 8a 03 09 31 81 02 c0
    c0
    """
)
INFO = DeviceInfo(name="test", uri="replay:test", bus="usb", vendor_id=0x1234, product_id=0x0001)


def touch(slots: list[tuple[int, int, int, int]], scan: int, count: int) -> bytes:
    """Report 3 with up to two (tip, id, x, y) slots."""
    body = b"".join(struct.pack("<BBHH", tip, cid, x, y) for tip, cid, x, y in slots)
    body += bytes(6 * (2 - len(slots)))
    return bytes([3]) + body + struct.pack("<HB", scan, count)


def decoder(**overrides: object):
    return make_hid_decoder(DESCRIPTOR, INFO, "dev", dict(overrides))


def test_positions_are_millimetres_and_ids_are_stable() -> None:
    d = decoder()
    (frame,) = d.feed(0.0, touch([(1, 7, 4095, 0), (1, 9, 0, 4095)], 0, 2))
    a, b = frame.contacts
    assert (a.x, a.y) == (pytest.approx(120.5), 0.0) and (b.x, b.y) == (0.0, pytest.approx(90.6))
    assert frame.device == "dev" and a.id != b.id and a.t == frame.t
    (frame,) = d.feed(0.01, touch([(1, 7, 2048, 0), (1, 9, 0, 2048)], 100, 2))
    assert [c.id for c in frame.contacts] == [a.id, b.id]


def test_hybrid_frames_wait_for_every_contact() -> None:
    d = decoder(quirks=["-CONTACT_CNT_ACCURATE", "CONTACT_CNT_ACCURATE"])
    assert d.feed(0.0, touch([(1, 1, 10, 10), (1, 2, 20, 20)], 0, 3)) == []  # 3 announced, 2 here
    (frame,) = d.feed(0.001, touch([(1, 3, 30, 30)], 0, 0))
    assert len(frame.contacts) == 3
    assert d.stats.continued_frames == 1


def test_lifted_contact_leaves_and_a_new_touch_gets_a_new_id() -> None:
    d = decoder()
    (first,) = d.feed(0.0, touch([(1, 5, 100, 100)], 0, 1))
    (gone,) = d.feed(0.01, touch([(0, 5, 100, 100)], 100, 1))
    assert gone.contacts == ()
    (again,) = d.feed(0.02, touch([(1, 5, 100, 100)], 200, 1))
    assert again.contacts[0].id != first.contacts[0].id


def test_win8_silence_releases_after_the_timeout() -> None:
    d = decoder(quirks=["STICKY_FINGERS"])
    d.feed(0.0, touch([(1, 5, 100, 100)], 0, 1))
    assert d.tick(0.05) == []
    (released,) = d.tick(0.2)
    assert released.contacts == () and released.t == pytest.approx(0.1)
    assert d.stats.timeout_releases == 1


def test_scan_time_refines_host_time_and_survives_a_wrap() -> None:
    d = decoder()
    times = []
    scan = 65535 - 100
    for i in range(6):
        host = i * 0.0105  # host jitter: 10.5 ms, the device says 10 ms
        (frame,) = d.feed(host, touch([(1, 1, 100, 100)], scan % 65536, 1))
        times.append(frame.t)
        scan += 100
    deltas = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert deltas == pytest.approx([0.01] * 5)  # 100 ticks of 100 us, across the wrap


def test_not_seen_means_up_and_duplicates() -> None:
    d = decoder(quirks=["-ALWAYS_VALID", "-CONTACT_CNT_ACCURATE", "NOT_SEEN_MEANS_UP", "IGNORE_DUPLICATES"])
    (frame,) = d.feed(0.0, touch([(1, 1, 10, 10), (1, 1, 99, 99)], 0, 2))
    assert len(frame.contacts) == 1 and d.stats.duplicates == 1
    assert frame.contacts[0].x == pytest.approx(10 * 120.5 / 4095)
    (frame,) = d.feed(0.01, touch([(1, 2, 10, 10)], 100, 1))
    assert len(frame.contacts) == 1 and frame.contacts[0].id != 1  # id 1 unseen: released


def test_pen_is_reported_as_a_pen() -> None:
    d = decoder()
    (frame,) = d.feed(0.0, bytes([4, 0b11]) + struct.pack("<HH", 2048, 2048))
    (pen,) = frame.contacts
    assert pen.kind == "pen" and pen.x == pytest.approx(60.27, abs=0.05)


def test_overrides_resize_and_range_but_never_orient() -> None:
    d = decoder(width_mm=300, height_mm=400)
    (frame,) = d.feed(0.0, touch([(1, 1, 4095, 4095)], 0, 1))
    c = frame.contacts[0]
    assert (c.x, c.y) == (pytest.approx(300.0), pytest.approx(400.0))
    d = decoder(x_max=2047)
    (frame,) = d.feed(0.0, touch([(1, 1, 2047, 0)], 0, 1))
    assert frame.contacts[0].x == pytest.approx(d.geometry.width_mm)
    for key in ("rotation", "flip_x", "flip_y"):  # the orientation stage's, not the decoder's
        with pytest.raises(ConfigError, match=f"unknown HID override '{key}'"):
            decoder(**{key: 1})
    with pytest.raises(ConfigError, match="unknown HID override"):
        decoder(size=3)
    with pytest.raises(ConfigError, match="unknown HID quirk"):
        decoder(quirks=["NOT_A_QUIRK"])


def test_unknown_and_short_reports_are_counted() -> None:
    d = decoder()
    assert d.feed(0.0, bytes([9, 1, 2])) == []
    with pytest.raises(ReportError, match="report 3"):
        d.feed(0.0, bytes([3, 1]))
    assert dict(d.stats.undecodable) == {9: 1, 3: 1}
    assert d.feed(0.01, touch([(1, 1, 5, 5)], 0, 1))  # still usable


def test_descriptor_without_contacts_is_refused() -> None:
    keyboard = parse_hex("05 01 09 06 a1 01 05 07 19 e0 29 e7 15 00 25 01 75 01 95 08 81 02 c0")
    with pytest.raises(DescriptorError, match="no touch"):
        make_hid_decoder(keyboard, INFO, "kbd")


def test_hid_recorder_files_round_trip(tmp_path: Path) -> None:
    reports = [(0.0, touch([(1, 1, 10, 10)], 0, 1)), (0.5, touch([(0, 1, 10, 10)], 5000, 1))]
    devices = [RecordedHidDevice(INFO, DESCRIPTOR, reports), RecordedHidDevice(INFO, DESCRIPTOR, [(0.25, reports[0][1])])]
    path = tmp_path / "two.hid"
    write_hid_recording(path, devices)
    text = path.read_text()
    assert text.count("D: ") == 5 and "E: 000000.250000" in text
    back = read_hid_recording(path)
    assert [len(d.reports) for d in back] == [2, 1]
    assert back[0].descriptor == DESCRIPTOR and back[0].reports == reports
    assert back[1].info.uri.endswith("?device=1")
    assert back[0].info.width_mm == pytest.approx(120.5) and back[0].info.max_contacts == 10
    single = format_hid_recording(devices[:1])
    assert not single.startswith("D:")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("E: 0.1 2 03 00\n", "before the device's R"),
        ("R: 3 05 0d\n", "says 3 bytes but holds 2"),
        ("R: 2 05 zz\n", "not '<len> <hex bytes>'"),
        ("I: 3 xyz 1\n", "non-hex"),
        ("D: one\n", "bad device selector"),
        ("Q: what\n", "unknown line type"),
    ],
)
def test_malformed_recordings_name_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.hid"
    path.write_text("# a comment\n" + text)
    with pytest.raises(RecordingError, match=message) as info:
        read_hid_recording(path)
    assert info.value.line == 2 and str(path) in str(info.value)


def test_contact_shape_from_width_and_height() -> None:
    corpus = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
    if not corpus.is_dir():
        pytest.skip("shared corpus not found")
    device = read_hid_recording(corpus / "multitouch/win8/n-trig_1b96_0c01.hid")[0]
    d = make_hid_decoder(device.descriptor, device.info, "ntrig")
    shaped = [c for t, r in device.reports for f in d.feed(t, r) for c in f.contacts if c.kind == "finger"]
    assert shaped and all(math.isfinite(c.major) and c.major >= c.minor >= 0 for c in shaped)
    assert all(c.angle in (0.0, math.pi / 2) for c in shaped)


def test_mouse_emulation_beside_touch_is_kind_mouse() -> None:
    corpus = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
    if not corpus.is_dir():
        pytest.skip("shared corpus not found")
    device = read_hid_recording(corpus / "multitouch/win7/3m_0596_0500.hid")[0]
    d = make_hid_decoder(device.descriptor, device.info, "3m")
    pointer = bytes([1, 1, 0]) + struct.pack("<HH", 16384, 16384) + bytes(57)  # button 1 down
    (frame,) = d.feed(0.0, pointer)
    (mouse,) = frame.contacts
    assert mouse.kind == "mouse" and mouse.x == pytest.approx(device.info.width_mm / 2, rel=1e-3)
    (frame,) = d.feed(0.01, bytes([1, 0, 0]) + struct.pack("<HH", 16384, 16384) + bytes(57))
    assert frame.contacts == ()
