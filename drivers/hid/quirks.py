"""Per-device behaviour, in the vocabulary of Linux hid-multitouch.

A device gets a *class* (a set of quirk names) from the table below keyed by
``bus:vid:pid`` (hex, as the kernel prints it), else from its descriptor as the kernel does:
a Win8 certification blob means the Win8 class, otherwise the default class. Quirks that
need a Contact Count are dropped when the descriptor has none, and a report with a single
contact slot gets the serial defaults (kernel mt_post_parse_default_settings).
"""

from __future__ import annotations

from collections.abc import Iterable

from fwd.drivers.hid.digitizer import Digitizer
from fwd.errors import ConfigError

QUIRK_NAMES: tuple[str, ...] = (
    "NOT_SEEN_MEANS_UP",
    "SLOT_IS_CONTACTID",
    "CYPRESS",
    "SLOT_IS_CONTACTNUMBER",
    "ALWAYS_VALID",
    "VALID_IS_INRANGE",
    "VALID_IS_CONFIDENCE",
    "CONFIDENCE",
    "SLOT_IS_CONTACTID_MINUS_ONE",
    "NO_AREA",
    "IGNORE_DUPLICATES",
    "HOVERING",
    "CONTACT_CNT_ACCURATE",
    "FORCE_GET_FEATURE",
    "FIX_CONST_CONTACT_ID",
    "TOUCH_SIZE_SCALING",
    "STICKY_FINGERS",
    "ASUS_CUSTOM_UP",
    "WIN8_PTP_BUTTONS",
    "SEPARATE_APP_REPORT",
    "FORCE_MULTI_INPUT",
)

CLASSES: dict[str, frozenset[str]] = {
    "DEFAULT": frozenset({"ALWAYS_VALID", "CONTACT_CNT_ACCURATE"}),
    "NSMU": frozenset({"NOT_SEEN_MEANS_UP"}),
    "SERIAL": frozenset({"ALWAYS_VALID"}),
    "CONFIDENCE": frozenset({"VALID_IS_CONFIDENCE"}),
    "CONFIDENCE_CONTACT_ID": frozenset({"VALID_IS_CONFIDENCE", "SLOT_IS_CONTACTID"}),
    "CONFIDENCE_MINUS_ONE": frozenset({"VALID_IS_CONFIDENCE", "SLOT_IS_CONTACTID_MINUS_ONE"}),
    "DUAL_INRANGE_CONTACTID": frozenset({"VALID_IS_INRANGE", "SLOT_IS_CONTACTID"}),
    "DUAL_INRANGE_CONTACTNUMBER": frozenset({"VALID_IS_INRANGE", "SLOT_IS_CONTACTNUMBER"}),
    "INRANGE_CONTACTNUMBER": frozenset({"VALID_IS_INRANGE", "SLOT_IS_CONTACTNUMBER"}),
    "WIN_8": frozenset(
        {"ALWAYS_VALID", "IGNORE_DUPLICATES", "HOVERING", "CONTACT_CNT_ACCURATE", "STICKY_FINGERS", "WIN8_PTP_BUTTONS"}
    ),
    "3M": frozenset({"VALID_IS_CONFIDENCE", "SLOT_IS_CONTACTID", "TOUCH_SIZE_SCALING"}),
    "EGALAX": frozenset({"SLOT_IS_CONTACTID", "VALID_IS_INRANGE"}),
    "EGALAX_SERIAL": frozenset({"SLOT_IS_CONTACTID", "ALWAYS_VALID"}),
    "TOPSEED": frozenset({"ALWAYS_VALID"}),
    "FLATFROG": frozenset({"NOT_SEEN_MEANS_UP", "NO_AREA"}),
    "LG": frozenset({"ALWAYS_VALID", "FIX_CONST_CONTACT_ID", "IGNORE_DUPLICATES", "HOVERING", "CONTACT_CNT_ACCURATE"}),
    "CYPRESS": frozenset({"NOT_SEEN_MEANS_UP", "CYPRESS"}),
}

