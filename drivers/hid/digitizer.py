"""The digitizer model: which reports carry fingers, pens and mice, and where each value is.

Built once per device from a parsed descriptor (pure). A finger report holds one or more
*slots* (one contact each) plus report-level Contact Count and Scan Time. Slots follow the
Finger collections when the descriptor has them; otherwise, as the kernel does, a slot ends
when a usage it already holds appears again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from fwd.drivers.hid import usages as U
from fwd.drivers.hid.descriptor import Field, ReportDescriptor
from fwd.drivers.hid.units import extent_mm

LayoutKind = Literal["finger", "pen", "mouse"]

#: kernel defaults (hid-multitouch: MT_DEFAULT_MAXCONTACT, MT_MAX_MAXCONTACT)
DEFAULT_MAX_CONTACTS = 10
MAX_MAX_CONTACTS = 250

_SLOT_USAGES: dict[int, str] = {
    U.DG_TIP_SWITCH: "tip",
    U.DG_IN_RANGE: "in_range",
    U.DG_CONFIDENCE: "confidence",
    U.DG_CONTACT_ID: "contact_id",
    U.GD_X: "x",
    U.GD_Y: "y",
    U.DG_WIDTH: "width",
    U.DG_HEIGHT: "height",
    U.DG_AZIMUTH: "azimuth",
    U.DG_TIP_PRESSURE: "pressure",
    U.usage(U.PAGE_BUTTON, 1): "button",
}
_REPORT_USAGES: dict[int, str] = {U.DG_CONTACT_COUNT: "contact_count", U.DG_SCAN_TIME: "scan_time"}


@dataclass(frozen=True, slots=True)
class Value:
    """One element of a field: where it sits in the payload and what its numbers mean."""

    usage: int
    bit: int  # offset in the report payload (after the report id byte)
    size: int
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    unit_exponent: int
    relative: bool = False

    @property
    def signed(self) -> bool:
        return self.logical_min < 0

    @property
    def mask(self) -> int:
        return (1 << self.size) - 1

    @property
    def extent_mm(self) -> float | None:
        return extent_mm(self.physical_min, self.physical_max, self.unit, self.unit_exponent)

    def read(self, payload: int) -> int:
        """The element's value from the payload read as one little-endian integer."""
        raw = (payload >> self.bit) & self.mask
        if self.signed and self.size and raw >> (self.size - 1):
            raw -= 1 << self.size
        return raw

    @classmethod
    def of(cls, f: Field, index: int, usage: int) -> Value:
        return cls(
            usage,
            f.bit_offset + index * f.size,
            f.size,
            f.logical_min,
            f.logical_max,
            f.physical_min,
            f.physical_max,
            f.unit,
            f.unit_exponent,
            f.is_relative,
        )


@dataclass(slots=True)
class SlotLayout:
    """The values of one contact in a report."""

    collection: int | None = None  # index of its Finger/Stylus collection, if any
    tip: Value | None = None
    in_range: Value | None = None
    confidence: Value | None = None
    contact_id: Value | None = None
    x: Value | None = None
    y: Value | None = None
    width: Value | None = None
    height: Value | None = None
    azimuth: Value | None = None
    pressure: Value | None = None
    button: Value | None = None

    def has(self, name: str) -> bool:
        return getattr(self, name) is not None


@dataclass(slots=True)
class InputLayout:
    """One input report that carries contacts (fingers, a pen or an absolute pointer)."""

    report_id: int
    kind: LayoutKind
    application: int
    payload_bits: int
    size_bytes: int  # on the wire, with the report id byte when ids are used
    slots: list[SlotLayout] = field(default_factory=list)
    contact_count: Value | None = None
    scan_time: Value | None = None
    values: list[Value] = field(default_factory=list)  # every variable element, in order
    finger_collections: int = 0
    stylus: bool = False

    @property
    def payload_bytes(self) -> int:
        return (self.payload_bits + 7) // 8

    def has_usage(self, usage: int) -> bool:
        return any(v.usage == usage for v in self.values)

    def first(self, usage: int) -> Value | None:
        return next((v for v in self.values if v.usage == usage), None)


@dataclass(frozen=True, slots=True)
class FeatureRef:
    report_id: int
    application: int
    value: Value
    report_size_bytes: int


