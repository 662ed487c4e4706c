"""HID input reports to frames of contacts (pure).

One :class:`HidDecoder` per device. It routes each report by its report id to a finger or
pen layout, reads every slot with one compiled reader call (``extract.py``: one
``struct.unpack_from`` of byte-aligned containers on the common layouts), applies the
device's hid-multitouch quirks, assembles frames spread over several reports (hybrid
mode: the first report carries the total Contact Count, the others 0), numbers each contact
from its down (slot keys recur; the tracker turns these contact ids into touch ids), and
releases its contacts itself: on a lift, when a complete frame leaves them out or misses
them too long, and after the device's silence timeout (the tracker never times them out).

This slot-by-slot decoding is the reference. ``fastpath.py`` installs faster readers that
must decode identically (tests/test_hid_fastpath.py), compiled where the extension is built.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

from fwd.drivers.hid.descriptor import ReportDescriptor
from fwd.drivers.hid.digitizer import MAX_MAX_CONTACTS, Digitizer, InputLayout, SlotLayout, Value
from fwd.drivers.hid.extract import FlagSpec, Read, Reader, ValueIndex, compile_reader
from fwd.drivers.hid.geometry import Geometry, build_geometry, check_overrides
from fwd.drivers.hid.quirks import quirks_for
from fwd.drivers.hid.timebase import Timebase
from fwd.errors import DescriptorError, ReportError
from fwd.model import NAN, Contact, ContactKind, DeviceInfo, Frame

RELEASE_TIMEOUT_S = 0.1  # STICKY_FINGERS: device silent this long releases every contact
IDLE_RELEASE_S = 30.0  # other devices may go quiet while a finger rests; not forever
MIN_MISSED_FRAMES = 20  # a contact absent from this many frames that update others is lost
BUS_NUMBERS = {"usb": 0x03, "bluetooth": 0x05, "i2c": 0x18, "virtual": 0x06}
BUS_NAMES = {number: name for name, number in BUS_NUMBERS.items()}


def bus_number(bus: str | int) -> int:
    if isinstance(bus, int):
        return bus
    text = bus.strip().lower()
    if text in BUS_NUMBERS:
        return BUS_NUMBERS[text]
    try:
        return int(text, 16) if text.startswith("0x") else int(text)
    except ValueError:
        return 0


@dataclass(slots=True)
class HidDecoderStats:
    reports: int = 0
    frames: int = 0
    undecodable: Counter[int] = field(default_factory=Counter)  # unknown id or too short
    other_reports: Counter[int] = field(default_factory=Counter)  # declared, but not contacts
    continued_frames: int = 0  # reports that left their frame open for the next one
    duplicates: int = 0
    timeout_releases: int = 0
    unknown_ids: int = 0  # of the undecodable: reports whose id the descriptor does not declare

    def discards(self) -> dict[str, int]:
        """What was thrown away that was not malformed (a report too short for its layout is
        a parse error), by reason; only the reasons that happened."""
        found = {
            "unknown_report_ids": self.unknown_ids,
            "non_contact_reports": sum(self.other_reports.values()),
            "duplicate_contacts": self.duplicates,
        }
        return {key: value for key, value in found.items() if value}

    def to_json(self) -> dict[str, Any]:
        return {
            "reports": self.reports,
            "frames": self.frames,
            "undecodable": {str(k): v for k, v in sorted(self.undecodable.items())},
            "other_reports": {str(k): v for k, v in sorted(self.other_reports.items())},
            "continued_frames": self.continued_frames,
            "duplicates": self.duplicates,
            "timeout_releases": self.timeout_releases,
        }


@dataclass(slots=True)
class _DeviceState:
    """What every layout of a device shares while decoding (a slots class: the compiled
    frame reader reads and writes these fields in place)."""

    max_contacts: int
    next_id: int = 1  # the next contact id (a new one at every down)
    last_report_host: float | None = None
    last_frame_nonempty: bool = False


@dataclass(slots=True)
class _FrameState:
    expected: int = 0
    received: int = 0
    prev_scan: int | None = None
    frame_t: float = 0.0  # time of the frame being assembled (set by its first report)
    seen: set[int] = field(default_factory=set)


_FINGER, _PEN, _MOUSE = 0, 1, 2
_HALF_PI = math.pi / 2
# the hot path builds Contacts by setting these fields on a bare instance (80 ns less than
# the dataclass __init__ here); a changed model must fail loudly, not lose a field
_CONTACT_FIELDS = ("id", "t", "x", "y", "major", "minor", "angle", "pressure", "confidence", "kind")
_FRAME_FIELDS = ("t", "device", "contacts")
if tuple(f.name for f in fields(Contact)) != _CONTACT_FIELDS or tuple(f.name for f in fields(Frame)) != _FRAME_FIELDS:
    raise ImportError("fwd.model's Contact or Frame changed: update the HID decoder's construction of them")
_new = object.__new__
_SLOT_FLAGS = ("tip", "in_range", "confidence", "button")
_SLOT_VALUES = ("contact_id", "x", "y", "pressure", "width", "height", "azimuth")


class _SlotPlan(NamedTuple):
    """A slot compiled to one reader call (values at their indices in the reader's tuple,
    None when absent), with its unit conversions precomputed. A tuple, so the hot loop
    unpacks it in one step."""

    read: Read
    offset: int
    tip: FlagSpec | None
    in_range: FlagSpec | None
    confidence: FlagSpec | None
    button: FlagSpec | None
    contact_key: FlagSpec | None  # the Contact Identifier's bits, when only its identity matters
    contact_id: ValueIndex | None  # its value, when a slot quirk computes with it
    x: ValueIndex
    y: ValueIndex
    pressure: ValueIndex | None
    width: ValueIndex | None
    height: ValueIndex | None
    azimuth: ValueIndex | None
    w_scale: float
    h_scale: float
    p_min: int
    p_inv: float
    az_min: int
    az_scale: float

    @property
    def conversions(self) -> tuple[float, float, int, float, int, float]:
        """w_scale, h_scale, p_min, p_inv, az_min, az_scale: what slots must share to be
        read alike."""
        return self.w_scale, self.h_scale, self.p_min, self.p_inv, self.az_min, self.az_scale


def _plan_slot(
    slot: SlotLayout,
    reads: tuple[dict[str, Value], dict[str, Value]],
    geometry: Geometry,
    size_scale: float,
    payload_bytes: int,
    id_bytes: int,
) -> _SlotPlan:
    assert slot.x is not None and slot.y is not None
    values, flags = reads  # _slot_reads
    pressure = values.get("pressure")
    reader = compile_reader(values, flags, payload_bytes, id_bytes)
    index, flag = reader.values.get, reader.flags.get
    w_scale = _mm_per_unit(slot.width, geometry.mm_per_unit_x) * size_scale if slot.width is not None else 1.0
    h_scale = _mm_per_unit(slot.height, geometry.mm_per_unit_y) * size_scale if slot.height is not None else 1.0
    p_min, p_inv = (pressure.logical_min, 1.0 / (pressure.logical_max - pressure.logical_min)) if pressure else (0, NAN)
    az = slot.azimuth
    az_min, az_scale = (az.logical_min, 2 * math.pi / (az.logical_max - az.logical_min + 1)) if az else (0, 0.0)
    return _SlotPlan(
        reader.read, reader.offset, flag("tip"), flag("in_range"), flag("confidence"), flag("button"),
        flag("contact_key"), index("contact_id"), reader.values["x"], reader.values["y"], index("pressure"),
        index("width"), index("height"), index("azimuth"), w_scale, h_scale, p_min, p_inv, az_min, az_scale,
    )


def _slot_reads(slot: SlotLayout, no_area: bool, id_as_key: bool) -> tuple[dict[str, Value], dict[str, Value]]:
    """What a slot's reader reads: values as integers, flags for truth only."""
    wanted: dict[str, Value | None] = {name: getattr(slot, name) for name in _SLOT_VALUES}
    if id_as_key:  # its bits identify the contact as well as its value does, with no shift
        wanted["contact_id"] = None
    pressure = slot.pressure if slot.pressure and slot.pressure.logical_max > slot.pressure.logical_min else None
    wanted["pressure"] = pressure
    if no_area:
        wanted["width"] = wanted["height"] = None
    values = {name: v for name, v in wanted.items() if v is not None}
    flags = {name: v for name in _SLOT_FLAGS if (v := getattr(slot, name)) is not None}
    if id_as_key and slot.contact_id is not None:
        flags["contact_key"] = slot.contact_id
    return values, flags


