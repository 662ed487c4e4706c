"""The pure pipeline per device: frames -> touch events -> segment events.

``Pipeline`` wires the tracker and segmenter; helpers here run it over a whole source for
batch commands (``fwd analyze``, training, tests).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.model import Frame, Performance, TouchEvent
from fwd.segment import SegmentEvent, Segmenter, SegmenterOptions
from fwd.tracker import RELEASE_TIMEOUT_S, Tracker


@dataclass(slots=True)
class Step:
    """What one frame (or tick) produced."""

    touch_events: list[TouchEvent] = field(default_factory=list)
    segment_events: list[SegmentEvent] = field(default_factory=list)


class Pipeline:
    """Tracker plus one segmenter per ``Frame.device`` (one driver may carry several
    devices, e.g. several TUIO sources on one socket: their performances stay apart).

    ``release_timeout`` is the tracker's last resort for a device that went silent; a
    pipeline that adopts a driver which releases its own contacts never uses it.

    ``numbers`` gives performance numbers; the daemon passes one source for its whole life,
    so a reopened device or a reload never reuses a number.
    """

    def __init__(
        self, options: SegmenterOptions | None = None, release_timeout: float | None = RELEASE_TIMEOUT_S,
        numbers: Callable[[], int] | None = None,
    ) -> None:
        self.options = options
        self.tracker = Tracker(release_timeout)
        self.segmenters: dict[str, Segmenter] = {}
        self.frames = 0
        self._numbers = numbers or itertools.count().__next__
        #: what next_tick says, until the tracker or a segmenter changes (None: to work out)
        self._next_tick: float | None = None

    def feed(self, frame: Frame) -> Step:
        return self.segment(frame, self.track(frame))

    def track(self, frame: Frame) -> list[TouchEvent]:
        """The first half of :meth:`feed`: the frame's touch events, for a caller that
        publishes them before the segmenter's half (:meth:`segment`) has run."""
        self.frames += 1
        self._next_tick = None
        return self.tracker.feed(frame)

    def segment(self, frame: Frame, touch_events: list[TouchEvent]) -> Step:
        """The second half of :meth:`feed`: ``frame``'s touch events (from :meth:`track`)
        through its device's segmenter."""
        segmenter = self._segmenter(frame.device)
        self._next_tick = None
        step = Step(touch_events, segmenter.tick(frame.t))
        said = segmenter.feed_all(touch_events)  # a frame's events are its device's
        if said:
            step.segment_events += said
        return step

    def tick(self, t: float) -> Step:
        self._next_tick = None
        step = Step(self.tracker.tick(t))
        if step.touch_events:
            self._segment(step)
        for segmenter in self.segmenters.values():
            if segmenter.under_way:  # only an open performance can end by time passing
                step.segment_events += segmenter.tick(t)
        return step

    def next_tick(self) -> float:
        """The stream time from which :meth:`tick` can decide something (a silent device's
        touches released, an idle performance ended); inf while time alone can end nothing.
        Kept until the pipeline is next fed, ticked or changed: the work loop asks twice a pass."""
        due = self._next_tick
        if due is None:
            due = self.tracker.next_release()
            for segmenter in self.segmenters.values():
                if segmenter.under_way:
                    due = min(due, segmenter.next_end())
            self._next_tick = due
        return due

    def flush(self) -> Step:
        """End of stream (or end on request): release touches, end performances."""
        self._next_tick = None
        step = Step(self.tracker.flush())
        self._segment(step)
        for segmenter in self.segmenters.values():
            step.segment_events += segmenter.flush()
        return step

    def adopt(self, driver: Driver) -> None:
        """Take what an open driver knows: its active area, and whether it ends its own
        contacts (then the tracker never times them out: one owner per release)."""
        self.set_area(driver.info.width_mm, driver.info.height_mm)
        self.tracker.release_timeout = release_timeout_for(driver)
        self._next_tick = None

    def set_area(self, width_mm: float, height_mm: float) -> None:
        """The device's active area, so contacts far outside it are excluded (if unset)."""
        options = self.options or SegmenterOptions()
        if options.area_mm is None and math.isfinite(width_mm) and math.isfinite(height_mm):
            self.options = replace(options, area_mm=(width_mm, height_mm))
            for segmenter in self.segmenters.values():
                segmenter.options = self.options

    def _segment(self, step: Step) -> None:
        """A tick's or flush's touch events (of any devices) to their devices' segmenters."""
        said = step.segment_events
        for event in step.touch_events:
            said += self._segmenter(event.device).feed(event)

    def _segmenter(self, device: str) -> Segmenter:
        segmenter = self.segmenters.get(device)
        if segmenter is None:
            segmenter = self.segmenters[device] = Segmenter(self.options, device)
            segmenter.share_index(self)
        return segmenter

    @property
    def idle(self) -> bool:
        """No touch down and no performance open on any of its devices."""
        return self.tracker.live_count == 0 and not any(s.under_way for s in self.segmenters.values())

    def next_index(self) -> int:
        """Performance numbers unique across this pipeline's devices."""
        return self._numbers()

    @property
    def excluded(self) -> dict[str, int]:
        total: dict[str, int] = {}
        for segmenter in self.segmenters.values():
            for key, value in segmenter.excluded.items():
                total[key] = total.get(key, 0) + value
        return total


def release_timeout_for(driver: Driver) -> float | None:
    """The tracker's release timeout for frames of ``driver``: none if it ends its own contacts."""
    return None if driver.releases_contacts else RELEASE_TIMEOUT_S


def ended_performances(step: Step) -> list[Performance]:
    return [e.performance for e in step.segment_events if e.kind == "end"]


def finished_performances(step: Step) -> list[Performance]:
    """Every performance the step finished: ended, or discarded (``Performance.discarded``
    says why), in the order they finished: as many as began."""
    return [e.performance for e in step.segment_events if e.kind in ("end", "discard")]


def performances_from_driver(driver: Driver, options: SegmenterOptions | None = None) -> list[Performance]:
    """Run a finite source to its end; the performances in the order they ended."""
    pipeline = Pipeline(options)
    ended: list[Performance] = []
    with driver:
        pipeline.adopt(driver)
        while (frame := driver.read(None)) is not None:
            ended += ended_performances(pipeline.feed(frame))
    ended += ended_performances(pipeline.flush())
    return sorted(ended, key=lambda p: p.t_begin)


def performances_from_source(uri: str, options: SegmenterOptions | None = None, **segmenter_options: float) -> list[Performance]:
    """``performances_from_source("replay:walk.fwdrec")`` — every performance in a source."""
    if options is None and segmenter_options:
        options = SegmenterOptions(**segmenter_options)
    return performances_from_driver(open_driver(uri), options)
