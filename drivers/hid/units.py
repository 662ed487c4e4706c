"""HID physical units (HID 1.11 §6.2.2.7) converted to millimetres.

A unit is eight nibbles: system, then the exponents of length, mass, time, temperature,
current, luminous intensity. Digitizers use length only. As recent kernels do
(hidinput_calc_abs_res), any length exponent is accepted: 0x33 ("inch cubed") is common on
3M, Cando and Atmel panels and plainly means inch.
"""

from __future__ import annotations

import math

SYSTEM_SI_LINEAR = 1
SYSTEM_SI_ROTATION = 2
SYSTEM_ENGLISH_LINEAR = 3
SYSTEM_ENGLISH_ROTATION = 4

_MM_PER_UNIT = {SYSTEM_SI_LINEAR: 10.0, SYSTEM_ENGLISH_LINEAR: 25.4}
_SYSTEM_NAMES = {1: "SI linear", 2: "SI rotation", 3: "English linear", 4: "English rotation"}
_LENGTH_NAMES = {1: "cm", 3: "in"}


def unit_system(unit: int) -> int:
    return unit & 0xF


def length_exponent(unit: int) -> int:
    nibble = (unit >> 4) & 0xF
    return nibble - 16 if nibble & 0x8 else nibble


def is_length(unit: int) -> bool:
    """True when the unit is a linear length (any length exponent, nothing else)."""
    return unit_system(unit) in _MM_PER_UNIT and length_exponent(unit) != 0 and (unit >> 8) == 0


def extent_mm(physical_min: int, physical_max: int, unit: int, exponent: int) -> float | None:
    """The physical extent in mm, or None when the descriptor does not give one."""
    extent = physical_max - physical_min
    if extent <= 0 or not is_length(unit) or not -15 <= exponent <= 15:
        return None  # a nibble exponent is -8..7; wider values are firmware garbage
    mm = extent * (10.0**exponent) * _MM_PER_UNIT[unit_system(unit)]
    return mm if math.isfinite(mm) and mm > 0 else None


def unit_label(unit: int) -> str | None:
    """A short label such as ``cm``, ``in`` or ``in^3`` (None for no unit)."""
    if unit == 0:
        return None
    system = unit_system(unit)
    if system in _MM_PER_UNIT and (unit >> 8) == 0:
        base = "cm" if system == SYSTEM_SI_LINEAR else "in"
        power = length_exponent(unit)
        return base if power == 1 else f"{base}^{power}"
    if unit == 0x1001:
        return "s"
    if system in (SYSTEM_SI_ROTATION, SYSTEM_ENGLISH_ROTATION) and (unit >> 8) == 0:
        return "rad" if system == SYSTEM_SI_ROTATION else "deg"
    return f"0x{unit:x} ({_SYSTEM_NAMES.get(system, 'no system')})"
