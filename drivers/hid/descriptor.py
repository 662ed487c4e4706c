"""A pure HID report descriptor parser (HID 1.11 §6.2.2).

Bytes in, a :class:`ReportDescriptor` out: every short and long item, the global state with
push/pop, local usages (extended 32-bit usages, usage ranges, delimiters), collections, and
one :class:`Field` per main item with its bit offset inside its report. Limits follow the
Linux kernel's hid-core so that a hostile descriptor cannot make fwd allocate without bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from fwd.errors import DescriptorError

ReportType = Literal["input", "output", "feature"]

# item types and tags
MAIN, GLOBAL, LOCAL = 0, 1, 2
TAG_INPUT, TAG_OUTPUT, TAG_FEATURE, TAG_COLLECTION, TAG_END_COLLECTION = 8, 9, 11, 10, 12
G_USAGE_PAGE, G_LOGICAL_MIN, G_LOGICAL_MAX, G_PHYSICAL_MIN, G_PHYSICAL_MAX = 0, 1, 2, 3, 4
G_UNIT_EXPONENT, G_UNIT, G_REPORT_SIZE, G_REPORT_ID, G_REPORT_COUNT, G_PUSH, G_POP = range(5, 12)
L_USAGE, L_USAGE_MIN, L_USAGE_MAX, L_DELIMITER = 0, 1, 2, 10

# main item flag bits
FLAG_CONSTANT, FLAG_VARIABLE, FLAG_RELATIVE, FLAG_WRAP = 0x01, 0x02, 0x04, 0x08
FLAG_NULL_STATE = 0x40

COLLECTION_PHYSICAL, COLLECTION_APPLICATION, COLLECTION_LOGICAL = 0, 1, 2

#: the kernel's bounds (include/linux/hid.h): usages per main item, report size in bytes
MAX_USAGES = 12288
MAX_REPORT_BYTES = 16384
MAX_FIELD_BITS = 256
MAX_COLLECTION_DEPTH = 64
MAX_PUSH_DEPTH = 16

_MAIN_REPORT_TYPES: dict[int, ReportType] = {
    TAG_INPUT: "input",
    TAG_OUTPUT: "output",
    TAG_FEATURE: "feature",
}


@dataclass(frozen=True, slots=True)
class Item:
    """One descriptor item as it appears in the bytes."""

    offset: int
    type: int  # 0 main, 1 global, 2 local, 3 reserved; long items have type 3, tag 15
    tag: int
    size: int  # data size in bytes
    data: int  # unsigned little-endian value of the data bytes (0 for long items)

    @property
    def signed(self) -> int:
        if self.size == 0:
            return 0
        bits = 8 * self.size
        value = self.data
        return value - (1 << bits) if value >> (bits - 1) else value


def iter_items(data: bytes) -> list[Item]:
    """Split a descriptor into items; a truncated item is a DescriptorError."""
    items: list[Item] = []
    pos, end = 0, len(data)
    while pos < end:
        prefix = data[pos]
        if prefix == 0xFE:  # long item: size byte, tag byte, data
            if pos + 3 > end:
                raise DescriptorError(f"truncated long item at byte {pos}")
            size = data[pos + 1]
            if pos + 3 + size > end:
                raise DescriptorError(f"long item at byte {pos} runs past the end")
            items.append(Item(pos, 3, 15, size, 0))
            pos += 3 + size
            continue
        size = (0, 1, 2, 4)[prefix & 3]
        if pos + 1 + size > end:
            raise DescriptorError(f"item 0x{prefix:02x} at byte {pos} needs {size} data bytes")
        value = int.from_bytes(data[pos + 1 : pos + 1 + size], "little")
        items.append(Item(pos, (prefix >> 2) & 3, prefix >> 4, size, value))
        pos += 1 + size
    return items


@dataclass(frozen=True, slots=True, eq=False)
class Collection:
    index: int
    kind: int  # 0 physical, 1 application, 2 logical, ...
    usage: int  # 32-bit extended usage (page << 16 | id), 0 when none was given
    parent: Collection | None
    depth: int

    def ancestors(self) -> list[Collection]:
        chain: list[Collection] = []
        node: Collection | None = self
        while node is not None:
            chain.append(node)
            node = node.parent
        return chain

    @property
    def application(self) -> Collection | None:
        """The outermost application collection this one is in (or is)."""
        found = None
        for node in self.ancestors():
            if node.kind == COLLECTION_APPLICATION:
                found = node
        return found


@dataclass(frozen=True, slots=True, eq=False)
class Field:
    """One main item: ``count`` elements of ``size`` bits at ``bit_offset`` in its report."""

    report_type: ReportType
    report_id: int  # 0 when the descriptor declares no report ids
    bit_offset: int  # within the report payload (after the report id byte)
    size: int
    count: int
    flags: int
    usages: tuple[int, ...]
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    unit_exponent: int
    collection: Collection | None

    @property
    def is_constant(self) -> bool:
        return bool(self.flags & FLAG_CONSTANT)

    @property
    def is_variable(self) -> bool:
        return bool(self.flags & FLAG_VARIABLE)

    @property
    def is_relative(self) -> bool:
        return bool(self.flags & FLAG_RELATIVE)

    @property
    def application(self) -> int:
        app = self.collection.application if self.collection else None
        return app.usage if app else 0

    def usage_at(self, index: int) -> int:
        """The usage of element ``index`` of a variable field (the last usage repeats)."""
        if not self.usages:
            return 0
        return self.usages[min(index, len(self.usages) - 1)]

    def in_collection(self, usage: int) -> Collection | None:
        """The innermost enclosing collection with ``usage``, if any."""
        node = self.collection
        while node is not None:
            if node.usage == usage:
                return node
            node = node.parent
        return None


@dataclass(slots=True)
class Report:
    report_type: ReportType
    report_id: int
    fields: list[Field] = field(default_factory=list)
    bit_length: int = 0

    def size_bytes(self, with_id: bool) -> int:
        """Bytes on the wire, including the report id byte when ids are used."""
        return (self.bit_length + 7) // 8 + (1 if with_id else 0)

    @property
    def application(self) -> int:
        for f in self.fields:
            if f.application:
                return f.application
        return 0


@dataclass(slots=True)
class _Globals:
    usage_page: int = 0
    logical_min: int = 0
    logical_max_raw: tuple[int, int] = (0, 0)  # (unsigned value, size in bytes)
    physical_min: int = 0
    physical_max_raw: tuple[int, int] = (0, 0)
    unit_exponent: int = 0
    unit: int = 0
    report_size: int = 0
    report_id: int = 0
    report_count: int = 0

    def copy(self) -> _Globals:
        return _Globals(*(getattr(self, name) for name in self.__slots__))  # type: ignore[attr-defined]


def _as_signed(value: int, size: int) -> int:
    if size == 0:
        return 0
    bits = 8 * size
    return value - (1 << bits) if value >> (bits - 1) else value


def _unit_exponent(raw: int, size: int) -> int:
    """A 4-bit two's complement nibble per HID 1.11 (0x0E = -2); wider values as signed."""
    if raw <= 0xF:
        return raw - 16 if raw & 0x8 else raw
    return _as_signed(raw, size)