@dataclass(slots=True)
class Digitizer:
    descriptor: ReportDescriptor
    inputs: dict[int, InputLayout]  # every contact-carrying input report by report id
    contact_count_max: FeatureRef | None
    input_mode: FeatureRef | None
    win8_blob: bool
    features: dict[int, FeatureRef]  # first feature element by usage

    @classmethod
    def from_descriptor(cls, descriptor: ReportDescriptor) -> Digitizer:
        inputs: dict[int, InputLayout] = {}
        for report in descriptor.reports_of("input"):
            layout = _input_layout(report.report_id, report.fields, report.bit_length, descriptor.uses_report_ids)
            if layout is not None:
                inputs[report.report_id] = layout
        features = _feature_refs(descriptor)
        return cls(
            descriptor,
            inputs,
            features.get(U.DG_CONTACT_COUNT_MAX),
            features.get(U.DG_INPUT_MODE),
            U.VENDOR_WIN8_BLOB in features,
            features,
        )

    @property
    def fingers(self) -> dict[int, InputLayout]:
        return {rid: lay for rid, lay in self.inputs.items() if lay.kind == "finger" and lay.slots}

    @property
    def is_touch(self) -> bool:
        return bool(self.fingers)

    @property
    def slots_per_report(self) -> int:
        return max((len(lay.slots) for lay in self.fingers.values()), default=0)

    @property
    def max_contacts(self) -> int:
        """Contact Count Maximum when it is sensible, else the kernel's default of 10."""
        declared = self.contact_count_max.value.logical_max if self.contact_count_max else 0
        if 0 < declared <= MAX_MAX_CONTACTS:
            return max(declared, self.slots_per_report)
        return max(DEFAULT_MAX_CONTACTS, self.slots_per_report)

    def main_finger_layout(self) -> InputLayout | None:
        """The finger report with the most slots (the one that defines the surface)."""
        fingers = list(self.fingers.values())
        return max(fingers, key=lambda lay: len(lay.slots)) if fingers else None


def _feature_refs(descriptor: ReportDescriptor) -> dict[int, FeatureRef]:
    refs: dict[int, FeatureRef] = {}
    # descriptor order: the first declaration of a usage wins, except Contact Count Maximum,
    # where hid-multitouch (mt_feature_mapping) keeps the last one
    for report in (r for r in descriptor.reports.values() if r.report_type == "feature"):
        size = report.size_bytes(descriptor.uses_report_ids)
        for f in report.fields:
            for index in range(max(f.count, 1) if f.is_variable else min(len(f.usages), 1)):
                usage = f.usage_at(index) if f.is_variable else (f.usages[0] if f.usages else 0)
                if usage and (usage not in refs or usage == U.DG_CONTACT_COUNT_MAX):
                    refs[usage] = FeatureRef(report.report_id, f.application, Value.of(f, index, usage), size)
    return refs


def _layout_kind(fields: list[Field]) -> tuple[LayoutKind | None, int, bool]:
    application = next((f.application for f in fields if f.application), 0)
    stylus = any(f.in_collection(U.DG_STYLUS) is not None for f in fields)
    fingers = any(f.in_collection(U.DG_FINGER) is not None for f in fields)
    usages = {u for f in fields for u in f.usages}
    if application == U.DG_PEN or stylus:
        return "pen", application, stylus
    if application in U.TOUCH_APPLICATIONS or fingers or U.DG_CONTACT_ID in usages:
        return "finger", application, stylus
    if application in (U.GD_MOUSE, U.GD_POINTER) and U.GD_X in usages:
        return "mouse", application, stylus
    return None, application, stylus


def _input_layout(report_id: int, fields: list[Field], bits: int, uses_ids: bool) -> InputLayout | None:
    kind, application, stylus = _layout_kind(fields)
    if kind is None:
        return None
    layout = InputLayout(report_id, kind, application, bits, (bits + 7) // 8 + (1 if uses_ids else 0), stylus=stylus)
    finger_collections: set[int] = set()
    current: SlotLayout | None = None
    for f in fields:
        if not f.usages or (f.is_constant and U.DG_CONTACT_ID not in f.usages):
            continue
        if not f.is_variable:
            continue  # arrays carry key codes or button states, never contact values
        holder = f.in_collection(U.DG_FINGER) or f.in_collection(U.DG_STYLUS)
        if holder is not None and holder.usage == U.DG_FINGER:
            finger_collections.add(holder.index)
        previous_usage = None
        for index in range(f.count):
            usage = f.usage_at(index)
            value = Value.of(f, index, usage)
            layout.values.append(value)
            report_level = _REPORT_USAGES.get(usage)
            if report_level is not None:
                if getattr(layout, report_level) is None:
                    setattr(layout, report_level, value)
                continue
            name = _SLOT_USAGES.get(usage)
            if name is None or (usage in (U.GD_X, U.GD_Y) and usage == previous_usage):
                previous_usage = usage
                continue  # a second X right after X is the contact's tool centre: unused
            previous_usage = usage
            holder_index = holder.index if holder is not None else None
            if current is None or current.has(name) or (
                holder_index is not None and current.collection is not None and holder_index != current.collection
            ):
                current = SlotLayout(collection=holder_index)
                layout.slots.append(current)
            if current.collection is None:
                current.collection = holder_index
            setattr(current, name, value)
    layout.slots = [s for s in layout.slots if s.x is not None and s.y is not None]
    layout.finger_collections = len(finger_collections)
    return layout
