"""The daemon loop behind ``fwd run``: devices -> pipelines -> publisher.

Each device is read by its own thread (a blocking or slow driver never stalls the others);
frames arrive on one queue and the main thread runs the pure pipeline and publishes, so
the ZeroMQ socket is used from one thread only. A device alone in the daemon whose driver
reads from a kernel buffer (a TUIO socket) is read by the main thread itself once opened:
there the thread would only add a hop to every frame. Time for idle detection is the device's
stream time advanced by host time since its last frame (for a source read faster than real
time, a recording or an unpaced simulation, only its frames advance its time).

Every performance that begins ends exactly once: when its idle gap passes, or when its
device closes, is lost or fails, on reload and on shutdown; as ``end`` (then analysed) or
``end`` with ``discarded`` and the reason. Messages about a device go out in stream-time
order: each carries, as ``t``, the stream time at which it was decided. A live source's
``pose`` messages are the exception: each carries its own time on the pose clock, and goes out
after the frames that were ready when it fell due (a frame waits behind one pose at most), up
to ``fwd.live.POSE_SLACK_S`` before or after that time so that it shares the wake of a frame.
Performance numbers come from one counter for the daemon's life (the service shares it across
reloads).

Analysis runs on a thread of its own (fwd/analysis_thread.py), not on the work loop. An ended
performance's messages (its ``end``, which carries the analysis, the live character's final
pose, then ``class``, ``path``, ``animation``) wait in its device's outbox until the analysis
is done, and leave in the order the performances ended. A source read faster than real time
that can wait (a recording, an unpaced simulation) is held meanwhile: its later messages and
frames wait behind the analysis, so it publishes exactly what it would if analysis took no
time. Any other source goes on, and what it says meanwhile goes out at once; an analysed
``end`` then carries the stream time it went out at. A live source's performance that ends
while ``ANALYSIS_QUEUE`` analyses are under way is published unanalysed (``unanalysed``:
``overload``, counted in its stats). Stopping (shutdown, reload, a dropped device) waits up to
``ANALYSIS_WAIT_S`` in all for analyses under way, then publishes the rest ``unfinished``.

No source can starve the loop: each device may have at most ``DEVICE_BACKLOG`` frames
waiting (a recording or the simulator then waits; a live source loses the frames, counted in
its ``drops``), and one :meth:`Daemon.step` handles at most ``STEP_MESSAGES`` messages or
``STEP_BUDGET_S`` seconds of work, so the caller's watchdog, signals and heartbeats keep
their cadence under any input rate. The garbage collector's full passes wait for a step with
nothing under way (fwd/collector.py), so none stalls the frames of a performance.
"""

from __future__ import annotations

import itertools
import logging
import math
import select
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any

from fwd import wire
from fwd.analysis_thread import AnalysisJob, AnalysisThread
from fwd.collector import Collector
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.errors import DeviceGone, DriverUnavailable, FwdError
from fwd.model import DeviceInfo, Frame, Performance, TouchEvent
from fwd.pipeline import Pipeline, Step
from fwd.publish import Publisher
from fwd.segment import SegmenterOptions
from fwd.service.waiting import Waiter

if TYPE_CHECKING:
    from fwd.live import LiveStage

log = logging.getLogger("fwd.daemon")
#: frames one device may have waiting for the work loop (a second or more of any digitizer)
DEVICE_BACKLOG = 512
#: messages one step handles at most, and its time budget: the rest waits for the next step
STEP_MESSAGES = 256
STEP_BUDGET_S = 0.1
#: analyses under way (running or queued) at most; a live source's performance past it goes unanalysed
ANALYSIS_QUEUE = 8
#: how long stopping waits, in all, for analyses under way (host seconds): well within the
#: unit's WatchdogSec and TimeoutStopSec (10 s), which a reload and a stop must not run past
ANALYSIS_WAIT_S = 3.0
#: the longest wait inside the read of a device the loop reads itself but cannot sleep on
#: (it has no descriptor): nothing else wakes that wait
READ_WAIT_S = 0.05
#: the attribute on log records that repeat a device state change already sent to ``on_event``
DEVICE_STATE_RECORD = "device_state"
PerformanceHook = Callable[[Performance], None]
EventHook = Callable[[str, str, dict[str, Any]], None]  # (kind, device, body)
ENDED_STATES = ("closed", "failed", "lost")


@dataclass(slots=True)
class _DeviceMessage:
    device: str
    frame: Frame | None = None
    state: str = ""  # open / closed / lost / failed; empty: a problem reported, state unchanged
    error: str = ""
    final: bool = False  # a failure retrying cannot fix (e.g. a missing optional extra)


#: what the analysis thread puts in the inbox when a job is done: wakes the loop to publish it
_ANALYSED = _DeviceMessage("")


@dataclass(slots=True)
class _Ended:
    """A performance that ended; its messages go out once ``job`` (its analysis) is done."""

    device: str
    performance: Performance
    t: float
    cause: str
    job: AnalysisJob | None = None  # None: nothing to wait for
    unanalysed: str = ""  # one of wire.UNANALYSED_REASONS when its analysis does not come through

    @property
    def ready(self) -> bool:
        return self.job is None or self.job.done.is_set()


