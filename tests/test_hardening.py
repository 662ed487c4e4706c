"""The daemon survives what a table meets unattended: a full disk, a malformed recording,
a source faster than the pipeline. Every test asserts what the code decided (counts,
states), never how long something took."""

from __future__ import annotations

import errno
import json
import os
import re
import socket
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from fwd import daemon as daemon_module
from fwd import wire
from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.drivers.uri import DeviceURI
from fwd.errors import ConfigError
from fwd.model import Contact, DeviceInfo, Frame
from fwd.record import RecordingReader, RecordingWriter
from fwd.service.config import DeviceSettings, load_settings, parse_settings
from fwd.service.devices import ConfiguredDriver
from fwd.service.supervisor import Service
from test_service import RECV_TIMEOUT, WALKER, config_text, notify_socket, start, wait_for  # noqa: F401 (fixture)

Event = tuple[str, str, dict[str, Any]]
RECORD = '{"t":0.1,"contacts":[{"id":1,"x":10,"y":10}]}\n'


def no_space() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


class DiskFillsUp(RecordingWriter):
    """A recording whose disk is full after ``room`` records: writes fail, and so does the
    final flush of whatever was buffered (as a real full disk does)."""

    room = 20

    def _write(self, record: dict[str, Any]) -> None:
        if self.records >= self.room:
            raise no_space()
        super()._write(record)

    def close(self) -> None:
        super().close()
        raise no_space()