@dataclass(slots=True)
class _Compiled:
    layout: InputLayout
    geometry: Geometry
    kind: ContactKind
    state: _FrameState
    scan_modulus: int
    slots: list[_SlotPlan] = field(default_factory=list)
    mode: int = 0  # _FINGER, _PEN or _MOUSE (a single-touch screen's pointer)
    need: int = 0  # report bytes the layout reads, with the report id byte
    header: Reader | None = None  # Scan Time and Contact Count
    scan: ValueIndex | None = None
    count: ValueIndex | None = None
    linear: tuple[int, float, float, int, float, float] | None = None
    limited: bool = False  # CONTACT_CNT_ACCURATE: slots beyond the Contact Count are not read
    reads: list[tuple[dict[str, Value], dict[str, Value]]] = field(default_factory=list)  # per slot: values, flags
    decode: Callable[[float, bytes], list[Frame]] | None = None  # its fast reader (fastpath.py), if any
    listed_only: bool = False  # a complete frame lists every contact: the unlisted are gone


class HidDecoder:
    """A RawDecoder for one HID digitizer; build it with :func:`make_hid_decoder`."""

    def __init__(
        self,
        digitizer: Digitizer,
        device_id: str,
        quirks: frozenset[str],
        overrides: Mapping[str, Any],
        max_contacts: int,
        read_whole_reports: bool = True,
        accelerate: bool = True,
    ) -> None:
        self.digitizer = digitizer
        self.device_id = device_id
        self.quirks = quirks
        self._state = _DeviceState(max_contacts)
        self.release_timeout = float(overrides.get("release_timeout", RELEASE_TIMEOUT_S))
        # the kernel's release timer exists for Win8 devices, which must report while touched;
        # Win7 panels (Cando, IRTOUCH) stay silent while a finger rests (kernel parity tests)
        self.silence_timeout = self.release_timeout if "STICKY_FINGERS" in quirks else IDLE_RELEASE_S
        self.stats = HidDecoderStats()
        self.timebase = Timebase(float(overrides.get("scan_time_unit_s", 100e-6)))
        self._uses_ids = digitizer.descriptor.uses_report_ids
        self._declared = {rid for (kind, rid) in digitizer.descriptor.reports if kind == "input"}
        self._layouts = _compile_layouts(digitizer, quirks, overrides)
        self._single_layout = len(self._layouts) == 1
        # live contacts by slot key << 8 | report id, with when each was last reported
        self._live: dict[int, Contact] = {}
        self._seen_at: dict[int, float] = {}
        self._missed: dict[int, int] = {}
        q = quirks
        self._always_valid = "ALWAYS_VALID" in q
        self._valid_inrange = "VALID_IS_INRANGE" in q
        self._valid_confidence = "VALID_IS_CONFIDENCE" in q
        self._nsmu = "NOT_SEEN_MEANS_UP" in q
        self._cnt_accurate = "CONTACT_CNT_ACCURATE" in q
        self._ignore_duplicates = "IGNORE_DUPLICATES" in q
        self._win8_ptp = "WIN8_PTP_BUTTONS" in q
        self._slot_rule = _slot_rule(q)
        self._implementation = "reference"  # install_frame_readers says otherwise
        if read_whole_reports:
            from fwd.drivers.hid.fastpath import install_frame_readers  # it builds on this module

            install_frame_readers(self, accelerate)

    @property
    def max_contacts(self) -> int:
        """Contact Count Maximum, raised when the firmware reports more contacts."""
        return self._state.max_contacts

    @max_contacts.setter
    def max_contacts(self, value: int) -> None:
        self._state.max_contacts = value

    def discards(self) -> dict[str, int]:
        return self.stats.discards()

    @property
    def implementation(self) -> str:
        """Which path decodes this device's contact reports: "compiled" (the C frame
        reader), "python" (whole-report readers in Python) or "reference" (slot by slot)."""
        return self._implementation

    # -- RawDecoder --------------------------------------------------------------------
    def feed(self, t: float, data: bytes) -> list[Frame]:
        self.stats.reports += 1
        if self._uses_ids:
            if not data:
                self.stats.undecodable[-1] += 1
                raise ReportError(f"{self.device_id}: empty report")
            rid = data[0]
        else:
            rid = 0
        compiled = self._layouts.get(rid)
        if compiled is None:
            if rid in self._declared:
                self.stats.other_reports[rid] += 1
            else:
                self.stats.undecodable[rid] += 1
                self.stats.unknown_ids += 1
            return self._expire(t)
        if len(data) < compiled.need:
            self.stats.undecodable[rid] += 1
            payload = len(data) - (1 if self._uses_ids else 0)
            raise ReportError(
                f"{self.device_id}: report {rid} has {payload} payload bytes, its layout needs {compiled.layout.payload_bytes}"
            )
        if compiled.decode is not None:  # a fast reader holds the hot path (fastpath.py)
            return compiled.decode(t, data)
        last = self._state.last_report_host
        frames = self._expire(t) if last is not None and t - last > self.silence_timeout else []
        self._state.last_report_host = t
        # -- frame assembly, slot by slot
        st = compiled.state
        scan = count = None
        if compiled.header is not None:
            header = compiled.header
            raw = header.read(data, header.offset)
            if compiled.scan is not None:
                scan = raw[compiled.scan]
            if compiled.count is not None:
                count = raw[compiled.count]
        if count is not None:
            self._count_frame(st, count, scan)
        st.prev_scan = scan
        if st.received == 0:
            st.frame_t = self.timebase.frame_time(t, scan, compiled.scan_modulus)
        self._read_slots(compiled, rid, data, t, st.expected if compiled.limited and count is not None else -1)
        if count is None or st.received >= st.expected:
            frame = self._sync(compiled, rid)
            if frame is not None:
                frames.append(frame)
            return frames
        self.stats.continued_frames += 1
        return frames

    def _count_frame(self, st: _FrameState, count: int, scan: int | None) -> None:
        """A report's Contact Count sets the size of the frame being assembled."""
        if self._win8_ptp and st.received == 0 and scan != st.prev_scan:
            st.expected = count
        elif count > 0:
            if self.max_contacts < count <= MAX_MAX_CONTACTS:
                self.max_contacts = count  # the firmware understated Contact Count Maximum
            # as the kernel: a non-zero count sets the frame size but does not restart
            # the frame (CVTouch repeats the total count in every packet of a frame)
            st.expected = count

    def tick(self, t: float) -> list[Frame]:
        return self._expire(t)

    @property
    def decodable_report_ids(self) -> list[int]:
        return sorted(self._layouts)

    @property
    def geometry(self) -> Geometry:
        """The logical-to-mm map of the main contact report (fingers first, then pen)."""
        ranked = sorted(self._layouts.values(), key=lambda c: (c.mode, -len(c.slots)))
        return ranked[0].geometry

    # -- frame assembly ----------------------------------------------------------------
    def _read_slots(self, compiled: _Compiled, rid: int, data: bytes, t: float, limit: int) -> None:
        """Every contact slot of a report into the live table, up to ``limit`` slots of the
        frame when that is not negative. The hot path: one reader call per slot, then
        tuple indexing; live contacts are keyed ``slot key << 8 | report id``."""
        st = compiled.state
        seen = st.seen
        live = self._live
        seen_at = self._seen_at
        mode = compiled.mode
        kind = compiled.kind
        frame_t = st.frame_t
        linear = compiled.linear
        check_valid = not self._always_valid
        by_key = self._slot_rule == "KEY"
        missed = self._missed
        ignore_duplicates = self._ignore_duplicates
        not_mouse = mode != _MOUSE
        new = _new
        if linear is not None:
            x_min, sx, width_mm, y_min, sy, height_mm = linear
        position = st.received
        for (
            read, offset, tip_f, in_range_f, confidence_f, button_f, cid_f, cid_i, x_i, y_i, pressure_i,
            width_i, height_i, azimuth_i, w_scale, h_scale, p_min, p_inv, az_min, az_scale,
        ) in compiled.slots:
            if 0 <= limit <= position:
                break
            position += 1
            raw = read(data, offset)
            tip = None if tip_f is None else raw[tip_f[0]] & tip_f[1]
            in_range = None if in_range_f is None else raw[in_range_f[0]] & in_range_f[1]
            confidence = None if confidence_f is None else raw[confidence_f[0]] & confidence_f[1]
            if check_valid and not self._is_valid(tip, in_range, confidence):
                continue
            if by_key:
                key = position - 1 if cid_f is None else raw[cid_f[0]] & cid_f[1]
            else:
                key = self._slot_key(None if cid_i is None else raw[cid_i], position - 1)
                if key is None:
                    continue
            live_key = (key << 8) | rid
            if ignore_duplicates and live_key in seen:
                self.stats.duplicates += 1
                continue
            seen.add(live_key)
            # switches are tested for truth only: masked containers, not shifted to 0/1
            if tip is not None and not_mouse:
                active = tip
            elif not not_mouse:
                active = button_f is not None and raw[button_f[0]] & button_f[1]
            else:
                active = in_range if in_range is not None else mode == _FINGER
            if not active:
                if live.pop(live_key, None) is not None:
                    del seen_at[live_key]
                    if missed:
                        missed.pop(live_key, None)
                continue
            if linear is not None:
                x = (raw[x_i] - x_min) * sx
                x = 0.0 if x < 0.0 else (width_mm if x > width_mm else x)
                y = (raw[y_i] - y_min) * sy
                y = 0.0 if y < 0.0 else (height_mm if y > height_mm else y)
            else:
                x, y = compiled.geometry.to_mm(raw[x_i], raw[y_i])
            if width_i is None:
                major = minor = angle = NAN
            else:
                major = raw[width_i] * w_scale
                minor = raw[height_i] * h_scale if height_i is not None else major
                if azimuth_i is not None:
                    angle = ((raw[azimuth_i] - az_min) * az_scale) % math.pi
                else:
                    angle = 0.0 if major >= minor else _HALF_PI
                if major < minor:
                    major, minor = minor, major
            pressure = NAN if pressure_i is None else (raw[pressure_i] - p_min) * p_inv
            previous = live.get(live_key)
            if previous is None:
                touch_id = self._state.next_id
                self._state.next_id += 1
            else:
                touch_id = previous.id
                if missed:
                    missed.pop(live_key, None)
            contact = live[live_key] = new(Contact)  # every field set here: see _CONTACT_FIELDS
            contact.id = touch_id
            contact.t = frame_t
            contact.x = x
            contact.y = y
            contact.major = major
            contact.minor = minor
            contact.angle = angle
            contact.pressure = pressure
            contact.confidence = True if confidence is None else confidence != 0
            contact.kind = kind
            seen_at[live_key] = t
        st.received = position

    def _is_valid(self, tip: int | None, in_range: int | None, confidence: int | None) -> bool:
        valid = True  # no quirk decides: the slot counts
        if self._valid_inrange and in_range is not None:
            valid = bool(in_range)
        if self._nsmu and tip is not None:
            valid = bool(tip)
        if self._valid_confidence and confidence is not None:
            valid = bool(confidence)
        return valid

    def _slot_key(self, contact_id: int | None, position: int) -> int | None:
        rule = self._slot_rule
        if rule == "KEY":
            return position if contact_id is None else contact_id
        if contact_id is None or rule == "SLOT_IS_CONTACTNUMBER":
            key = position
        elif rule == "SLOT_IS_CONTACTID_MINUS_ONE":
            key = contact_id - 1
        elif rule == "CYPRESS":
            key = contact_id if contact_id != 0 or position == 0 else -1
        else:
            key = contact_id
        if key < 0 or key >= self.max_contacts:
            return None
        return key

    def _sync(self, compiled: _Compiled, rid: int) -> Frame | None:
        st = compiled.state
        if not self._live.keys() <= st.seen:
            self._settle_unseen(compiled, rid)
        st.received = 0
        st.seen.clear()
        return self._emit(st.frame_t)

    def _settle_unseen(self, compiled: _Compiled, rid: int) -> None:
        """A frame is complete and some live contacts were not in it."""
        st = compiled.state
        seen = st.seen
        unseen = self._live.keys() - seen
        if not self._single_layout:
            unseen = {k for k in unseen if k & 0xFF == rid}
        if compiled.listed_only:
            # a complete frame of a Win8-style device lists every contact: the unlisted are
            # gone (fwd's guard against the kernel's ghost fingers when an up is lost)
            for live_key in unseen:
                self._release(live_key)
        elif seen:
            self._drop_neglected(unseen, self._state.last_report_host or st.frame_t)

    def _drop_neglected(self, unseen: set[int], t: float) -> None:
        """Serial devices report their contacts in turn, so a contact may miss frames; one
        missing from many frames that update others lost its up report."""
        limit = max(MIN_MISSED_FRAMES, 2 * self.max_contacts)
        for key in unseen:
            missed = self._missed[key] = self._missed.get(key, 0) + 1
            if missed > limit and t - self._seen_at[key] > self.release_timeout:
                self._release(key)
                self.stats.timeout_releases += 1

    def _release(self, key: int) -> None:
        del self._live[key]
        del self._seen_at[key]
        self._missed.pop(key, None)

    def _release_all(self) -> None:
        self.stats.timeout_releases += len(self._live)
        self._live.clear()
        self._seen_at.clear()
        self._missed.clear()

    def flush(self, t: float) -> list[Frame]:
        """The stream ended at ``t``: release every contact."""
        if not self._live:
            return []
        self._release_all()
        return _listed(self._emit(self.timebase.advance(t)))

    def _expire(self, t: float) -> list[Frame]:
        """Release every contact once the device has been silent for its timeout."""
        last = self._state.last_report_host
        if not self._live or last is None or t - last <= self.silence_timeout:
            return []
        expiry = last + self.silence_timeout
        self._release_all()
        for compiled in self._layouts.values():
            compiled.state.received = 0
            compiled.state.seen.clear()  # cleared, not replaced: frame readers hold it
        return _listed(self._emit(self.timebase.advance(expiry)))

    def _emit(self, t: float) -> Frame | None:
        """The frame at ``t`` of every live contact. A contact that this frame did not report
        (serial devices report one or a few per frame) is carried as it was last sampled,
        its ``t`` the time of that sample: the frame holds every live contact, and
        copying an unchanged contact to restamp it cost serial devices most of their decode
        time; the tracker stamps every sample with its frame's time anyway."""
        live = self._live
        if not live and not self._state.last_frame_nonempty:
            return None
        contacts = tuple(live.values())
        self._state.last_frame_nonempty = bool(contacts)
        self.stats.frames += 1
        frame = _new(Frame)  # every field set here: see _FRAME_FIELDS
        frame.t = t
        frame.device = self.device_id
        frame.contacts = contacts
        return frame


