"""TUIO datagrams to fwd frames: the pure decoder shared by the live driver and replay.

One frame per TUIO frame (bundle) per source; contacts leave only when their session
leaves ``alive`` / ``alv`` (or when the sender falls silent for ``release_timeout``).
Every ``(protocol, source)`` pair is its own device: ``tuio-<source>`` for TUIO 1.1 and
``tuio2-<source>`` for TUIO 2.0 (``default`` when a sender names no source).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

from fwd.drivers.decoding import MAX_CONTACTS
from fwd.drivers.tuio.geometry import TableGeometry
from fwd.drivers.tuio.layout import FrameLayout, learn
from fwd.drivers.tuio.osc import TuioDatagramError, parse_datagram
from fwd.drivers.tuio.protocol import FrameUpdate, Version, updates_from
from fwd.drivers.tuio.steady import AVAILABLE as STEADY_READERS
from fwd.drivers.tuio.steady import steady_reader
from fwd.drivers.tuio.stream import SourceStream
from fwd.errors import ParseError
from fwd.model import Frame

ErrorSink = Callable[[ParseError], None]

DEFAULT_RELEASE_TIMEOUT = 1.0
DEFAULT_SOURCE = "default"
#: sources tracked at once; idle ones are forgotten first when a new one appears
MAX_SOURCES = 64
#: frame layouts kept (drivers/tuio/layout.py); all are forgotten when one more comes
MAX_LAYOUTS = 16
_NOT_ID_CHARS = re.compile(r"[^A-Za-z0-9_-]+")
#: the counters that count input thrown away (the others count repairs and events)
DISCARDS = ("late_frames", "too_many_sources", "too_many_contacts", "filtered_sources", "out_of_range",
            "duplicate_ids", "ignored_profiles")


class TuioDecoder:
    """Implements :class:`fwd.drivers.decoding.RawDecoder` for TUIO 1.1 and 2.0 over OSC.

    ``counters`` counts what was dropped or repaired: ``late_frames``, ``restarts``,
    ``ignored_profiles``, ``duplicate_ids``, ``out_of_range``, ``timeout_releases``,
    ``filtered_sources``, ``too_many_contacts``, ``too_many_sources``, and
    ``malformed:<kind>`` for malformed datagrams or messages.
    Whole-datagram problems raise :class:`TuioDatagramError`; problems with single
    messages are counted and passed to ``on_error`` while the rest of the frame is used.
    ``accelerate=False`` reads steady frames in Python too (what the compiled reader is
    tested against).
    """

    def __init__(
        self,
        width_mm: float,
        height_mm: float,
        flip_x: bool = False,
        flip_y: bool = False,
        source_filter: str | None = None,
        release_timeout: float = DEFAULT_RELEASE_TIMEOUT,
        on_error: ErrorSink | None = None,
        accelerate: bool = True,
    ) -> None:
        try:  # seconds as a float, so that every comparison with it is a float's
            timeout = float(release_timeout) if isinstance(release_timeout, int | float) else math.nan
        except OverflowError:
            timeout = math.nan
        if not timeout > 0:
            raise ValueError(f"release_timeout must be positive seconds, got {release_timeout!r}")
        release_timeout = timeout
        self.geometry = TableGeometry(width_mm, height_mm, flip_x, flip_y)
        self.source_filter = source_filter
        self.release_timeout = release_timeout
        self.on_error = on_error
        self.counters: Counter[str] = Counter()
        self._streams: dict[tuple[str, str], SourceStream] = {}
        #: layouts of clean cursor frames read in full, by datagram length (one per source, mostly)
        self._layouts: dict[int, FrameLayout] = {}
        #: compiled readers of a steady source's frames (drivers/tuio/steady.py), by datagram length
        self._steady: dict[int, Any] = {}
        self._accelerate = accelerate and STEADY_READERS
        #: datagrams read by a layout instead of in full, and of those, by a steady reader
        self.layout_reads = 0
        self.steady_reads = 0
        #: no source with contacts was last seen before this (inf: none has contacts), so
        #: :meth:`tick` releases nothing while less than ``release_timeout`` has passed since
        self._oldest_seen = math.inf

    @property
    def implementation(self) -> str:
        """``compiled`` when a steady source's frames are read by the compiled reader, else ``python``."""
        return "compiled" if self._accelerate else "python"

    def discards(self) -> dict[str, int]:
        """What was thrown away, by reason (only the reasons that happened)."""
        return {key: self.counters[key] for key in DISCARDS if self.counters[key]}

    @property
    def devices(self) -> list[str]:
        """Ids of the devices that produced frames, in order of first appearance."""
        return [stream.device for stream in self._streams.values() if stream.frames]

    def rename(self, device: str, name: str) -> bool:
        """The frames of the source whose device is ``device`` carry ``name`` from now on
        (its id here stays ``device``); False when no source has that device."""
        for stream in self._streams.values():
            if stream.device == device:
                stream.frames_device = name
                return True
        return False

    def feed(self, t: float, data: bytes) -> list[Frame]:
        length = len(data)
        layout = self._layouts.get(length)
        update = None
        if layout is not None:
            steady = self._steady.get(length)
            if steady is not None and (frame := steady.read(data, t)) is not None:
                # a steady source's frame, read, judged and applied in one call
                self.layout_reads += 1
                self.steady_reads += 1
                if t < self._oldest_seen:  # seen now, as below: time may have gone back
                    self._oldest_seen = t
                frames = self.tick(t)
                frames.append(frame)
                return frames
            update = layout.read(data)
        if update is not None:  # laid out as a frame read in full: its changing values alone
            self.layout_reads += 1
            updates: Sequence[FrameUpdate] = (update,)
        else:
            layout = None  # read in full: no layout read it, so none is settled below
            updates = self._read_in_full(data)
        # released after the reading, which may refuse the whole datagram: a release made
        # first would be lost with it (the next tick makes it instead)
        frames = self.tick(t)
        # Each update applied to its source's stream. Every frame passes here, so the steps
        # are written out in this loop rather than in a function of their own.
        counters = self.counters
        for update in updates:
            # adding nothing to a count that is there changes nothing: a clean frame skips it
            if update.ignored or update.duplicate_ids or update.out_of_range or "out_of_range" not in counters:
                counters["ignored_profiles"] += update.ignored
                counters["duplicate_ids"] += update.duplicate_ids
                counters["out_of_range"] += update.out_of_range
            source = update.source or DEFAULT_SOURCE
            if self.source_filter is not None and not self._wanted(source, update.protocol):
                counters["filtered_sources"] += 1
                continue
            # the frame touches a profile fwd decodes
            decodable = bool(update.alive) or any(update.samples.values())
            key = (update.protocol, source)
            stream = self._streams.get(key)
            if stream is None:
                if not decodable:
                    continue  # e.g. a 2Dobj-only bundle: no device to create
                stream = self._new_stream(key)
                if stream is None:
                    counters["too_many_sources"] += 1
                    continue
            verdict = stream.order.judge(update.fseq, t)
            stream.last_seen = t
            if t < self._oldest_seen:  # the source may have contacts after this frame
                self._oldest_seen = t
            if verdict == "late":
                counters["late_frames"] += 1
                continue
            if verdict == "restart":
                counters["restarts"] += 1
                stream.restart()
            if not decodable:
                continue
            frame = stream.apply(t, update)
            if frame is None:
                continue
            if len(frame.contacts) > MAX_CONTACTS:
                counters["too_many_contacts"] += len(frame.contacts) - MAX_CONTACTS
                frame = Frame(frame.t, frame.device, frame.contacts[:MAX_CONTACTS])
            elif layout is not None and self._accelerate:
                self._settle(layout, stream, update)
            frames.append(frame)
        return frames

    def _settle(self, layout: FrameLayout, stream: SourceStream, update: FrameUpdate) -> None:
        """After ``stream`` applied ``update``, read by ``layout``: a compiled reader for the
        stream's next frames of that layout, if it is steady now (steady.py)."""
        reader = steady_reader(layout, stream, update, self.release_timeout, MAX_CONTACTS)
        if reader is None:
            self._steady.pop(layout.length, None)
        else:
            self._steady[layout.length] = reader

    def _read_in_full(self, data: bytes) -> list[FrameUpdate]:
        """Every message of ``data`` read and checked, its issues reported; its layout kept
        if it is a clean cursor frame."""
        try:
            datagram = parse_datagram(data)
            updates, issues = updates_from(datagram)
        except TuioDatagramError as error:
            self.counters[f"malformed:{error.kind}"] += 1
            raise
        layout = learn(data, datagram, updates, issues)
        if layout is not None:
            if len(self._layouts) >= MAX_LAYOUTS:
                self._layouts.clear()
                self._steady.clear()
            self._layouts[len(data)] = layout
            self._steady.pop(len(data), None)  # a reader of the layout it replaces
        for issue in issues:
            self._report(issue)
        return updates

    def tick(self, t: float) -> list[Frame]:
        if t - self._oldest_seen < self.release_timeout:
            return []  # every read asks, and mostly no source has been silent for long
        frames: list[Frame] = []
        oldest = math.inf
        for stream in self._streams.values():
            if stream.has_contacts:
                if t - stream.last_seen >= self.release_timeout:
                    self.counters["timeout_releases"] += 1
                    frames.append(stream.release(t))
                elif stream.last_seen < oldest:
                    oldest = stream.last_seen
        self._oldest_seen = oldest
        return frames

    def next_release(self) -> float:
        """The ``t`` from which :meth:`tick` releases a silent source's contacts; inf if none are down."""
        due = math.inf
        if self._oldest_seen == math.inf:
            return due
        for stream in self._streams.values():
            if stream.has_contacts and stream.last_seen + self.release_timeout < due:
                due = stream.last_seen + self.release_timeout
        return due

    # -- internals ----------------------------------------------------------------------
    def _new_stream(self, key: tuple[Version, str]) -> SourceStream | None:
        """The stream of a source seen first now; None when too many are down to make room."""
        if len(self._streams) >= MAX_SOURCES and not self._forget_an_idle_source():
            return None
        protocol, source = key
        stream = self._streams[key] = SourceStream(self._unique_device(protocol, source), self.geometry,
                                                   self.release_timeout)
        return stream

    def _forget_an_idle_source(self) -> bool:
        idle = [(s.last_seen, key) for key, s in self._streams.items() if not s.has_contacts]
        if not idle:
            return False
        del self._streams[min(idle)[1]]
        return True

    def _unique_device(self, protocol: str, source: str) -> str:
        """Distinct sources whose ids reduce to the same text get a numeric suffix."""
        base = device_id(protocol, source)
        taken = {s.device for s in self._streams.values()}
        name, number = base, 1
        while name in taken:
            number += 1
            name = f"{base}-{number}"
        return name

    def _wanted(self, source: str, protocol: str) -> bool:
        wanted = self.source_filter
        assert wanted is not None, "no filter: every source is wanted"
        name = re.split(r"[@:]", source, maxsplit=1)[0]
        return wanted in (source, name, device_id(protocol, source))

    def _report(self, error: TuioDatagramError) -> None:
        self.counters[f"malformed:{error.kind}"] += 1
        if self.on_error is not None:
            self.on_error(error)


def device_id(protocol: str, source: str) -> str:
    """``tuio-walk_sender-127-0-0-1`` for TUIO 1.1 source ``walk_sender@127.0.0.1``."""
    slug = _NOT_ID_CHARS.sub("-", source).strip("-") or DEFAULT_SOURCE
    return f"{protocol}-{slug}"