def run_daemon(factory: Any, uris: list[str]) -> tuple[Daemon, list[Event]]:
    events: list[Event] = []
    daemon = Daemon(uris, None, driver_factory=factory, on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    assert daemon.run(seconds=60) == 0
    return daemon, events


def ends(events: list[Event], device: str) -> list[dict[str, Any]]:
    return [b for k, d, b in events if k == "performance" and d == device and b["state"] == "end"
            and not b.get("discarded")]


def device_messages(events: list[Event], device: str) -> list[dict[str, Any]]:
    return [b for k, d, b in events if k == "device" and d == device]


# -- a full disk while recording ------------------------------------------------------
@pytest.mark.parametrize("room", [20, 10**9], ids=["while-writing", "at-close"])
def test_a_recording_that_cannot_be_written_stops_alone_and_says_why(tmp_path: Path, room: int) -> None:
    writer = type("Full", (DiskFillsUp,), {"room": room})

    def factory(uri: str) -> Driver:
        name = DeviceURI.parse(uri).params["name"]
        recorded = tmp_path if name == "recorded" else None
        return ConfiguredDriver(open_driver(uri), DeviceSettings(uri=uri), recorded, writer=writer)

    uris = [f"sim:?type=walk&count=2&seed={seed}&name={name}" for seed, name in ((1, "recorded"), (2, "other"))]
    daemon, events = run_daemon(factory, uris)
    assert len(ends(events, "recorded")) == 2 and len(ends(events, "other")) == 2  # both devices went on
    problems = [b for b in device_messages(events, "recorded") if "recording stopped" in b["error"]]
    assert len(problems) == 1
    assert "No space left on device" in problems[0]["error"] and problems[0]["stats"]["last_error"]
    assert [b["state"] for b in device_messages(events, "recorded")][-1] == "closed"  # never "lost"
    (path,) = tmp_path.glob("recorded-*.fwdrec")
    with RecordingReader(path) as reader:  # what reached the disk stays readable
        records = list(reader.records())
    frames = daemon.slots["recorded"].driver.stats.frames
    assert len(records) == (frames if room > frames else room - 1)  # the header was the first record


def test_a_recording_that_cannot_start_leaves_the_device_running(tmp_path: Path) -> None:
    blocked = tmp_path / "file-not-folder"
    blocked.write_text("")
    uri = "sim:?type=walk&count=1&seed=1&name=walker"
    factory = lambda u: ConfiguredDriver(open_driver(u), DeviceSettings(uri=u), blocked / "recordings")  # noqa: E731
    _, events = run_daemon(factory, [uri])
    assert len(ends(events, "walker")) == 1
    (problem,) = [b["error"] for b in device_messages(events, "walker") if b["error"]]
    assert problem.startswith(f"recording stopped: {blocked / 'recordings'}: ")


# -- a malformed recording header -----------------------------------------------------
@pytest.mark.parametrize("width", [[1], "wide"])
def test_a_malformed_replay_header_fails_that_device_alone(tmp_path: Path, width: Any) -> None:
    bad = tmp_path / "bad.fwdrec"
    header = {"fwdrec": 1, "driver": "sim", "device": {"name": "bad", "uri": "sim:", "width_mm": width}}
    bad.write_text(json.dumps(header) + "\n" + RECORD)
    _, events = run_daemon(open_driver, [f"replay:{bad}", "sim:?type=walk&count=1&seed=1&name=good"])
    assert len(ends(events, "good")) == 1
    failed = [b for k, d, b in events if k == "device" and b["state"] == "failed"]
    assert len(failed) == 1 and f"{bad}:1: bad header: device.width_mm must be a number" in failed[0]["error"]


class BadInfo(Driver):
    """A driver that opens and then describes itself with nonsense (a driver bug)."""

    scheme = "badinfo"

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("bad", "badinfo:", width_mm="wide")  # type: ignore[arg-type]

    @property
    def device_id(self) -> str:
        return "bad"

    def _read_internal(self, timeout: float | None) -> Frame | None:
        return None


def test_a_driver_with_an_unusable_description_fails_alone() -> None:
    factory = lambda u: BadInfo(DeviceURI.parse(u)) if u.startswith("badinfo") else open_driver(u)  # noqa: E731
    _, events = run_daemon(factory, ["badinfo:", "sim:?type=walk&count=1&seed=1&name=good"])
    assert len(ends(events, "good")) == 1
    (failed,) = [b for b in device_messages(events, "bad") if b["state"] == "failed"]
    assert "unusable device description: TypeError" in failed["error"]


def test_check_config_rejects_a_replay_whose_header_would_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.fwdrec"
    bad.write_text(json.dumps({"fwdrec": 1, "device": {"name": "bad", "uri": "x", "width_mm": "wide"}}) + "\n" + RECORD)
    config = tmp_path / "fwd.toml"
    config.write_text(f'[[devices]]\nuri = "replay:{bad}"\n')
    with pytest.raises(ConfigError, match=r"fwd\.toml:2: devices\[0\]\.uri: .*bad\.fwdrec:1: bad header: device\.width_mm"):
        load_settings(config)
    config.write_text(f'[[devices]]\nuri = "replay:{tmp_path / "later.fwdrec"}"\n')  # not there yet: run time's
    assert load_settings(config).devices[0].uri.endswith("later.fwdrec")


# -- a source faster than the pipeline ------------------------------------------------
class Firehose(Driver):
    """A live source that makes ``total`` frames as fast as it can, then ends."""

    scheme = "firehose"

    def __init__(self, uri: DeviceURI, total: int) -> None:
        super().__init__(uri)
        self.total = total
        self.made = 0
        self.finished = threading.Event()

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("hose", "firehose:", width_mm=300.0, height_mm=200.0)

    @property
    def device_id(self) -> str:
        return "hose"

    @property
    def exhausted(self) -> bool:
        return self.made >= self.total

    def _read_internal(self, timeout: float | None) -> Frame | None:
        self.made += 1
        t = self.made / 1000
        if self.made == self.total:
            self.finished.set()
        return Frame(t, "hose", (Contact(1, t, 100.0 + self.made % 50, 100.0),))


class Clock:
    """Host time that moves only by ``tick`` per reading (the step's budget is on it)."""

    def __init__(self, tick: float = 0.0) -> None:
        self.now, self.tick = 1000.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


def burst(total: int, clock: Clock) -> tuple[Firehose, Daemon, list[Event]]:
    """A daemon whose live source has sent its whole burst before the loop took anything."""
    hose = Firehose(DeviceURI.parse("firehose:"), total)
    events: list[Event] = []
    daemon = Daemon(["firehose:"], None, driver_factory=lambda u: hose, clock=clock,
                    on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    assert hose.finished.wait(60)
    daemon.slots["hose"].thread.join(10)
    return hose, daemon, events


def test_a_live_source_faster_than_the_pipeline_loses_counted_frames_and_steps_stay_bounded() -> None:
    hose, daemon, events = burst(3000, Clock())
    assert hose.stats.drops == 3000 - daemon_module.DEVICE_BACKLOG  # every frame it could not queue is counted
    daemon.step(0)
    # one step, bounded work: the device's "open" and then frames up to the bound
    assert daemon.frames == daemon_module.STEP_MESSAGES - 1 and daemon.busy_steps == 1
    daemon.run(seconds=60)
    assert daemon.frames == daemon_module.DEVICE_BACKLOG
    closed = device_messages(events, "hose")[-1]
    assert closed["state"] == "closed" and closed["stats"]["drops"] == hose.stats.drops  # published


def test_a_source_that_can_wait_is_slowed_down_and_loses_nothing() -> None:
    daemon = Daemon(["sim:?type=walk&count=0&realtime=0&name=fast"], None)
    daemon.start()
    for _ in range(20):
        daemon.step(0.05)  # returns: the old loop drained an inbox that is never empty
    driver = daemon.slots["fast"].driver
    daemon.stop()
    daemon.slots["fast"].thread.join(60)  # (shutdown waits a second at most: a loaded machine may need longer)
    daemon.shutdown()
    assert driver.stats.drops == 0 and daemon.frames + daemon.left_unread == driver.stats.frames
    assert daemon.frames <= 20 * daemon_module.STEP_MESSAGES
    assert daemon.left_unread <= daemon_module.DEVICE_BACKLOG


class PatientHose(Firehose):
    """The same burst from a source that can wait (a recording read as fast as it goes)."""

    @property
    def can_wait(self) -> bool:
        return True


def test_stopping_leaves_a_waiting_sources_backlog_unread() -> None:
    hose = PatientHose(DeviceURI.parse("firehose:"), total=3000)
    daemon = Daemon(["firehose:"], None, driver_factory=lambda u: hose, clock=Clock())
    daemon.start()
    while hose.made <= daemon_module.DEVICE_BACKLOG:  # the reader fills the backlog, then waits
        threading.Event().wait(0.01)
    daemon.shutdown()
    assert hose.stats.drops == 0 and daemon.frames == 0  # nothing lost, nothing worked off
    # the backlog, and the frame read while it waited for room
    assert daemon.left_unread == daemon_module.DEVICE_BACKLOG + 1 == hose.made


def test_a_step_stops_when_its_time_budget_is_spent() -> None:
    _, daemon, _ = burst(100, Clock(tick=daemon_module.STEP_BUDGET_S))  # every message takes the budget
    daemon.step(0)
    assert (daemon.frames, daemon.busy_steps) == (0, 1)  # the device's "open" alone
    daemon.step(0)
    assert (daemon.frames, daemon.busy_steps) == (1, 2)


# -- signals while starting -----------------------------------------------------------
SIGNAL_SPY = """
import json, os, signal, sys
seen = []
real_signal = signal.signal
def spy(signum, handler):
    result = real_signal(signum, handler)
    if not seen:  # the first handler fwd installs: what was imported by then
        seen.append(sorted(m for m in ("numpy", "scipy", "sklearn", "zmq") if m in sys.modules))
    if signum == signal.SIGHUP and len(seen) == 1:  # all are installed (SIGHUP last): signal at once
        seen.append(True)
        for name in sys.argv[1].split(","):
            os.kill(os.getpid(), getattr(signal, name))
    return result
signal.signal = spy
from fwd.cli import main
status = main(["run", "--device", "sim:?type=walk&count=0&realtime=1", "--publish", "tcp://127.0.0.1:0"])
print(json.dumps({"status": status, "heavy_before_handlers": seen[0]}))
"""


@pytest.mark.parametrize("signals", ["SIGTERM", "SIGHUP,SIGTERM"])
def test_signals_while_starting_are_held_and_sigterm_exits_cleanly(signals: str) -> None:
    result = subprocess.run([sys.executable, "-c", SIGNAL_SPY, signals], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr  # not 143 (SIGTERM) nor 129 (SIGHUP)
    outcome = json.loads(result.stdout.splitlines()[-1])
    assert outcome == {"status": 0, "heavy_before_handlers": []}
    assert "stopped before start" in result.stderr and "READY" not in result.stdout


# -- a reload that cannot be applied ---------------------------------------------------
def test_a_reload_onto_an_endpoint_in_use_keeps_the_running_configuration(
    tmp_path: Path, notify_socket: tuple[socket.socket, str]
) -> None:
    sock, path = notify_socket
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    config = tmp_path / "fwd.toml"
    config.write_text(config_text([("a", WALKER.replace("name=walker", "name=a"))]))
    service = Service(parse_settings(config.read_text(), str(config)), config_file=config, env={"NOTIFY_SOCKET": path})
    thread = start(service)
    try:
        wait_for(sock, lambda m: m.startswith("STATUS=1 device(s): a open"))
        running = service.publisher
        endpoint = running.bound_endpoint
        busy = config_text([("b", WALKER.replace("name=walker", "name=b"))]).replace(
            "tcp://127.0.0.1:0", f"tcp://127.0.0.1:{port}")
        config.write_text(busy)
        service.reload_event.set()
        seen = wait_for(sock, lambda m: m.startswith("READY=1"))
        assert any(m.startswith("RELOADING=1") for m in seen)
        assert wait_for(sock, lambda m: m.startswith("STATUS="))[-1].startswith("STATUS=1 device(s): a open")
        assert service.reloads == 0 and service.publisher is running and running.bound_endpoint == endpoint
        assert thread.is_alive()
    finally:
        service.stop()
        thread.join(RECV_TIMEOUT)
        taken.close()
    assert not thread.is_alive()


def test_a_source_faster_than_the_pipeline_does_not_stop_the_pings_or_the_heartbeat(
    notify_socket: tuple[socket.socket, str]
) -> None:
    sock, path = notify_socket
    fast = "sim:?type=walk&count=0&realtime=0&name=fast"
    service = Service(parse_settings(config_text([("fast", fast)]), "t.toml"),
                      env={"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "100000"})
    thread = start(service)
    try:
        wait_for(sock, lambda m: m.startswith("READY=1"))
        for _ in range(30):  # each ping is half the watchdog interval after the one before
            wait_for(sock, lambda m: m == "WATCHDOG=1")
        wait_for(sock, lambda m: m.startswith("STATUS=1 device(s): fast open"))
        assert service.publisher.sent["hb"] >= 1  # 30 pings span more than the heartbeat interval
    finally:
        service.stop()
        thread.join(RECV_TIMEOUT)
    assert not thread.is_alive()  # and it stopped when told


# -- losses nobody saw ------------------------------------------------------------------
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SO_RXQ_OVFL is Linux's")


def flood_udp(port: int, packets: list[bytes]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        for packet in packets:
            sender.sendto(packet, ("127.0.0.1", port))  # loopback delivers (or drops) at once


def tiny_udp_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1)  # the kernel's minimum: a few datagrams
    sock.bind(("127.0.0.1", 0))
    return sock


@linux_only
def test_kernel_receive_drops_are_counted_and_every_discard_class_is_in_the_device_stats() -> None:
    from test_tuio_wire import tuio2_frame

    from fwd.drivers.tuio.decoder import MAX_SOURCES
    from fwd.drivers.tuio.driver import TuioDriver

    sock = tiny_udp_socket()
    driver = TuioDriver(DeviceURI.parse("tuio:udp://127.0.0.1:0?release_timeout=1000"), sock=sock)  # no releases
    with driver:
        port = sock.getsockname()[1]
        # every source holds a contact, so none can be forgotten for the one past the limit
        frames = [tuio2_frame(1, {1: (0.5, 0.5)}, source=f"s{n}") for n in range(MAX_SOURCES + 1)]
        received = 0
        for frame in frames:
            flood_udp(port, [frame])
            received += driver.read(1.0) is not None  # read one by one: nothing lost yet
        flood_udp(port, frames[:1] * 500)  # now far more than the buffer holds, unread
        before = -1
        while driver.stats.reports != before:  # read what the buffer kept
            before = driver.stats.reports
            driver.read(0.2)
        # a datagram carries the drop count as of its arrival: the next one tells of the flood
        flood_udp(port, [tuio2_frame(2, {1: (0.5, 0.5)}, source="s0")])
        assert driver.read(5.0) is not None
        stats = driver.stats.to_json()
    assert received == MAX_SOURCES  # the last source was one too many
    assert stats["discarded"] == {"too_many_sources": 1}
    assert 0 < stats["kernel_drops"] < 500 and stats["kernel_drops"] + stats["reports"] == len(frames) + 501
    sock.close()


@linux_only
def test_kernel_drops_are_still_told_once_the_socket_is_closed() -> None:
    from test_tuio_wire import tuio2_frame

    from fwd.drivers.tuio.driver import TuioDriver

    sock = tiny_udp_socket()
    driver = TuioDriver(DeviceURI.parse("tuio:udp://127.0.0.1:0"), sock=sock)
    with driver:
        flood_udp(sock.getsockname()[1], [tuio2_frame(1, {1: (0.5, 0.5)})] * 200)  # none read
    assert driver.stats.kernel_drops > 0
    assert driver.stats.to_json()["kernel_drops"] == driver.stats.kernel_drops


def test_the_heartbeat_carries_every_devices_stats(zmq_context: Any) -> None:
    import zmq

    from fwd.publish import Publisher

    publisher = Publisher("inproc://hb-stats", context=zmq_context, clock=Clock(tick=10.0))  # always due
    sub = zmq_context.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.hb")
    sub.connect("inproc://hb-stats")
    while publisher.subscriptions == 0:
        publisher.pump(timeout=0.1)
    daemon = Daemon(["sim:?type=walk&count=1&name=walker"], publisher)
    daemon.start()
    daemon.run(seconds=60)
    daemon.step(0)  # after the end: this heartbeat has all the frames
    beats = []
    while sub.poll(1000):
        beats.append(json.loads(sub.recv_multipart()[1]))
    assert beats and all(wire.validate("hb", body) == [] for body in beats)
    walker = beats[-1]["stats"]["walker"]
    assert walker["frames"] == daemon.frames > 0
    assert {"drops", "kernel_drops", "discarded", "parse_errors"} <= set(walker)


def test_diag_names_kernel_drops() -> None:
    from fwd.service.diag import Diagnostics, verdicts

    diagnostics = Diagnostics()
    diagnostics.add_frame(Frame(0.0, "d", (Contact(1, 0.0, 1.0, 1.0),)))
    diagnostics.add_frame(Frame(0.01, "d", (Contact(1, 0.01, 1.0, 1.0),)))
    found = [v.text for v in verdicts(diagnostics.report(decoder={"kernel_drops": 7}))]
    assert any(text.startswith("the kernel dropped 7 datagram(s)") for text in found)


# -- TCP TUIO that keeps sending junk --------------------------------------------------
def test_a_tcp_tuio_server_sending_junk_is_reconnected_with_backoff_and_said_so(
    notify_socket: tuple[socket.socket, str]
) -> None:
    sock, path = notify_socket
    server = socket.create_server(("127.0.0.1", 0))
    connections: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            connections.append(connection)
            connection.sendall(b"\x7f\xff\xff\xff junk")  # a length prefix no TUIO packet has

    threading.Thread(target=serve, daemon=True).start()
    events: list[dict[str, Any]] = []
    uri = f"tuio:tcp://127.0.0.1:{server.getsockname()[1]}"
    text = config_text([("tcp", uri)], "reconnect_initial_s = 0.05\nreconnect_max_s = 0.2\n")
    service = Service(parse_settings(text, "t.toml"), env={"NOTIFY_SOCKET": path},
                      on_event=lambda k, d, b: events.append(b) if k == "device" else None)
    thread = start(service)
    try:
        # STATUS is sampled: it may skip an attempt, so wait for four or more
        wait_for(sock, lambda m: (found := re.search(r"tcp retrying \((\d+)\)", m)) is not None and int(found[1]) >= 4)
    finally:
        service.stop()
        thread.join(RECV_TIMEOUT)
        server.close()
    attempts = service.backoffs["tcp"].failures
    assert len(connections) <= attempts + 1  # one connection per attempt, no storm in between
    states = [b["state"] for b in events]
    assert states[:3] == ["open", "lost", "retrying"]
    lost = next(b for b in events if b["state"] == "lost")
    assert "out of sync" in lost["error"] and lost["stats"]["parse_errors"] == {"tcp_framing": 1}
    delays = [b["retry_in_s"] for b in events if b["state"] == "retrying"]
    assert delays[0] < delays[-1]  # backing off
    for connection in connections:
        connection.close()