def _compile_layouts(digitizer: Digitizer, quirks: frozenset[str], overrides: Mapping[str, Any]) -> dict[int, _Compiled]:
    """Every contact report of the device, compiled for decoding, by report id."""
    layouts: dict[int, _Compiled] = {}
    single_touch = not any(lay.kind != "mouse" and lay.slots for lay in digitizer.inputs.values())
    surface: dict[str, float] = {}  # the finger surface, for pen/mouse reports without a size
    no_area = "NO_AREA" in quirks
    size_scale = 0.5 if "TOUCH_SIZE_SCALING" in quirks else 1.0
    for rid, layout in sorted(digitizer.inputs.items(), key=lambda item: item[1].kind != "finger"):
        if not layout.slots or (layout.kind == "mouse" and not _absolute_pointer(layout)):
            continue  # a relative mouse has no place on the table
        first = layout.slots[0]
        assert first.x is not None and first.y is not None
        if not _has_range(first.x, first.y, overrides):
            continue  # empty logical ranges: no position can be read from this report
        sized = first.x.extent_mm and first.y.extent_mm
        geometry = build_geometry(first.x, first.y, overrides if sized or not surface else {**surface, **overrides})
        if layout.kind == "finger" and not surface:
            surface = {"width_mm": geometry.width_mm, "height_mm": geometry.height_mm}
        # a device that is only an absolute pointer is a single-touch screen: its contact is
        # a finger; beside a touch report, mouse emulation is reported as kind "mouse"
        kind: ContactKind = "finger" if layout.kind == "mouse" and single_touch else layout.kind
        compiled = _Compiled(layout, geometry, kind, _FrameState(), _scan_modulus(layout.scan_time))
        id_bytes = 1 if digitizer.descriptor.uses_report_ids else 0
        # with the KEY rule and an identifier in every slot, keys are only compared
        id_as_key = _slot_rule(quirks) == "KEY" and all(slot.contact_id is not None for slot in layout.slots)
        compiled.reads = [_slot_reads(slot, no_area, id_as_key) for slot in layout.slots]
        compiled.slots = [
            _plan_slot(slot, reads, geometry, size_scale, layout.payload_bytes, id_bytes)
            for slot, reads in zip(layout.slots, compiled.reads, strict=True)
        ]
        header = _header_values(layout)
        if header:
            compiled.header = compile_reader(header, {}, layout.payload_bytes, id_bytes)
            compiled.scan, compiled.count = compiled.header.values.get("scan"), compiled.header.values.get("count")
        compiled.linear = geometry.linear()
        compiled.need = layout.payload_bytes + id_bytes
        # NOT_SEEN_MEANS_UP, or an exact Contact Count (fwd's guard against the kernel's
        # ghost fingers when an up is lost)
        compiled.limited = "CONTACT_CNT_ACCURATE" in quirks
        compiled.listed_only = "NOT_SEEN_MEANS_UP" in quirks or (
            "CONTACT_CNT_ACCURATE" in quirks and layout.contact_count is not None
        )
        compiled.mode = {"finger": _FINGER, "pen": _PEN, "mouse": _MOUSE}[layout.kind]
        layouts[rid] = compiled
    return layouts


