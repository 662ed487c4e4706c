"""Every input a decoder throws away is counted by reason in the driver's stats, reaches the
published ``device`` stats and is shown by ``fwd diag``: HID, evdev, TUIO, recordings.

Bad input goes in through the drivers (live on fakes, and replayed), the counts are
asserted where a user reads them: the daemon's ``device`` messages and the diag output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from fwd.daemon import Daemon
from fwd.drivers.evdev import codes as c
from fwd.drivers.registry import open_driver
from fwd.drivers.uri import DeviceURI
from fwd.model import DeviceInfo
from fwd.record import RecordingHeader, RecordingWriter
from test_hid_decoder import DESCRIPTOR, touch

HID_INFO = DeviceInfo(name="panel", uri="hidraw:/dev/hidraw9", bus="usb", vendor_id=0x1234, product_id=1)


def daemon_stats(uri: str) -> dict[str, Any]:
    """The stats of the last ``device`` message the daemon published for ``uri``'s device."""
    events: list[tuple[str, str, dict[str, Any]]] = []
    daemon = Daemon([uri], None, on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    assert daemon.run(seconds=60) == 0
    (last, *_) = [b for k, _, b in reversed(events) if k == "device"]
    assert last["state"] == "closed"
    return last["stats"]


def fwd_diag(source: Path | str, *options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fwd", "diag", str(source), *options],
                          capture_output=True, text=True, timeout=120)


# -- HID --------------------------------------------------------------------------------
def hid_reports() -> list[tuple[float, bytes]]:
    """Touches, with two reports of an id the descriptor does not declare, one report too
    short for its layout and one contact sent twice in a frame."""
    reports = [(0.01 * i, touch([(1, 1, 100 + 10 * i, 200)], i * 100, 1)) for i in range(20)]
    reports[5] = (0.05, bytes([9, 1, 2, 3]))
    reports[6] = (0.06, bytes([3, 1]))
    reports[7] = (0.07, bytes([9]))
    reports[8] = (0.08, touch([(1, 1, 180, 200), (1, 1, 190, 200)], 800, 2))
    return reports


HID_DISCARDS = {"unknown_report_ids": 2, "duplicate_contacts": 1}


def hid_recording(tmp_path: Path) -> Path:
    path = tmp_path / "panel.fwdrec"
    header = RecordingHeader("hidraw", HID_INFO, hid_descriptor=DESCRIPTOR, decoder={"quirks": "IGNORE_DUPLICATES"})
    with RecordingWriter(path, header) as writer:
        for t, report in hid_reports():
            writer.write_raw(t, "hid", report)
    return path


def test_a_live_hid_devices_discards_are_in_its_stats() -> None:
    from test_hid_backends import Clock, FakeHidapiDevice

    from fwd.drivers.hid.hidapi import HidapiDriver
    from fwd.drivers.hid.hidrecorder import RecordedHidDevice
    from fwd.errors import DeviceGone

    clock = Clock()
    device = RecordedHidDevice(HID_INFO, DESCRIPTOR, hid_reports())
    uri = DeviceURI.parse("hidapi:1234:0001?quirks=IGNORE_DUPLICATES")
    with HidapiDriver(uri, clock=clock, device_factory=lambda: FakeHidapiDevice(device, clock)) as driver:
        with pytest.raises(DeviceGone):  # the fake is unplugged after its last report
            while True:
                driver.read(0.1)
        stats = driver.stats.to_json()
    assert stats["discarded"] == HID_DISCARDS
    assert stats["parse_errors"] == {"report": 1} and "report 3 has 1 payload bytes" in stats["last_error"]


def test_a_replayed_hid_recordings_discards_are_in_the_device_message(tmp_path: Path) -> None:
    stats = daemon_stats(f"replay:{hid_recording(tmp_path)}")
    assert stats["discarded"] == HID_DISCARDS and stats["parse_errors"] == {"report": 1}


def test_fwd_diag_shows_the_hid_discards(tmp_path: Path) -> None:
    path = hid_recording(tmp_path)
    text = fwd_diag(path)
    assert "discarded: duplicate_contacts: 1, unknown_report_ids: 2" in text.stdout.splitlines()
    assert "parse errors: report: 1" in text.stdout.splitlines()
    assert "PROBLEM: 2 report(s) with an id the descriptor does not declare were ignored" in text.stdout
    report = json.loads(fwd_diag(path, "--json").stdout)
    assert report["discarded"] == HID_DISCARDS


# -- evdev ------------------------------------------------------------------------------
EVEMU_HEADER = """\
N: test panel
I: 0003 1234 0001 0001
A: 2f 0 9 0 0 0
A: 35 0 1000 0 0 10
A: 36 0 1000 0 0 10
A: 39 0 65535 0 0 0
"""


def evemu_events() -> list[tuple[int, int, int]]:
    """One finger down and moving; a slot the device does not have; a SYN_DROPPED (its two
    events up to the next report are thrown away); a 40-contact protocol A frame."""
    down = [(c.EV_ABS, c.ABS_MT_SLOT, 0), (c.EV_ABS, c.ABS_MT_TRACKING_ID, 5),
            (c.EV_ABS, c.ABS_MT_POSITION_X, 100), (c.EV_ABS, c.ABS_MT_POSITION_Y, 100), (c.EV_SYN, c.SYN_REPORT, 0)]
    moves = [(c.EV_ABS, c.ABS_MT_POSITION_X, 110 + i) for i in range(5)]
    events = down + [e for m in moves for e in (m, (c.EV_SYN, c.SYN_REPORT, 0))]
    events += [(c.EV_ABS, c.ABS_MT_SLOT, 12), (c.EV_ABS, c.ABS_MT_TRACKING_ID, 6), (c.EV_ABS, c.ABS_MT_POSITION_X, 1),
               (c.EV_ABS, c.ABS_MT_SLOT, 0), (c.EV_SYN, c.SYN_REPORT, 0)]
    events += [(c.EV_SYN, c.SYN_DROPPED, 0), (c.EV_ABS, c.ABS_MT_POSITION_X, 500), (c.EV_ABS, c.ABS_MT_POSITION_Y, 500),
               (c.EV_SYN, c.SYN_REPORT, 0)]
    events += [(c.EV_ABS, c.ABS_MT_TRACKING_ID, -1), (c.EV_SYN, c.SYN_REPORT, 0)]
    return events


EVDEV_DISCARDS = {"out_of_range_slots": 1, "syn_dropped": 1, "dropped_events": 2}


def evemu_file(tmp_path: Path) -> Path:
    path = tmp_path / "panel.events"
    lines = [f"E: {0.01 * i:.6f} {ty:04x} {code:04x} {value}" for i, (ty, code, value) in enumerate(evemu_events())]
    path.write_text(EVEMU_HEADER + "\n".join(lines) + "\n")
    return path


def test_a_live_evdev_devices_discards_are_in_its_stats(tmp_path: Path) -> None:
    from test_evdev import FakeInputDevice

    from fwd.drivers.evdev.driver import EvdevDriver
    from fwd.errors import DeviceGone

    path = evemu_file(tmp_path)
    driver = EvdevDriver(DeviceURI.parse("evdev:/dev/input/event9"), opener=lambda _: FakeInputDevice(path))
    with driver, pytest.raises(DeviceGone):
        while True:
            driver.read(1.0)
    assert driver.stats.to_json()["discarded"] == EVDEV_DISCARDS


def test_a_replayed_evemu_recordings_discards_are_in_the_device_message(tmp_path: Path) -> None:
    assert daemon_stats(f"replay:{evemu_file(tmp_path)}")["discarded"] == EVDEV_DISCARDS


def test_fwd_diag_shows_the_evdev_discards(tmp_path: Path) -> None:
    text = fwd_diag(evemu_file(tmp_path)).stdout
    assert "discarded: dropped_events: 2, out_of_range_slots: 1, syn_dropped: 1" in text.splitlines()
    assert "PROBLEM: the kernel's event buffer overflowed 1 time(s)" in text
    assert "PROBLEM: 1 contact slot(s) outside the device's range were ignored" in text


def test_evdev_contacts_beyond_the_per_frame_limit_are_counted_and_memory_stays_bounded() -> None:
    from fwd.drivers.decoding import MAX_CONTACTS
    from fwd.drivers.evdev.decoder import EvdevDecoder
    from fwd.drivers.evdev.evemu import AbsInfo

    decoder = EvdevDecoder({c.ABS_MT_POSITION_X: AbsInfo(0, 1000), c.ABS_MT_POSITION_Y: AbsInfo(0, 1000)})
    frames = []
    for n in range(MAX_CONTACTS + 40):  # protocol A: anonymous contacts, each closed by SYN_MT_REPORT
        for event in ((c.EV_ABS, c.ABS_MT_POSITION_X, 10 * n), (c.EV_ABS, c.ABS_MT_POSITION_Y, 10), (c.EV_SYN, c.SYN_MT_REPORT, 0)):
            frames += decoder.feed_event(0.0, *event)
    frames += decoder.feed_event(0.0, c.EV_SYN, c.SYN_REPORT, 0)
    (frame,) = frames
    assert len(frame.contacts) == MAX_CONTACTS
    assert decoder.discards() == {"too_many_contacts": 40}
    # protocol B with a slot range wider than the limit: the same cap
    wide = EvdevDecoder({c.ABS_MT_SLOT: AbsInfo(0, 999), c.ABS_MT_TRACKING_ID: AbsInfo(0, 65535),
                         c.ABS_MT_POSITION_X: AbsInfo(0, 1000), c.ABS_MT_POSITION_Y: AbsInfo(0, 1000)})
    for n in range(MAX_CONTACTS + 3):
        for event in ((c.EV_ABS, c.ABS_MT_SLOT, n), (c.EV_ABS, c.ABS_MT_TRACKING_ID, n), (c.EV_ABS, c.ABS_MT_POSITION_X, n)):
            wide.feed_event(0.0, *event)
    (frame,) = wide.feed_event(0.0, c.EV_SYN, c.SYN_REPORT, 0)
    assert len(frame.contacts) == MAX_CONTACTS and wide.discards() == {"too_many_contacts": 3}


# -- TUIO and .fwdrec lines -------------------------------------------------------------
def test_a_replayed_tuio_recordings_discards_are_in_the_device_message(tmp_path: Path) -> None:
    from test_tuio_wire import tuio2_frame

    from fwd.drivers.decoding import MAX_CONTACTS

    path = tmp_path / "tuio.fwdrec"
    info = DeviceInfo(name="tracker", uri="tuio:", bus="udp", width_mm=400.0, height_mm=300.0)
    crowd = {n: (0.01 * n, 0.5) for n in range(1, MAX_CONTACTS + 6)}
    with RecordingWriter(path, RecordingHeader("tuio", info, decoder={"width_mm": 400.0, "height_mm": 300.0})) as w:
        w.write_raw(0.0, "osc", tuio2_frame(1, crowd))
        w.write_raw(0.01, "osc", b"not osc")
    stats = daemon_stats(f"replay:{path}")
    assert stats["discarded"] == {"too_many_contacts": 5}
    assert sum(stats["parse_errors"].values()) == 1
    text = fwd_diag(path).stdout
    assert "discarded: too_many_contacts: 5" in text.splitlines()
    assert "PROBLEM: 5 contacts beyond the per-frame limit were dropped" in text


def test_skipped_and_torn_recording_lines_are_counted(tmp_path: Path) -> None:
    path = tmp_path / "s.fwdrec"
    header = {"fwdrec": 1, "driver": "sim", "device": {"name": "s", "uri": "sim:", "width_mm": 100, "height_mm": 100}}
    good = [json.dumps({"t": 0.01 * i, "contacts": [{"id": 1, "x": 10 + i, "y": 10}]}) for i in range(10)]
    lines = [json.dumps(header), *good[:4], "{not json", '{"t": "late"}', *good[4:]]
    path.write_text("\n".join(lines) + '\n{"t": 0.2, "conta')  # the recorder was interrupted
    stats = daemon_stats(f"replay:{path}?strict=0")
    assert stats["parse_errors"] == {"recording": 2} and "s.fwdrec:7:" in stats["last_error"]
    assert stats["discarded"] == {"torn_last_lines": 1}
    text = fwd_diag(f"replay:{path}?strict=0", "--json")
    assert json.loads(text.stdout)["discarded"] == {"torn_last_lines": 1}
