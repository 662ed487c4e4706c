"""Helpers for the HID tests: replay a recorded device through the decoder, read evemu."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fwd.drivers.hid.decoder import HidDecoder, make_hid_decoder
from fwd.drivers.hid.hidrecorder import RecordedHidDevice
from fwd.errors import ParseError
from fwd.model import Frame


@dataclass
class Replayed:
    decoder: HidDecoder
    frames: list[Frame]
    parse_errors: int = 0


def replay_device(device: RecordedHidDevice, overrides: dict | None = None) -> Replayed:
    decoder = make_hid_decoder(device.descriptor, device.info, "dev", overrides)
    frames: list[Frame] = []
    errors = 0
    for t, report in device.reports:
        try:
            frames.extend(decoder.feed(t, report))
        except ParseError:
            errors += 1
    end = device.reports[-1][0] if device.reports else 0.0
    frames.extend(decoder.tick(end + 60.0))  # long silence: every contact is released
    return Replayed(decoder, frames, errors)


@dataclass
class KernelTouch:
    down: tuple[int, int]
    up: tuple[int, int]


@dataclass
class EvemuResult:
    touches: list[KernelTouch] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)  # active slots at each SYN_REPORT


ABS_MT_SLOT, ABS_MT_POSITION_X, ABS_MT_POSITION_Y, ABS_MT_TRACKING_ID = 0x2F, 0x35, 0x36, 0x39


def read_evemu_touches(path: Path) -> EvemuResult:
    """Touches (down and up positions) and per-frame contact counts of an evemu file."""
    result = EvemuResult()
    slot = 0
    active: dict[int, list[int]] = {}  # slot -> [down_x, down_y, x, y, started]
    pending_down: set[int] = set()
    slot_position: dict[int, list[int]] = {}  # a slot keeps its values across touches
    for line in path.read_text().splitlines():
        if not line.startswith("E:"):
            continue
        _, _, kind, code, value = line.split()[:5]
        kind_i, code_i, value_i = int(kind, 16), int(code, 16), int(value)
        if kind_i == 3 and code_i == ABS_MT_SLOT:
            slot = value_i
        elif kind_i == 3 and code_i == ABS_MT_TRACKING_ID:
            if value_i < 0:
                state = active.pop(slot, None)
                if state is not None:
                    result.touches.append(KernelTouch((state[0], state[1]), (state[2], state[3])))
            else:
                x, y = slot_position.get(slot, [0, 0])
                active[slot] = [x, y, x, y]
                pending_down.add(slot)
        elif kind_i == 3 and code_i in (ABS_MT_POSITION_X, ABS_MT_POSITION_Y):
            index = 0 if code_i == ABS_MT_POSITION_X else 1
            slot_position.setdefault(slot, [0, 0])[index] = value_i
            if slot not in active:
                continue
            active[slot][2 + index] = value_i
            if slot in pending_down:
                active[slot][index] = value_i
        elif kind_i == 0 and code_i == 0:
            pending_down.clear()
            result.counts.append(len(active))
    for state in active.values():
        result.touches.append(KernelTouch((state[0], state[1]), (state[2], state[3])))
    return result


def collapse(values: list[int]) -> list[int]:
    out: list[int] = []
    for v in values:
        if not out or out[-1] != v:
            out.append(v)
    return out


#: hid-multitouch's sn_move per class: input core smooths moves under (max - min) / sn_move
KERNEL_SN_MOVE = {"3M": 2048, "EGALAX": 4096, "EGALAX_SERIAL": 4096, "FLATFROG": 2048}


def kernel_defuzz(values: list[int], fuzz: int) -> list[int]:
    """The input core's input_defuzz_abs_event applied to one axis of one touch."""
    if not values or fuzz <= 0:
        return list(values)
    out = [values[0]]
    for value in values[1:]:
        old = out[-1]
        if old - fuzz // 2 < value < old + fuzz // 2:
            value = old
        elif old - fuzz < value < old + fuzz:
            value = (old * 3 + value) // 4
        elif old - fuzz * 2 < value < old + fuzz * 2:
            value = (old + value) // 2
        out.append(value)
    return out
