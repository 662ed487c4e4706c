"""Recordings: crash-safe writing, torn lines, malformed input, and faithful replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from driver_contract import DriverContract
from fwd.cli import main
from fwd.drivers.registry import open_driver
from fwd.drivers.replay import ReplayDriver
from fwd.drivers.uri import DeviceURI
from fwd.errors import RecordingError
from fwd.pipeline import performances_from_source
from fwd.record import RecordingHeader, RecordingReader, RecordingWriter

SIM = "sim:?type=jog&path=turn45&count=2&seed=9&subject=ana"


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "jog.fwdrec"
    assert main(["record", SIM, "-o", str(path), "--label", "subject=bo", "--label", "finger_mm=81"]) == 0
    return path


class TestReplayContract(DriverContract):
    path: Path | None = None

    @pytest.fixture(autouse=True)
    def _recording(self, recording: Path) -> None:
        type(self).path = recording

    def make_driver(self) -> ReplayDriver:
        return open_driver(f"replay:{self.path}")


class TestPacedReplayContract(TestReplayContract):
    virtual_time = True

    def make_driver(self) -> ReplayDriver:
        return ReplayDriver(DeviceURI.parse(f"replay:{self.path}?realtime=1"), clock=self.clock, sleep=self.clock.sleep)


class _CorpusReplayContract(DriverContract):
    """A corpus recording replayed in real time on the contract's clock."""

    virtual_time = True
    recording = ""

    @pytest.fixture(autouse=True)
    def _corpus(self, corpus: Path) -> None:
        type(self).corpus_path = corpus

    def make_driver(self) -> ReplayDriver:
        uri = DeviceURI.parse(f"replay:{self.corpus_path / self.recording}?realtime=1")
        return ReplayDriver(uri, clock=self.clock, sleep=self.clock.sleep)


class TestMultiReportHidReplayContract(_CorpusReplayContract):
    # hybrid mode: a frame spread over several reports, contacts carried between them
    min_frames = 400
    read_timeout = 30.0  # on the contract's clock: the pauses between touches pass at once
    recording = "hid/recordings/multitouch/win7/trs-star_238f_0001.hid"


class TestSerialHidReplayContract(_CorpusReplayContract):
    # one contact per report: every other live contact is carried with its last sample's time
    min_frames = 100
    read_timeout = 30.0
    recording = "hid/recordings/multitouch/win7/egalax-capacitive_0eef_a001.hid"


class TestEvemuReplayContract(_CorpusReplayContract):
    recording = "evdev/evemu-devices_touchscreens/Atmel maXTouch Touchscreen.4-finger-drag-down.events"


def view(perfs) -> list:
    return [(p.t_begin, p.t_end, [(f.x, f.y, f.t_down, f.t_up, f.touches, f.merged) for f in p.footprints]) for p in perfs]


def test_replay_reproduces_touches_and_performances(recording: Path) -> None:
    assert view(performances_from_source(f"replay:{recording}")) == view(performances_from_source(SIM))


def test_header_has_device_and_labels(recording: Path) -> None:
    header = json.loads(recording.read_text().splitlines()[0])
    assert header["fwdrec"] == 1 and header["driver"] == "sim"
    assert header["device"]["width_mm"] == 1000.0 and header["device"]["height_mm"] == 620.0
    assert header["labels"] == {"type": "jog", "subject": "bo", "finger_mm": 81.0, "path": "turn45"}
    first = json.loads(recording.read_text().splitlines()[1])
    assert set(first) == {"t", "contacts"}
    assert set(first["contacts"][0]) == {"id", "x", "y", "major", "minor", "angle", "pressure"}