@dataclass(slots=True)
class _Locals:
    usages: list[tuple[int, bool, int, int]] = field(default_factory=list)  # value, extended, page, epoch
    usage_min: tuple[int, bool] | None = None
    delimiter_depth: int = 0
    delimiter_sets: int = 0
    count: int = 0

    def clear(self) -> None:
        self.usages.clear()
        self.usage_min = None
        self.delimiter_depth = 0
        self.delimiter_sets = 0
        self.count = 0


@dataclass(slots=True)
class ReportDescriptor:
    """A parsed report descriptor; build it with :meth:`parse`."""

    raw: bytes
    items: list[Item]
    collections: list[Collection]
    reports: dict[tuple[ReportType, int], Report]
    uses_report_ids: bool

    @classmethod
    def parse(cls, data: bytes | bytearray | memoryview) -> ReportDescriptor:
        raw = bytes(data)
        if not raw:
            raise DescriptorError("empty report descriptor")
        return _Parser(raw).run()

    def reports_of(self, report_type: ReportType) -> list[Report]:
        return sorted(
            (r for (kind, _), r in self.reports.items() if kind == report_type),
            key=lambda r: r.report_id,
        )

    def report_ids(self, report_type: ReportType) -> list[int]:
        return [r.report_id for r in self.reports_of(report_type)]

    def fields(self, report_type: ReportType | None = None) -> list[Field]:
        return [
            f
            for (kind, _), report in sorted(self.reports.items())
            if report_type is None or kind == report_type
            for f in report.fields
        ]


