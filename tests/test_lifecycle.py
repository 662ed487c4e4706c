"""Every performance that begins ends exactly once, visibly, in time order.

Ended and analysed, or ended with ``discarded`` and the reason: when its idle gap passes,
its source ends, its device is lost, on reload and on shutdown; on the wire, in
``fwd replay`` and in ``fwd analyze``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zmq

from fwd import wire
from fwd.cli import main
from fwd.daemon import Daemon
from fwd.drivers.registry import open_driver
from fwd.publish import Publisher
from fwd.record import RecordingHeader, RecordingWriter

from conftest import CORPUS


def corpus_recordings() -> list[Path]:
    """Every .hid, evemu and .fwdrec recording of the corpus (none when it is absent)."""
    if not CORPUS.is_dir():
        return []
    suffixes = {".hid", ".events", ".ev", ".fwdrec"}
    return sorted(p for p in CORPUS.rglob("*") if p.suffix in suffixes and p.is_file())


def published_stream(uri: str) -> list[tuple[str, str, dict]]:
    """Replay ``uri`` through the daemon and a real publisher; every message a subscriber got."""
    context = zmq.Context()
    try:  # destroyed however this ends: a context left to the garbage collector can hang it
        publisher = Publisher(f"inproc://lifecycle-{id(context)}", context=context, high_water_mark=0)
        sub = context.socket(zmq.SUB)
        sub.setsockopt(zmq.RCVHWM, 0)
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
        sub.connect(publisher.bound_endpoint)
        while publisher.subscriptions == 0:
            publisher.pump(timeout=0.1)
        got: list[tuple[str, str, dict]] = []

        def drain() -> None:
            while sub.poll(0):
                topic, payload = sub.recv_multipart()
                kind, device = wire.parse_topic(topic)
                got.append((kind, device, json.loads(payload)))

        daemon = Daemon([uri], publisher)
        daemon.start()
        while not daemon.stop_event.is_set():
            daemon.step(0.05)
            drain()
            if all(s.state in ("closed", "failed", "lost") for s in daemon.slots.values()):
                break
        daemon.shutdown()
        drain()
    finally:
        context.destroy(linger=0)
    return got


@pytest.mark.parametrize("path", corpus_recordings(), ids=lambda p: p.name)
def test_every_begin_of_a_corpus_recording_ends_once_on_the_wire(path: Path) -> None:
    stream = published_stream(f"replay:{path}")
    performances = [b for k, _, b in stream if k == "performance"]
    begins = [b["performance"] for b in performances if b["state"] == "begin"]
    ends = [b["performance"] for b in performances if b["state"] == "end"]
    assert sorted(ends) == sorted(begins) and len(set(ends)) == len(ends), path.name
    for body in performances:
        if body["state"] == "end":
            assert body["ended_by"] in wire.END_CAUSES
            assert ("discarded" in body) == (len(body["footprints"]) < 2)
    by_device: dict[str, list[float]] = {}
    for kind, device, body in stream:
        if kind in ("contact", "footprint", "performance"):
            by_device.setdefault(device, []).append(body["t"])
    for device, times in by_device.items():
        assert times == sorted(times), f"{path.name}: {device}'s messages go back in time"
    seqs: dict[tuple[str, str], list[int]] = {}
    for kind, device, body in stream:
        seqs.setdefault((kind, device), []).append(body["seq"])
    assert all(v == list(range(1, len(v) + 1)) for v in seqs.values())  # nothing lost or repeated
    states = [b["state"] for k, _, b in stream if k == "device"]
    assert states[-1] in ("closed", "failed"), states
    last_end = max((i for i, (k, _, b) in enumerate(stream) if k == "performance" and b["state"] == "end"), default=-1)
    closed_at = max(i for i, (k, _, _) in enumerate(stream) if k == "device")
    assert last_end < closed_at  # the source's performances end before it is reported closed


def test_replay_and_analyze_show_every_performance(capsys: pytest.CaptureFixture[str], corpus: Path) -> None:
    # six one-finger drags: each begins, and each is discarded as stray (fewer than two footprints)
    recording = corpus / "hid/recordings/multitouch/win7/rafi_05bd_0107.hid"
    assert main(["replay", str(recording)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert sum(" begin" in line for line in lines) == 6
    assert sum("discarded (stray" in line for line in lines) == 6
    assert "6 performances (0 analysed, 6 discarded: stray=6)" in err
    stream_times = [float(line.split()[0]) for line in lines if "device " not in line]
    assert stream_times == sorted(stream_times)
    assert main(["analyze", str(recording), "--json"]) == 0
    analysed = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [p["performance"] for p in analysed] == list(range(6))
    assert all(p["discarded"] == "stray" for p in analysed)


def test_analyze_counts_every_performance_that_began(capsys: pytest.CaptureFixture[str]) -> None:
    source = "sim:?type=walk&count=3&seed=2&stray=1"
    begins = published_stream(source)
    begun = sum(1 for k, _, b in begins if k == "performance" and b["state"] == "begin")
    assert main(["analyze", source, "--json"]) == 0
    printed = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(printed) == begun > 3  # the stray taps are performances too, set aside
    assert {p.get("discarded") for p in printed} == {None, "stray"}
    assert all("type" in p for p in printed if "discarded" not in p)


def test_a_performance_cut_by_shutdown_ends_and_says_why() -> None:
    seen: list[tuple[str, dict]] = []
    daemon = Daemon(["sim:?type=walk&count=0&seed=5"], None, on_event=lambda k, d, b: seen.append((k, b)))
    daemon.start()
    while daemon.begun < 3:
        daemon.step(0.05)
    daemon.shutdown()
    ends = [b for k, b in seen if k == "performance" and b["state"] == "end"]
    assert daemon.begun == daemon.finished == len(ends)
    assert ends[-1]["ended_by"] == "shutdown" and {e["ended_by"] for e in ends[:-1]} == {"idle"}
    device_states = [b["state"] for k, b in seen if k == "device"]
    assert device_states == ["open", "closed"]
    assert [k for k, _ in seen][-1] == "device"  # the device closes after its performances end


def test_unpaced_sources_end_performances_by_their_own_time_only() -> None:
    # read as fast as possible, a recording's performances end where its frames say, however
    # slowly the machine runs: a daemon whose host clock leaps ahead ends nothing early
    host = [0.0]

    def clock() -> float:
        host[0] += 5.0  # every look at the clock: five seconds later
        return host[0]

    seen: list[tuple[str, dict]] = []
    daemon = Daemon(["sim:?type=walk&count=2&seed=3"], None, clock=clock,
                    on_event=lambda k, d, b: seen.append((k, b)))
    daemon.start()
    daemon.run()
    ends = [b for k, b in seen if k == "performance" and b["state"] == "end"]
    assert len(ends) == 2 and not any("discarded" in b for b in ends)


def test_recorded_fwdrec_pairs_up(tmp_path: Path) -> None:
    driver = open_driver("sim:?type=jog&count=2&seed=9&stray=1")
    path = tmp_path / "s.fwdrec"
    with driver, RecordingWriter(path, RecordingHeader("sim", driver.info, driver.labels)) as writer:
        while (frame := driver.read(None)) is not None:
            writer.write_frame(frame)
    stream = published_stream(f"replay:{path}")
    states = [b["state"] for k, _, b in stream if k == "performance" and b["state"] != "update"]
    assert states.count("begin") == states.count("end") >= 3
