"""Finite sources end (``closed``, then heartbeats; ``loop=1`` repeats), a missing extra fails
once, numbers are never reused, and every source a driver carries keeps its own device."""

from __future__ import annotations

import importlib.util
import json
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zmq

from fwd import wire
from fwd.daemon import Daemon
from fwd.drivers.uri import DeviceURI
from fwd.publish import Publisher
from fwd.record import RecordingReader
from fwd.service.config import DeviceSettings, parse_settings
from fwd.service.devices import ConfiguredDriver
from fwd.service.supervisor import Service

from test_daemon import TwoSources  # two senders on one port: 'left' and 'right'

WAIT_S = 30.0  # an upper bound for a loaded machine, never a timing assertion
Message = tuple[str, str, dict[str, Any]]


class Wire:
    """A service in a thread, publishing over inproc to a subscriber this test reads."""

    def __init__(self, config: str, tmp_path: Path, **service: Any) -> None:
        self.context = zmq.Context()
        self.endpoint = f"inproc://sources-end-{id(self)}"
        self.publisher: Publisher | None = None
        self.sub = self.context.socket(zmq.SUB)
        self.sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
        self.messages: list[Message] = []
        self.endpoints: queue.Queue[str] = queue.Queue()  # bound by the service, to connect
        self.bound = 0
        file = tmp_path / "fwd.toml"
        file.write_text(config + '\n[publish]\nendpoint = "tcp://127.0.0.1:0"\n')
        # the settings of the file itself: a reload of the same file changes nothing but the daemon
        self.service = Service(parse_settings(file.read_text(), str(file)), config_file=file, env={},
                               make_publisher=self._publisher, **service)
        self.thread = threading.Thread(target=self.service.run, daemon=True)

    def _publisher(self, settings: Any) -> Publisher:
        # Called on the service's thread (again on reload): a ZeroMQ socket is not thread-safe,
        # so the subscriber is connected by the test's thread, in until(), never here.
        self.bound += 1
        endpoint = f"{self.endpoint}-{self.bound}"
        publisher = Publisher(endpoint, context=self.context)
        self.endpoints.put(endpoint)
        deadline = time.monotonic() + WAIT_S
        while publisher.subscriptions == 0 and time.monotonic() < deadline:
            publisher.pump(timeout=0.1)  # nothing published is lost to a late subscription
        self.publisher = publisher
        return publisher

    def __enter__(self) -> Wire:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.service.stop()
        self.thread.join(WAIT_S)
        self.sub.close(0)
        self.context.destroy(linger=0)

    def until(self, done: Callable[[list[Message]], bool]) -> list[Message]:
        deadline = time.monotonic() + WAIT_S
        while not done(self.messages):
            assert time.monotonic() < deadline, f"not seen within {WAIT_S} s: {self.summary()[-8:]}"
            while not self.endpoints.empty():
                self.sub.connect(self.endpoints.get_nowait())
            if self.sub.closed or not self.sub.poll(100):
                continue
            topic, payload = self.sub.recv_multipart()
            kind, device = wire.parse_topic(topic)
            self.messages.append((kind, device, json.loads(payload)))
        return self.messages

    def summary(self) -> list[tuple[str, str]]:
        return [(k, b.get("state", "")) for k, _, b in self.messages if k in ("device", "performance", "hb")]


def performance_states(messages: list[Message]) -> list[tuple[str, int]]:
    return [(b["state"], b["performance"]) for k, _, b in messages if k == "performance" and b["state"] != "update"]


def heartbeats_after_closed(messages: list[Message], device: str) -> int:
    closed = [i for i, (k, d, b) in enumerate(messages) if k == "device" and d == device and b["state"] == "closed"]
    return sum(1 for k, _, _ in messages[closed[0]:] if k == "hb") if closed else 0


def test_a_finite_simulation_publishes_its_performances_then_closed_then_heartbeats(tmp_path: Path) -> None:
    config = '[[devices]]\nuri = "sim:?seed=1&count=2"\nname = "sim"\n[service]\nreconnect_initial_s = 0.05\n'
    with Wire(config, tmp_path) as wire_:
        messages = wire_.until(lambda m: heartbeats_after_closed(m, "sim") >= 2)
    assert performance_states(messages) == [("begin", 0), ("end", 0), ("begin", 1), ("end", 1)]
    assert not any("discarded" in b for k, _, b in messages if k == "performance")
    device_states = [b["state"] for k, d, b in messages if k == "device" and d == "sim"]
    assert device_states == ["open", "closed"]  # not retried: it stays closed