@dataclass(slots=True)
class DeviceSlot:
    uri: str
    driver: Driver | None = None
    pipeline: Pipeline = field(default_factory=Pipeline)
    state: str = "starting"
    last_frame_t: float | None = None
    last_frame_host: float = 0.0
    thread: threading.Thread | None = None
    info: DeviceInfo | None = None
    #: set to stop this device's reader alone (the service drops a silent device)
    stop: threading.Event = field(default_factory=threading.Event)
    #: a problem reported while the device was starting, published with the state it reaches
    problem: str = ""
    #: room for this device's frames in the inbox, so a flooding device cannot crowd out others
    backlog: threading.BoundedSemaphore = field(default_factory=lambda: threading.BoundedSemaphore(DEVICE_BACKLOG))
    #: stream time of the last message about this device (messages never go back in time)
    said_t: float | None = None
    #: its failure is one that retrying cannot fix
    final: bool = False
    #: read by the work loop itself, not by a reader thread (see Daemon.step)
    inline: bool = False
    inline_message: _DeviceMessage | None = None
    #: the inline driver's descriptor, and a poll of it alone (None: it has none)
    descriptor: int | None = None
    readable: select.poll | None = None
    #: what waits for an analysis: an ended performance first, then what was said after it
    outbox: deque[_Ended | Callable[[], None]] = field(default_factory=deque)
    #: messages of a held source (see Daemon._holds) that came while its outbox waited; its
    #: frames here keep their places in its backlog, so its reader waits
    parked: deque[_DeviceMessage] = field(default_factory=deque)

    #: whether its frames come as stream time passes, so host time counts as stream time: its
    #: driver's, which is fixed, so kept with it (every pass asks, several times)
    paced: bool = True

    def __post_init__(self) -> None:
        self.use(self.driver)

    def use(self, driver: Driver | None) -> None:
        """Read from ``driver`` from now on."""
        self.driver = driver
        self.paced = bool(getattr(driver, "paced", True))


