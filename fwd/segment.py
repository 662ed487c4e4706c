"""The online segmenter: touch events -> footprints and performances.

Rules from the paper: a footprint is a touch's first point of contact; two consecutive
touches whose overlap in time is at least 50% of the duration of either are one footprint
at the midpoint of their first points (Appendix A, Figure 15); a performance ends after an
idle gap with no contact. Palm contacts, contacts outside the active area, third fingers
of one hand and bounces are excluded and counted; hands far apart are separate performers.

It is a state machine: ``feed(event) -> [SegmentEvent]``, ``tick(t)``, ``flush()``; output
is the same whether events arrive one by one or all at once.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Literal

from fwd.model import Footprint, Performance, Touch, TouchEvent

MERGE_OVERLAP = 0.5  # the paper's 50% rule
SegmentEventKind = Literal[
    "begin", "footprint", "merge", "footprint_final", "update", "end", "discard", "excluded"
]


@dataclass(frozen=True, slots=True)
class SegmentEvent:
    """``footprint`` is provisional (a touch just landed); ``merge`` may be provisional
    (``final`` False) while both touches are still down; ``footprint_final`` is decided."""

    kind: SegmentEventKind
    performance: Performance
    footprint: Footprint | None = None
    final: bool = True
    reason: str = ""


@dataclass(frozen=True, slots=True)
class SegmenterOptions:
    idle_gap: float = 0.8  # seconds without contact that end a performance
    merge_overlap: float = MERGE_OVERLAP
    hand_radius_mm: float = 200.0  # farther than this from a performer: another performer
    min_touch_s: float = 0.02  # shorter touches are bounces ("stray")
    max_fingers: int = 2  # index and middle finger
    min_footprints: int = 2  # fewer at the end: a stray tap, discarded and counted
    area_mm: tuple[float, float] | None = None  # (width, height) of the active area
    area_margin_mm: float = 10.0


def overlaps_enough(a_down: float, a_up: float, b_down: float, b_up: float, fraction: float = MERGE_OVERLAP) -> bool:
    """The paper's double-stance rule, the one definition every stage uses: two contacts
    are one footprint when they overlap in time by at least ``fraction`` of the duration
    of either (so of the shorter one). The overlap must be positive: a contact of zero
    duration, or two that only meet end to start, never merge. ``b_up`` may be infinite
    for a contact still down: the answer then holds however long it stays."""
    overlap = min(a_up, b_up) - max(a_down, b_down)
    if not overlap > 0.0:
        return False
    return overlap >= fraction * min(a_up - a_down, b_up - b_down)


def should_merge(a: Touch, b: Touch, ratio: float = MERGE_OVERLAP) -> bool:
    """:func:`overlaps_enough` for two lifted touches."""
    return overlaps_enough(a.t_down, a.t_up, b.t_down, b.t_up, ratio)


def merge_pair(a: Footprint, b: Footprint) -> Footprint:
    """Two footprints as one, at the midpoint of their first points of contact."""
    return Footprint(
        x=(a.x + b.x) / 2,
        y=(a.y + b.y) / 2,
        t_down=min(a.t_down, b.t_down),
        t_up=max(a.t_up, b.t_up),
        touches=tuple(a.touches) + tuple(b.touches),
        merged=True,
    )


def merged_footprint(a: Touch, b: Touch) -> Footprint:
    return merge_pair(single_footprint(a), single_footprint(b))


def single_footprint(a: Touch) -> Footprint:
    p = a.footprint
    return Footprint(p.x, p.y, a.t_down, a.t_up, (a.id,), False)


@dataclass(slots=True)
class _Performer:
    performance: Performance
    live: dict[int, Touch] = field(default_factory=dict)
    pending: list[Touch] = field(default_factory=list)  # unresolved, in t_down order
    anchor: tuple[float, float] = (0.0, 0.0)
    last_activity: float = 0.0
    provisional_merges: set[tuple[int, int]] = field(default_factory=set)
    #: when its provisional merges were last looked for: asked again at that time with the
    #: same touches down and pending (every move of a frame), the answer is the same
    merges_checked: float = -math.inf


class Segmenter:
    def __init__(self, options: SegmenterOptions | None = None, device: str = "") -> None:
        self.options = options or SegmenterOptions()
        self.device = device
        self._performers: list[_Performer] = []
        self._touch_owner: dict[int, _Performer | None] = {}
        self._next_index = 0
        self._index_source: Callable[[], int] | None = None
        self.excluded: Counter[str] = Counter()
        self.performances_ended = 0
        #: the latest time no performer was idle long enough to end: until a touch lifts, a
        #: performer can only become idle by time passing beyond it
        self._idle_checked = -math.inf

    # -- public ------------------------------------------------------------------------
    def feed(self, event: TouchEvent) -> list[SegmentEvent]:
        return self.feed_all((event,))

    def feed_all(self, events: Iterable[TouchEvent]) -> list[SegmentEvent]:
        """Each event in turn (a frame's at once), what they decide joined. A move, the usual
        event, is handled here: a frame's moves come ten at a time at the frame's rate, and
        a call each would cost more than its work."""
        out: list[SegmentEvent] = []
        owners = self._touch_owner
        for event in events:
            contact = event.contact
            t = contact.t
            # every event of a frame but the first finds the frame's time checked already
            if t > self._idle_checked and self._performers:
                said = self._end_idle(t)
                if said:
                    out += said
            kind = event.kind
            if kind == "move":
                performer = owners.get(contact.id)
                if performer is None:
                    continue
                performer.last_activity = t
                if len(performer.pending) < 2 or performer.merges_checked == t:
                    continue  # no pair of touches to merge, or none that was not merged at t already
                performer.merges_checked = t
                said = self._provisional_merges(performer, t)
            elif kind == "down":
                said = self._on_down(event)
            else:
                said = self._on_up(event)
            if said:
                out += said
        return out

    def tick(self, t: float) -> list[SegmentEvent]:
        """Time has passed: end performances idle for ``idle_gap``."""
        return self._end_idle(t)

    def next_end(self) -> float:
        """The time from which :meth:`tick` ends an idle performance; inf while none can end
        by time alone (every performer has a touch down)."""
        gap = self.options.idle_gap
        due = math.inf
        for performer in self._performers:
            if not performer.live:
                due = min(due, performer.last_activity + gap)
        return due

    def flush(self) -> list[SegmentEvent]:
        """End every performance now (end of stream, or on request)."""
        out: list[SegmentEvent] = []
        for performer in list(self._performers):
            out += self._end(performer)
        return out

    def share_index(self, owner: object) -> None:
        """Number performances from ``owner.next_index()`` (unique across segmenters)."""
        self._index_source = owner.next_index  # type: ignore[attr-defined]

    @property
    def under_way(self) -> bool:
        """A performance is open (it has begun and not ended)."""
        return bool(self._performers)

    @property
    def active_performances(self) -> list[Performance]:
        return [p.performance for p in self._performers]

    # -- events ------------------------------------------------------------------------
    def _on_down(self, event: TouchEvent) -> list[SegmentEvent]:
        touch = event.touch or Touch(event.contact.id, event.device, [event.contact])
        first = touch.footprint
        performer = self._nearest_performer(first.x, first.y)
        reason = self._exclusion_at_down(touch, performer)
        if reason:
            return self._exclude(touch, performer, reason)
        out: list[SegmentEvent] = []
        if performer is None:
            performer = self._begin(first.t, event.device)
            out.append(SegmentEvent("begin", performer.performance))
        self._touch_owner[touch.id] = performer
        performer.live[touch.id] = touch
        performer.pending.append(touch)
        performer.merges_checked = -math.inf  # a new pair to look at
        performer.performance.touches.append(touch)
        performer.anchor = (first.x, first.y)
        performer.last_activity = first.t
        landed = Footprint(first.x, first.y, first.t, math.nan, (touch.id,), False)
        out.append(SegmentEvent("footprint", performer.performance, landed, final=False))
        return out

    def _on_up(self, event: TouchEvent) -> list[SegmentEvent]:
        tid = event.contact.id
        if tid not in self._touch_owner:
            return []
        # a performer may be left with no touch down: idle from then on, whatever was checked
        self._idle_checked = -math.inf
        performer = self._touch_owner.pop(tid)
        if performer is None:
            return []  # an excluded touch ended
        touch = performer.live.pop(tid)
        performer.merges_checked = -math.inf  # a lifted touch merges no more provisionally
        performer.last_activity = event.contact.t
        performer.performance.t_end = max(performer.performance.t_end, touch.t_up)
        late_reason = self._exclusion_at_up(touch)
        if late_reason:
            performer.pending.remove(touch)
            return self._exclude(touch, performer, late_reason, attach=False)
        return self._resolve(performer)

    # -- merging -----------------------------------------------------------------------
    def _resolve(self, performer: _Performer) -> list[SegmentEvent]:
        """Decide footprints from the front of the pending queue as far as data allows."""
        out: list[SegmentEvent] = []
        ratio = self.options.merge_overlap
        pending = performer.pending
        while pending:
            a = pending[0]
            if a.id in performer.live:
                break
            b = pending[1] if len(pending) > 1 else None
            if b is None or b.t_down >= a.t_up:
                out += self._emit(performer, single_footprint(a))
                pending.pop(0)
                continue
            if b.id in performer.live:
                break  # decided by b's duration; the merged footprint's t_up needs b's lift too
            if should_merge(a, b, ratio):
                out += self._emit(performer, merged_footprint(a, b))
                del pending[:2]
            else:
                out += self._emit(performer, single_footprint(a))
                pending.pop(0)
        return out

    def _provisional_merges(self, performer: _Performer, now: float) -> list[SegmentEvent]:
        out: list[SegmentEvent] = []
        pending = performer.pending
        for a, b in zip(pending, pending[1:]):
            key = (a.id, b.id)
            if key in performer.provisional_merges or a.id not in performer.live:
                continue
            if b.id not in performer.live:
                continue
            # provisional: the merge holds if the earlier touch lifts now, however long the
            # later one stays down
            if overlaps_enough(a.t_down, now, b.t_down, math.inf, self.options.merge_overlap):
                performer.provisional_merges.add(key)
                fp = merged_footprint(a, b)
                out.append(SegmentEvent("merge", performer.performance, fp, final=False))
        return out

    def _emit(self, performer: _Performer, footprint: Footprint) -> list[SegmentEvent]:
        perf = performer.performance
        perf.footprints.append(footprint)
        out = []
        if footprint.merged:
            out.append(SegmentEvent("merge", perf, footprint, final=True))
        out.append(SegmentEvent("footprint_final", perf, footprint))
        out.append(SegmentEvent("update", perf))
        return out

    # -- performers --------------------------------------------------------------------
    def _begin(self, t: float, device: str) -> _Performer:
        if self._index_source is not None:
            index = self._index_source()
        else:
            index, self._next_index = self._next_index, self._next_index + 1
        perf = Performance(index=index, device=device or self.device, t_begin=t, t_end=t)
        performer = _Performer(perf, last_activity=t)
        self._performers.append(performer)
        return performer

    def _end_idle(self, t: float) -> list[SegmentEvent]:
        if t <= self._idle_checked:
            return []  # asked again at the same time (every event of a frame): nothing new can be idle
        self._idle_checked = t
        gap = self.options.idle_gap
        out: list[SegmentEvent] = []
        # ending one performer changes no other's state: the idle ones can be picked first
        for performer in [p for p in self._performers if not p.live and t - p.last_activity >= gap]:
            out += self._end(performer)
        return out

    def _end(self, performer: _Performer) -> list[SegmentEvent]:
        for touch in list(performer.live.values()):
            self._touch_owner.pop(touch.id, None)
        performer.live.clear()  # ended on request: touches still down count as they are
        out = self._resolve(performer)
        perf = performer.performance
        perf.t_end = max([perf.t_begin] + [t.t_up for t in perf.touches if not t.excluded])
        self._performers.remove(performer)
        if len(perf.footprints) < self.options.min_footprints:
            accepted = sum(1 for t in perf.touches if not t.excluded)
            self.excluded["stray"] += accepted
            perf.discarded = "stray"
            out.append(SegmentEvent("discard", perf, reason="stray"))
            return out
        self.performances_ended += 1
        out.append(SegmentEvent("end", perf))
        return out

    def _nearest_performer(self, x: float, y: float) -> _Performer | None:
        best, best_d = None, self.options.hand_radius_mm
        for performer in self._performers:
            d = math.hypot(x - performer.anchor[0], y - performer.anchor[1])
            if d <= best_d:
                best, best_d = performer, d
        return best

    # -- exclusion ---------------------------------------------------------------------
    def _exclusion_at_down(self, touch: Touch, performer: _Performer | None) -> str:
        first = touch.footprint
        if not first.confidence:
            return "palm"
        if first.kind != "finger":
            return first.kind
        area = self.options.area_mm
        margin = self.options.area_margin_mm
        if area is not None and not (
            -margin <= first.x <= area[0] + margin and -margin <= first.y <= area[1] + margin
        ):
            return "outside"
        if performer is not None and len(performer.live) >= self.options.max_fingers:
            return "extra_finger"
        return ""

    def _exclusion_at_up(self, touch: Touch) -> str:
        if any(not s.confidence for s in touch.samples):
            return "palm"
        if touch.duration < self.options.min_touch_s:
            return "stray"
        return ""

    def _exclude(
        self, touch: Touch, performer: _Performer | None, reason: str, attach: bool = True
    ) -> list[SegmentEvent]:
        touch.excluded = reason
        self.excluded[reason] += 1
        if attach:
            self._touch_owner[touch.id] = None
        if performer is None:
            return []
        perf = performer.performance
        perf.excluded[reason] = perf.excluded.get(reason, 0) + 1
        if attach:
            perf.touches.append(touch)
        return [SegmentEvent("excluded", perf, reason=reason)] + (
            [] if attach else self._resolve(performer)
        )


def segment_touches(touches: list[Touch], options: SegmenterOptions | None = None) -> list[Performance]:
    """Batch form: the performances the online segmenter yields for whole, finished touches.

    Replays the touches as the event stream a tracker would have produced, growing fresh
    Touch objects sample by sample, so batch and online results agree by construction.
    """
    order = {"up": 0, "down": 1, "move": 2}
    timeline: list[tuple[float, int, int, int]] = []  # (t, order, touch index, sample index)
    for ti, touch in enumerate(touches):
        for si, sample in enumerate(touch.samples):
            timeline.append((sample.t, order["down" if si == 0 else "move"], ti, si))
        timeline.append((touch.t_up, order["up"], ti, len(touch.samples) - 1))
    timeline.sort()
    growing = [Touch(t.id, t.device) for t in touches]
    events: list[TouchEvent] = []
    for _, kind_order, ti, si in timeline:
        kind = ("up", "down", "move")[kind_order]
        sample = touches[ti].samples[si]
        if kind != "up":
            growing[ti].samples.append(sample)
        events.append(TouchEvent(kind, sample, touches[ti].device, growing[ti]))
    return run_segmenter(events, options)


def run_segmenter(events: list[TouchEvent], options: SegmenterOptions | None = None) -> list[Performance]:
    segmenter = Segmenter(options)
    ended: list[Performance] = []
    for event in events:
        ended += [e.performance for e in segmenter.feed(event) if e.kind == "end"]
    ended += [e.performance for e in segmenter.flush() if e.kind == "end"]
    return ended
