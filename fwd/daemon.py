"""The daemon loop behind ``fwd run``: devices -> pipelines -> publisher.

Each device is read by its own thread (a blocking or slow driver never stalls the others);
frames arrive on one queue and the main thread runs the pure pipeline and publishes, so
the ZeroMQ socket is used from one thread only. Time for idle detection is the device's
stream time advanced by host time since its last frame.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from fwd import wire
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.errors import DeviceGone, FwdError
from fwd.model import DeviceInfo, Frame, Performance
from fwd.pipeline import Pipeline, Step
from fwd.publish import Publisher
from fwd.segment import SegmenterOptions

log = logging.getLogger("fwd.daemon")
PerformanceHook = Callable[[Performance], None]
EventHook = Callable[[str, str, dict[str, Any]], None]  # (kind, device, body)


@dataclass(slots=True)
class _DeviceMessage:
    device: str
    frame: Frame | None = None
    state: str = ""  # open / closed / lost / failed
    error: str = ""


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
    ) -> None:
        self.publisher = publisher
        self.options = options
        self.on_performance = on_performance
        self.on_event = on_event
        self.clock = clock
        self.driver_factory = driver_factory
        self.slots: dict[str, DeviceSlot] = {}
        self._uris = list(uris)
        self._inbox: queue.Queue[_DeviceMessage] = queue.Queue(maxsize=10_000)
        self.stop_event = threading.Event()
        self.frames = 0
        self.performances = 0
        self.loop_iterations = 0

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Construct every driver (bad URIs fail here, before anything runs) and start readers."""
        drivers = [(uri, self.driver_factory(uri)) for uri in self._uris]
        for uri, driver in drivers:
            name = self._unique_name(driver.device_id)
            slot = DeviceSlot(uri, driver, Pipeline(self.options))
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
            if all(s.state in ("closed", "failed", "lost") for s in self.slots.values()) and self._inbox.empty():
                break
        self.shutdown()
        return 0

    def step(self, timeout: float) -> None:
        """One iteration of the work loop: drain frames, tick idle devices, heartbeat."""
        self.loop_iterations += 1
        try:
            message = self._inbox.get(timeout=timeout)
        except queue.Empty:
            message = None
        while message is not None:
            self._handle(message)
            try:
                message = self._inbox.get_nowait()
            except queue.Empty:
                message = None
        self._tick_idle()
        if self.publisher is not None:
            self.publisher.pump()
            if self.publisher.heartbeat_due():
                self.publisher.heartbeat(len(self.slots))

    def stop(self) -> None:
        self.stop_event.set()

    def reopen(self, name: str) -> None:
        """Start device ``name`` again with a fresh driver (the service's reconnect).

        Construction errors propagate; the caller retries later with backoff.
        """
        slot = self.slots[name]
        if slot.thread is not None and slot.thread.is_alive():
            return
        if slot.driver is not None:
            slot.driver.close()
        slot.driver = self.driver_factory(slot.uri)
        # a new session has its own time base: end what the old one left open
        self._dispatch(name, slot, slot.pipeline.flush())
        slot.pipeline = Pipeline(self.options)
        slot.last_frame_t = None
        slot.state = "starting"
        self._start_reader(name, slot)

    def drop(self, name: str, error: str) -> None:
        """Stop reading device ``name`` and report it lost (e.g. it went silent)."""
        slot = self.slots[name]
        slot.stop.set()
        if slot.thread is not None:
            slot.thread.join(timeout=1.0)
        self._dispatch(name, slot, slot.pipeline.flush())
        if slot.driver is not None:
            slot.driver.close()
        self._set_state(name, slot, "lost", error)

    def _start_reader(self, name: str, slot: DeviceSlot) -> None:
        assert slot.driver is not None
        slot.stop = threading.Event()
        slot.thread = threading.Thread(
            target=self._reader, args=(name, slot.driver, slot.stop), daemon=True, name=f"fwd-{name}"
        )
        slot.thread.start()

    def shutdown(self) -> None:
        """Stop readers, end open performances, tell subscribers the devices closed."""
        self.stop_event.set()
        for slot in self.slots.values():
            if slot.thread is not None:
                slot.thread.join(timeout=1.0)
        while not self._inbox.empty():
            self._handle(self._inbox.get_nowait())
        for name, slot in self.slots.items():
            self._dispatch(name, slot, slot.pipeline.flush())
            if slot.driver is not None:
                slot.driver.close()
            if slot.state not in ("closed", "failed", "lost"):
                self._set_state(name, slot, "closed")

    # -- reader threads ----------------------------------------------------------------
    def _reader(self, name: str, driver: Driver, stop: threading.Event) -> None:
        try:
            driver.open()
            self._inbox.put(_DeviceMessage(name, state="open"))
            while not self.stop_event.is_set() and not stop.is_set():
                frame = driver.read(0.1)
                if frame is not None:
                    self._inbox.put(_DeviceMessage(name, frame))
                elif driver.exhausted:
                    self._inbox.put(_DeviceMessage(name, state="closed"))
                    return
        except DeviceGone as exc:
            self._inbox.put(_DeviceMessage(name, state="lost", error=str(exc)))
        except FwdError as exc:
            self._inbox.put(_DeviceMessage(name, state="failed", error=str(exc)))
        except OSError as exc:
            self._inbox.put(_DeviceMessage(name, state="lost", error=f"{driver.uri.text}: {exc}"))
        except Exception as exc:  # a driver bug must not leave the device silently dead
            log.exception("%s: reader failed", name)
            self._inbox.put(_DeviceMessage(name, state="failed", error=f"{type(exc).__name__}: {exc}"))

    # -- main thread -------------------------------------------------------------------
    def _handle(self, message: _DeviceMessage) -> None:
        slot = self.slots[message.device]
        if message.frame is None:
            self._set_state(message.device, slot, message.state, message.error)
            return
        self.frames += 1
        slot.last_frame_t = message.frame.t
        slot.last_frame_host = self.clock()
        step = slot.pipeline.feed(message.frame)
        self._dispatch(message.device, slot, step, message.frame.t)

    def _tick_idle(self) -> None:
        now = self.clock()
        for name, slot in self.slots.items():
            if slot.last_frame_t is not None:
                stream_now = slot.last_frame_t + (now - slot.last_frame_host)
                self._dispatch(name, slot, slot.pipeline.tick(stream_now))

    def _dispatch(self, name: str, slot: DeviceSlot, step: Step, t: float | None = None) -> None:
        own = slot.driver.device_id if slot.driver is not None else name
        # one driver may carry several devices (TUIO sources on one socket): each keeps its
        # own topic; the driver's own device is published under the slot's unique name
        label = {own: name}
        by_device: dict[str, list] = {}
        for touch_event in step.touch_events:
            by_device.setdefault(touch_event.device, []).append(touch_event)
        for device, events in by_device.items():
            t_contacts = t if t is not None else events[-1].contact.t
            self._emit("contact", label.get(device, device), wire.contact_body(t_contacts, events))
        for event in step.segment_events:
            perf = event.performance
            device = label.get(perf.device, perf.device or name)
            if event.kind in ("footprint", "footprint_final") and event.footprint is not None:
                final = event.kind == "footprint_final"
                self._emit("footprint", device, wire.footprint_body(perf, event.footprint, final))
            elif event.kind == "merge" and event.footprint is not None and not event.final:
                self._emit("footprint", device, wire.footprint_body(perf, event.footprint, False))
            elif event.kind in ("begin", "update"):
                self._emit("performance", device, wire.performance_body(perf, event.kind))
            elif event.kind == "end":
                self._end_performance(device, perf)
            elif event.kind == "discard":
                body = wire.performance_body(perf, "end")
                body["discarded"] = event.reason
                self._emit("performance", device, body)

    def _end_performance(self, name: str, perf: Performance) -> None:
        self.performances += 1
        if self.on_performance is not None:
            try:
                self.on_performance(perf)
            except FwdError as exc:
                log.warning("%s: analysis of performance %d failed: %s", name, perf.index, exc)
            except Exception:  # a bug in one analysis must not stop the table's service
                log.exception("%s: analysis of performance %d crashed", name, perf.index)
        self._emit("performance", name, wire.performance_body(perf, "end"))
        analysis = perf.analysis
        if "type" in analysis:
            self._emit("class", name, {"t": perf.t_end, "performance": perf.index, "type": analysis["type"],
                                       "probabilities": analysis.get("probabilities", {})})
        if "path" in analysis:
            self._emit("path", name, {"t": perf.t_end, "performance": perf.index, **analysis["path"]})
        if "animation_clip" in analysis:
            self._emit("animation", name, {"t": perf.t_end, "performance": perf.index, "format": "fwd-clip-json",
                                           "clip": analysis["animation_clip"]})

    def _set_state(self, name: str, slot: DeviceSlot, state: str, error: str = "") -> None:
        slot.state = state
        driver = slot.driver
        if driver is not None and state == "open":
            slot.info = driver.info
            slot.pipeline.set_area(slot.info.width_mm, slot.info.height_mm)
        info = slot.info or DeviceInfo(name=name, uri=slot.uri)
        stats = driver.stats.to_json() if driver is not None else {}
        if error:
            log.error("%s: %s", name, error)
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
