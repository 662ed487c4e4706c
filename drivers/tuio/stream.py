"""The live state of one TUIO source: sessions, alive lists and their contacts."""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwd.drivers.tuio.geometry import NO_SHAPE, Ellipse, TableGeometry
from fwd.drivers.tuio.protocol import FrameUpdate, Profile, Sample
from fwd.drivers.tuio.timing import FrameOrder, SenderClock
from fwd.model import Contact, Frame

NAN = math.nan
#: a source's first contact id, as the tracker numbers touches: the contacts of a single
#: source then carry their touch's id already, and the tracker takes them as its samples
#: without a copy
FIRST_CONTACT_ID = 1


@dataclass(slots=True)
class Placement:
    """A sample converted to table millimetres."""

    x: float
    y: float
    shape: Ellipse
    pressure: float
    hover: bool


@dataclass(slots=True)
class Session:
    """One TUIO session id while it is alive; ``contact_id`` is fwd's id for its touch."""

    contact_id: int
    cursor: Placement | None = None
    blob: Placement | None = None
    #: a cursor's blob only shapes it: once the cursor left, the blob must not revive it
    retired: bool = False

    def contact(self, t: float) -> Contact | None:
        spot = self.cursor or self.blob
        if self.retired or spot is None or spot.hover:
            return None
        shape = self.blob.shape if self.blob is not None else spot.shape
        return Contact(
            self.contact_id, t, spot.x, spot.y, shape.major, shape.minor, shape.angle,
            spot.pressure,
        )


class SourceStream:
    def __init__(self, device: str, geometry: TableGeometry, restart_silence: float) -> None:
        self.device = device
        self.geometry = geometry
        self.order = FrameOrder(restart_silence)
        self.clock = SenderClock()
        self.last_seen = -math.inf
        self._last_t = -math.inf
        self._alive: dict[Profile, frozenset[int]] = {"cursor": frozenset(), "blob": frozenset()}
        self._alive_ids: dict[Profile, list[int]] = {}  # the alive lists as last received
        self._sessions: dict[int, Session] = {}
        self._next_contact_id = FIRST_CONTACT_ID
        self._last_frame_empty = True
        self.frames = 0

    @property
    def has_contacts(self) -> bool:
        return not self._last_frame_empty

    def apply(self, t: float, update: FrameUpdate) -> Frame | None:
        """Apply one accepted frame; the frame to emit, or None if nothing is to be said."""
        if update.alive:
            self._take_alive(update.alive)
        for profile, samples in update.samples.items():
            if samples:  # a cursor frame sets no blob, and the other way round
                self._take_samples(profile, samples)
        frame_t = self._frame_time(t, update.device_time)
        contacts = [c for s in self._sessions.values() if (c := s.contact(frame_t)) is not None]
        if not contacts and self._last_frame_empty:
            return None  # nothing was down and nothing is: no frame (no phantom devices)
        self._last_frame_empty = not contacts
        self._last_t = frame_t
        self.frames += 1
        # already in contact id order: sessions are kept in creation order, ids ascend with it
        return Frame(frame_t, self.device, tuple(contacts))

    def release(self, t: float) -> Frame:
        """The sender went silent: every contact is up now."""
        self._reset_sessions()
        self._last_frame_empty = True
        self._last_t = max(t, self._last_t)
        self.frames += 1
        return Frame(self._last_t, self.device, ())

    def restart(self) -> None:
        """The sender restarted: its old sessions are gone, its clock is new."""
        self._reset_sessions()
        self.clock.reset()

    # -- internals ----------------------------------------------------------------------
    def _reset_sessions(self) -> None:
        self._sessions.clear()
        self._alive = {"cursor": frozenset(), "blob": frozenset()}
        self._alive_ids.clear()

    def _take_alive(self, alive: dict[Profile, list[int]]) -> None:
        """New alive lists; sessions they no longer hold end. A list the same as the last
        one (a sender says alive every frame) changes nothing: the sessions already agree
        with it, as only sessions it holds were given samples since."""
        changed = False
        for profile, ids in alive.items():
            if ids != self._alive_ids.get(profile):
                self._alive_ids[profile] = ids
                self._alive[profile] = frozenset(ids)
                changed = True
        if changed:
            self._drop_dead_sessions()

    def _drop_dead_sessions(self) -> None:
        cursors, blobs = self._alive["cursor"], self._alive["blob"]
        for session_id in [s for s in self._sessions if s not in cursors and s not in blobs]:
            del self._sessions[session_id]
        for session_id, session in self._sessions.items():
            if session.cursor is not None and session_id not in cursors:
                session.cursor = None
                session.retired = True
            if session.blob is not None and session_id not in blobs:
                session.blob = None

    def _take_samples(self, profile: Profile, samples: dict[int, Sample]) -> None:
        alive, sessions, place = self._alive[profile], self._sessions, self._place
        cursor = profile == "cursor"
        for session_id, sample in samples.items():
            if session_id not in alive:
                continue  # a set for a session its alive list does not hold is stale
            session = sessions.get(session_id)
            if session is None:
                session = sessions[session_id] = Session(self._next_contact_id)
                self._next_contact_id += 1
            if cursor:
                session.cursor = place(sample, session.cursor)
            else:
                session.blob = place(sample, session.blob)

    def _place(self, sample: Sample, placement: Placement | None) -> Placement:
        """``sample`` in mm, written over the session's last ``placement`` when it has one:
        only its session holds a placement, and a contact copies what it needs of it."""
        x, y = self.geometry.point(sample.x, sample.y)
        box_width, radius = sample.box_width, sample.radius
        if box_width != box_width and radius != radius:  # both NaN: a bare cursor, the usual sample
            shape = NO_SHAPE
        elif math.isfinite(box_width):
            shape = self.geometry.box(box_width, sample.box_height, sample.box_angle)
        elif math.isfinite(radius):
            shape = self.geometry.circle(radius)
        else:
            shape = NO_SHAPE
        if placement is None:
            return Placement(x, y, shape, sample.pressure, sample.hover)
        placement.x, placement.y, placement.shape = x, y, shape
        placement.pressure, placement.hover = sample.pressure, sample.hover
        return placement

    def _frame_time(self, t: float, sender_time: float | None) -> float:
        frame_t = t if sender_time is None else min(t, self.clock.map(sender_time, t))
        return max(frame_t, self._last_t)
