"""The work loop sleeps until something is due: each owner of a deadline says when, and
whatever comes sooner (a datagram, a subscription, a message, a stop) wakes the sleep.

Sleeps here are unbounded (``math.inf``) or long; a test that passes does so because the
loop was woken, and one that breaks hangs until pytest's timeout instead of passing by luck.
"""

from __future__ import annotations

import math
import os
import socket
import threading

import pytest
import zmq
from test_service import tuio_bundle

from fwd.daemon import Daemon
from fwd.drivers.tuio import TuioDriver
from fwd.drivers.tuio.decoder import TuioDecoder
from fwd.drivers.tuio.driver import parse_endpoint
from fwd.drivers.tuio.transport import UdpTransport
from fwd.drivers.uri import DeviceURI
from fwd.model import Contact, Frame
from fwd.publish import Publisher
from fwd.segment import Segmenter, SegmenterOptions
from fwd.service.notify import Notifier, WatchdogPinger
from fwd.service.waiting import Waiter
from fwd.tracker import Tracker


class ManualClock:
    def __init__(self, now: float = 100.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


def frame(t: float, *ids: int) -> Frame:
    return Frame(t, "d", tuple(Contact(i, t, 10.0 * i, 10.0) for i in ids))


# -- the waiter -----------------------------------------------------------------------------
def test_a_wake_from_another_thread_ends_an_endless_sleep() -> None:
    waiter = Waiter()
    try:
        threading.Timer(0.05, waiter.wake).start()
        assert waiter.sleep(math.inf) == [] and waiter.wakeups == 1
        waiter.wake()  # before the sleep: the next one ends at once
        waiter.wake()  # and more wakes than sleeps are one wake-up
        assert waiter.sleep(math.inf) == [] and waiter.wakeups == 2
    finally:
        waiter.close()


def test_the_sleep_says_which_watched_descriptor_is_readable_and_forgets_a_closed_one() -> None:
    waiter = Waiter()
    a, b = socket.socketpair()
    try:
        b.send(b"x")
        assert waiter.sleep(math.inf, (a.fileno(),)) == [a.fileno()]
        a.recv(1)
        other = os.dup(a.fileno())
        os.close(other)  # a descriptor closed under the loop is dropped, not reported again and again
        assert waiter.sleep(0.0, (a.fileno(), other)) == []
        assert waiter.sleep(0.0, (a.fileno(), other)) == []
    finally:
        a.close()
        b.close()
        waiter.close()
    waiter.wake()  # closed: nothing is written to a descriptor number that may be reused


# -- owners of deadlines --------------------------------------------------------------------
def test_the_tracker_says_when_a_silent_device_s_touches_are_released() -> None:
    tracker = Tracker(release_timeout=1.0)
    assert tracker.next_release() == math.inf
    tracker.feed(frame(5.0, 1))
    assert tracker.next_release() == 6.0
    assert tracker.tick(5.99) == [] and [e.kind for e in tracker.tick(6.0)] == ["up"]
    assert tracker.next_release() == math.inf
    tracker.feed(frame(7.0, 1))
    tracker.release_timeout = None  # a driver that releases its own contacts
    assert tracker.next_release() == math.inf


def test_the_segmenter_says_when_an_idle_performance_ends() -> None:
    tracker, segmenter = Tracker(None), Segmenter(SegmenterOptions(idle_gap=0.8, min_footprints=1))
    for t in (1.0, 1.1):
        for event in tracker.feed(frame(t, 1)):
            segmenter.feed(event)
    assert segmenter.under_way and segmenter.next_end() == math.inf  # a touch is down
    for event in tracker.feed(frame(1.2)):
        segmenter.feed(event)
    assert segmenter.next_end() == 1.2 + 0.8
    assert segmenter.tick(1.99) == []
    assert [e.kind for e in segmenter.tick(2.0)][-1] == "end" and segmenter.next_end() == math.inf


def test_the_tuio_decoder_says_when_a_silent_sender_s_contacts_are_released() -> None:
    decoder = TuioDecoder(1000.0, 1000.0, release_timeout=0.5)
    assert decoder.next_release() == math.inf
    assert decoder.feed(3.0, tuio_bundle(1))
    assert decoder.next_release() == 3.5
    assert decoder.tick(3.49) == [] and len(decoder.tick(3.5)) == 1
    assert decoder.next_release() == math.inf


def test_the_watchdog_pinger_says_when_the_next_ping_is_due() -> None:
    clock = ManualClock()
    assert WatchdogPinger(Notifier(None), None, clock).due_in() == math.inf
    pinger = WatchdogPinger(Notifier(None), 2.0, clock)
    assert pinger.due_in() == 0.0  # the first pass pings
    pinger.alive()
    clock.now += 0.25
    assert pinger.due_in() == 0.75


def test_a_loop_passing_often_asks_zeromq_for_subscriptions_every_few_passes() -> None:
    """Passes less than FREQUENT_PASS_S apart (a frame's) ask ZeroMQ (a system call) once in
    SUBSCRIPTION_CHECK_PASSES, and in between are due again within FREQUENT_PASS_S: when the
    frames stop, that pass asks (asking re-arms the descriptor). Any other pass asks."""
    from fwd.publish import FREQUENT_PASS_S, SUBSCRIPTION_CHECK_PASSES

    clock = ManualClock()
    context = zmq.Context()
    publisher = Publisher("tcp://127.0.0.1:*", context=context, clock=clock, heartbeat_s=2.0)
    sub = context.socket(zmq.SUB)
    try:
        sub.connect(publisher.bound_endpoint)
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
        waiter = Waiter()
        while publisher.due_in() > 0.0:  # the subscription waits in ZeroMQ
            waiter.sleep(math.inf, (publisher.descriptor,))
        waiter.close()
        dues = []
        for _ in range(3 * SUBSCRIPTION_CHECK_PASSES):  # frames at 240 Hz
            clock.now += 1 / 240
            dues.append(publisher.due_in())
        asked = [k for k, due in enumerate(dues) if due == 0.0]
        assert asked == [SUBSCRIPTION_CHECK_PASSES - 1 + n * SUBSCRIPTION_CHECK_PASSES for n in range(3)]
        assert [due for due in dues if due] == pytest.approx([FREQUENT_PASS_S] * (len(dues) - 3))
        clock.now += 2 * FREQUENT_PASS_S  # the frames stopped: the pass that wakes asks
        assert publisher.due_in() == 0.0
        publisher.pump()
        clock.now += 2 * FREQUENT_PASS_S
        assert publisher.subscriptions == 1 and publisher.due_in() == pytest.approx(102.0 - clock.now)
    finally:
        sub.close(0)
        publisher.close()


def test_the_publisher_is_due_at_its_heartbeat_or_at_once_for_a_waiting_subscription() -> None:
    clock = ManualClock()
    context = zmq.Context()
    publisher = Publisher("tcp://127.0.0.1:*", context=context, clock=clock, heartbeat_s=2.0)
    sub = context.socket(zmq.SUB)
    try:
        clock.now += 0.5
        assert publisher.due_in() == 1.5
        waiter = Waiter()
        sub.connect(publisher.bound_endpoint)
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
        while publisher.due_in() > 0.0:  # the subscription arrives: its descriptor woke the sleep
            waiter.sleep(math.inf, (publisher.descriptor,))
        publisher.pump()
        clock.now += 0.25  # a pass a while after the last: it asks, and nothing waits
        assert publisher.subscriptions == 1 and publisher.due_in() == 1.25
        waiter.close()
    finally:
        sub.close(0)
        publisher.close()
        context.term()


# -- the daemon loop ------------------------------------------------------------------------
class CountingUdp(UdpTransport):
    """The UDP transport, counting the reads of its socket."""

    def __init__(self, host: str, port: int) -> None:
        super().__init__(host, port)
        self.receives = 0

    def receive(self, timeout: float | None) -> bytes | None:
        self.receives += 1
        return super().receive(timeout)


class CountingTuio(TuioDriver):
    """The tuio: driver, counting the reads of its socket."""

    def __init__(self, uri: DeviceURI) -> None:
        _, host, port = parse_endpoint(uri)
        self.counting = CountingUdp(host, port)
        super().__init__(uri, transport=self.counting)

    @property
    def receives(self) -> int:
        return self.counting.receives


def tuio_daemon() -> tuple[Daemon, CountingTuio, list[tuple[str, dict]]]:
    driver = CountingTuio(DeviceURI.parse("tuio:udp://127.0.0.1:0?width_mm=1000&height_mm=1000"))
    events: list[tuple[str, dict]] = []
    daemon = Daemon(["tuio:"], None, driver_factory=lambda uri: driver, on_event=lambda k, d, b: events.append((k, b)))
    daemon.start()
    daemon.step(math.inf)  # woken by the reader's "open"; then it hands the socket to the loop
    slot = next(iter(daemon.slots.values()))
    while not slot.inline:
        threading.Event().wait(0.005)
    return daemon, driver, events


def test_a_step_sleeps_until_a_datagram_comes_and_reads_the_socket_once_for_it() -> None:
    daemon, driver, events = tuio_daemon()
    try:
        assert [k for k, _ in events] == ["device"]
        receives = driver.receives
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            threading.Timer(0.05, sender.sendto, (tuio_bundle(1), driver.address)).start()
            while daemon.frames == 0:  # (a wake-up of the hand-over may end a first sleep)
                daemon.step(math.inf)
        assert daemon.frames == 1 and "contact" in [k for k, _ in events]
        assert driver.receives == receives + 1  # no second, empty read to learn that nothing else came
    finally:
        daemon.shutdown()


def test_a_sleep_begun_before_the_socket_was_handed_to_the_loop_wakes_for_its_datagram() -> None:
    driver = CountingTuio(DeviceURI.parse("tuio:udp://127.0.0.1:0"))
    daemon = Daemon(["tuio:"], None, driver_factory=lambda uri: driver)
    daemon.start()
    try:
        daemon.step(math.inf)  # the reader's "open"; the next sleep may begin before the hand-over
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            threading.Timer(0.05, sender.sendto, (tuio_bundle(1), driver.address)).start()
            while daemon.frames == 0:
                daemon.step(math.inf)
    finally:
        daemon.shutdown()


def test_stop_from_another_thread_ends_an_endless_sleep() -> None:
    daemon, _, _ = tuio_daemon()
    try:
        threading.Timer(0.05, daemon.stop).start()
        while not daemon.stop_event.is_set():
            daemon.step(math.inf)
        assert daemon.frames == 0
    finally:
        daemon.shutdown()
