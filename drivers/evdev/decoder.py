"""Linux input events (MT protocol A and B, single-touch fallback) -> frames. Pure.

Protocol B: ``ABS_MT_SLOT`` selects a slot, ``ABS_MT_TRACKING_ID`` -1 frees it, only changes
are sent, ``SYN_REPORT`` closes the frame. Protocol A (anonymous contacts, each closed by
``SYN_MT_REPORT``; N-Trig still sends it) has no ids, so contacts are matched to the
previous frame's by distance. ``SYN_DROPPED`` discards events up to the next report.
Positions become mm through the absinfo resolution (units/mm) or a configured size.
What is thrown away is counted by reason (:meth:`EvdevDecoder.discards`): the kernel's
buffer overflows (``syn_dropped``) and the events they cost (``dropped_events``), slots
outside the device's range (``out_of_range_slots``), contacts past the per-frame limit.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from fwd.drivers.decoding import MAX_CONTACTS
from fwd.drivers.evdev import codes as c
from fwd.drivers.evdev.evemu import AbsInfo
from fwd.errors import ParseError
from fwd.model import Contact, Frame

EVENT = struct.Struct("<HHi")  # type, code, value: how raw records store one event
# protocol A: a contact this close to one of the last frame is the same touch (a finger
# dragged fast at ~100 reports/s moves 10-20 mm per report); without known units, a
# fraction of the panel's diagonal
MATCH_RADIUS_MM = 40.0
MATCH_RADIUS_OF_DIAGONAL = 0.05
#: the slot selected by an ABS_MT_SLOT outside the device's range: its events are ignored
_NO_SLOT = -1


class EventError(ParseError):
    kind = "evdev"


@dataclass(slots=True)
class _Slot:
    tracking_id: int = -1
    values: dict[int, int] = field(default_factory=dict)


class EvdevDecoder:
    """Feed events with ``feed_event``; ``feed(t, raw)`` takes one packed event (RawDecoder)."""

    def __init__(
        self,
        absinfo: dict[int, AbsInfo],
        device_id: str = "evdev",
        width_mm: float | None = None,
        height_mm: float | None = None,
    ) -> None:
        self.absinfo = absinfo
        self.device_id = device_id
        x = absinfo.get(c.ABS_MT_POSITION_X) or absinfo.get(c.ABS_X) or AbsInfo(0, 1)
        y = absinfo.get(c.ABS_MT_POSITION_Y) or absinfo.get(c.ABS_Y) or AbsInfo(0, 1)
        self._x, self._y = x, y
        self.scale_x = self._scale(x, width_mm)
        self.scale_y = self._scale(y, height_mm)
        self.units_known = bool((x.resolution and y.resolution) or (width_mm and height_mm))
        self._slots: dict[int, _Slot] = {}
        self._slot = 0
        slots = absinfo.get(c.ABS_MT_SLOT)
        # without a declared range, no more slots than contacts a frame may hold
        self._slot_range = (slots.minimum, slots.maximum) if slots is not None else (0, MAX_CONTACTS - 1)
        self._type_a: list[dict[int, int]] = []
        self._pending_a: dict[int, int] = {}
        self._single: dict[int, int] = {}
        self._touching = False
        self._saw_mt = False
        self._dropping = False
        self._previous_a: list[tuple[int, float, float]] = []
        self._next_a_id = 0
        self.reports = 0
        self.counters: Counter[str] = Counter()

    @property
    def dropped_reports(self) -> int:
        """Reports lost to the kernel's buffer overflowing (``SYN_DROPPED``)."""
        return self.counters["syn_dropped"]

    def discards(self) -> dict[str, int]:
        """What was thrown away, by reason (only the reasons that happened)."""
        return {key: value for key, value in self.counters.items() if value}

    @staticmethod
    def _scale(info: AbsInfo, size_mm: float | None) -> float:
        if size_mm:
            return size_mm / info.extent
        return 1.0 / info.resolution if info.resolution else 1.0

    @property
    def size_mm(self) -> tuple[float, float]:
        return self._x.extent * self.scale_x, self._y.extent * self.scale_y

    # -- RawDecoder -------------------------------------------------------------------
    def feed(self, t: float, data: bytes) -> list[Frame]:
        if len(data) != EVENT.size:
            raise EventError(f"an evdev record is {EVENT.size} bytes, got {len(data)}")
        return self.feed_event(t, *EVENT.unpack(data))

    def tick(self, t: float) -> list[Frame]:
        return []  # evdev devices always report the lift (tracking id -1 / BTN_TOUCH 0)

    # -- events -----------------------------------------------------------------------
    def feed_event(self, t: float, ev_type: int, code: int, value: int) -> list[Frame]:
        if ev_type == c.EV_SYN:
            return self._syn(t, code)
        if self._dropping:
            self.counters["dropped_events"] += 1
            return []
        if ev_type == c.EV_ABS:
            self._abs(code, value)
        elif ev_type == c.EV_KEY and code == c.BTN_TOUCH:
            self._touching = value != 0
        return []

    def _abs(self, code: int, value: int) -> None:
        if code == c.ABS_MT_SLOT:
            self._saw_mt = True
            self._slot = self._selected_slot(value)
        elif self._slot == _NO_SLOT and c.ABS_MT_TOUCH_MAJOR <= code <= c.ABS_MT_PRESSURE:
            return  # for a slot the device does not have (counted when it was selected)
        elif code == c.ABS_MT_TRACKING_ID:
            self._saw_mt = True
            slot = self._slots.setdefault(self._slot, _Slot())
            if value < 0:
                slot.tracking_id = -1
            elif value != slot.tracking_id:
                slot.tracking_id, slot.values = value, dict(slot.values)
        elif c.ABS_MT_TOUCH_MAJOR <= code <= c.ABS_MT_PRESSURE:
            self._saw_mt = True
            if c.ABS_MT_TRACKING_ID in self.absinfo or c.ABS_MT_SLOT in self.absinfo:
                self._slots.setdefault(self._slot, _Slot()).values[code] = value
            else:
                self._pending_a[code] = value
        else:
            self._single[code] = value

    def _selected_slot(self, value: int) -> int:
        low, high = self._slot_range
        if low <= value <= high:
            return value
        self.counters["out_of_range_slots"] += 1
        return _NO_SLOT

    def _syn(self, t: float, code: int) -> list[Frame]:
        if code == c.SYN_DROPPED:
            self._dropping = True
            self.counters["syn_dropped"] += 1
            return []
        if code == c.SYN_MT_REPORT:
            if len(self._type_a) >= MAX_CONTACTS:
                self.counters["too_many_contacts"] += bool(self._pending_a)
            elif self._pending_a:
                self._type_a.append(self._pending_a)
            self._pending_a = {}
            return []
        if code != c.SYN_REPORT:
            return []
        if self._dropping:
            self._dropping = False  # state may be stale until the next full report
            return []
        self.reports += 1
        return [Frame(t, self.device_id, self._contacts(t))]

    # -- contacts ---------------------------------------------------------------------
    def _contacts(self, t: float) -> tuple[Contact, ...]:
        if self._type_a or (self._saw_mt and not self._slots):
            contacts = self._match_type_a(t, self._type_a)
            self._type_a = []
            return contacts
        if self._slots:
            active = [(key, slot) for key, slot in sorted(self._slots.items()) if slot.tracking_id >= 0]
            if len(active) > MAX_CONTACTS:
                self.counters["too_many_contacts"] += len(active) - MAX_CONTACTS
                del active[MAX_CONTACTS:]
            return tuple(self._contact(slot.tracking_id, t, slot.values) for _, slot in active)
        if self._touching and c.ABS_X in self._single and c.ABS_Y in self._single:
            values = {c.ABS_MT_POSITION_X: self._single[c.ABS_X], c.ABS_MT_POSITION_Y: self._single[c.ABS_Y]}
            if c.ABS_PRESSURE in self._single:
                values[c.ABS_MT_PRESSURE] = self._single[c.ABS_PRESSURE]
            return (self._contact(0, t, values),)
        return ()

    def _match_type_a(self, t: float, raw: list[dict[int, int]]) -> tuple[Contact, ...]:
        contacts = [self._contact(-1, t, values) for values in raw if c.ABS_MT_POSITION_X in values]
        radius = MATCH_RADIUS_MM if self.units_known else MATCH_RADIUS_OF_DIAGONAL * math.hypot(*self.size_mm)
        pairs = sorted(
            (math.hypot(p[1] - contact.x, p[2] - contact.y), i, j)
            for i, contact in enumerate(contacts) for j, p in enumerate(self._previous_a)
        )
        ids: dict[int, int] = {}
        used: set[int] = set()
        for distance, i, j in pairs:  # closest pairs first
            if distance <= radius and i not in ids and j not in used:
                ids[i] = self._previous_a[j][0]
                used.add(j)
        matched: list[Contact] = []
        for i, contact in enumerate(contacts):
            if i not in ids:
                ids[i], self._next_a_id = self._next_a_id, self._next_a_id + 1
            matched.append(Contact(ids[i], t, contact.x, contact.y, contact.major, contact.minor,
                                   contact.angle, contact.pressure, contact.confidence))
        self._previous_a = [(m.id, m.x, m.y) for m in matched]
        return tuple(matched)

    def _contact(self, ident: int, t: float, values: dict[int, int]) -> Contact:
        x = (values.get(c.ABS_MT_POSITION_X, self._x.minimum) - self._x.minimum) * self.scale_x
        y = (values.get(c.ABS_MT_POSITION_Y, self._y.minimum) - self._y.minimum) * self.scale_y
        major = values.get(c.ABS_MT_TOUCH_MAJOR)
        minor = values.get(c.ABS_MT_TOUCH_MINOR, major)
        return Contact(
            id=ident, t=t, x=x, y=y,
            major=math.nan if major is None else major * self.scale_x,
            minor=math.nan if minor is None else minor * self.scale_x,
            angle=self._angle(values.get(c.ABS_MT_ORIENTATION)),
            pressure=self._pressure(values.get(c.ABS_MT_PRESSURE)),
            confidence=values.get(c.ABS_MT_TOOL_TYPE, c.MT_TOOL_FINGER) != c.MT_TOOL_PALM,
            kind="pen" if values.get(c.ABS_MT_TOOL_TYPE) == c.MT_TOOL_PEN else "finger",
        )

    def _angle(self, value: int | None) -> float:
        info = self.absinfo.get(c.ABS_MT_ORIENTATION)
        if value is None or info is None or info.maximum <= 0:
            return math.nan
        # the kernel's convention: max means a quarter turn clockwise (0..1 ranges: a flag)
        return (value / info.maximum) * math.pi / 2

    def _pressure(self, value: int | None) -> float:
        info = self.absinfo.get(c.ABS_MT_PRESSURE)
        if value is None or info is None:
            return math.nan
        return (value - info.minimum) / info.extent

    def settings(self) -> dict[str, Any]:
        """JSON settings that rebuild this decoder on replay."""
        return {"absinfo": {str(k): [v.minimum, v.maximum, v.resolution] for k, v in self.absinfo.items()}}


def absinfo_from_settings(data: Any) -> dict[int, AbsInfo]:
    """``{"code": [min, max(, resolution)]}`` as ``settings()`` writes it; raises ValueError
    naming the entry that is not."""
    if not isinstance(data, dict):
        raise ValueError("decoder.absinfo must be an object of axis code -> [min, max, resolution]")
    absinfo: dict[int, AbsInfo] = {}
    for key, value in data.items():
        where = f"decoder.absinfo[{key!r}]"
        if not (isinstance(key, str) and key.isdigit() and int(key) <= 0xFFFF):
            raise ValueError(f"{where}: the key must be an axis code (a decimal number)")
        if not (isinstance(value, list) and 2 <= len(value) <= 3
                and all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
            raise ValueError(f"{where} must be [min, max] or [min, max, resolution] (whole numbers)")
        absinfo[int(key)] = AbsInfo(value[0], value[1], value[2] if len(value) > 2 else 0)
    return absinfo