def _header_values(layout: InputLayout) -> dict[str, Value]:
    """A report's Scan Time and Contact Count, those it has."""
    return {name: v for name, v in (("scan", layout.scan_time), ("count", layout.contact_count)) if v is not None}


def _slot_rule(quirks: frozenset[str]) -> str:
    """How a slot's key is found: the slot quirk in force, else KEY (its Contact Identifier,
    or its position in the frame)."""
    slot_quirks = ("SLOT_IS_CONTACTID", "SLOT_IS_CONTACTID_MINUS_ONE", "SLOT_IS_CONTACTNUMBER", "CYPRESS")
    return next((name for name in slot_quirks if name in quirks), "KEY")


def _listed(frame: Frame | None) -> list[Frame]:
    return [] if frame is None else [frame]


def _has_range(x: Value, y: Value, overrides: Mapping[str, Any]) -> bool:
    x_ok = x.logical_max > x.logical_min or ("x_min" in overrides and "x_max" in overrides)
    y_ok = y.logical_max > y.logical_min or ("y_min" in overrides and "y_max" in overrides)
    return x_ok and y_ok


def _absolute_pointer(layout: InputLayout) -> bool:
    first = layout.slots[0]
    return first.x is not None and first.button is not None and not first.x.relative


def _scan_modulus(scan: Value | None) -> int:
    if scan is None:
        return 0
    if scan.logical_max > 0:
        return scan.logical_max + 1
    return 1 << scan.size


