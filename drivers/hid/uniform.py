"""Whole-report reading for contact reports whose slots repeat one pattern (pure).

Most digitizers lay out every contact slot of a report alike: the same values, at the
same distances from each other, with the same ranges. Such a report is read with one
compiled reader call for the header (Scan Time, Contact Count) and every slot together, and
each slot is then a base index into that one tuple plus the same offsets for every slot.
That saves a reader call and a plan unpacking per slot, which is most of what a slot costs
in Python. A report that does not fit (slots that differ, values that share a container
across slots, values that need shifting) is read slot by slot instead
(:func:`compile_uniform` gives None); callers cannot tell the two apart.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

from fwd.drivers.hid.digitizer import Value
from fwd.drivers.hid.extract import Read, compile_reader

#: offset from a slot's base index, and the bits to test
FlagOffset = tuple[int, int]
_FLAGS = ("tip", "in_range", "confidence", "button", "contact_key")
_VALUES = ("contact_id", "x", "y", "pressure", "width", "height", "azimuth")


class UniformReport(NamedTuple):
    """One reader call for a whole report: ``read(report, offset)``; slot ``k``'s value
    ``name`` is at ``bases[k] + <name>`` (None: the slots have no such value)."""

    read: Read
    offset: int
    bases: tuple[int, ...]
    scan: int | None  # header values: absolute indices
    count: int | None
    tip: FlagOffset | None
    in_range: FlagOffset | None
    confidence: FlagOffset | None
    button: FlagOffset | None
    contact_key: FlagOffset | None
    contact_id: int | None
    x: int
    y: int
    pressure: int | None
    width: int | None
    height: int | None
    azimuth: int | None


def compile_uniform(
    slot_values: Sequence[Mapping[str, Value]],
    slot_flags: Sequence[Mapping[str, Value]],
    header: Mapping[str, Value],
    payload_bytes: int,
    id_bytes: int,
) -> UniformReport | None:
    """The whole-report reader, or None when the slots are not read alike.

    ``slot_values``/``slot_flags`` hold, per slot, what that slot's own reader reads (by
    the names in ``_VALUES``/``_FLAGS``); ``header`` may hold ``scan`` and ``count``."""
    if not slot_values or set(slot_values[0]) - set(_VALUES) or set(slot_flags[0]) - set(_FLAGS):
        return None
    values: dict[str, Value] = {f"h.{name}": v for name, v in header.items()}
    flags: dict[str, Value] = {}
    for k, (own_values, own_flags) in enumerate(zip(slot_values, slot_flags, strict=True)):
        if set(own_values) != set(slot_values[0]) or set(own_flags) != set(slot_flags[0]):
            return None
        values.update({f"{k}.{name}": v for name, v in own_values.items()})
        flags.update({f"{k}.{name}": v for name, v in own_flags.items()})
    reader = compile_reader(values, flags, payload_bytes, id_bytes)
    bases = tuple(reader.values[f"{k}.x"] for k in range(len(slot_values)))
    offsets: dict[str, int | FlagOffset] = {}
    for k, base in enumerate(bases):
        mine: dict[str, int | FlagOffset] = {name: reader.values[f"{k}.{name}"] - base for name in slot_values[0]}
        for name in slot_flags[0]:
            index, mask = reader.flags[f"{k}.{name}"]
            mine[name] = (index - base, mask)
        if k == 0:
            offsets = mine
        elif mine != offsets:
            return None  # a slot sits differently: read slot by slot
    return UniformReport(
        reader.read, reader.offset, bases, reader.values.get("h.scan"), reader.values.get("h.count"),
        *(offsets.get(name) for name in _FLAGS),  # type: ignore[arg-type]
        *(offsets.get(name) for name in _VALUES),  # type: ignore[arg-type]
    )
