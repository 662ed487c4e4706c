"""The HID decoder's fast paths decode exactly as the slot-by-slot reference does.

Two fast paths exist (drivers/hid/fastpath.py): the compiled frame reader (_framereader.c,
where it is built) and Python whole-report frame readers (uniform.py and a closure per
layout). Both are optimisations only: on every corpus recording, and on random
reports against every corpus descriptor, each must give the same frames, the same errors
and the same statistics as ``make_hid_decoder(..., read_whole_reports=False)``.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path
from typing import Any

import pytest

from fwd.drivers.hid import fastpath
from fwd.drivers.hid.decoder import make_hid_decoder
from fwd.drivers.hid.descriptor import parse_hex
from fwd.drivers.hid.digitizer import Value
from fwd.drivers.hid.hidrecorder import RecordedHidDevice, read_hid_recording
from fwd.drivers.hid.uniform import compile_uniform
from fwd.errors import FwdError
from fwd.model import DeviceInfo, Frame

RECORDINGS = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
FILES = sorted(str(p.relative_to(RECORDINGS)) for p in RECORDINGS.rglob("*.hid")) if RECORDINGS.is_dir() else []


def _same(a: Any) -> Any:
    """A frame's contents, NaN made comparable."""
    return "nan" if isinstance(a, float) and math.isnan(a) else a


def _frames(frames: list[Frame]) -> list[tuple]:
    return [
        (f.t, f.device, [tuple(_same(getattr(c, k)) for k in c.__slots__) for c in f.contacts])  # type: ignore[attr-defined]
        for f in frames
    ]


def _run(decoder: Any, reports: list[tuple[float, bytes]]) -> tuple[list[tuple], list[str], dict, tuple]:
    frames: list[Frame] = []
    errors: list[str] = []
    for t, report in reports:
        try:
            frames.extend(decoder.feed(t, report))
        except FwdError as exc:
            errors.append(str(exc))
    end = reports[-1][0] if reports else 0.0
    frames.extend(decoder.tick(end + 0.05))
    frames.extend(decoder.flush(end + 1.0))
    clock = (decoder.timebase.last_scan, decoder.timebase.resyncs)
    return _frames(frames), errors, decoder.stats.to_json(), clock


@pytest.fixture(params=["compiled", "python"])
def accelerate(request: pytest.FixtureRequest) -> bool:
    """Each fast path in turn: the compiled frame reader, then the Python one."""
    if request.param == "compiled" and fastpath._framereader is None:
        pytest.skip("the compiled frame reader is not built here (no C compiler at install?)")
    return request.param == "compiled"


def _pair(descriptor: bytes, info: DeviceInfo, accelerate: bool) -> tuple[Any, Any]:
    fast = make_hid_decoder(descriptor, info, "dev", accelerate=accelerate)
    reference = make_hid_decoder(descriptor, info, "dev", read_whole_reports=False)
    return fast, reference


@pytest.mark.parametrize("rel", FILES)
def test_fast_paths_match_the_reference_on_every_recording(rel: str, accelerate: bool) -> None:
    for device in read_hid_recording(RECORDINGS / rel):
        fast, reference = _pair(device.descriptor, device.info, accelerate)
        assert _run(fast, device.reports) == _run(reference, device.reports), device.info.name


def test_the_fast_paths_are_taken(corpus: Path, accelerate: bool) -> None:
    """The fast paths must actually be used, or this suite would compare the reference
    with itself."""
    layouts = fast = devices = compiled_feeds = 0
    for path in sorted((corpus / "hid" / "recordings").rglob("*.hid")):
        for device in read_hid_recording(path):
            decoder = make_hid_decoder(device.descriptor, device.info, "dev", accelerate=accelerate)
            devices += 1
            compiled_feeds += decoder.implementation == "compiled"
            assert decoder.implementation in ({"compiled"} if accelerate else {"python", "reference"})
            for compiled in decoder._layouts.values():
                layouts += 1
                fast += compiled.decode is not None
    assert layouts > 100 and fast / layouts > (0.99 if accelerate else 0.9)
    assert compiled_feeds == (devices if accelerate else 0)


def test_random_reports_decode_alike_on_every_descriptor(corpus: Path, accelerate: bool) -> None:
    """Random payloads with valid report ids (so the slot loops run with every switch and
    value pattern), against every corpus descriptor; seeded."""
    rng = random.Random(20261216)
    entries = json.loads((corpus / "hid" / "descriptors.json").read_text())
    checked = 0
    for entry in entries:
        descriptor = parse_hex(entry["descriptor_hex"])
        info = DeviceInfo(name=entry["name"], uri="test:", bus=entry["bus"] or 3,
                          vendor_id=_hex(entry["vendor_id"]), product_id=_hex(entry["product_id"]))
        try:
            fast, reference = _pair(descriptor, info, accelerate)
        except FwdError:
            continue
        ids = fast.decodable_report_ids
        size = max(c.need for c in fast._layouts.values())
        reports = []
        t = 0.0
        for _ in range(300):
            t += rng.choice((0.004, 0.008, 0.2))
            payload = bytes(rng.getrandbits(8) if rng.random() < 0.7 else 0 for _ in range(size))
            rid = rng.choice(ids)
            report = (bytes([rid]) + payload[1:]) if fast._uses_ids else payload
            reports.append((t, report[: rng.choice((len(report), len(report), len(report) - 1))]))
        assert _run(fast, reports) == _run(reference, reports), info.name
        checked += 1
    assert checked > 50


def _hex(value: str | int | None) -> int:
    return value if isinstance(value, int) else int(value or "0", 16)


def _value(bit: int, size: int = 8, logical_max: int = 255) -> Value:
    return Value(usage=0, bit=bit, size=size, logical_min=0, logical_max=logical_max,
                 physical_min=0, physical_max=0, unit=0, unit_exponent=0)


def test_slots_laid_out_alike_share_one_reader() -> None:
    slots = [{"x": _value(8 + 40 * k, 16, 4095), "y": _value(24 + 40 * k, 16, 4095)} for k in range(3)]
    flags = [{"tip": _value(40 * k, 1, 1)} for k in range(3)]
    uniform = compile_uniform(slots, flags, {"count": _value(120)}, 16, 1)
    assert uniform is not None
    report = bytes([7]) + b"".join(bytes([1, k, 1, 2 * k, 2]) for k in range(3)) + bytes([3])
    raw = uniform.read(report, uniform.offset)
    assert [raw[b + uniform.x] for b in uniform.bases] == [256, 257, 258]
    assert [raw[b + uniform.y] for b in uniform.bases] == [512, 514, 516]
    assert uniform.tip is not None and all(raw[b + uniform.tip[0]] & uniform.tip[1] for b in uniform.bases)
    assert raw[uniform.count] == 3


def test_slots_that_differ_are_read_one_by_one() -> None:
    slots = [{"x": _value(8), "y": _value(16)}, {"x": _value(32), "y": _value(48)}]
    # padding between values is fine (the reader skips it) ...
    assert compile_uniform(slots, [{"tip": _value(0, 1, 1)}, {"tip": _value(24, 1, 1)}], {}, 8, 0) is not None
    # ... a switch in another bit of its byte is not
    assert compile_uniform(slots, [{"tip": _value(0, 1, 1)}, {"tip": _value(25, 1, 1)}], {}, 8, 0) is None
    assert compile_uniform([{"x": _value(8), "y": _value(16)}, {"x": _value(32)}], [{}, {}], {}, 8, 0) is None