def _mm_per_unit(v: Value, fallback: float) -> float:
    """Width/Height in mm per logical unit: their own physical extent, else the axis'."""
    extent = v.extent_mm
    span = v.logical_max - v.logical_min
    return extent / span if extent and span > 0 else fallback


def make_hid_decoder(
    descriptor: bytes,
    info: DeviceInfo,
    device_id: str,
    overrides: dict | None = None,
    *,
    read_whole_reports: bool = True,
    accelerate: bool = True,
) -> HidDecoder:
    """A decoder for the device with this report descriptor.

    ``overrides`` may hold ``width_mm``, ``height_mm`` (along the sensor's axes),
    ``x_min``/``x_max``/``y_min``/``y_max``, ``calibration`` (6 numbers),
    ``quirks`` (names, ``-NAME`` to drop one), ``release_timeout``, ``scan_time_unit_s``
    and ``max_contacts``. Raises DescriptorError when the device has no contact report.
    ``read_whole_reports=False`` reads every report slot by slot (the reference the fast
    paths are tested against); ``accelerate=False`` keeps the fast paths in Python even
    where the compiled frame reader is built.
    """
    options = dict(overrides or {})
    check_overrides(options)
    digitizer = Digitizer.from_descriptor(ReportDescriptor.parse(descriptor))
    extra = options.get("quirks", ())
    if isinstance(extra, str):
        extra = extra.replace(",", " ").split()
    quirks = quirks_for(digitizer, bus_number(info.bus), info.vendor_id, info.product_id, extra)
    max_contacts = int(options.get("max_contacts", digitizer.max_contacts))
    decoder = HidDecoder(digitizer, device_id, quirks, options, max_contacts, read_whole_reports, accelerate)
    if not decoder.decodable_report_ids:
        raise DescriptorError(f"{info.name}: the descriptor has no touch, pen or single-touch report fwd can decode")
    return decoder


