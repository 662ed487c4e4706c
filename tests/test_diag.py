"""Device diagnostics over synthetic streams with known defects, and `fwd diag`."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from fwd.cli import main
from fwd.errors import FwdError
from fwd.model import Contact, DeviceInfo, Frame
from fwd.service.diag import ContactTrack, Diagnostics

INFO = DeviceInfo(name="t", uri="sim:", width_mm=100.0, height_mm=100.0, max_contacts=2)


def frame(t: float, *contacts: tuple[int, float, float]) -> Frame:
    return Frame(t, "t", tuple(Contact(i, t, x, y, 8.0, 6.0, 0.0) for i, x, y in contacts))


def stream(times: list[float], x: float = 50.0, cid: int = 1) -> Diagnostics:
    diagnostics = Diagnostics(INFO)
    for t in times:
        diagnostics.add_frame(frame(t, (cid, x + t, 50.0)))
    return diagnostics


def test_regular_stream_has_no_problems() -> None:
    report = stream([i * 0.01 for i in range(101)]).report()
    assert report.frames == 101
    assert report.frame_rate_hz == pytest.approx(100.0)
    assert report.nominal_interval_ms == pytest.approx(10.0)
    assert report.jitter_ms == pytest.approx(0.0, abs=1e-9)
    assert (report.late_frames, report.dropped_frames) == (0, 0)
    assert report.contacts_per_frame == {1: 101}
    assert report.contacts == 1
    assert [v.text.split(":")[0] for v in report.verdicts] == [
        "contacts covered only 1% of the active area (touch all of it to check for dead zones, size or rotation)"
    ]
    assert report.lines()[-1] == "OK: no problems found"


def test_missing_frames_while_touched_are_late_and_counted() -> None:
    times = [i * 0.01 for i in range(50)] + [0.49 + 0.04 + i * 0.01 for i in range(50)]
    report = stream(times).report()
    assert report.late_frames == 1
    assert report.dropped_frames == 3
    assert "PROBLEM: 1 late frame(s) with one or two contacts, about 3 frame(s) lost in all" in "\n".join(report.lines())


def test_idle_gaps_are_not_late_frames() -> None:
    diagnostics = Diagnostics(INFO)
    for i in range(20):
        diagnostics.add_frame(frame(i * 0.01, (1, 50, 50)))
    diagnostics.add_frame(frame(0.2))  # lift-off
    for i in range(20):
        diagnostics.add_frame(frame(5.0 + i * 0.01, (2, 50, 50)))
    report = diagnostics.report()
    assert report.late_frames == 0
    assert report.contacts == 2
    assert report.time_with_contacts["0"] > 0.9


def test_jitter() -> None:
    mild = [sum(0.008 if i % 2 else 0.012 for i in range(n)) for n in range(60)]
    assert stream(mild).report().jitter_ms == pytest.approx(2.0, abs=0.05)
    assert not any("jitter" in v.text for v in stream(mild).report().verdicts)
    rough = [sum(0.0055 if i % 2 else 0.0145 for i in range(n)) for n in range(60)]
    report = stream(rough).report()
    assert report.jitter_ms == pytest.approx(4.5, abs=0.05)
    assert any(v.level == "warning" and "jitter" in v.text for v in report.verdicts)


def test_frames_made_without_a_report_release_contacts_by_timeout() -> None:
    diagnostics = Diagnostics(INFO)
    for i in range(5):
        diagnostics.add_raw(i * 0.01, "hid", b"\x01")
        diagnostics.add_frame(frame(i * 0.01, (1, 10, 10), (2, 20, 20)))
    diagnostics.add_raw(0.05, "hid", b"\x01")
    diagnostics.add_frame(frame(0.05, (2, 20, 20)))  # 1 lifted, reported
    diagnostics.add_frame(frame(0.15))  # 2 vanished with no report: the decoder's timeout
    report = diagnostics.report()
    assert report.reports == 6
    assert report.report_rate_hz == pytest.approx(6 / 0.15)  # over the time a contact was down
    assert report.timeout_releases == 1
    assert [t.released_by_timeout for t in diagnostics.finished] == [False, True]
    assert any("1 contact(s) released by timeout" in v.text for v in report.verdicts)


def test_without_raw_records_no_release_is_blamed_on_timeout() -> None:
    diagnostics = Diagnostics(INFO)
    diagnostics.add_frame(frame(0.0, (1, 10, 10)))
    diagnostics.add_frame(frame(0.01))
    assert diagnostics.report().timeout_releases == 0


def test_stuck_contact_is_a_ghost() -> None:
    diagnostics = Diagnostics(INFO)
    for i in range(1300):
        diagnostics.add_frame(frame(i * 0.01, (7, 30.0, 40.0)))
    report = diagnostics.report()
    assert report.stuck_contacts == 1
    assert any("stuck contact" in v.text for v in report.verdicts)
    moving = stream([i * 0.01 for i in range(1300)]).report()
    assert moving.stuck_contacts == 0


def test_coverage_outside_duplicates_and_invalid_positions() -> None:
    diagnostics = Diagnostics(INFO)
    points = [(5, 5), (15, 5), (25, 5), (95, 95), (99.9, 100.0), (150, 50)]
    for i, (x, y) in enumerate(points):
        diagnostics.add_frame(frame(i * 0.01, (i, x, y)))
    diagnostics.add_frame(Frame(0.1, "t", (Contact(9, 0.1, 1, 1), Contact(9, 0.1, 2, 2))))
    diagnostics.add_frame(Frame(0.11, "t", (Contact(10, 0.11, math.nan, 1),)))
    report = diagnostics.report()
    assert report.coverage == pytest.approx(4 / 100)  # cells (0,0) (1,0) (2,0) (9,9)
    assert report.outside_area == 1
    assert report.extent_mm == (1.0, 1.0, 150.0, 100.0)
    assert report.duplicate_ids == 1
    assert report.invalid_positions == 1
    texts = [v.text for v in report.verdicts]
    assert any(t.startswith("1 contact sample(s) outside the active area") for t in texts)
    assert any(t.startswith("contacts covered only 4% of the active area") for t in texts)
    assert any(t.startswith("1 contact id(s) repeated within a frame") for t in texts)


def test_more_contacts_than_the_device_maximum() -> None:
    diagnostics = Diagnostics(INFO)
    diagnostics.add_frame(frame(0.0, (1, 1, 1), (2, 2, 2), (3, 3, 3)))
    assert any("more contacts (3) than the device's maximum (2)" in v.text for v in diagnostics.report().verdicts)


def test_driver_counters_and_decoder_facts_are_reported() -> None:
    report = stream([i * 0.01 for i in range(10)]).report(
        parse_errors={"report": 3, "descriptor": 1},
        driver_drops=2,
        decoder={"hybrid_frames": 40, "scan_time_wraps": 2, "scan_time_gaps": 5, "scan_time_resyncs": 1},
    )
    lines = report.lines()
    assert "parse errors: descriptor: 1, report: 3" in lines
    assert "decoder: hybrid_frames: 40, scan_time_gaps: 5, scan_time_resyncs: 1, scan_time_wraps: 2" in lines
    assert any(line.startswith("WARNING: 1 Scan Time resync(s): device time disagreed") for line in lines)
    assert "PROBLEM: 4 malformed record(s) (descriptor: 1, report: 3)" in lines
    assert "PROBLEM: the driver dropped 2 late or out-of-sequence frame(s)" in lines
    assert "PROBLEM: 5 scan time gaps (frames the device made but fwd never saw)" in lines


def test_no_frames() -> None:
    report = Diagnostics(INFO).report()
    assert [v.line() for v in report.verdicts] == [
        "PROBLEM: no frames: the source sent nothing (touch the table while diagnosing)"
    ]


def test_late_frames_with_many_contacts_are_only_a_warning() -> None:
    diagnostics = Diagnostics(INFO)
    t = 0.0
    for i in range(60):
        t += 0.03 if i == 30 else 0.01
        diagnostics.add_frame(frame(t, (1, 10, 10), (2, 20, 20), (3, 30, 30)))
    report = diagnostics.report()
    assert (report.late_frames, report.late_frames_walking) == (1, 0)
    assert [v.level for v in report.verdicts if "late frame" in v.text] == ["warning"]


def test_out_of_order_frames() -> None:
    report = stream([0.0, 0.01, 0.03, 0.02, 0.04]).report()
    assert report.out_of_order_frames == 1


def test_json_is_strict_json() -> None:
    data = Diagnostics(INFO).report().to_json()
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text)["nominal_interval_ms"] is None
    assert json.loads(text)["device"]["width_mm"] == 100.0


def test_resample_at_30_hz_is_linear() -> None:
    from fwd.service.diagplot import resample

    track = ContactTrack(1, 0.0, 1.0, 0.0, 0.0)
    track.samples = [Contact(1, 0.0, 0.0, 0.0, 10, 5, 0), Contact(1, 1.0, 30.0, 60.0, 20, 5, 0)]
    rows = resample(track)
    assert rows.shape == (31, 6)
    assert rows[15, 1] == pytest.approx(15.0) and rows[15, 2] == pytest.approx(30.0)
    assert rows[15, 3] == pytest.approx(15.0)


def test_plot_needs_the_plot_extra(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from fwd.service.diagplot import plot_diagnostics

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(FwdError, match=r"install it with: pip install 'fwd\[plot\]'"):
        plot_diagnostics(stream([0.0, 0.01]), tmp_path / "x.png")


def test_diag_command_on_the_simulator(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("fwd.drivers.sim")
    plot = tmp_path / "diag.png"
    status = main(["diag", "sim:?type=walk&count=1&seed=3", "--json", "--plot", str(plot)])
    data = json.loads(capsys.readouterr().out)
    assert status == 0
    assert data["device"]["name"] == "sim"
    assert data["frame_rate_hz"] == pytest.approx(60.0)
    assert data["late_frames"] == 0 and data["parse_errors"] == {}
    assert data["contacts"] >= 4
    assert set(data["contacts_per_frame"]) <= {"0", "1", "2"}
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def tuio_bundle(fseq: int, x: float) -> bytes:
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    bundle = OscBundleBuilder(IMMEDIATELY)
    for args in (["alive", 1], ["set", 1, x, 0.5, 0.0, 0.0, 0.0], ["fseq", fseq]):
        message = OscMessageBuilder("/tuio/2Dcur")
        for arg in args:
            message.add_arg(arg)
        bundle.add_content(message.build())
    return bundle.build().dgram


def test_diag_on_a_tuio_recording_reports_out_of_order_frames(tmp_path: Path) -> None:
    pytest.importorskip("pythonosc")
    from fwd.cli.diag import diagnose
    from fwd.drivers.registry import open_driver
    from fwd.record import RecordingHeader, RecordingWriter

    path = tmp_path / "tuio.fwdrec"
    info = DeviceInfo(name="tracker", uri="tuio:", bus="udp", width_mm=400.0, height_mm=300.0)
    order = [*range(1, 11), 12, 11, *range(13, 31)]  # frame 11 arrives after 12
    with RecordingWriter(path, RecordingHeader("tuio", info, decoder={"width_mm": 400.0, "height_mm": 300.0})) as w:
        for i, fseq in enumerate(order):
            w.write_raw(i * 0.01, "osc", tuio_bundle(fseq, 0.1 + 0.01 * fseq))
    _, report = diagnose(open_driver(f"replay:{path}"), None)
    assert report.reports == 30
    assert report.decoder["fseq_late_frames"] == 1
    assert report.frames == 30  # 29 decoded (one dropped) + the release when the recording ends
    assert any(v.line().startswith("PROBLEM: 1 TUIO frame(s) arrived out of order") for v in report.verdicts)


def test_diag_on_a_live_tuio_port_uses_the_drivers_decoder() -> None:
    pytest.importorskip("pythonosc")
    import socket

    from fwd.cli.diag import diagnose
    from fwd.drivers.registry import open_driver

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    driver = open_driver(f"tuio:udp://127.0.0.1:{port}")
    driver.open()  # bound now: the datagrams below wait in its socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        for fseq in [1, 2, 3, 5, 4, 6, 7, 8]:
            sender.sendto(tuio_bundle(fseq, 0.1 * fseq), ("127.0.0.1", port))
    _, report = diagnose(driver, seconds=0.5)
    assert report.reports == 8
    assert report.decoder["fseq_late_frames"] == 1
    assert report.device is not None and report.device.bus == "udp"


def test_plot_title_names_the_device_and_the_recording_file() -> None:
    from fwd.cli.diag import plot_title

    assert plot_title(Diagnostics(INFO), "/data/long/path/session.hid") == "t (replay:session.hid)"
    assert plot_title(Diagnostics(INFO), "replay:/x/a.fwdrec?realtime=1") == "t (replay:a.fwdrec)"
    assert plot_title(Diagnostics(), "sim:?seed=1") == "sim:?seed=1"
