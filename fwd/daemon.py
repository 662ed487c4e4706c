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
order: each carries, as ``t``, the stream time at which it was decided. Performance numbers
come from one counter for the daemon's life (the service shares it across reloads).

No source can starve the loop: each device may have at most ``DEVICE_BACKLOG`` frames
waiting (a recording or the simulator then waits; a live source loses the frames, counted in
its ``drops``), and one :meth:`Daemon.step` handles at most ``STEP_MESSAGES`` messages or
``STEP_BUDGET_S`` seconds of work, so the caller's watchdog, signals and heartbeats keep
their cadence under any input rate.
"""

from __future__ import annotations

import itertools
import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from fwd import wire
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.errors import DeviceGone, DriverUnavailable, FwdError
from fwd.model import DeviceInfo, Frame, Performance
from fwd.pipeline import Pipeline, Step
from fwd.publish import Publisher
from fwd.segment import SegmenterOptions

if TYPE_CHECKING:
    from fwd.live import LiveStage

log = logging.getLogger("fwd.daemon")
#: frames one device may have waiting for the work loop (a second or more of any digitizer)
DEVICE_BACKLOG = 512
#: messages one step handles at most, and its time budget: the rest waits for the next step
STEP_MESSAGES = 256
STEP_BUDGET_S = 0.1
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

    @property
    def paced(self) -> bool:
        """Whether its frames come as stream time passes, so host time counts as stream time."""
        return bool(getattr(self.driver, "paced", True))


class Daemon:
    def __init__(
        self,
        uris: Sequence[str],
        publisher: Publisher | None,
        *,
        options: SegmenterOptions | None = None,
        on_performance: PerformanceHook | None = None,
        on_event: EventHook | None = None,
        clock: Callable[[], float] = time.monotonic,
        driver_factory: Callable[[str], Driver] = open_driver,
        live: LiveStage | None = None,
        numbers: Callable[[], int] | None = None,
    ) -> None:
        self.publisher = publisher
        #: the live characters and their pose stream (None: no poses)
        self.live = live
        self.options = options
        self.on_performance = on_performance
        self.on_event = on_event
        self.clock = clock
        self.driver_factory = driver_factory
        self.slots: dict[str, DeviceSlot] = {}
        self._uris = list(uris)
        # unbounded itself: every device's frames in it are bounded by the device's backlog
        self._inbox: queue.Queue[_DeviceMessage] = queue.Queue()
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

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Construct every driver (bad URIs fail here, before anything runs) and start readers."""
        drivers = [(uri, self.driver_factory(uri)) for uri in self._uris]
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
            if deadline is not None and self.clock() >= deadline:
                break
            self.step(0.05)
            if all(s.state in ENDED_STATES for s in self.slots.values()) and self._inbox.empty():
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
        inline = self._inline_slot()
        if inline is None:
            try:
                message: _DeviceMessage | None = self._inbox.get(timeout=self._wait(timeout))
            except queue.Empty:
                message = None
        else:
            message = self._waiting() or self._read_inline(*inline, self._wait(timeout))
        if self.publisher is not None:  # subscriptions first: a new one gets the cache, then news
            self.publisher.pump()
        handled, budget_end = 0, self.clock() + STEP_BUDGET_S
        while message is not None:
            self._handle(message)
            handled += 1
            if handled >= STEP_MESSAGES or self.clock() >= budget_end:
                self.busy_steps += not self._inbox.empty()
                break
            try:
                message = self._inbox.get_nowait()
            except queue.Empty:
                message = None
        self._tick_idle()
        self._live_poses()
        if self.publisher is not None:
            if self.publisher.heartbeat_due():
                self.publisher.heartbeat(len(self.slots), self.device_stats())

    def stop(self) -> None:
        self.stop_event.set()

    def _inline_slot(self) -> tuple[str, DeviceSlot] | None:
        for name, slot in self.slots.items():
            if slot.inline and not slot.stop.is_set() and not self.stop_event.is_set():
                return name, slot
        return None

    def _waiting(self) -> _DeviceMessage | None:
        try:
            return self._inbox.get_nowait()
        except queue.Empty:
            return None

    def _read_inline(self, name: str, slot: DeviceSlot, timeout: float) -> _DeviceMessage | None:
        """One read of the device the loop reads itself; what the reader thread would queue."""
        driver = slot.driver
        assert driver is not None
        try:
            frame = driver.read(timeout)
        except Exception as exc:  # as in the reader thread: the device fails, the loop goes on
            slot.inline = False
            return self._failure(name, driver, exc)
        if frame is not None:
            slot.backlog.acquire(blocking=False)  # _handle gives it back, as for a queued frame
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
        slot.driver = self.driver_factory(slot.uri)
        # a new session has its own time base: end what the old one left open
        self._finish(name, slot, slot.state if slot.state in ENDED_STATES else "lost")
        slot.pipeline = self._pipeline()
        slot.last_frame_t = None
        slot.said_t = None
        slot.final = False
        slot.state = "starting"
        self._start_reader(name, slot)

    def drop(self, name: str, error: str) -> None:
        """Stop reading device ``name`` and report it lost (e.g. it went silent)."""
        slot = self.slots[name]
        slot.stop.set()
        if slot.thread is not None:
            slot.thread.join(timeout=1.0)
        self._finish(name, slot, "lost")
        if slot.driver is not None:
            slot.driver.close()
        self._set_state(name, slot, "lost", error)

    def _start_reader(self, name: str, slot: DeviceSlot) -> None:
        assert slot.driver is not None
        slot.stop = threading.Event()
        slot.driver.on_problem = lambda error: self._inbox.put(_DeviceMessage(name, error=error))
        slot.thread = threading.Thread(
            target=self._reader, args=(name, slot.driver, slot.stop, slot.backlog), daemon=True, name=f"fwd-{name}"
        )
        slot.thread.start()

    def shutdown(self, cause: str = "shutdown") -> None:
        """Stop readers, end open performances (``cause`` says why: shutdown or reload),
        tell subscribers the devices closed."""
        self.stop_event.set()
        for slot in self.slots.values():
            if slot.thread is not None:
                slot.thread.join(timeout=1.0)
        self._handle_waiting(stopping=True)
        for name, slot in self.slots.items():
            self._finish(name, slot, cause)
            if slot.driver is not None:
                slot.driver.close()
                self._handle_waiting()  # e.g. its recording could not be closed
            if slot.state not in ENDED_STATES:
                self._set_state(name, slot, "closed")

    @property
    def finished(self) -> int:
        """Performances ended so far, analysed or discarded (equals ``begun`` once all ended)."""
        return self.performances + sum(self.discarded.values())

    # -- reader threads ----------------------------------------------------------------
    def _reader(self, name: str, driver: Driver, stop: threading.Event, backlog: threading.BoundedSemaphore) -> None:
        try:
            driver.open()
            self._inbox.put(_DeviceMessage(name, state="open"))
            if self._single and driver.reads_from_a_buffer:
                slot = self.slots[name]
                slot.inline_message = _DeviceMessage(name)
                slot.inline = True  # the work loop reads it from now on (see step)
                return
            while not self.stop_event.is_set() and not stop.is_set():
                frame = driver.read(0.1)
                if frame is not None:
                    if self._make_room(driver, stop, backlog):
                        self._inbox.put(_DeviceMessage(name, frame))
                elif driver.exhausted:
                    self._inbox.put(_DeviceMessage(name, state="closed"))
                    return
        except Exception as exc:
            self._inbox.put(self._failure(name, driver, exc))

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
        while not self._inbox.empty():
            message = self._inbox.get_nowait()
            slot = self.slots[message.device]
            if stopping and message.frame is not None and slot.driver is not None and slot.driver.can_wait:
                slot.backlog.release()
                self.left_unread += 1
                continue
            self._handle(message)

    def _handle(self, message: _DeviceMessage) -> None:
        slot = self.slots[message.device]
        if message.frame is None:
            if not message.state and slot.state == "starting":
                slot.problem = message.error  # no state to publish it with yet: it goes with "open"
                return
            if message.state in ENDED_STATES:  # the source ended: so do its performances, first
                self._finish(message.device, slot, message.state)
                slot.final = message.final
            error, slot.problem = message.error or slot.problem, ""
            self._set_state(message.device, slot, message.state or slot.state, error)
            return
        slot.backlog.release()
        self.frames += 1
        if self.live is not None:  # the poses due before this frame, from what came before it
            for kind, device, body in self.live.due(message.device, message.frame.t, before=True):
                self._emit(kind, device, body)
        slot.last_frame_t = message.frame.t
        slot.last_frame_host = self.clock()
        step = slot.pipeline.feed(message.frame)
        self._dispatch(message.device, slot, step, message.frame.t)

    def _stream_now(self, slot: DeviceSlot, now: float) -> float | None:
        if slot.last_frame_t is None:
            return None
        return slot.last_frame_t + (now - slot.last_frame_host)

    def _wait(self, timeout: float) -> float:
        """How long the loop may wait for frames: no longer than the next pose is due."""
        if self.live is None:
            return timeout
        now = self.clock()
        for name, slot in self.slots.items():
            due, stream_now = self.live.next_due(name), self._stream_now(slot, now)
            if due is not None and stream_now is not None and slot.paced:
                timeout = min(timeout, max(due - stream_now, 0.0))
        return timeout

    def _live_poses(self) -> None:
        if self.live is None:
            return
        now = self.clock()
        for name, slot in self.slots.items():
            stream_now = self._stream_now(slot, now)
            # a source read faster than real time: its poses come with its frames alone
            if stream_now is not None and slot.paced:
                for kind, device, body in self.live.due(name, stream_now, catch_up=False):
                    self._emit(kind, device, body)

    def _tick_idle(self) -> None:
        for name, slot in self.slots.items():
            if slot.last_frame_t is not None and slot.paced:
                stream_now = self._decision_time(slot)
                self._dispatch(name, slot, slot.pipeline.tick(stream_now), stream_now)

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
        """Publish what one frame, tick or flush decided at stream time ``t``."""
        if slot.said_t is not None and t < slot.said_t:
            t = slot.said_t  # a tick estimated ahead of a frame that was still queued
        slot.said_t = t
        if not step.touch_events and not step.segment_events:
            return  # most ticks decide nothing: no per-pass dictionaries for them
        own = slot.driver.device_id if slot.driver is not None else name
        # one driver may carry several devices (TUIO sources on one socket): each keeps its
        # own topic; the driver's own device is published under the slot's unique name
        label = {own: name}
        by_device: dict[str, list] = {}
        for touch_event in step.touch_events:
            by_device.setdefault(touch_event.device, []).append(touch_event)
        for device, events in by_device.items():
            self._emit("contact", label.get(device, device), wire.contact_body(t, events))
        if self.live is not None:
            for kind, device, body in self.live.observe(name, label, step):
                self._emit(kind, device, body)
        for event in step.segment_events:
            perf = event.performance
            device = label.get(perf.device, perf.device or name)
            if event.kind in ("footprint", "footprint_final") and event.footprint is not None:
                final = event.kind == "footprint_final"
                self._emit("footprint", device, wire.footprint_body(perf, event.footprint, final, t))
            elif event.kind == "merge" and event.footprint is not None and not event.final:
                self._emit("footprint", device, wire.footprint_body(perf, event.footprint, False, t))
            elif event.kind in ("begin", "update"):
                self.begun += event.kind == "begin"
                self._emit("performance", device, wire.performance_body(perf, event.kind, t))
            elif event.kind in ("end", "discard"):
                self._end_performance(device, perf, t, cause)

    def _end_performance(self, name: str, perf: Performance, t: float, cause: str) -> None:
        if perf.discarded:
            self.discarded[perf.discarded] += 1
            if self.live is not None:
                self.live.drop(perf)
        else:
            self.performances += 1
            self._analyse(name, perf)
        ended = wire.ended_bodies(perf, t, cause)
        kind, body = ended[0]  # the end, then the live character's last word, then the analysis
        self._emit(kind, name, body)
        if self.live is not None and not perf.discarded:
            for kind, device, body in self.live.finish(perf):
                self._emit(kind, device, body)
        for kind, body in ended[1:]:
            self._emit(kind, name, body)

    def _analyse(self, name: str, perf: Performance) -> None:
        if self.on_performance is None:
            return
        try:
            self.on_performance(perf)
        except FwdError as exc:
            log.warning("%s: analysis of performance %d failed: %s", name, perf.index, exc)
        except Exception:  # a bug in one analysis must not stop the table's service
            log.exception("%s: analysis of performance %d crashed", name, perf.index)

    def _set_state(self, name: str, slot: DeviceSlot, state: str, error: str = "") -> None:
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
        if self.on_event is not None:
            self.on_event(kind, device, body)

    def _unique_name(self, base: str) -> str:
        name, n = base, 2
        while name in self.slots:
            name, n = f"{base}-{n}", n + 1
        return name
