"""The service: systemd notifications, the watchdog, reconnect, reload and clean stop.

In-process tests run :class:`Service` in a thread against sim devices and a datagram
socket bound as ``$NOTIFY_SOCKET``; the subprocess test runs ``fwd run`` for real.
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zmq

from fwd import wire
from fwd.drivers.registry import open_driver
from fwd.model import Frame
from fwd.record import RecordingHeader, RecordingReader, RecordingWriter
from fwd.service.config import DeviceSettings, parse_settings
from fwd.service.devices import ConfiguredDriver, effective_uri
from fwd.service.supervisor import Service

WALKER = "sim:?type=walk&count=0&realtime=1&name=walker&seed=1"
RECV_TIMEOUT = 20.0  # an upper bound for a loaded machine, never a timing assertion


@pytest.fixture
def notify_socket(tmp_path: Path) -> Iterator[tuple[socket.socket, str]]:
    path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(RECV_TIMEOUT)
    yield sock, path
    sock.close()


def wait_for(sock: socket.socket, predicate: Any) -> list[str]:
    """Receive notifications until one satisfies ``predicate``; all of them, in order."""
    seen: list[str] = []
    deadline = time.monotonic() + RECV_TIMEOUT  # steady pings must not keep a failing wait alive
    while True:
        if time.monotonic() > deadline:
            raise AssertionError(f"no matching notification within {RECV_TIMEOUT} s; saw {seen[-5:]}")
        message = sock.recv(4096).decode()
        seen.append(message)
        if predicate(message):
            return seen


def config_text(devices: list[tuple[str, str]], extra: str = "") -> str:
    tables = "".join(f'[[devices]]\nuri = "{uri}"\nname = "{name}"\n' for name, uri in devices)
    return f'{tables}[publish]\nendpoint = "tcp://127.0.0.1:0"\n[service]\nstatus_interval_s = 0.2\n{extra}'


def start(service: Service) -> threading.Thread:
    thread = threading.Thread(target=service.run, daemon=True)
    thread.start()
    return thread


def test_ready_status_watchdog_stopping(notify_socket: tuple[socket.socket, str]) -> None:
    sock, path = notify_socket
    settings = parse_settings(config_text([("walker", WALKER)]), "test.toml")
    service = Service(settings, env={"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "200000"})
    thread = start(service)
    seen = wait_for(sock, lambda m: m.startswith("READY=1"))
    assert seen[-1].startswith("READY=1\nSTATUS=1 device(s): walker ")
    wait_for(sock, lambda m: m == "WATCHDOG=1")
    status = wait_for(sock, lambda m: m.startswith("STATUS=1 device(s): walker open"))[-1]
    assert status.endswith(" frames") and "performance(s)" in status
    service.stop()
    assert wait_for(sock, lambda m: m == "STOPPING=1")[-1] == "STOPPING=1"
    thread.join(RECV_TIMEOUT)
    assert not thread.is_alive()


class ManualClock:
    """Host time for the service that moves only when the test moves it (thread-safe enough:
    one float, written by the test, read by the service)."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_a_wedged_pipeline_stops_the_watchdog_pings(notify_socket: tuple[socket.socket, str]) -> None:
    sock, path = notify_socket
    wedge, wedged, release = threading.Event(), threading.Event(), threading.Event()

    def stage(kind: str, device: str, body: dict[str, Any]) -> None:
        if wedge.is_set() and kind == "contact":
            wedged.set()
            release.wait(RECV_TIMEOUT)  # a pipeline stage that hangs

    clock = ManualClock()  # a ping is due only when the test moves the clock past the interval
    settings = parse_settings(config_text([("walker", WALKER)]), "test.toml")
    service = Service(settings, env={"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "100000"}, on_event=stage, clock=clock)
    thread = start(service)
    wait_for(sock, lambda m: m == "WATCHDOG=1")  # the first pass pings
    clock.now += 0.06
    wait_for(sock, lambda m: m == "WATCHDOG=1")  # and the next once the interval has passed
    pings = service.pinger.pings
    wedge.set()
    assert wedged.wait(RECV_TIMEOUT)
    clock.now += 1.0  # twenty ping intervals: a loop that still worked would ping now
    sock.settimeout(0.5)
    try:
        while True:  # nothing but what the wedged pass had sent before it hung (a STATUS at most)
            assert sock.recv(4096).decode() != "WATCHDOG=1"
    except TimeoutError:
        pass
    assert service.pinger.pings == pings  # the loop, wedged, never asked for a ping
    wedge.clear()
    release.set()
    sock.settimeout(RECV_TIMEOUT)
    wait_for(sock, lambda m: m == "WATCHDOG=1")  # unwedged: pings resume
    assert service.pinger.pings == pings + 1
    service.stop()
    thread.join(RECV_TIMEOUT)


class ContactMessages:
    """An event hook that counts ``contact`` messages, for a test to wait on."""

    def __init__(self) -> None:
        self.count = 0
        self._changed = threading.Condition()

    def __call__(self, kind: str, device: str, body: dict[str, Any]) -> None:
        if kind == "contact":
            with self._changed:
                self.count += 1
                self._changed.notify_all()

    def wait_for(self, count: int) -> None:
        with self._changed:
            assert self._changed.wait_for(lambda: self.count >= count, RECV_TIMEOUT), "no contacts"


def test_a_pass_does_the_service_s_own_work_only_when_some_is_due(notify_socket: tuple[socket.socket, str]) -> None:
    """Most passes are a frame's: with the service's clock still, no ping, status line or
    retry falls due, and the watchdog is not even asked; once the clock passes the ping's
    time, the next pass pings."""
    sock, path = notify_socket
    clock = ManualClock()
    contacts = ContactMessages()
    settings = parse_settings(config_text([("walker", WALKER)]), "test.toml")
    service = Service(settings, env={"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "100000"}, clock=clock,
                      on_event=contacts)
    asked = [0]
    alive = service.pinger.alive

    def counting_alive() -> bool:
        asked[0] += 1
        return alive()

    service.pinger.alive = counting_alive  # type: ignore[method-assign]
    thread = start(service)
    wait_for(sock, lambda m: m == "WATCHDOG=1")  # the first pass pings
    contacts.wait_for(20)  # open, and walking
    assert service.daemon is not None
    asked_before, passes_before, seen = asked[0], service.daemon.loop_iterations, contacts.count
    contacts.wait_for(seen + 30)
    # frames queued meanwhile may share a pass: how many passes is the machine's business
    assert service.daemon.loop_iterations > passes_before and asked[0] == asked_before
    pings = service.pinger.pings
    clock.now += 0.06  # past the ping interval (half the watchdog's 0.1 s)
    wait_for(sock, lambda m: m == "WATCHDOG=1")
    assert service.pinger.pings == pings + 1 and asked[0] > asked_before
    service.stop()
    thread.join(RECV_TIMEOUT)


def test_sighup_reload_switches_devices_and_a_broken_file_keeps_running(
    tmp_path: Path, notify_socket: tuple[socket.socket, str]
) -> None:
    sock, path = notify_socket
    config = tmp_path / "fwd.toml"
    config.write_text(config_text([("a", WALKER.replace("name=walker", "name=a"))]))
    events: list[tuple[str, str]] = []
    service = Service(
        parse_settings(config.read_text(), str(config)), config_file=config,
        env={"NOTIFY_SOCKET": path}, on_event=lambda k, d, b: events.append((d, b["state"])) if k == "device" else None,
    )
    thread = start(service)
    wait_for(sock, lambda m: m.startswith("STATUS=1 device(s): a open"))
    config.write_text(config_text([("b", WALKER.replace("name=walker", "name=b").replace("seed=1", "seed=2"))]))
    service.reload_event.set()
    seen = wait_for(sock, lambda m: m.startswith("READY=1"))
    assert any(m.startswith("RELOADING=1\nMONOTONIC_USEC=") for m in seen)
    wait_for(sock, lambda m: m.startswith("STATUS=1 device(s): b open"))
    assert ("a", "closed") in events and ("b", "open") in events
    config.write_text("[service]\nlog_level = 'loud'\n")
    service.reload_event.set()
    wait_for(sock, lambda m: m.startswith("READY=1"))
    assert service.reloads == 1
    assert wait_for(sock, lambda m: m.startswith("STATUS="))[-1].startswith("STATUS=1 device(s): b open")
    service.stop()
    thread.join(RECV_TIMEOUT)


def test_a_device_that_cannot_open_is_retried_while_the_other_runs(notify_socket: tuple[socket.socket, str]) -> None:
    sock, path = notify_socket
    events: list[tuple[str, dict[str, Any]]] = []
    text = config_text(
        [("walker", WALKER), ("gone", "replay:/nonexistent/table.fwdrec")],
        "reconnect_initial_s = 0.05\nreconnect_max_s = 0.2\n",
    )
    service = Service(parse_settings(text, "t.toml"), env={"NOTIFY_SOCKET": path},
                      on_event=lambda k, d, b: events.append((d, b)) if k in ("device", "contact") else None)
    thread = start(service)
    # the status is a sample: it may show any attempt from the third on; and the walker has
    # to have walked meanwhile (its frames counted in the same line)
    def retried_while_walking(message: str) -> bool:
        attempt = re.search(r"gone retrying \((\d+)\)", message)
        frames = re.search(r"(\d+) frames", message)
        return bool(attempt and frames and int(attempt.group(1)) >= 3 and int(frames.group(1)) >= 30)

    wait_for(sock, retried_while_walking)
    service.stop()
    thread.join(RECV_TIMEOUT)
    gone = [b for d, b in events if d == "gone"]
    states = [b["state"] for b in gone]
    assert states[:4] == ["failed", "retrying", "failed", "retrying"]
    assert "no such file" in gone[0]["error"]
    assert [b["attempt"] for b in gone if b["state"] == "retrying"][:3] == [1, 2, 3]
    delays = [b["retry_in_s"] for b in gone if b["state"] == "retrying"][:3]
    assert delays[0] < delays[1] < delays[2]  # backing off
    walker = [b for d, b in events if d == "walker"]
    assert sum(1 for b in walker if "contacts" in b) > 3  # kept publishing meanwhile


def tuio_bundle(fseq: int) -> bytes:
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    bundle = OscBundleBuilder(IMMEDIATELY)
    for args in (["source", "test"], ["alive", 1], ["set", 1, 0.5, 0.5, 0.0, 0.0, 0.0], ["fseq", fseq]):
        message = OscMessageBuilder("/tuio/2Dcur")
        for arg in args:
            message.add_arg(arg)
        bundle.add_content(message.build())
    return bundle.build().dgram


def test_a_tuio_port_that_goes_silent_is_dropped_and_reconnected(notify_socket: tuple[socket.socket, str]) -> None:
    pytest.importorskip("pythonosc")
    sock, path = notify_socket
    port = free_udp_port()
    events: queue.Queue[tuple[str, dict[str, Any]]] = queue.Queue()
    text = config_text(
        [("walker", WALKER), ("tuio", f"tuio:udp://127.0.0.1:{port}")],
        "reconnect_initial_s = 0.05\n",
    ).replace('name = "tuio"\n', 'name = "tuio"\nsilence_timeout_s = 0.3\n')
    service = Service(parse_settings(text, "t.toml"), env={"NOTIFY_SOCKET": path},
                      on_event=lambda k, d, b: events.put((d, b)) if k == "device" else None)
    thread = start(service)

    def next_state(device: str) -> dict[str, Any]:
        deadline = time.monotonic() + RECV_TIMEOUT
        while time.monotonic() < deadline:
            name, body = events.get(timeout=RECV_TIMEOUT)
            if name == device:
                return body
        raise AssertionError(f"{device}: no state within {RECV_TIMEOUT} s")

    assert next_state("tuio")["state"] == "open"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        for fseq in range(1, 6):
            sender.sendto(tuio_bundle(fseq), ("127.0.0.1", port))
    lost = next_state("tuio")  # then the tracker goes silent
    assert lost["state"] == "lost"
    assert lost["error"] == "silent for 0.3 s (no data from the source)"
    assert lost["stats"]["reports"] == 5
    assert next_state("tuio")["state"] == "retrying"
    assert next_state("tuio")["state"] == "open"  # the port is bound again
    status = wait_for(sock, lambda m: m.startswith("STATUS=") and "walker open" in m)[-1]
    assert status.startswith("STATUS=2 device(s): walker open")
    service.stop()
    thread.join(RECV_TIMEOUT)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_configured_driver_applies_name_rotation_and_records(tmp_path: Path) -> None:
    device = DeviceSettings(uri="sim:?seed=4&width_mm=400&height_mm=300", name="table", rotation=90, flip_y=True)
    plain = open_driver(device.uri)
    configured = ConfiguredDriver(open_driver(device.uri), device, recording_dir=tmp_path)
    with plain, configured:
        a, b = plain.read(1.0), configured.read(1.0)
        assert configured.info.name == "table" and configured.device_id == "table"
        assert (configured.info.width_mm, configured.info.height_mm) == (300.0, 400.0)
    assert a is not None and b is not None and b.device == "table"
    (ca,), (cb,) = a.contacts, b.contacts
    # rotate 90 clockwise: (x, y) -> (H - y, x); then flip y in the rotated 300 x 400 area
    assert cb.x == pytest.approx(300.0 - ca.y) and cb.y == pytest.approx(400.0 - ca.x)
    assert configured.stats.frames == 1
    recordings = list(tmp_path.glob("table-*.fwdrec"))
    assert len(recordings) == 1
    with RecordingReader(recordings[0]) as reader:
        records = list(reader.records())
    assert len(records) == 1 and isinstance(records[0], Frame)
    assert records[0].contacts[0].x == ca.x  # recorded as the device gave it


def test_quirks_reach_hid_uris_only() -> None:
    assert effective_uri(DeviceSettings(uri="hidraw:/dev/hidraw0", quirks=("NOT_SEEN_MEANS_UP", "-HOVERING"))) == (
        "hidraw:/dev/hidraw0?quirks=NOT_SEEN_MEANS_UP,-HOVERING"
    )
    assert effective_uri(DeviceSettings(uri="hidraw:/dev/hidraw0?x=1", quirks=("NO_AREA",))) == (
        "hidraw:/dev/hidraw0?x=1&quirks=NO_AREA"
    )
    assert effective_uri(DeviceSettings(uri="sim:", quirks=("NO_AREA",))) == "sim:"


# -- the real thing ------------------------------------------------------------------
def short_recording(path: Path) -> Path:
    """A few seconds of simulated walking, as a .fwdrec of frames."""
    with open_driver("sim:?type=walk&count=1&seed=5&name=rec") as driver:
        header = RecordingHeader("sim", driver.info)
        with RecordingWriter(path, header) as writer:
            while (frame := driver.read(None)) is not None:
                writer.write_frame(frame)
    return path


class Subscriber:
    def __init__(self, endpoint: str) -> None:
        self.socket = zmq.Context.instance().socket(zmq.SUB)
        self.socket.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
        self.socket.setsockopt(zmq.RCVTIMEO, int(RECV_TIMEOUT * 1000))
        self.socket.connect(endpoint)
        self.messages: list[tuple[str, str, dict[str, Any]]] = []

    def until(self, predicate: Any) -> None:
        deadline = time.monotonic() + RECV_TIMEOUT  # a steady stream must not keep a failing wait alive
        while True:
            if time.monotonic() > deadline:
                raise AssertionError(f"no matching message within {RECV_TIMEOUT} s")
            topic, body = self.socket.recv_multipart()
            kind, device = wire.parse_topic(topic)
            self.messages.append((kind, device, json.loads(body)))
            if predicate(kind, device, self.messages[-1][2]):
                return

    def drain(self) -> None:
        self.socket.setsockopt(zmq.RCVTIMEO, 300)
        try:
            self.until(lambda *_: False)
        except zmq.Again:
            pass

    def states(self, device: str) -> list[str]:
        return [b["state"] for k, d, b in self.messages if k == "device" and d == device]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_fwd_run_keeps_one_device_going_after_a_recording_ends_and_stops_cleanly(tmp_path: Path) -> None:
    recording = short_recording(tmp_path / "rec.fwdrec")
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    config = tmp_path / "fwd.toml"
    config.write_text(
        f'[[devices]]\nuri = "{WALKER}"\nname = "walker"\n'
        f'[[devices]]\nuri = "replay:{recording}?realtime=1&speed=4"\nname = "rec"\n'
        f'[service]\nreconnect_initial_s = 0.2\n[publish]\nendpoint = "{endpoint}"\n'
        f'[recording]\nenabled = true\ndirectory = "{tmp_path / "recordings"}"\n'
    )
    stderr_path = tmp_path / "stderr"
    with open(stderr_path, "w") as stderr:
        status = os.fstat(stderr.fileno())
        env = {**os.environ, "JOURNAL_STREAM": f"{status.st_dev}:{status.st_ino}", "PYTHONUNBUFFERED": "1"}
        env.pop("NOTIFY_SOCKET", None)
        subscriber = Subscriber(endpoint)
        process = subprocess.Popen(
            [sys.executable, "-m", "fwd", "run", "--config", str(config), "--quiet"],
            stdout=subprocess.DEVNULL, stderr=stderr, env=env,
        )
        try:
            # the recording ends and is reported closed (a finite source is not retried)...
            subscriber.until(lambda k, d, b: k == "device" and d == "rec" and b["state"] == "closed")
            count_at_end = sum(1 for k, d, _ in subscriber.messages if k == "contact" and d == "walker")
            # ... while the walker keeps publishing
            subscriber.until(lambda k, d, b: k == "contact" and d == "walker")
            assert sum(1 for k, d, _ in subscriber.messages if k == "contact" and d == "walker") > count_at_end
            process.send_signal(signal.SIGTERM)
            returncode = process.wait(timeout=RECV_TIMEOUT)  # a bound, not a timing: bench/sigterm_exit.py times it
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    subscriber.drain()
    assert returncode == 0
    assert subscriber.states("rec") == ["open", "closed"]  # it stays closed
    assert subscriber.states("walker")[-1] == "closed"  # subscribers are told
    # the session recordings are complete: every line parses, none torn
    recordings = sorted((tmp_path / "recordings").glob("walker-*.fwdrec"))
    assert len(recordings) == 1
    with RecordingReader(recordings[0]) as reader:
        frames = list(reader.records())
        assert not reader.torn_last_line
    assert len(frames) > 10
    assert recordings[0].read_text().endswith("\n")
    lines = stderr_path.read_text().splitlines()
    assert lines and all(line.startswith("<") for line in lines)
    assert not any("rec: closed; retrying" in line for line in lines)
    assert any(line.startswith("<6>fwd.service: stopping") for line in lines)


def test_fwd_run_under_a_service_manager_notifies_and_reloads_on_sighup(
    tmp_path: Path, notify_socket: tuple[socket.socket, str]
) -> None:
    sock, path = notify_socket
    config = tmp_path / "fwd.toml"
    config.write_text(config_text([("a", WALKER.replace("name=walker", "name=a"))]))
    env = {**os.environ, "NOTIFY_SOCKET": path, "WATCHDOG_USEC": "400000"}
    process = subprocess.Popen(
        [sys.executable, "-m", "fwd", "run", "--config", str(config), "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
    )
    try:
        ready = wait_for(sock, lambda m: m.startswith("READY=1"))[-1]
        assert ready.startswith("READY=1\nSTATUS=1 device(s): a ")
        wait_for(sock, lambda m: m == "WATCHDOG=1")
        config.write_text(config_text([("b", WALKER.replace("name=walker", "name=b"))]))
        process.send_signal(signal.SIGHUP)
        seen = wait_for(sock, lambda m: m.startswith("READY=1"))
        assert any(m.startswith("RELOADING=1\nMONOTONIC_USEC=") for m in seen)
        wait_for(sock, lambda m: m.startswith("STATUS=1 device(s): b open"))
        process.send_signal(signal.SIGTERM)
        wait_for(sock, lambda m: m == "STOPPING=1")
        assert process.wait(timeout=RECV_TIMEOUT) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_curve_publisher_from_the_configuration(tmp_path: Path) -> None:
    import zmq.auth

    from fwd.errors import ConfigError
    from fwd.service.supervisor import make_publisher

    _, server_secret_file = zmq.auth.create_certificates(str(tmp_path), "server")
    client_public_file, client_secret_file = zmq.auth.create_certificates(str(tmp_path), "client")
    settings = parse_settings(
        f'[publish]\nendpoint = "tcp://127.0.0.1:0"\ncurve_secret_key = "{server_secret_file}"\n', str(tmp_path / "f.toml")
    )
    publisher = make_publisher(settings.publish)
    server_public, _ = zmq.auth.load_certificate(server_secret_file)
    client_public, client_secret = zmq.auth.load_certificate(client_secret_file)
    subscriber = zmq.Context.instance().socket(zmq.SUB)
    subscriber.curve_serverkey = server_public
    subscriber.curve_publickey = client_public
    subscriber.curve_secretkey = client_secret
    subscriber.setsockopt(zmq.SUBSCRIBE, b"")
    subscriber.setsockopt(zmq.RCVTIMEO, 200)
    subscriber.connect(publisher.bound_endpoint)
    try:
        received = None
        for _ in range(int(RECV_TIMEOUT / 0.2)):  # PUB drops until the subscription arrives
            publisher.pump()  # subscriptions take effect when the publisher handles them
            publisher.publish("hb", "fwd", {"t": 0.0, "uptime": 0.0, "devices": 0})
            try:
                received = subscriber.recv_multipart()
                break
            except zmq.Again:
                continue
        assert received is not None and received[0] == b"fwd.v1.hb.fwd."
    finally:
        subscriber.close(0)
        publisher.close()
    bad = parse_settings(f'[publish]\ncurve_secret_key = "{client_public_file}"\n', str(tmp_path / "f.toml"))
    with pytest.raises(ConfigError, match=r"publish.curve_secret_key: .*client.key holds no secret key"):
        make_publisher(bad.publish)


def test_no_enabled_devices_is_a_configuration_error() -> None:
    from fwd.errors import ConfigError

    settings = parse_settings('[[devices]]\nuri = "sim:"\nenabled = false\n', "/etc/fwd/fwd.toml")
    with pytest.raises(ConfigError) as caught:
        Service(settings, env={}).run()
    assert str(caught.value) == (
        "/etc/fwd/fwd.toml: every device is disabled: add a [[devices]] table with a uri (or give fwd run --device URI)"
    )
