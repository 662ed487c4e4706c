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


class SourceStream:
    # slots: a steady reader (steady.py) reads and writes them in place, by their offsets
    __slots__ = ("device", "frames_device", "geometry", "order", "clock", "last_seen", "_last_t", "_alive",
                 "_alive_ids", "_sessions", "_next_contact_id", "has_contacts", "frames", "steady")

    def __init__(self, device: str, geometry: TableGeometry, restart_silence: float) -> None:
        #: the source's device id, unique among the decoder's sources
        self.device = device
        #: the device its frames carry: its id, unless the decoder's user named it otherwise
        self.frames_device = device
        self.geometry = geometry
        self.order = FrameOrder(restart_silence)
        self.clock = SenderClock()
        self.last_seen = -math.inf
        self._last_t = -math.inf
        self._alive: dict[Profile, frozenset[int]] = {"cursor": frozenset(), "blob": frozenset()}
        self._alive_ids: dict[Profile, list[int]] = {}  # the alive lists as last received
        self._sessions: dict[int, Session] = {}
        self._next_contact_id = FIRST_CONTACT_ID
        #: the last frame said had contacts (a source with none has nothing to release)
        self.has_contacts = False
        self.frames = 0
        #: what reads this source's steady frames in its stead (drivers/tuio/steady.py), while
        #: nothing but this stream's placements' positions changes; any other change ends it
        self.steady: object | None = None

    def apply(self, t: float, update: FrameUpdate) -> Frame | None:
        """Apply one accepted frame; the frame to emit, or None if nothing is to be said.

        Every frame of the source passes here, so its steps are written out in this one
        function rather than in helpers of their own: new alive lists, the samples, the
        contacts."""
        self.steady = None
        sessions = self._sessions
        # New alive lists; sessions they no longer hold end. A list the same as the last one
        # (a sender says alive every frame) changes nothing: the sessions already agree with
        # it, as only sessions it holds were given samples since.
        if update.alive:
            changed = False
            alive_ids = self._alive_ids
            for profile, ids in update.alive.items():
                if ids != alive_ids.get(profile):
                    alive_ids[profile] = ids
                    self._alive[profile] = frozenset(ids)
                    changed = True
            if changed:
                self._drop_dead_sessions()
        # Each sample in mm, written over its session's last placement when it has one: only
        # its session holds a placement, and a contact copies what it needs of it.
        geometry = self.geometry
        for profile, samples in update.samples.items():
            if not samples:
                continue  # a cursor frame sets no blob, and the other way round
            alive = self._alive[profile]
            cursor = profile == "cursor"
            flip_x, flip_y, width, height = geometry.flip_x, geometry.flip_y, geometry.width_mm, geometry.height_mm
            for session_id, sample in samples.items():
                if session_id not in alive:
                    continue  # a set for a session its alive list does not hold is stale
                session = sessions.get(session_id)
                if session is None:
                    session = sessions[session_id] = Session(self._next_contact_id)
                    self._next_contact_id += 1
                # the normalised point (in 0..1 already) in mm, flipped as the table asks
                x = (1.0 - sample.x if flip_x else sample.x) * width
                y = (1.0 - sample.y if flip_y else sample.y) * height
                if sample.box_width != sample.box_width and sample.radius != sample.radius:
                    shape = NO_SHAPE  # both NaN: a bare cursor, the usual sample
                else:
                    shape = self._shape(sample)
                placement = session.cursor if cursor else session.blob
                if placement is None:
                    placement = Placement(x, y, shape, sample.pressure, sample.hover)
                    if cursor:
                        session.cursor = placement
                    else:
                        session.blob = placement
                else:
                    placement.x, placement.y, placement.shape = x, y, shape
                    placement.pressure, placement.hover = sample.pressure, sample.hover
        sender_time = update.device_time
        frame_t = t if sender_time is None else min(t, self.clock.map(sender_time, t))
        if frame_t < self._last_t:
            frame_t = self._last_t  # never before the frame said last
        # The contact of every session that touches the table, in contact id order (sessions
        # are kept in creation order, and ids ascend with it). A session touches while its
        # cursor or, lacking one, its blob is there and not hovering; a cursor's blob shapes
        # it, and a retired cursor's blob does not bring it back.
        contacts = []
        for session in sessions.values():
            blob = session.blob
            spot = session.cursor or blob
            if session.retired or spot is None or spot.hover:
                continue
            shape = spot.shape if blob is None else blob.shape
            contacts.append(Contact(session.contact_id, frame_t, spot.x, spot.y, shape.major, shape.minor, shape.angle,
                                    spot.pressure))
        if not contacts and not self.has_contacts:
            return None  # nothing was down and nothing is: no frame (no phantom devices)
        self.has_contacts = bool(contacts)
        self._last_t = frame_t
        self.frames += 1
        return Frame(frame_t, self.frames_device, tuple(contacts))

    def release(self, t: float) -> Frame:
        """The sender went silent: every contact is up now."""
        self.steady = None
        self._reset_sessions()
        self.has_contacts = False
        self._last_t = max(t, self._last_t)
        self.frames += 1
        return Frame(self._last_t, self.frames_device, ())

    def restart(self) -> None:
        """The sender restarted: its old sessions are gone, its clock is new."""
        self.steady = None
        self._reset_sessions()
        self.clock.reset()

    def steady_plan(self, update: FrameUpdate) -> list[tuple[int, int, Placement]] | None:
        """After :meth:`apply` of ``update``, a cursor frame: if a frame that sets the same
        sessions again, in the same order, with nothing but new positions, makes this frame
        again with those positions (its contacts in session order, the frame at the
        stream's time), then for each contact (its sample's index in ``update``, the
        contact's id, its placement); None when it would make anything else."""
        sessions, samples = self._sessions, update.samples["cursor"]
        if update.samples["blob"] or update.device_time is not None or len(sessions) != len(samples):
            return None
        index = {session_id: k for k, session_id in enumerate(samples)}
        plan = []
        for session_id, session in sessions.items():
            k, spot = index.get(session_id), session.cursor
            if (k is None or spot is None or session.retired or session.blob is not None or spot.hover
                    or spot.shape is not NO_SHAPE or spot.pressure == spot.pressure):
                return None  # a session the frame does not set, or one with more than a point
            plan.append((k, session.contact_id, spot))
        return plan

    # -- internals ----------------------------------------------------------------------
    def _reset_sessions(self) -> None:
        self._sessions.clear()
        self._alive = {"cursor": frozenset(), "blob": frozenset()}
        self._alive_ids.clear()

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

    def _shape(self, sample: Sample) -> Ellipse:
        """The ellipse of a sample with a box (a blob, a TUIO 2.0 bnd) or a radius (a ptr)."""
        if math.isfinite(sample.box_width):
            return self.geometry.box(sample.box_width, sample.box_height, sample.box_angle)
        if math.isfinite(sample.radius):
            return self.geometry.circle(sample.radius)
        return NO_SHAPE