#: bus:vid:pid -> class, for the devices of the corpus and those the kernel lists by id
DEVICE_CLASSES: dict[str, str] = {
    "0003:0596:0500": "3M",
    "0003:0596:0502": "3M",
    "0003:0596:0506": "3M",
    "0003:2101:1011": "NSMU",  # ActionStar
    "0003:03eb:211c": "SERIAL",  # Atmel maXTouch
    "0003:2087:0a01": "DUAL_INRANGE_CONTACTNUMBER",  # Cando
    "0003:2087:0a02": "DUAL_INRANGE_CONTACTNUMBER",
    "0003:2087:0a03": "DUAL_INRANGE_CONTACTNUMBER",
    "0003:2087:0b03": "DUAL_INRANGE_CONTACTNUMBER",
    "0003:2087:0f01": "DUAL_INRANGE_CONTACTID",  # PixCir
    "0003:1ff7:0013": "NSMU",  # CVTouch
    "0003:04b4:c001": "CYPRESS",
    "0003:0eef:7224": "EGALAX_SERIAL",
    "0003:0eef:722a": "EGALAX_SERIAL",
    "0003:0eef:725e": "EGALAX_SERIAL",
    "0003:0eef:7262": "EGALAX_SERIAL",
    "0003:0eef:726b": "EGALAX",
    "0003:0eef:72a1": "EGALAX",
    "0003:0eef:72aa": "EGALAX_SERIAL",
    "0003:0eef:72c4": "EGALAX",
    "0003:0eef:72d0": "EGALAX",
    "0003:0eef:72fa": "EGALAX",
    "0003:0eef:7302": "EGALAX",
    "0003:0eef:7349": "EGALAX_SERIAL",
    "0003:0eef:73f7": "EGALAX_SERIAL",
    "0003:0eef:a001": "EGALAX_SERIAL",
    "0003:25b5:0002": "FLATFROG",
    "0003:10c4:81b9": "SERIAL",  # FocalTech
    "0003:20b3:0a18": "DUAL_INRANGE_CONTACTID",  # Hanvon
    "0003:222a:0001": "NSMU",  # Ilitek dual
    "0003:0486:0185": "CONFIDENCE_MINUS_ONE",  # Asus / MosArt
    "0003:0486:0186": "CONFIDENCE_MINUS_ONE",
    "0003:202e:0006": "CONFIDENCE_MINUS_ONE",  # Lumio
    "0003:202e:0007": "CONFIDENCE_MINUS_ONE",
    "0003:093a:8001": "INRANGE_CONTACTNUMBER",  # PixArt
    "0003:093a:8002": "INRANGE_CONTACTNUMBER",
    "0003:093a:8003": "INRANGE_CONTACTNUMBER",
    "0003:0408:3000": "CONFIDENCE_CONTACT_ID",  # Quanta
    "0003:0408:3001": "CONFIDENCE_CONTACT_ID",
    "0003:0408:3008": "CONFIDENCE_CONTACT_ID",
    "0003:1f87:0002": "CONFIDENCE",  # Stantum
    "0003:1784:0016": "TOPSEED",
    "0003:227d:0709": "NSMU",  # Unitec
    "0003:227d:0a19": "NSMU",
    "0003:6615:0070": "DUAL_INRANGE_CONTACTID",  # IRTOUCH
}

#: quirks that only make sense with a Contact Count input
_NEEDS_CONTACT_COUNT = frozenset({"CONTACT_CNT_ACCURATE"})
_NOT_FOR_SERIAL = frozenset({"NOT_SEEN_MEANS_UP", "VALID_IS_INRANGE", "VALID_IS_CONFIDENCE", "CONTACT_CNT_ACCURATE"})


def device_key(bus: int, vendor_id: int, product_id: int) -> str:
    return f"{bus:04x}:{vendor_id:04x}:{product_id:04x}"


def class_for(digitizer: Digitizer, bus: int, vendor_id: int, product_id: int) -> str:
    """The hid-multitouch class name for a device: by id, else from its descriptor."""
    known = DEVICE_CLASSES.get(device_key(bus, vendor_id, product_id))
    if known is not None:
        return known
    return "WIN_8" if digitizer.win8_blob else "DEFAULT"


def quirks_for(
    digitizer: Digitizer,
    bus: int,
    vendor_id: int,
    product_id: int,
    extra: Iterable[str] = (),
) -> frozenset[str]:
    """The effective quirk set; ``extra`` entries are names, ``-NAME`` removes one."""
    name = class_for(digitizer, bus, vendor_id, product_id)
    quirks = set(CLASSES[name])
    has_count = any(lay.contact_count is not None for lay in digitizer.fingers.values())
    if not has_count:
        quirks -= _NEEDS_CONTACT_COUNT
    generic = device_key(bus, vendor_id, product_id) not in DEVICE_CLASSES
    if generic and digitizer.slots_per_report == 1:
        quirks = (quirks - _NOT_FOR_SERIAL) | {"ALWAYS_VALID"}
    for entry in extra:
        remove = entry.startswith("-")
        quirk = entry.lstrip("+-").upper()
        if quirk not in QUIRK_NAMES:
            raise ConfigError(f"unknown HID quirk {quirk!r}; known: {', '.join(QUIRK_NAMES)}")
        if remove:
            quirks.discard(quirk)
        else:
            quirks.add(quirk)
    return frozenset(quirks)