class Daemon:
    def __init__(
        self,
        uris: Sequence[str],
        publisher: Publisher | None,
        *,
        options: SegmenterOptions | None = None,
        on_performance: PerformanceHook | None = None,
        on_event: EventHook | None = None,
        event_kinds: Collection[str] | None = None,
        clock: Callable[[], float] = time.monotonic,
        driver_factory: Callable[[str], Driver] = open_driver,
        live: LiveStage | None = None,
        numbers: Callable[[], int] | None = None,
        analysis_queue: int = ANALYSIS_QUEUE,
        analysis_wait_s: float = ANALYSIS_WAIT_S,
        collector: Collector | None = None,
        waiter: Waiter | None = None,
    ) -> None:
        self.publisher = publisher
        #: where the loop sleeps until something is due (the service shares one, which signals wake)
        self._owns_waiter = waiter is None
        self.waiter = waiter if waiter is not None else Waiter()
        self._publisher_fd: tuple[int, ...] = () if publisher is None else (publisher.descriptor,)
        #: the garbage collector's full passes wait for idle times while the daemon runs
        self.collector = collector if collector is not None else Collector()
        #: the live characters and their pose stream (None: no poses)
        self.live = live
        # event_kinds: the kinds of message on_event takes (None: every kind). A sink that takes
        # no poses leaves them to subscribers, so that poses nobody takes are not worked out; one
        # that takes no contacts is not called for every frame
        self._event_kinds = None if event_kinds is None else frozenset(event_kinds)
        self._wire_live(live, publisher, on_event is not None and (event_kinds is None or "pose" in event_kinds))
        self.options = options
        self.on_performance = on_performance
        self.on_event = on_event
        self.clock = clock
        self.driver_factory = driver_factory
        self.slots: dict[str, DeviceSlot] = {}
        self._uris = list(uris)
        # unbounded itself: every device's frames in it are bounded by the device's backlog. A
        # deque, not a Queue: only this thread takes from it, and never waits on it (a put
        # wakes the loop's sleep), so a look at it costs no lock
        self._inbox: deque[_DeviceMessage] = deque()
        self.stop_event = threading.Event()
        self._single = False  # one device only (start): it may be read without a thread
        self.numbers = numbers or itertools.count().__next__
        self.frames = 0
        self.begun = 0
        self.performances = 0  # ended and analysed
        self.discarded: Counter[str] = Counter()  # ended and set aside, by reason
        self.loop_iterations = 0
        #: steps that ended on their bound with messages still waiting (the loop is overloaded)
        self.busy_steps = 0
        #: frames read from sources that can wait but left unprocessed because the daemon stopped
        self.left_unread = 0
        #: ended performances published without their analysis, by reason (also in device stats)
        self.unanalysed: Counter[str] = Counter()
        self.analysis_wait_s = analysis_wait_s
        self._analyses = AnalysisThread(on_performance, analysis_queue, self._wake) if on_performance else None
        self._unpublished = 0  # ended performances in outboxes
        self._pump = True  # whether this step pumps the publisher's subscriptions
        self._parked = 0  # messages in parked queues
        #: how often a device's state was set (the service's retries look again when it moves)
        self.state_changes = 0

    @staticmethod
    def _wire_live(live: LiveStage | None, publisher: Publisher | None, sink_poses: bool) -> None:
        """Who takes the live poses: ``on_event`` all of them when it takes poses
        (``event_kinds``, e.g. a VMC or OSC output), else the publisher's subscribers of each
        performer's topic (none without a publisher); poses nobody takes are not worked out.
        The heartbeat carries the stage's counters (a publisher kept across a reload drops
        those of a stage the new configuration turned off)."""
        if live is None:
            if publisher is not None:
                publisher.reports.pop("live", None)
            return
        if sink_poses:
            live.wants = None
        elif publisher is not None:
            live.wants = publisher.wants
        else:
            live.wants = _nobody
        if publisher is not None:
            publisher.reports["live"] = live.stats

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Construct every driver (bad URIs fail here, before anything runs) and start readers."""
        drivers = [(uri, self.driver_factory(uri)) for uri in self._uris]
        self.collector.apply()
        self._single = len(drivers) == 1
        for uri, driver in drivers:
            name = self._unique_name(driver.device_id)
            slot = DeviceSlot(uri, driver, self._pipeline())
            self.slots[name] = slot
            self._start_reader(name, slot)

    def run(self, seconds: float | None = None) -> int:
        """Process until every device has ended, ``stop()`` is called or ``seconds`` pass."""
        if not self.slots:
            self.start()
        deadline = None if seconds is None else self.clock() + seconds
        while not self.stop_event.is_set():
            now = self.clock()
            if deadline is not None and now >= deadline:
                break
            self.step(math.inf if deadline is None else deadline - now)
            if self.ended:
                break
        self.shutdown()
        return 0

    def step(self, timeout: float) -> None:
        """One iteration of the work loop: bounded work on frames, tick idle devices, heartbeat.

        A device alone in the daemon whose driver reads from a kernel buffer (a TUIO socket)
        is read here, once its reader thread has opened it: a thread in front of it would
        only add a wake-up and a queue to every frame (bench/latency.py). Any other device
        keeps its reader thread, so that a slow or blocking read never stalls the loop.
        """
        self.loop_iterations += 1
        if self._unpublished:
            self._publish_analysed()
        inline = self._inline_slot()
        self._pump = True  # unless the sleep shows there is nothing to pump (see _wait)
        wait = 0.0 if self._releasable() else self._wait(timeout, inline)
        message = self._first_message(inline, wait)
        if self.publisher is not None and self._pump:  # subscriptions first: a new one gets the cache, then news
            self.publisher.pump()
        budget_end = self.clock() + STEP_BUDGET_S
        handled = self._release_parked(STEP_MESSAGES, budget_end) if self._parked else 0
        handled = self._work_off(message, inline, handled, budget_end)
        self._tick_idle()
        handled = self._live_poses(inline, handled, budget_end)
        if self._inbox and (handled >= STEP_MESSAGES or self.clock() >= budget_end):
            self.busy_steps += 1
        if self.publisher is not None:
            if self.publisher.heartbeat_due():
                self.publisher.heartbeat(len(self.slots), self.device_stats())
        if not handled and self.idle:
            self.collector.idle()

    @property
    def ended(self) -> bool:
        """Every device has ended (closed, failed or lost) and nothing waits to be handled."""
        return all(s.state in ENDED_STATES for s in self.slots.values()) and not self._inbox

    @property
    def idle(self) -> bool:
        """Nothing under way: no touch down, no performance open, nothing waiting to be said."""
        return not (self._unpublished or self._parked) and all(s.pipeline.idle for s in self.slots.values())

    def stop(self) -> None:
        self.stop_event.set()
        self.waiter.wake()

    def _work_off(self, message: _DeviceMessage | None, inline: tuple[str, DeviceSlot] | None,
                  handled: int, budget_end: float) -> int:
        """Handle ``message``, taken already (None: none), then those ready behind it while the
        step's bounds allow; returns the step's count of messages handled."""
        while message is not None:
            self._handle(message)
            handled += 1
            message = self._ready(inline) if self._within_bounds(handled, budget_end) else None
        return handled

    def _within_bounds(self, handled: int, budget_end: float) -> bool:
        return handled < STEP_MESSAGES and self.clock() < budget_end

    def _ready(self, inline: tuple[str, DeviceSlot] | None) -> _DeviceMessage | None:
        """A message that is there already: queued, or in the buffer of the inline device."""
        return self._waiting() or self._waiting_inline(inline)

    def _first_message(self, inline: tuple[str, DeviceSlot] | None, wait: float) -> _DeviceMessage | None:
        """A step's first message, after sleeping up to ``wait`` for it or for whatever else
        wakes the loop (a subscription, a signal, a finished analysis)."""
        if inline is not None and inline[1].descriptor is None:  # only its own read can wait for it
            self._pump = True  # nothing watched the publisher meanwhile
            return self._waiting() or self._read_inline(*inline, min(wait, READ_WAIT_S))
        watch = self._publisher_fd if inline is None else (*self._publisher_fd, inline[1].descriptor)
        waiter = self.waiter
        waiter.asleep = True  # before looking at the inbox: a message put after the look wakes the sleep
        try:
            ready = waiter.sleep(0.0 if self._inbox else wait, watch)
        finally:
            waiter.asleep = False
        if self._publisher_fd and self._publisher_fd[0] in ready:
            self._pump = True
        message = self._waiting()
        if message is None and inline is not None:
            driver = inline[1].driver
            assert driver is not None
            if inline[1].descriptor in ready or driver.due() <= driver.clock():
                message = self._read_inline(*inline, 0.0)
        return message

    def _post(self, message: _DeviceMessage) -> None:
        """From any thread: queue a message for the loop, waking it if it sleeps."""
        self._inbox.append(message)
        if self.waiter.asleep:
            self.waiter.wake()

    def _inline_slot(self) -> tuple[str, DeviceSlot] | None:
        for name, slot in self.slots.items():
            if slot.inline and not slot.stop.is_set() and not self.stop_event.is_set():
                return name, slot
        return None

    def _waiting(self) -> _DeviceMessage | None:
        """A queued message, if any (only this thread takes from the inbox)."""
        return self._inbox.popleft() if self._inbox else None

    def _waiting_inline(self, inline: tuple[str, DeviceSlot] | None) -> _DeviceMessage | None:
        """A frame already waiting in the buffer of the device the loop reads itself."""
        if inline is None or not inline[1].inline or self.stop_event.is_set():
            return None
        slot = inline[1]
        if slot.readable is not None:  # nothing there: asking costs one poll, not a whole read
            driver = slot.driver
            assert driver is not None
            if not slot.readable.poll(0) and driver.due() > driver.clock():
                return None
        return self._read_inline(*inline, 0.0)

    def _read_inline(self, name: str, slot: DeviceSlot, timeout: float) -> _DeviceMessage | None:
        """One read of the device the loop reads itself; what the reader thread would queue."""
        driver = slot.driver
        assert driver is not None
        try:
            frame = driver.read(timeout)
        except Exception as exc:  # as in the reader thread: the device fails, the loop goes on
            slot.inline = False
            return self._failure(name, driver, exc)
        if frame is not None:  # no room taken in its backlog: it waits in the socket's buffer, not the inbox
            message = slot.inline_message
            assert message is not None
            message.frame = frame  # one message object for all of them: _handle keeps none
            return message
        if driver.exhausted:
            slot.inline = False
            return _DeviceMessage(name, state="closed")
        return None

    def device_stats(self) -> dict[str, dict[str, Any]]:
        """Every device's counters (frames, drops, discards, errors), as ``device`` messages carry them."""
        return {name: slot.driver.stats.to_json() for name, slot in self.slots.items() if slot.driver is not None}

    def reopen(self, name: str) -> None:
        """Start device ``name`` again with a fresh driver (the service's reconnect).

        Construction errors propagate; the caller retries later with backoff.
        """
        slot = self.slots[name]
        if slot.inline or (slot.thread is not None and slot.thread.is_alive()):
            return
        if slot.driver is not None:
            slot.driver.close()
        slot.use(self.driver_factory(slot.uri))
        # a new session has its own time base: end what the old one left open
        self._finish(name, slot, slot.state if slot.state in ENDED_STATES else "lost")
        self._settle(slot, time.monotonic() + self.analysis_wait_s)
        slot.pipeline = self._pipeline()
        slot.last_frame_t = None
        slot.said_t = None
        slot.final = False
        slot.state = "starting"
        self.state_changes += 1
        self._start_reader(name, slot)

    def drop(self, name: str, error: str) -> None:
        """Stop reading device ``name`` and report it lost (e.g. it went silent)."""
        slot = self.slots[name]
        slot.stop.set()
        if slot.thread is not None:
            slot.thread.join(timeout=1.0)
        deadline = time.monotonic() + self.analysis_wait_s
        self._settle(slot, deadline, stopping=True)
        self._finish(name, slot, "lost")
        self._settle(slot, deadline)  # its performances end before it is lost
        if slot.driver is not None:
            slot.driver.close()
        self._set_state(name, slot, "lost", error)

    def _start_reader(self, name: str, slot: DeviceSlot) -> None:
        assert slot.driver is not None
        slot.stop = threading.Event()
        slot.driver.on_problem = lambda error: self._post(_DeviceMessage(name, error=error))
        slot.thread = threading.Thread(
            target=self._reader, args=(name, slot.driver, slot.stop, slot.backlog), daemon=True, name=f"fwd-{name}"
        )
        slot.thread.start()

    def shutdown(self, cause: str = "shutdown") -> None:
        """Stop readers, end open performances (``cause`` says why: shutdown or reload),
        publish them once analysed (waiting ``analysis_wait_s`` in all), tell subscribers
        the devices closed."""
        self.stop_event.set()
        for slot in self.slots.values():
            if slot.thread is not None:
                slot.thread.join(timeout=1.0)
        deadline = time.monotonic() + self.analysis_wait_s
        self._handle_waiting(stopping=True)
        for name, slot in self.slots.items():
            self._settle(slot, deadline, stopping=True)
            self._finish(name, slot, cause)
            if slot.driver is not None:
                slot.driver.close()
                self._handle_waiting()  # e.g. its recording could not be closed
            self._settle(slot, deadline, stopping=True)
            if slot.state not in ENDED_STATES:
                self._set_state(name, slot, "closed")
        if self._analyses is not None:
            self._analyses.close()
        self.collector.restore()
        if self._owns_waiter:
            self.waiter.close()

    @property
    def unpublished(self) -> int:
        """Ended performances whose messages wait for an analysis (or for one before them)."""
        return self._unpublished

    @property
    def finished(self) -> int:
        """Performances ended so far, analysed or discarded (equals ``begun`` once all ended)."""
        return self.performances + sum(self.discarded.values())

    # -- reader threads ----------------------------------------------------------------
    def _reader(self, name: str, driver: Driver, stop: threading.Event, backlog: threading.BoundedSemaphore) -> None:
        try:
            driver.open()
            self._post(_DeviceMessage(name, state="open"))  # handled before any frame the loop reads
            if self._single and driver.reads_from_a_buffer:
                self._read_by_the_loop(self.slots[name], _DeviceMessage(name))
                return
            while not self.stop_event.is_set() and not stop.is_set():
                frame = driver.read(0.1)
                if frame is not None:
                    if self._make_room(driver, stop, backlog):
                        self._post(_DeviceMessage(name, frame))
                elif driver.exhausted:
                    self._post(_DeviceMessage(name, state="closed"))
                    return
        except Exception as exc:
            self._post(self._failure(name, driver, exc))

    def _read_by_the_loop(self, slot: DeviceSlot, message: _DeviceMessage) -> None:
        """Hand an opened device to the work loop (see step); its reader thread ends."""
        driver = slot.driver
        assert driver is not None
        slot.inline_message = message
        slot.descriptor = driver.descriptor
        if slot.descriptor is not None:
            slot.readable = select.poll()
            slot.readable.register(slot.descriptor, select.POLLIN)
        slot.inline = True  # last: the loop reads it from now on
        self.waiter.wake()  # a sleep that began before this does not watch its descriptor

    @staticmethod
    def _failure(name: str, driver: Driver, exc: Exception) -> _DeviceMessage:
        """What a driver's exception means for its device."""
        if isinstance(exc, DeviceGone):
            return _DeviceMessage(name, state="lost", error=str(exc))
        if isinstance(exc, DriverUnavailable):  # installing the extra fixes it, retrying does not
            return _DeviceMessage(name, state="failed", error=str(exc), final=True)
        if isinstance(exc, FwdError):
            return _DeviceMessage(name, state="failed", error=str(exc))
        if isinstance(exc, OSError):
            return _DeviceMessage(name, state="lost", error=f"{driver.uri.text}: {exc}")
        # a driver bug must not leave the device silently dead
        log.exception("%s: reader failed", name, exc_info=exc)
        return _DeviceMessage(name, state="failed", error=f"{type(exc).__name__}: {exc}")

    def _make_room(self, driver: Driver, stop: threading.Event, backlog: threading.BoundedSemaphore) -> bool:
        """Room for one more frame of this device: wait for it, or (live source) drop the frame."""
        if not driver.can_wait:
            if backlog.acquire(blocking=False):
                return True
            driver.stats.drops += 1
            return False
        while not backlog.acquire(timeout=0.1):
            if self.stop_event.is_set() or stop.is_set():
                self.left_unread += 1  # read, but stopped before there was room for it
                return False
        return True

    # -- main thread -------------------------------------------------------------------
    def _handle_waiting(self, stopping: bool = False) -> None:
        """Everything still queued. ``stopping``: frames of sources that can wait are left
        (as if never read: a recording or the simulator loses nothing real), so stopping
        does not first work off a fast source's whole backlog; a live source's are real input."""
        while self._inbox:
            message = self._inbox.popleft()
            if message is not _ANALYSED and stopping and self._unread(self.slots[message.device], message):
                continue
            self._handle(message)

    def _unread(self, slot: DeviceSlot, message: _DeviceMessage) -> bool:
        """Leave a frame of a source that can wait unread (stopping: it loses nothing real)."""
        if message.frame is None or slot.driver is None or not slot.driver.can_wait:
            return False
        slot.backlog.release()
        self.left_unread += 1
        return True

    def _handle(self, message: _DeviceMessage, *, unparked: bool = False) -> None:
        if message is _ANALYSED:
            if self._unpublished:
                self._publish_analysed()
            return
        slot = self.slots[message.device]
        if not unparked and (slot.parked or (slot.outbox and self._holds(slot))):
            slot.parked.append(message)  # behind the analysis its source waits for
            self._parked += 1
            return
        if message.frame is None:
            if not message.state and slot.state == "starting":
                slot.problem = message.error  # no state to publish it with yet: it goes with "open"
                return
            if message.state in ENDED_STATES:  # the source ended: so do its performances, first
                self._finish(message.device, slot, message.state)
                slot.final = message.final
            error, slot.problem = message.error or slot.problem, ""
            change = partial(self._set_state, message.device, slot, message.state or slot.state, error)
            if slot.outbox:  # after its performances' ends, which wait for their analyses
                slot.outbox.append(change)
            else:
                change()
            return
        if message is not slot.inline_message:  # a frame the loop read itself took no room in the backlog
            slot.backlog.release()
        self.frames += 1
        if self.live is not None and not slot.paced:
            # a source read faster than real time: the poses due before this frame, from what
            # came before it (a live source's come after the frames that are ready: _live_poses)
            for kind, device, body in self.live.due(message.device, message.frame.t, before=True):
                self._emit(kind, device, body)
        slot.last_frame_t = message.frame.t
        slot.last_frame_host = self.clock()
        self._feed(message.device, slot, message.frame)

    def _stream_now(self, slot: DeviceSlot, now: float) -> float | None:
        if slot.last_frame_t is None:
            return None
        return slot.last_frame_t + (now - slot.last_frame_host)

    def _wait(self, timeout: float, inline: tuple[str, DeviceSlot] | None) -> float:
        """How long the loop may sleep, at most ``timeout``: until the first thing due, as its
        owner says (a pose, a tick that can release a touch or end a performance, the inline
        driver's own deadline, the publisher's heartbeat or waiting subscriptions)."""
        now = self.clock()
        live = self.live
        for name, slot in self.slots.items():
            if slot.last_frame_t is None or not slot.paced:
                continue  # a source read faster than real time: only its frames move its time
            due = slot.pipeline.next_tick()
            pose = None if live is None else live.next_due(name)
            if pose is not None and pose < due:
                due = pose
            if due < math.inf:
                timeout = min(timeout, max(due - (slot.last_frame_t + now - slot.last_frame_host), 0.0))
        if inline is not None and inline[1].descriptor is not None:
            driver = inline[1].driver
            assert driver is not None
            timeout = min(timeout, max(driver.due() - driver.clock(), 0.0))
        if self.publisher is not None:
            # nothing waits in the publisher now, so until its descriptor wakes the sleep
            # nothing will: the step need not pump
            due = self.publisher.due_in()
            self._pump = due == 0.0
            timeout = min(timeout, due)
        return timeout

    def _live_poses(self, inline: tuple[str, DeviceSlot] | None, handled: int, budget_end: float) -> int:
        """The live sources' poses due now, one at a time: the frames that came meanwhile are
        handled before the next one, so a frame waits behind one pose at most (a source read
        faster than real time has its poses with its frames: _handle). Returns the step's
        count of messages handled."""
        live = self.live
        if live is None:
            return handled
        for name, slot in self.slots.items():
            while slot.paced and (stream_now := self._stream_now(slot, self.clock())) is not None:
                pose = live.next_pose(name, stream_now)
                if pose is None:
                    break
                self._emit(*pose)
                if self._within_bounds(handled, budget_end):
                    handled = self._work_off(self._ready(inline), inline, handled, budget_end)
        return handled

    def _tick_idle(self) -> None:
        for name, slot in self.slots.items():
            if slot.last_frame_t is not None and slot.paced:
                stream_now = self._decision_time(slot)
                if stream_now < slot.pipeline.next_tick():
                    self._said_at(slot, stream_now)  # the tick would decide nothing but that
                else:
                    self._dispatch(name, slot, slot.pipeline.tick(stream_now), stream_now)

    @staticmethod
    def _said_at(slot: DeviceSlot, t: float) -> float:
        """What a device decides at stream time ``t`` is said at ``t``, or at the time of
        what it said last if that is later (a tick estimated ahead of a frame still queued):
        its messages never go back in time."""
        if slot.said_t is not None and t < slot.said_t:
            return slot.said_t
        slot.said_t = t
        return t

    def _decision_time(self, slot: DeviceSlot) -> float:
        """The device's stream time now, as far as what is decided now is concerned."""
        if slot.last_frame_t is None:
            return slot.said_t or 0.0
        if not slot.paced:
            return slot.last_frame_t
        return slot.last_frame_t + (self.clock() - slot.last_frame_host)

    def _finish(self, name: str, slot: DeviceSlot, cause: str) -> None:
        """End every performance still open on this device; ``cause`` is one of wire.END_CAUSES."""
        self._dispatch(name, slot, slot.pipeline.flush(), self._decision_time(slot), cause)

    def _pipeline(self) -> Pipeline:
        return Pipeline(self.options, numbers=self.numbers)

    def _dispatch(self, name: str, slot: DeviceSlot, step: Step, t: float, cause: str = "idle") -> None:
        """Publish what one tick or flush decided at stream time ``t``."""
        t = self._said_at(slot, t)
        if not step.touch_events and not step.segment_events:
            return  # most ticks decide nothing: no per-pass dictionaries for them
        label = self._labels(name, slot)
        self._publish_contacts(label, step.touch_events, t)
        self._publish_decisions(name, slot, label, step, t, cause)

    def _feed(self, name: str, slot: DeviceSlot, frame: Frame) -> None:
        """One frame through the pipeline. Its contacts go out as soon as the tracker has
        named them, before the segmenter's part: a renderer of contacts waits for nothing else."""
        t = self._said_at(slot, frame.t)
        pipeline = slot.pipeline
        touch_events = pipeline.track(frame)
        label = self._labels(name, slot)
        if touch_events:
            self._publish_contacts(label, touch_events, t, frame.device)
        step = pipeline.segment(frame, touch_events)
        if touch_events or step.segment_events:
            self._publish_decisions(name, slot, label, step, t, "idle")

    @staticmethod
    def _labels(name: str, slot: DeviceSlot) -> dict[str, str]:
        """One driver may carry several devices (TUIO sources on one socket): each keeps its
        own topic; the driver's own device is published under the slot's unique name."""
        return {slot.driver.device_id if slot.driver is not None else name: name}

    def _publish_contacts(self, label: dict[str, str], touch_events: list[TouchEvent], t: float,
                          device: str | None = None) -> None:
        """One ``contact`` message per device of ``touch_events`` (stream time ``t``, said
        already); ``device``: they are all that device's (a frame's), so need no sorting."""
        if device is not None:
            self._emit("contact", label.get(device, device), wire.contact_body(t, touch_events))
            return
        by_device: dict[str, list] = {}
        for touch_event in touch_events:
            events = by_device.get(touch_event.device)
            if events is None:  # not setdefault: it would make a list for every event
                events = by_device[touch_event.device] = []
            events.append(touch_event)
        for device, events in by_device.items():
            self._emit("contact", label.get(device, device), wire.contact_body(t, events))

    def _publish_decisions(self, name: str, slot: DeviceSlot, label: dict[str, str], step: Step, t: float,
                           cause: str) -> None:
        """What the segmenter (and the live stage) made of a step, at stream time ``t`` (said already)."""
        if self.live is not None:
            for kind, device, body in self.live.observe(name, label, step):
                self._emit(kind, device, body)
        for event in step.segment_events:
            perf = event.performance
            device = label.get(perf.device, perf.device or name)
            if event.kind in ("footprint", "footprint_final") and event.footprint is not None:
                final = event.kind == "footprint_final"
                self._say(slot, "footprint", device, wire.footprint_body(perf, event.footprint, final, t))
            elif event.kind == "merge" and event.footprint is not None and not event.final:
                self._say(slot, "footprint", device, wire.footprint_body(perf, event.footprint, False, t))
            elif event.kind in ("begin", "update"):
                self.begun += event.kind == "begin"
                self._say(slot, "performance", device, wire.performance_body(perf, event.kind, t))
            elif event.kind in ("end", "discard"):
                self._end_performance(slot, device, perf, t, cause)

    # -- ended performances and their analyses ------------------------------------------
    @staticmethod
    def _holds(slot: DeviceSlot) -> bool:
        """Whether this device waits while its analyses run: a source read faster than real
        time that can wait (a recording, an unpaced simulation), so that what it publishes is
        what it would be if analysis took no time. A live or paced source goes on."""
        return slot.driver is not None and slot.driver.can_wait and not slot.paced

    def _say(self, slot: DeviceSlot, kind: str, device: str, body: dict[str, Any]) -> None:
        """Publish now; for a held device with an analysis pending, after it."""
        if slot.outbox and self._holds(slot):
            slot.outbox.append(partial(self._emit, kind, device, body))
        else:
            self._emit(kind, device, body)

    def _end_performance(self, slot: DeviceSlot, device: str, perf: Performance, t: float, cause: str) -> None:
        """Hand the performance to the analysis thread; its messages go out when it is done,
        after those of performances that ended before it on this device."""
        ended = _Ended(device, perf, t, cause)
        if perf.discarded:
            self.discarded[perf.discarded] += 1
            if self.live is not None:
                self.live.drop(perf)
        else:
            self.performances += 1
            if self._analyses is not None:
                self._submit(slot, ended)
        if ended.ready and not slot.outbox:
            self._say_ended(slot, ended)
            return
        if self.live is not None and not perf.discarded:
            self.live.end(perf)  # its final pose waits for the analysis's type
        slot.outbox.append(ended)
        self._unpublished += 1

    def _submit(self, slot: DeviceSlot, ended: _Ended) -> None:
        assert self._analyses is not None
        ended.job = self._analyses.submit(ended.performance, beyond_capacity=self._holds(slot))
        if ended.job is None:  # a flood of performances from a source that cannot wait
            ended.unanalysed = "overload"
            count = self.unanalysed["overload"] + 1
            if count & (count - 1) == 0:  # the 1st, 2nd, 4th, ...: a flood does not flood the journal
                log.warning("%s: performance %d published unanalysed: %d analyses were under way "
                            "(%d performances so far)", ended.device, ended.performance.index,
                            self._analyses.capacity, count)

    def _say_ended(self, slot: DeviceSlot, ended: _Ended) -> None:
        """Publish an ended performance: its ``end``, then the live character's last word,
        then the analysis, at the stream time of its end or, if this device said something
        since, of that (its messages never go back in time)."""
        perf, job = ended.performance, ended.job
        if job is not None and not job.done.is_set():
            ended.unanalysed = "unfinished"
            log.warning("%s: performance %d published unanalysed: its analysis did not finish within "
                        "%.1f s of stopping", ended.device, perf.index, self.analysis_wait_s)
        elif job is not None:
            job.apply()
            if job.error is not None:
                ended.unanalysed = "failed"
                _log_failure(ended.device, perf, job.error)
        if ended.unanalysed:
            self.unanalysed[ended.unanalysed] += 1
            if slot.driver is not None:
                slot.driver.stats.unanalysed[ended.unanalysed] += 1
        t = ended.t if slot.said_t is None else max(ended.t, slot.said_t)
        slot.said_t = t
        messages = wire.ended_bodies(perf, t, ended.cause, ended.unanalysed)
        kind, body = messages[0]
        self._emit(kind, ended.device, body)
        if self.live is not None and not perf.discarded:
            for kind, device, body in self.live.finish(perf):
                self._emit(kind, device, body)
        for kind, body in messages[1:]:
            self._emit(kind, ended.device, body)

    def _flush_outbox(self, slot: DeviceSlot, give_up: bool = False) -> None:
        """Publish this device's outbox up to the first analysis not done (``give_up``: all)."""
        outbox = slot.outbox
        while outbox:
            entry = outbox[0]
            if isinstance(entry, _Ended):
                if not (entry.ready or give_up):
                    return
                outbox.popleft()
                self._unpublished -= 1
                self._say_ended(slot, entry)
            else:
                outbox.popleft()
                entry()

    def _publish_analysed(self) -> None:
        for slot in self.slots.values():
            if slot.outbox:
                self._flush_outbox(slot)

    def _releasable(self) -> bool:
        """Whether a held device has messages waiting whose analysis is out."""
        return bool(self._parked) and any(slot.parked and not slot.outbox for slot in self.slots.values())

    def _release_parked(self, limit: int, budget_end: float) -> int:
        """Handle messages held for devices whose analyses are out, within a step's bounds."""
        handled = 0
        for slot in self.slots.values():
            while slot.parked and not slot.outbox:
                if handled >= limit or self.clock() >= budget_end:
                    return handled
                self._parked -= 1
                self._handle(slot.parked.popleft(), unparked=True)
                handled += 1
        return handled

    def _settle(self, slot: DeviceSlot, deadline: float, stopping: bool = False) -> None:
        """Say all this device waits to say: wait for its analyses until ``deadline`` (host
        monotonic time; then publish them unfinished) and handle the messages they held.
        ``stopping``: frames of a source that can wait are left unread."""
        while slot.outbox or slot.parked:
            if slot.outbox:
                head = slot.outbox[0]
                if isinstance(head, _Ended) and head.job is not None:
                    head.job.done.wait(max(deadline - time.monotonic(), 0.0))
                self._flush_outbox(slot, give_up=time.monotonic() >= deadline)
                continue
            message = slot.parked.popleft()
            self._parked -= 1
            if not (stopping and self._unread(slot, message)):
                self._handle(message, unparked=True)

    def _wake(self) -> None:
        """Called on the analysis thread when a job is done: the loop publishes it."""
        self._post(_ANALYSED)

    def _set_state(self, name: str, slot: DeviceSlot, state: str, error: str = "") -> None:
        self.state_changes += 1
        changed = state != slot.state
        slot.state = state
        driver = slot.driver
        if driver is not None and state == "open" and changed:
            try:
                slot.info = driver.info
                slot.pipeline.adopt(driver)
            except Exception as exc:  # a bad device (e.g. a malformed recording header) is its own failure
                slot.stop.set()
                slot.info, slot.state, state = None, "failed", "failed"
                error = f"{slot.uri}: unusable device description: {type(exc).__name__}: {exc}"
        info = slot.info or DeviceInfo(name=name, uri=slot.uri)
        stats = driver.stats.to_json() if driver is not None else {}
        if error:  # marked, so a command that prints device states can skip the repeat
            log.error("%s: %s", name, error, extra={DEVICE_STATE_RECORD: state})
        self._emit("device", name, wire.device_body(self.clock(), info, state, stats, error))

    def _emit(self, kind: str, device: str, body: dict[str, Any]) -> None:
        if self.publisher is not None:
            self.publisher.publish(kind, device, body)
        if self.on_event is not None and (self._event_kinds is None or kind in self._event_kinds):
            self.on_event(kind, device, body)

    def _unique_name(self, base: str) -> str:
        name, n = base, 2
        while name in self.slots:
            name, n = f"{base}-{n}", n + 1
        return name


def _nobody(topic: bytes) -> bool:
    return False


def _log_failure(device: str, perf: Performance, error: Exception) -> None:
    if isinstance(error, FwdError):
        log.warning("%s: analysis of performance %d failed: %s", device, perf.index, error)
    else:  # a bug in one analysis must not stop the table's service
        log.error("%s: analysis of performance %d crashed", device, perf.index, exc_info=error)