def test_torn_last_line_is_ignored_with_a_warning(recording: Path, tmp_path: Path, caplog) -> None:
    torn = tmp_path / "torn.fwdrec"
    text = recording.read_text()
    torn.write_text(text + '{"t": 99.0, "contacts": [{"id": 1, "x"')
    reader = RecordingReader(torn)
    count = sum(1 for _ in reader.records())
    assert count == len(text.splitlines()) - 1 and reader.torn_last_line
    assert "torn last line" in caplog.text
    assert view(performances_from_source(f"replay:{torn}")) == view(performances_from_source(f"replay:{recording}"))


def test_malformed_line_names_file_and_line(recording: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.fwdrec"
    lines = recording.read_text().splitlines()
    lines[5] = '{"t": 1.0, "contacts": [{"id": 1}]}'
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"bad\.fwdrec:6: bad record: missing key 'x'"):
        performances_from_source(f"replay:{bad}")
    driver = open_driver(f"replay:{bad}?strict=0")
    with driver:
        while driver.read(None) is not None:
            pass
    assert driver.stats.frames == len(lines) - 2


def test_cli_reports_malformed_recording_in_one_line(recording: Path, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.fwdrec"
    lines = recording.read_text().splitlines()
    lines[3] = "not json at all"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["analyze", str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"fwd analyze: error: {bad}:4: not JSON (Expecting value at column 1)"]


def test_not_a_recording(tmp_path: Path) -> None:
    other = tmp_path / "x.fwdrec"
    other.write_text('{"hello": 1}\n')
    with pytest.raises(RecordingError, match="not a .fwdrec file"):
        open_driver(f"replay:{other}").open()
    with pytest.raises(RecordingError, match="no such file"):
        open_driver(f"replay:{tmp_path / 'missing.fwdrec'}").open()


def test_realtime_replay_is_paced_by_the_injected_clock(recording: Path) -> None:
    now = [100.0]
    slept: list[float] = []

    def sleep(seconds: float) -> None:
        slept.append(seconds)
        now[0] += seconds

    driver = ReplayDriver(DeviceURI.parse(f"replay:{recording}?realtime=1"), clock=lambda: now[0], sleep=sleep)
    with driver:
        first = driver.read(None)
        times = [first.t] + [driver.read(None).t for _ in range(30)]
    assert now[0] - 100.0 == pytest.approx(times[-1] - times[0], abs=1e-6)


def test_writer_flushes_every_record(tmp_path: Path) -> None:
    from fwd.model import Contact, DeviceInfo, Frame

    path = tmp_path / "live.fwdrec"
    writer = RecordingWriter(path, RecordingHeader("sim", DeviceInfo("d", "sim:")))
    writer.write_frame(Frame(0.5, "d", (Contact(1, 0.5, 1.0, 2.0),)))
    # readable before close: what a crash would leave behind
    reader = RecordingReader(path)
    assert [r.t for r in reader.records()] == [0.5]
    writer.write_raw(0.6, "hid", b"\x01\x02")
    writer.close()
    assert json.loads(path.read_text().splitlines()[-1]) == {"t": 0.6, "hid": "0102"}


HID_FILE = "hid/recordings/multitouch/win8/"


def _touch_view(uri: str) -> list:
    from fwd.tracker import Tracker

    tracker = Tracker()
    out = []
    with open_driver(uri) as driver:
        while (frame := driver.read(None)) is not None:
            out += [(e.kind, e.contact.id, round(e.contact.x, 6), round(e.contact.y, 6)) for e in tracker.feed(frame)]
    return out + [(e.kind, e.contact.id) for e in tracker.flush()]


def test_hid_sources_record_raw_reports_and_replay_identically(corpus: Path, tmp_path: Path) -> None:
    source = sorted((corpus / HID_FILE).glob("*.hid"))[0]
    fwdrec, hidrec = tmp_path / "again.fwdrec", tmp_path / "again.hid"
    assert main(["record", f"replay:{source}", "-o", str(fwdrec)]) == 0
    assert main(["record", f"replay:{source}", "-o", str(hidrec), "--format", "hid"]) == 0
    header = json.loads(fwdrec.read_text().splitlines()[0])
    assert header["hid_descriptor"] and '"hid":' in fwdrec.read_text().splitlines()[1]
    original = _touch_view(f"replay:{source}")
    assert len(original) > 10
    assert _touch_view(f"replay:{fwdrec}") == original
    assert _touch_view(f"replay:{hidrec}") == original


def _touches(uri: str) -> list[tuple]:
    """Every touch of a source as the tracker sees it: (t_down, t_up, first x, first y, last x, last y)."""
    from fwd.pipeline import Pipeline

    pipeline = Pipeline()
    ups = []
    with open_driver(uri) as driver:
        pipeline.adopt(driver)
        while (frame := driver.read(None)) is not None:
            ups += [e.touch for e in pipeline.feed(frame).touch_events if e.kind == "up"]
    ups += [e.touch for e in pipeline.flush().touch_events if e.kind == "up"]
    return [(t.t_down, t.t_up, t.samples[0].x, t.samples[0].y, t.samples[-1].x, t.samples[-1].y) for t in ups]


def _tuio_recording(corpus: Path, path: Path) -> Path:
    """Raw OSC datagrams of a TUIO 1.1 walk, recorded from a flipped 800 x 450 mm table."""
    from fwd.model import DeviceInfo

    decoder = {"width_mm": 800.0, "height_mm": 450.0, "flip_x": True, "flip_y": False}
    info = DeviceInfo("TUIO udp 127.0.0.1:3333", "tuio:?flip_x=1&width_mm=800&height_mm=450", "udp", width_mm=800.0, height_mm=450.0)
    with RecordingWriter(path, RecordingHeader("tuio", info, decoder=decoder)) as writer:
        for index, datagram in enumerate(sorted((corpus / "tuio/packets/tuio11_cpp_ref_2cursor_walk").glob("*.bin"))):
            writer.write_raw(index / 60, "osc", datagram.read_bytes())
    return path


@pytest.mark.parametrize("kind", ["evemu", "tuio", "hid", "fwdrec"])
def test_recording_a_replay_gives_the_same_touches_back(kind: str, corpus: Path, recording: Path, tmp_path: Path) -> None:
    sources = {
        "evemu": corpus / "evdev/evemu-devices_touchscreens/Atmel maXTouch Touchscreen.4-finger-drag-down.events",
        "hid": corpus / "hid/recordings/multitouch/win8/egalax-capacitive_0eef_790a.hid",
        "fwdrec": recording,
    }
    source = _tuio_recording(corpus, tmp_path / "tuio.fwdrec") if kind == "tuio" else sources[kind]
    again = tmp_path / "again.fwdrec"
    assert main(["record", f"replay:{source}", "-o", str(again)]) == 0
    original = _touches(f"replay:{source}")
    assert len(original) >= 2
    assert _touches(f"replay:{again}") == original
    if kind == "tuio":  # the table's size and flip are kept: x = 800 mm x (1 - normalised x)
        assert all(0.0 <= x <= 800.0 for _, _, x, _, _, _ in original)


def test_every_corpus_hid_recording_keeps_the_time_rule(corpus: Path) -> None:
    """Contact.t <= Frame.t on every frame of every corpus recording, and the tracker's
    samples carry their frame's time; carried contacts (older samples) do occur."""
    from fwd.pipeline import Pipeline

    frames = carried = 0
    for path in sorted((corpus / "hid/recordings").rglob("*.hid")):
        pipeline = Pipeline()
        with open_driver(f"replay:{path}") as driver:
            while (frame := driver.read(None)) is not None:
                frames += 1
                assert all(c.t <= frame.t for c in frame.contacts), path
                carried += any(c.t < frame.t for c in frame.contacts)
                assert all(e.contact.t == frame.t for e in pipeline.feed(frame).touch_events if e.kind != "up"), path
    assert frames > 80_000 and carried > 10_000