class _Parser:
    """The global/local state machine; one instance parses one descriptor."""

    def __init__(self, raw: bytes) -> None:
        self.raw = raw
        self.globals = _Globals()
        self.stack: list[_Globals] = []
        self.locals = _Locals()
        self.page_epoch = 0
        self.collections: list[Collection] = []
        self.open: list[Collection] = []
        self.reports: dict[tuple[ReportType, int], Report] = {}
        self.uses_ids = False

    def run(self) -> ReportDescriptor:
        items = iter_items(self.raw)
        for item in items:
            if item.type == MAIN:
                self._main(item)
            elif item.type == GLOBAL:
                self._global(item)
            elif item.type == LOCAL:
                self._local(item)
            # long items and reserved types carry nothing fwd uses
        if self.open:
            raise DescriptorError(f"{len(self.open)} collection(s) not closed at the end")
        return ReportDescriptor(self.raw, items, self.collections, self.reports, self.uses_ids)

    # -- items -----------------------------------------------------------------------
    def _global(self, item: Item) -> None:
        g, tag = self.globals, item.tag
        if tag == G_USAGE_PAGE:
            g.usage_page = item.data & 0xFFFF
            self.page_epoch += 1
        elif tag == G_LOGICAL_MIN:
            g.logical_min = item.signed
        elif tag == G_LOGICAL_MAX:
            g.logical_max_raw = (item.data, item.size)
        elif tag == G_PHYSICAL_MIN:
            g.physical_min = item.signed
        elif tag == G_PHYSICAL_MAX:
            g.physical_max_raw = (item.data, item.size)
        elif tag == G_UNIT_EXPONENT:
            g.unit_exponent = _unit_exponent(item.data, item.size)
        elif tag == G_UNIT:
            g.unit = item.data
        elif tag == G_REPORT_SIZE:
            if item.data > MAX_FIELD_BITS:
                raise DescriptorError(f"report size {item.data} at byte {item.offset} exceeds {MAX_FIELD_BITS} bits")
            g.report_size = item.data
        elif tag == G_REPORT_ID:
            if not 1 <= item.data <= 255:
                raise DescriptorError(f"invalid report id {item.data} at byte {item.offset}")
            g.report_id = item.data
            self.uses_ids = True
        elif tag == G_REPORT_COUNT:
            if item.data > MAX_USAGES:
                raise DescriptorError(f"report count {item.data} at byte {item.offset} exceeds {MAX_USAGES}")
            g.report_count = item.data
        elif tag == G_PUSH:
            if len(self.stack) >= MAX_PUSH_DEPTH:
                raise DescriptorError(f"global push at byte {item.offset} nests deeper than {MAX_PUSH_DEPTH}")
            self.stack.append(g.copy())
        elif tag == G_POP:
            if not self.stack:
                raise DescriptorError(f"global pop at byte {item.offset} without a push")
            self.globals = self.stack.pop()
            self.page_epoch += 1

    def _local(self, item: Item) -> None:
        loc, tag = self.locals, item.tag
        if tag == L_DELIMITER:
            if item.data == 1:
                loc.delimiter_depth += 1
                loc.delimiter_sets += 1
            elif loc.delimiter_depth:
                loc.delimiter_depth -= 1
            return
        # inside a delimiter only the first usage set counts (alternates are ignored)
        if loc.delimiter_depth and loc.delimiter_sets > 1:
            return
        extended = item.size == 4
        if tag == L_USAGE:
            self._add_usage(item.data, extended, item.offset)
        elif tag == L_USAGE_MIN:
            loc.usage_min = (item.data, extended)
        elif tag == L_USAGE_MAX:
            if loc.usage_min is None:
                raise DescriptorError(f"usage maximum at byte {item.offset} without a usage minimum")
            low, low_ext = loc.usage_min
            loc.usage_min = None
            high = item.data
            if low_ext != extended or (extended and low >> 16 != high >> 16):
                low, high = low & 0xFFFF, high & 0xFFFF
                extended = False
            if high < low:
                raise DescriptorError(f"usage range 0x{low:x}..0x{high:x} at byte {item.offset} is reversed")
            if loc.count + (high - low + 1) > MAX_USAGES:
                raise DescriptorError(f"usage range at byte {item.offset} exceeds {MAX_USAGES} usages")
            for value in range(low, high + 1):
                self._add_usage(value, extended, item.offset)

    def _add_usage(self, value: int, extended: bool, offset: int) -> None:
        loc = self.locals
        if loc.count >= MAX_USAGES:
            raise DescriptorError(f"more than {MAX_USAGES} usages before the main item at byte {offset}")
        loc.usages.append((value, extended, self.globals.usage_page, self.page_epoch))
        loc.count += 1

    def _resolved_usages(self) -> list[int]:
        """Usages as 32-bit values; a Usage Page given after the last usage applies to the
        usages of the same page group (as hid-core's hid_concatenate_last_usage_page)."""
        loc, page = self.locals, self.globals.usage_page
        if not loc.usages:
            return []
        last_epoch = loc.usages[-1][3]
        late_page = self.page_epoch != last_epoch
        resolved: list[int] = []
        for value, extended, parsed_page, epoch in loc.usages:
            if extended:
                resolved.append(value & 0xFFFFFFFF)
            elif late_page and epoch == last_epoch:
                resolved.append((page << 16) | (value & 0xFFFF))
            else:
                resolved.append((parsed_page << 16) | (value & 0xFFFF))
        return resolved

    def _main(self, item: Item) -> None:
        tag = item.tag
        if tag == TAG_COLLECTION:
            usages = self._resolved_usages()
            if len(self.open) >= MAX_COLLECTION_DEPTH:
                raise DescriptorError(f"collections nest deeper than {MAX_COLLECTION_DEPTH} at byte {item.offset}")
            parent = self.open[-1] if self.open else None
            node = Collection(len(self.collections), item.data & 0xFF, usages[0] if usages else 0, parent, len(self.open))
            self.collections.append(node)
            self.open.append(node)
        elif tag == TAG_END_COLLECTION:
            if not self.open:
                raise DescriptorError(f"end collection at byte {item.offset} without an open collection")
            self.open.pop()
        elif tag in _MAIN_REPORT_TYPES:
            self._add_field(_MAIN_REPORT_TYPES[tag], item)
        self.locals.clear()

    def _add_field(self, report_type: ReportType, item: Item) -> None:
        g = self.globals
        key = (report_type, g.report_id)
        report = self.reports.get(key)
        if report is None:
            report = self.reports[key] = Report(report_type, g.report_id)
        bits = g.report_size * g.report_count
        if report.bit_length + bits > (MAX_REPORT_BYTES - 1) * 8:
            raise DescriptorError(f"{report_type} report {g.report_id} grows beyond {MAX_REPORT_BYTES} bytes at byte {item.offset}")
        lmax_value, lmax_size = g.logical_max_raw
        lmax = _as_signed(lmax_value, lmax_size) if g.logical_min < 0 else lmax_value
        pmax_value, pmax_size = g.physical_max_raw
        pmax = _as_signed(pmax_value, pmax_size) if g.physical_min < 0 else pmax_value
        report.fields.append(
            Field(
                report_type=report_type,
                report_id=g.report_id,
                bit_offset=report.bit_length,
                size=g.report_size,
                count=g.report_count,
                flags=item.data,
                usages=tuple(self._resolved_usages()),
                logical_min=g.logical_min,
                logical_max=lmax,
                physical_min=g.physical_min,
                physical_max=pmax,
                unit=g.unit,
                unit_exponent=g.unit_exponent,
                collection=self.open[-1] if self.open else None,
            )
        )
        report.bit_length += bits


def parse_descriptor(data: bytes | bytearray | memoryview) -> ReportDescriptor:
    """Parse a report descriptor (the functional spelling of ReportDescriptor.parse)."""
    return ReportDescriptor.parse(data)


def parse_hex(text: str) -> bytes:
    """Bytes from hex text: spaces, commas, newlines and ``0x`` prefixes are allowed."""
    cleaned = text.replace(",", " ").replace("0x", " ").replace("0X", " ")
    tokens = cleaned.split()
    try:
        if all(len(t) <= 2 for t in tokens):
            return bytes(int(t, 16) for t in tokens)
        return bytes.fromhex("".join(tokens))
    except ValueError as exc:
        raise DescriptorError(f"not hex: {exc}") from None