def hid_device_info(
    descriptor: bytes,
    *,
    name: str,
    uri: str,
    bus: str | int = "usb",
    vendor_id: int = 0,
    product_id: int = 0,
    node: str | None = None,
    backends: tuple[str, ...] = (),
    overrides: Mapping[str, Any] | None = None,
) -> DeviceInfo:
    """DeviceInfo for a HID digitizer: size in mm and max contacts from its descriptor."""
    digitizer = Digitizer.from_descriptor(ReportDescriptor.parse(descriptor))
    options = dict(overrides or {})
    width = height = NAN
    main = digitizer.main_finger_layout() or next(
        (lay for kind in ("pen", "mouse") for lay in digitizer.inputs.values() if lay.kind == kind and lay.slots), None
    )
    if main is not None:
        first = main.slots[0]
        assert first.x is not None and first.y is not None
        if _has_range(first.x, first.y, options):
            geometry = build_geometry(first.x, first.y, options)
            width, height = geometry.width_mm, geometry.height_mm
    bus_name = BUS_NAMES.get(bus, f"0x{bus:02x}") if isinstance(bus, int) else bus
    return DeviceInfo(
        name=name,
        uri=uri,
        bus=bus_name,
        vendor_id=vendor_id,
        product_id=product_id,
        width_mm=width,
        height_mm=height,
        max_contacts=int(options.get("max_contacts", digitizer.max_contacts)),
        node=node,
        backends=backends,
    )
