"""The HID decoder's fast paths: they must decode exactly as the reference does.

``HidDecoder`` (decoder.py) decodes slot by slot; that is the reference. For each contact
report layout this module installs something faster, chosen per layout:

* the compiled frame reader (``_framereader.c``), where the extension is built and the
  layout has a linear geometry: header, slots, quirks, frames and Scan Time in C, built from
  a spec compiled here, with the decoder's state in its Python objects;
* else, when every slot is laid out alike, a Python frame reader: the whole report in one
  reader call (``uniform.py``) and every constant of the layout bound once, in a closure;

and a ``feed`` that routes reports to them without a second call. Everything rare goes back
to ``HidDecoder``. tests/test_hid_fastpath.py compares both paths with the reference on every
corpus recording and on random reports.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from functools import partial
from types import MethodType
from typing import Any

from fwd.drivers.hid.decoder import _FINGER, _HALF_PI, _MOUSE, HidDecoder, _Compiled, _header_values, _new
from fwd.drivers.hid.digitizer import MAX_MAX_CONTACTS, Value
from fwd.drivers.hid.timebase import MAX_DRIFT_S, RESYNC_AFTER_S
from fwd.drivers.hid.uniform import UniformReport, compile_uniform
from fwd.model import NAN, Contact, Frame

FRAMEREADER_SPEC_VERSION = 1  # the spec _compiled_frame_reader builds; the extension must match
try:  # the compiled hot path (drivers/hid/_framereader.c), when it was built
    from fwd.drivers.hid import _framereader
except ImportError:  # pragma: no cover - the pure-Python paths decode the same
    _framereader = None
if os.environ.get("FWD_HID_PURE_PYTHON") or getattr(_framereader, "SPEC_VERSION", None) != FRAMEREADER_SPEC_VERSION:
    _framereader = None  # asked for, or a stale build from another checkout: decode in Python


def install_frame_readers(dec: HidDecoder, accelerate: bool = True) -> None:
    """Give every layout of ``dec`` its fast reader (``compiled.decode``) and ``dec`` a
    routing ``feed``; ``accelerate=False`` keeps it all in Python."""
    readers = {}
    for rid, compiled in dec._layouts.items():
        reader = _compiled_frame_reader(dec, compiled, rid) if accelerate and _framereader is not None else None
        if reader is not None:
            readers[rid] = reader
            compiled.decode = reader.decode
        elif (uniform := _uniform_report(dec, compiled)) is not None:
            compiled.decode = _uniform_frame_reader(dec, compiled, rid, uniform)
    if readers:
        entry = next(iter(readers.values()))
        entry.route(list(readers.values()))
        dec.feed = entry.feed  # type: ignore[method-assign]
        dec._implementation = "compiled"
        return
    routes = {rid: (c.decode, c.need) for rid, c in dec._layouts.items() if c.decode is not None}
    if routes:
        dec.feed = _router(dec, routes)  # type: ignore[method-assign]  # one call less per report
        dec._implementation = "python"


def _uniform_report(dec: HidDecoder, compiled: _Compiled) -> UniformReport | None:
    """The whole-report reader of a layout whose slots are read alike, else None."""
    first = compiled.slots[0].conversions
    if any(plan.conversions != first for plan in compiled.slots):
        return None
    layout = compiled.layout
    return compile_uniform(
        [values for values, _ in compiled.reads], [flags for _, flags in compiled.reads], _header_values(layout),
        layout.payload_bytes, 1 if dec._uses_ids else 0,
    )


def _uniform_frame_reader(
    dec: HidDecoder, compiled: _Compiled, rid: int, u: UniformReport
) -> Callable[[float, bytes], list[Frame]]:
    """The hot path for a layout whose report is read whole: header, slots, frame sync and
    emission in one function, every constant of the layout bound once, here. The rules are
    those of ``HidDecoder.feed`` and ``_read_slots`` (tests compare the two on every
    corpus recording); only how values are reached differs. It takes a report already
    routed, checked and counted."""
    st = compiled.state
    live, seen_at, missed, stats, state = dec._live, dec._seen_at, dec._missed, dec.stats, dec._state
    frame_time, expire, silence = dec.timebase.frame_time, dec._expire, dec.silence_timeout
    read, offset, bases, scan_i, count_i = u.read, u.offset, u.bases, u.scan, u.count
    modulus, limited, kind, mode = compiled.scan_modulus, compiled.limited, compiled.kind, compiled.mode
    geometry, linear = compiled.geometry, compiled.linear
    check_valid, is_valid = not dec._always_valid, dec._is_valid
    by_key, slot_key = dec._slot_rule == "KEY", dec._slot_key
    ignore_duplicates, win8_ptp = dec._ignore_duplicates, dec._win8_ptp
    # a switch is (offset from the slot's base, bits); an absent one reads as None
    tip_o, tip_m = u.tip or (0, 0)
    in_range_o, in_range_m = u.in_range or (0, 0)
    confidence_o, confidence_m = u.confidence or (0, 0)
    button_o, button_m = u.button or (0, 0)
    key_o, key_m = u.contact_key or (0, 0)
    has_tip, has_in_range, has_confidence = u.tip is not None, u.in_range is not None, u.confidence is not None
    has_key = u.contact_key is not None
    cid_i, x_i, y_i, pressure_i, width_i, height_i, azimuth_i = u.contact_id, u.x, u.y, u.pressure, u.width, u.height, u.azimuth
    w_scale, h_scale, p_min, p_inv, az_min, az_scale = compiled.slots[0].conversions
    # which switch says the contact is down: Tip Switch, else a pointer's button, else In Range
    by_tip = has_tip and mode != _MOUSE
    by_button = mode == _MOUSE
    has_button = u.button is not None
    always_active = not by_tip and not by_button and not has_in_range and mode == _FINGER
    x_min, sx, width_mm, y_min, sy, height_mm = linear if linear is not None else (0, 1.0, 0.0, 0, 1.0, 0.0)
    to_mm = geometry.to_mm
    pi = math.pi
    new, contact_type, frame_type, device_id = _new, Contact, Frame, dec.device_id

    def decode(t: float, data: bytes) -> list[Frame]:
        last = state.last_report_host
        frames = expire(t) if last is not None and t - last > silence else []
        state.last_report_host = t
        raw = read(data, offset)
        scan = None if scan_i is None else raw[scan_i]
        position = st.received
        if count_i is not None:  # HidDecoder._count_frame, inline
            count = raw[count_i]
            if win8_ptp and position == 0 and scan != st.prev_scan:
                st.expected = count
            elif count > 0:
                if state.max_contacts < count <= MAX_MAX_CONTACTS:
                    state.max_contacts = count  # the firmware understated Contact Count Maximum
                st.expected = count
            slots = bases[: max(0, st.expected - position)] if limited else bases
        else:
            slots = bases
        st.prev_scan = scan
        if position == 0:
            frame_t = st.frame_t = frame_time(t, scan, modulus)
        else:
            frame_t = st.frame_t
        seen = st.seen
        for b in slots:
            position += 1
            tip = raw[b + tip_o] & tip_m if has_tip else None
            in_range = raw[b + in_range_o] & in_range_m if has_in_range else None
            confidence = raw[b + confidence_o] & confidence_m if has_confidence else None
            if check_valid and not is_valid(tip, in_range, confidence):
                continue
            if by_key:
                live_key = ((raw[b + key_o] & key_m if has_key else position - 1) << 8) | rid
            else:
                key = slot_key(None if cid_i is None else raw[b + cid_i], position - 1)
                if key is None:
                    continue
                live_key = (key << 8) | rid
            if ignore_duplicates and live_key in seen:
                stats.duplicates += 1
                continue
            seen.add(live_key)
            # switches are tested for truth only: masked containers, not shifted to 0/1
            if by_tip:
                active = tip
            elif by_button:
                active = has_button and raw[b + button_o] & button_m
            else:
                active = always_active or in_range
            if not active:
                if live.pop(live_key, None) is not None:
                    del seen_at[live_key]
                    if missed:
                        missed.pop(live_key, None)
                continue
            if linear is not None:
                x = (raw[b + x_i] - x_min) * sx
                x = 0.0 if x < 0.0 else (width_mm if x > width_mm else x)
                y = (raw[b + y_i] - y_min) * sy
                y = 0.0 if y < 0.0 else (height_mm if y > height_mm else y)
            else:
                x, y = to_mm(raw[b + x_i], raw[b + y_i])
            previous = live.get(live_key)
            if previous is None:
                touch_id = state.next_id
                state.next_id = touch_id + 1
            else:
                touch_id = previous.id
                if missed:
                    missed.pop(live_key, None)
            contact = live[live_key] = new(contact_type)  # every field set here: see _CONTACT_FIELDS
            contact.id = touch_id
            contact.t = frame_t
            contact.x = x
            contact.y = y
            if width_i is None:
                contact.major = contact.minor = contact.angle = NAN
            else:
                major = raw[b + width_i] * w_scale
                minor = raw[b + height_i] * h_scale if height_i is not None else major
                if azimuth_i is not None:
                    contact.angle = ((raw[b + azimuth_i] - az_min) * az_scale) % pi
                else:
                    contact.angle = 0.0 if major >= minor else _HALF_PI
                if major < minor:
                    major, minor = minor, major
                contact.major = major
                contact.minor = minor
            contact.pressure = NAN if pressure_i is None else (raw[b + pressure_i] - p_min) * p_inv
            contact.confidence = True if confidence is None else confidence != 0
            contact.kind = kind
            seen_at[live_key] = t
        st.received = position
        if count_i is not None and position < st.expected:
            stats.continued_frames += 1
            return frames
        # the frame is complete: _sync and _emit, inline
        if not live.keys() <= seen:
            dec._settle_unseen(compiled, rid)
        st.received = 0
        seen.clear()
        if not live and not state.last_frame_nonempty:
            return frames
        contacts = tuple(live.values())
        state.last_frame_nonempty = bool(contacts)
        stats.frames += 1
        frame = new(frame_type)  # every field set here: see _FRAME_FIELDS
        frame.t = frame_t
        frame.device = device_id
        frame.contacts = contacts
        frames.append(frame)
        return frames

    return decode


def _router(dec: HidDecoder, routes: Mapping[int, tuple[Callable[[float, bytes], list[Frame]], int]]) -> Callable[[float, bytes], list[Frame]]:
    """``feed`` for a device with frame readers: a report of theirs goes straight to its
    reader; anything else (another report, a short one) to ``HidDecoder.feed``, which
    counts it and says what is wrong."""
    feed, stats, get = HidDecoder.feed, dec.stats, routes.get
    if not dec._uses_ids:
        ((decode, need),) = routes.values()

        def entry_without_ids(t: float, data: bytes) -> list[Frame]:
            if len(data) < need:
                return feed(dec, t, data)
            stats.reports += 1
            return decode(t, data)

        return entry_without_ids

    def entry(t: float, data: bytes) -> list[Frame]:
        route = get(data[0]) if data else None
        if route is None or len(data) < route[1]:
            return feed(dec, t, data)
        stats.reports += 1
        return route[0](t, data)

    return entry


_SLOT_RULES = {"KEY": 0, "SLOT_IS_CONTACTNUMBER": 1, "SLOT_IS_CONTACTID_MINUS_ONE": 2, "CYPRESS": 3, "SLOT_IS_CONTACTID": 4}


def _bits(v: Value | None) -> tuple[int, int, int] | None:
    return None if v is None else (v.bit, v.size, int(v.signed))


def _compiled_frame_reader(dec: HidDecoder, compiled: _Compiled, rid: int) -> Any:
    """The extension's FrameReader for this layout, or None where it cannot read it (a
    geometry that is not linear, a value wider than 32 bits): Python reads those."""
    assert _framereader is not None
    layout = compiled.layout
    values = [layout.scan_time, layout.contact_count]
    slots = []
    for (own_values, own_flags), plan in zip(compiled.reads, compiled.slots, strict=True):
        fields = {**own_values, **own_flags}
        if "contact_key" in fields:  # its identity is its value, in C
            fields["contact_id"] = fields.pop("contact_key")
        values.extend(fields.values())
        slots.append(({name: _bits(v) for name, v in fields.items()}, plan.conversions))
    if compiled.linear is None or any(v is not None and v.size > 32 for v in values):
        return None
    spec = {
        "rid": rid, "uses_ids": int(dec._uses_ids), "payload_bytes": layout.payload_bytes,
        "limited": int(compiled.limited), "mode": compiled.mode, "slot_rule": _SLOT_RULES[dec._slot_rule],
        "id_as_key": int(any("contact_key" in flags for _, flags in compiled.reads)),
        "check_valid": int(not dec._always_valid), "valid_inrange": int(dec._valid_inrange), "nsmu": int(dec._nsmu),
        "valid_confidence": int(dec._valid_confidence), "ignore_duplicates": int(dec._ignore_duplicates),
        "win8_ptp": int(dec._win8_ptp), "scan": _bits(layout.scan_time), "count": _bits(layout.contact_count),
        "scan_modulus": compiled.scan_modulus, "linear": tuple(float(v) for v in compiled.linear),
        "silence": float(dec.silence_timeout), "resync_after": RESYNC_AFTER_S, "max_drift": MAX_DRIFT_S,
        "max_max_contacts": float(MAX_MAX_CONTACTS), "slots": slots,
        "kind": compiled.kind, "device_id": dec.device_id, "live": dec._live, "seen_at": dec._seen_at,
        "missed": dec._missed, "seen": compiled.state.seen, "state": dec._state, "stats": dec.stats,
        "frame_state": compiled.state, "timebase": dec.timebase, "expire": dec._expire,
        "settle": partial(dec._settle_unseen, compiled, rid), "fallback": MethodType(HidDecoder.feed, dec),
        "contact_type": Contact, "frame_type": Frame,
    }
    return _framereader.FrameReader(spec)