def test_loop_1_plays_a_finite_source_again(tmp_path: Path) -> None:
    config = '[[devices]]\nuri = "sim:?seed=1&count=2&loop=1"\nname = "sim"\n'
    with Wire(config, tmp_path) as wire_:
        messages = wire_.until(lambda m: sum(1 for s, _ in performance_states(m) if s == "end") >= 5)
    ends = [n for s, n in performance_states(messages) if s == "end"]
    assert ends[:5] == [0, 1, 2, 3, 4]  # on and on, numbered on
    assert [b["state"] for k, _, b in messages if k == "device"] == ["open"]
    times = [b["t"] for k, _, b in messages if k in ("contact", "footprint", "performance")]
    assert times == sorted(times)  # each pass later than the one before


@pytest.mark.skipif(importlib.util.find_spec("evdev") is not None, reason="python-evdev is installed here")
def test_a_missing_extra_fails_once_with_the_install_hint(tmp_path: Path) -> None:
    config = ('[[devices]]\nuri = "evdev:/dev/input/event99"\nname = "pad"\n'
              '[[devices]]\nuri = "sim:?seed=2&count=1"\nname = "sim"\n'
              '[service]\nreconnect_initial_s = 0.01\nreconnect_max_s = 0.02\n')
    with Wire(config, tmp_path) as wire_:
        # the simulation's end and three heartbeats later: dozens of retry periods have passed
        messages = wire_.until(lambda m: heartbeats_after_closed(m, "sim") >= 3)
    pad = [b for k, d, b in messages if k == "device" and d == "pad"]
    assert [b["state"] for b in pad] == ["failed"]
    assert "pip install 'fwd[evdev]'" in pad[0]["error"]


def test_performance_numbers_are_never_reused_across_reopen_and_reload(tmp_path: Path) -> None:
    config = '[[devices]]\nuri = "sim:?seed=1&count=1"\nname = "sim"\n'
    with Wire(config, tmp_path) as wire_:
        wire_.until(lambda m: heartbeats_after_closed(m, "sim") >= 1)
        wire_.service.reload_event.set()  # the same file again: a new daemon, the same numbers
        messages = wire_.until(lambda m: sum(1 for s, _ in performance_states(m) if s == "end") >= 2)
    assert [n for s, n in performance_states(messages) if s == "end"] == [0, 1]
    seen: list[int] = []
    daemon = Daemon(["sim:?seed=1&count=1"], None,
                    on_event=lambda k, d, b: seen.append(b["performance"]) if k == "performance" and b["state"] == "end" else None)
    daemon.start()
    while daemon.finished < 1:
        daemon.step(0.05)
    while next(iter(daemon.slots.values())).state != "closed":
        daemon.step(0.05)
    daemon.reopen("sim")  # what the service does for a device that came back
    while daemon.finished < 2:
        daemon.step(0.05)
    daemon.shutdown()
    assert seen == [0, 1]


def test_every_source_of_a_configured_driver_keeps_its_device_and_recording(tmp_path: Path) -> None:
    settings = DeviceSettings(uri="two:", name="table")
    seen: list[tuple[str, str, dict]] = []
    recordings = tmp_path / "rec"
    daemon = Daemon(["two:"], None,
                    driver_factory=lambda uri: ConfiguredDriver(TwoSources(DeviceURI.parse(uri)), settings, recordings),
                    on_event=lambda kind, device, body: seen.append((kind, device, body)))
    daemon.run(seconds=WAIT_S)
    sides: dict[str, set[str]] = {}
    for kind, device, body in seen:
        if kind == "contact":
            sides.setdefault(device, set()).update("left" if c["x"] < 400 else "right" for c in body["contacts"])
    assert sides == {"table": {"left"}, "right": {"right"}}  # the first sender takes the device's name; no jumping touch
    ends = sorted(d for k, d, b in seen if k == "performance" and b["state"] == "end")
    assert ends == ["right", "table"]
    (recording,) = recordings.glob("*.fwdrec")
    with RecordingReader(recording) as reader:
        devices = {frame.device for frame in reader.records()}
    assert devices == {"", "right"}  # the recorded device's own frames, and the other sender's by name
    replayed: list[tuple[str, str, dict]] = []
    Daemon([f"replay:{recording}"], None, on_event=lambda k, d, b: replayed.append((k, d, b))).run(seconds=WAIT_S)
    replayed_devices = {d for k, d, _ in replayed if k == "contact"}
    assert len(replayed_devices) == 2 and "right" in replayed_devices
