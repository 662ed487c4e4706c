"""The live poses are worked out only while somebody takes them.

The publisher says whether any applied subscription lets a topic through (real ZeroMQ
sockets: subscriptions, unsubscriptions, ended connections, in-process peers); the daemon's
live stage asks it at each pose time and passes over the poses nobody takes, on an injected
clock: a subscription comes or goes as the source's frame of a given time is read, so which
poses are worked out follows from the code alone.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zmq

from fwd import wire
from fwd.daemon import Daemon
from fwd.live import LiveStage
from fwd.model import Contact, Frame
from fwd.pipeline import Pipeline
from fwd.publish import MAX_PREFIX_BYTES, Publisher
from fwd.service.config import parse_settings
from fwd.service.stages import engine_kinds
from fwd.service.supervisor import Service
from test_live_schedule import RATE, Clock, LiveFingers, fingers

POSE_A = wire.topic("pose", "a")
CONTACT_A = wire.topic("contact", "a")
SIM = "sim:?type=walk&count=1&seed=5&finger_mm=75"


def _pump_until(publisher: Publisher, done: Callable[[], bool], seconds: float = 10.0) -> None:
    """Pump, waiting on the socket, until ``done()`` (bounded: the assertion after it says)."""
    for _ in range(int(seconds / 0.1)):
        if done():
            return
        publisher.pump(timeout=0.1)


def _sub(context: zmq.Context, endpoint: str, *prefixes: bytes) -> zmq.Socket:
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.LINGER, 0)
    for prefix in prefixes:
        sub.setsockopt(zmq.SUBSCRIBE, prefix)
    sub.connect(endpoint)
    return sub


# -- the publisher's answer ----------------------------------------------------------------
@pytest.mark.parametrize("endpoint", ["tcp://127.0.0.1:*", "inproc://wants"])
def test_wants_follows_subscriptions_unsubscriptions_and_ended_connections(
        endpoint: str, zmq_context: zmq.Context) -> None:
    publisher = Publisher(endpoint, context=zmq_context)
    bound = publisher.bound_endpoint
    assert not publisher.wants(CONTACT_A) and not publisher.wants(POSE_A)  # nobody yet
    contacts = _sub(zmq_context, bound, b"fwd.v1.contact.")
    _pump_until(publisher, lambda: publisher.subscriptions == 1)
    assert publisher.wants(CONTACT_A) and not publisher.wants(POSE_A)
    poses = _sub(zmq_context, bound, b"fwd.v1.pose.")
    _pump_until(publisher, lambda: publisher.subscriptions == 2)
    assert publisher.wants(POSE_A) and publisher.wants(wire.topic("pose", "b"))
    poses.setsockopt(zmq.UNSUBSCRIBE, b"fwd.v1.pose.")  # its own unsubscription
    _pump_until(publisher, lambda: not publisher.wants(POSE_A))
    assert not publisher.wants(POSE_A) and publisher.wants(CONTACT_A)
    poses.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.pose.a.")  # one device's alone
    _pump_until(publisher, lambda: publisher.subscriptions == 3)
    assert publisher.wants(POSE_A) and not publisher.wants(wire.topic("pose", "b"))
    poses.close(0)  # ended: ZeroMQ gives its subscriptions back without a User-Id
    _pump_until(publisher, lambda: not publisher.wants(POSE_A))
    assert not publisher.wants(POSE_A) and publisher.wants(CONTACT_A)
    contacts.close(0)
    _pump_until(publisher, lambda: not publisher.wants(CONTACT_A))
    assert not publisher.wants(CONTACT_A)
    publisher.close()


@pytest.mark.parametrize("prefix", [b"fwd.v1.", b"fwd.", b""])
def test_a_subscriber_of_everything_or_of_every_kind_wants_the_poses(prefix: bytes, zmq_context: zmq.Context) -> None:
    publisher = Publisher("tcp://127.0.0.1:*", context=zmq_context)
    sub = _sub(zmq_context, publisher.bound_endpoint, prefix)
    _pump_until(publisher, lambda: publisher.subscriptions == 1)
    assert publisher.wants(POSE_A) and publisher.wants(CONTACT_A)
    sub.close(0)
    publisher.close()


def test_a_refused_subscription_wants_nothing(zmq_context: zmq.Context) -> None:
    publisher = Publisher("tcp://127.0.0.1:*", context=zmq_context)
    long = POSE_A.ljust(MAX_PREFIX_BYTES + 1, b"x")  # past the longest prefix accepted
    sub = _sub(zmq_context, publisher.bound_endpoint, long, b"other.")
    _pump_until(publisher, lambda: sum(publisher.refused.values()) == 2)
    assert publisher.refused == {"too_long": 1, "foreign": 1}
    assert not publisher.wants(long) and not publisher.wants(POSE_A) and not publisher.wants(b"other.topic")
    sub.close(0)
    publisher.close()


# -- the live stage ------------------------------------------------------------------------
def test_the_stage_passes_over_poses_nobody_takes_and_keeps_the_grid() -> None:
    wanted = {"now": False}
    stage, pipeline = LiveStage(RATE), Pipeline()
    stage.wants = lambda topic: wanted["now"]
    sent = []
    times = [k / RATE for k in range(90)]
    for t in times:
        stage.observe("slot", {}, pipeline.feed(fingers(t, 100.0)))
        wanted["now"] = 30 <= round(t * RATE) < 60  # a subscriber from the 30th frame to the 60th
        if not wanted["now"]:
            assert stage.next_due("slot") is None  # no wake for poses nobody takes
        while (message := stage.next_pose("slot", t)) is not None:
            sent.append(message[2])
    assert [body["frame"] for body in sent] == list(range(30, 60))  # the grid's own numbers
    assert [body["t"] for body in sent] == pytest.approx(times[30:60])
    assert stage.poses == 30 and stage.unwanted == 60  # every pose due: worked out or passed over


def test_a_source_read_faster_than_real_time_passes_over_what_nobody_takes() -> None:
    wanted = {"now": False}
    stage, pipeline = LiveStage(RATE), Pipeline()
    stage.wants = lambda topic: wanted["now"]
    sent = []
    for k in range(0, 180, 3):  # frames at 20 Hz, poses at 60
        t = k / RATE
        wanted["now"] = 60 <= k < 120
        sent += [body for _, _, body in stage.due("slot", t, before=True)]
        stage.observe("slot", {}, pipeline.feed(fingers(t, 100.0)))
    # a frame brings the poses due since the one before it: from the subscriber's first frame on
    assert [body["frame"] for body in sent] == list(range(57, 117))
    assert stage.poses == 60 and stage.unwanted == 117  # the frame at 177/60 has the poses before it


# -- the daemon ----------------------------------------------------------------------------
def walking(times: Sequence[float], period: float = 0.25, duty: float = 1.1, step_mm: float = 30.0) -> list[Frame]:
    """A finger walk along +x, a step every ``period``: a performance that ends analysed
    (with its final pose), not a stray touch."""
    frames = []
    for t in times:
        down = tuple(Contact(i + 1, t, 100.0 + i * step_mm, 300.0 + (8.0 if i % 2 else -8.0))
                     for i in range(int(t / period) + 1) if i * period <= t < (i + duty) * period)
        frames.append(Frame(t, "fingers", down))
    return frames


class Subscribing(LiveFingers):
    """Live fingers; as the frame of index ``k`` in ``hooks`` is read, ``hooks[k]()`` runs
    (a subscriber comes or goes at a known point of the stream)."""

    def __init__(self, clock: Clock, frames: Sequence[Frame], hooks: dict[int, Callable[[], None]]) -> None:
        super().__init__(clock, frames)
        self.hooks = hooks

    def _read_internal(self, timeout: float | None) -> Frame | None:
        index = self._next
        frame = super()._read_internal(timeout)
        if frame is not None and index in self.hooks:
            self.hooks[index]()
        return frame


def _drain(sub: zmq.Socket, wait_ms: int = 300) -> list[tuple[str, dict[str, Any]]]:
    out = []
    while sub.poll(wait_ms):
        topic, payload = sub.recv_multipart()
        out.append((wire.parse_topic(topic)[0], json.loads(payload)))
        wait_ms = 50
    return out


#: every kind of message but poses
NO_POSES = frozenset(wire.KINDS) - {"pose"}


def _live_daemon(publisher: Publisher, clock: Clock, driver: LiveFingers, events: list[tuple[str, dict]],
                 sink_takes_poses: bool = False) -> Daemon:
    """``events``: what the daemon says. With ``sink_takes_poses``, through an event sink
    that takes every kind (so every pose is worked out); else as given to the publisher,
    the daemon having no sink."""
    if sink_takes_poses:
        return Daemon(["fingers:"], publisher, live=LiveStage(RATE), clock=clock, driver_factory=lambda uri: driver,
                      on_event=lambda kind, device, body: events.append((kind, body)))
    publish = publisher.publish

    def said(kind: str, device: str, body: dict) -> bool:
        events.append((kind, body))
        return publish(kind, device, body)

    publisher.publish = said  # type: ignore[method-assign]
    return Daemon(["fingers:"], publisher, live=LiveStage(RATE), clock=clock, driver_factory=lambda uri: driver)


def test_with_only_a_contact_subscriber_no_pose_is_worked_out_and_none_wakes_the_loop(
        zmq_context: zmq.Context) -> None:
    clock = Clock()
    frames = walking([k * 0.04 for k in range(50)])  # 25 Hz for 2 s: poses fall between frames

    def run(prefixes: tuple[bytes, ...]) -> tuple[Daemon, LiveFingers, list[tuple[str, dict]]]:
        clock.now = 0.0
        publisher = Publisher("tcp://127.0.0.1:*", context=zmq_context, clock=clock)
        sub = _sub(zmq_context, publisher.bound_endpoint, *prefixes)
        _pump_until(publisher, lambda: publisher.subscriptions == len(prefixes))
        driver, events = LiveFingers(clock, frames), []
        daemon = _live_daemon(publisher, clock, driver, events)
        daemon.run()
        sub.close(0)
        publisher.close()
        return daemon, driver, events

    daemon, driver, events = run((b"fwd.v1.contact.",))
    assert daemon.live is not None
    final = [b for k, b in events if k == "pose"]
    assert [b["provisional"] for b in final] == [False]  # the final pose alone
    assert daemon.live.poses == 1 and daemon.live.unwanted == final[0]["frame"] > 1.9 * RATE  # every other passed over
    assert driver.idle_reads <= 2  # the reads wait for the frames: the idle gap at the end
    wanted, wanted_driver, _ = run((b"fwd.v1.contact.", b"fwd.v1.pose."))
    assert wanted.live is not None and wanted.live.poses > 2.0 * RATE - 2 and wanted.live.unwanted == 0
    assert wanted_driver.idle_reads > 2.0 * RATE / 2  # the same stream, woken for its poses
    assert wanted.loop_iterations > daemon.loop_iterations + RATE


@pytest.mark.parametrize("prefix", [b"fwd.v1.pose.", b"fwd.v1.", b""])
@pytest.mark.parametrize("leaving", ["unsubscribes", "disconnects"])
def test_poses_start_at_the_next_pose_time_when_a_subscriber_comes_and_stop_when_it_leaves(
        prefix: bytes, leaving: str, zmq_context: zmq.Context) -> None:
    clock = Clock()
    publisher = Publisher("tcp://127.0.0.1:*", context=zmq_context, clock=clock)
    contacts = _sub(zmq_context, publisher.bound_endpoint, b"fwd.v1.contact.", b"fwd.v1.hb.")
    _pump_until(publisher, lambda: publisher.subscriptions == 2)
    pose_topic = wire.topic("pose", "fingers")
    received: list[dict] = []
    subscriber: list[zmq.Socket] = []

    def come() -> None:  # as the frame of 1 s is read
        subscriber.append(_sub(zmq_context, publisher.bound_endpoint, prefix))
        _pump_until(publisher, lambda: publisher.wants(pose_topic))

    def leave() -> None:  # as the frame of 2 s is read
        sub = subscriber[0]
        received.extend(b for k, b in _drain(sub) if k == "pose")  # first: a SUB drops what it unsubscribed
        if leaving == "unsubscribes":
            sub.setsockopt(zmq.UNSUBSCRIBE, prefix)
        else:
            sub.close(0)
        _pump_until(publisher, lambda: not publisher.wants(pose_topic))

    frames = walking([k / RATE for k in range(int(3 * RATE))])
    driver, events = Subscribing(clock, frames, {int(RATE): come, int(2 * RATE): leave}), []
    daemon = _live_daemon(publisher, clock, driver, events)
    daemon.run()
    stage = daemon.live
    assert stage is not None
    subscriber[0].close(0)
    # the poses of the second second, numbered on the grid that began with the performance
    assert [b["frame"] for b in received] == list(range(int(RATE), int(2 * RATE)))
    assert [b["t"] for b in received] == pytest.approx([k / RATE for k in range(int(RATE), int(2 * RATE))])
    assert all(b["provisional"] for b in received)
    worked_out = [b for k, b in events if k == "pose"]
    assert [b["frame"] for b in worked_out] == [b["frame"] for b in received] + [worked_out[-1]["frame"]]
    assert not worked_out[-1]["provisional"]  # and the final pose
    assert stage.poses == RATE + 1 and stage.unwanted == worked_out[-1]["frame"] - RATE
    publisher.heartbeat(1)
    heartbeats = [b for k, b in _drain(contacts) if k == "hb"]
    assert heartbeats[-1]["live"] == {"poses": RATE + 1, "unwanted": stage.unwanted}
    contacts.close(0)
    publisher.close()


def test_an_event_sink_that_wants_poses_gets_every_one(zmq_context: zmq.Context) -> None:
    clock = Clock()
    publisher = Publisher("tcp://127.0.0.1:*", context=zmq_context, clock=clock)
    contacts = _sub(zmq_context, publisher.bound_endpoint, b"fwd.v1.contact.")
    _pump_until(publisher, lambda: publisher.subscriptions == 1)
    frames = walking([k / RATE for k in range(int(2 * RATE))])
    events: list[tuple[str, dict]] = []
    daemon = _live_daemon(publisher, clock, LiveFingers(clock, frames), events, sink_takes_poses=True)
    daemon.run()
    poses = [b for k, b in events if k == "pose"]
    assert [b["frame"] for b in poses[:-1]] == list(range(len(poses) - 1)) and len(poses) > 2 * RATE - 2
    assert daemon.live is not None and daemon.live.unwanted == 0
    contacts.close(0)
    publisher.close()


def test_a_daemon_without_publisher_or_pose_sink_works_out_no_pose() -> None:
    clock = Clock()
    frames = walking([k / RATE for k in range(int(2 * RATE))])
    events: list[tuple[str, dict]] = []
    daemon = Daemon(["fingers:"], None, live=LiveStage(RATE), clock=clock,
                    driver_factory=lambda uri: LiveFingers(clock, frames),
                    on_event=lambda kind, device, body: events.append((kind, body)), event_kinds=NO_POSES)
    daemon.run()
    assert daemon.live is not None and daemon.live.poses == 1 and daemon.live.unwanted >= RATE - 1
    assert [k for k, _ in events].count("skeleton") == 1


@pytest.mark.parametrize("kinds", [None, frozenset({"device", "performance"})])
def test_an_event_sink_is_called_for_the_kinds_it_takes_alone(kinds: frozenset[str] | None) -> None:
    clock = Clock()
    frames = walking([k / RATE for k in range(int(2 * RATE))])
    events: list[str] = []
    daemon = Daemon(["fingers:"], None, clock=clock, driver_factory=lambda uri: LiveFingers(clock, frames),
                    on_event=lambda kind, device, body: events.append(kind), event_kinds=kinds)
    daemon.run()
    assert daemon.frames == len(frames) and events.count("performance") >= 2  # it began and ended
    if kinds is None:
        assert events.count("contact") >= len(frames)  # one a frame, and the last lift's
    else:
        assert set(events) == kinds


# -- the service and fwd run ---------------------------------------------------------------
@pytest.mark.parametrize("targets", ["", '[vmc]\ntarget = "127.0.0.1:39539"\n'])
def test_the_service_works_out_poses_for_its_event_sink_only_when_engines_take_them(targets: str) -> None:
    text = f'[[devices]]\nuri = "{SIM}"\nname = "walker"\n[publish]\nendpoint = "tcp://127.0.0.1:0"\n{targets}'
    service = Service(parse_settings(text, "t.toml"), env={}, reconnect=False,
                      on_event=lambda kind, device, body: None, event_kinds=engine_kinds)
    assert service.run(60) == 0
    assert service.daemon is not None and service.daemon.live is not None
    live = service.daemon.live
    if targets:
        assert live.poses > 100 and live.unwanted == 0
    else:
        assert live.poses == 1 and live.unwanted > 100  # nobody subscribed: the final pose alone


def test_fwd_run_with_a_vmc_target_streams_every_pose() -> None:
    pytest.importorskip("pythonosc", reason="python-osc (test extra) is the independent receiver")
    from vmc_receiver import VmcReceiver

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    port = sock.getsockname()[1]
    result = subprocess.run([sys.executable, "-m", "fwd", "run", "--device", SIM, "--once", "--quiet",
                             "--publish", "tcp://127.0.0.1:0", "--vmc", f"127.0.0.1:{port}"],
                            capture_output=True, text=True, timeout=120, cwd=Path(__file__).parent.parent)
    assert result.returncode == 0, result.stderr
    receiver = VmcReceiver()
    receiver.read(sock)
    sock.close()
    assert len(receiver.frames) > 100  # nobody subscribed over ZeroMQ: VMC alone takes them
    gaps = np.diff([f.t for f in receiver.frames])
    assert np.abs(gaps - 1.0 / RATE).max() < 1e-4  # every pose, none passed over
