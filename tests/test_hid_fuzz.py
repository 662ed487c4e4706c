"""Seeded fuzzing of the descriptor parser and report decoder: only fwd's typed errors."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import pytest

from fwd.drivers.hid.datasheet import datasheet
from fwd.drivers.hid.decoder import make_hid_decoder
from fwd.drivers.hid.descriptor import ReportDescriptor, parse_hex
from fwd.drivers.hid.summary import summarize
from fwd.errors import FwdError, ParseError
from fwd.model import DeviceInfo

SEED = 20121212
INFO = DeviceInfo(name="fuzz", uri="replay:fuzz", bus="usb", vendor_id=0x1234, product_id=0x5678)
# item prefixes of every kind, so random descriptors reach deep into the state machine
PREFIXES = [0x05, 0x06, 0x09, 0x0A, 0x0B, 0x15, 0x16, 0x25, 0x26, 0x27, 0x35, 0x45, 0x46, 0x55, 0x65, 0x66,
            0x75, 0x85, 0x95, 0x96, 0xA4, 0xB4, 0x19, 0x29, 0xA9, 0xA1, 0xC0, 0x81, 0x91, 0xB1, 0xFE]


@pytest.fixture(scope="module")
def descriptors(corpus: Path) -> list[bytes]:
    entries = json.loads((corpus / "hid" / "descriptors.json").read_text())
    return [parse_hex(e["descriptor_hex"]) for e in entries]


def mutate(data: bytes, rng: random.Random) -> bytes:
    buf = bytearray(data)
    for _ in range(rng.randint(1, 6)):
        choice = rng.random()
        if choice < 0.4 and buf:
            buf[rng.randrange(len(buf))] = rng.randrange(256)
        elif choice < 0.6 and buf:
            del buf[rng.randrange(len(buf)) :]
        elif choice < 0.8:
            pos = rng.randrange(len(buf) + 1)
            buf[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 5)))
        elif buf:
            start = rng.randrange(len(buf))
            buf[start : start + rng.randint(1, 8)] = b""
    return bytes(buf)


def random_descriptor(rng: random.Random) -> bytes:
    out = bytearray()
    for _ in range(rng.randint(1, 80)):
        prefix = rng.choice(PREFIXES)
        out.append(prefix)
        size = (0, 1, 2, 4)[prefix & 3] if prefix != 0xFE else rng.randint(0, 3)
        out.extend(rng.randrange(256) for _ in range(size))
    return bytes(out)


def exercise(descriptor: bytes, rng: random.Random, reports: int) -> None:
    """Parse, summarise, describe and decode; every failure must be a FwdError."""
    try:
        parsed = ReportDescriptor.parse(descriptor)
        summarize(parsed)
        datasheet(descriptor)
        decoder = make_hid_decoder(descriptor, INFO, "fuzz")
    except FwdError:
        return
    ids = decoder.decodable_report_ids
    t = 0.0
    for _ in range(reports):
        t += rng.choice((0.001, 0.008, 0.02, 0.3))
        rid = rng.choice(ids) if rng.random() < 0.9 else rng.randrange(256)
        length = rng.choice((0, 1, 2, 8, 32, 64, 300))
        body = bytes(rng.randrange(256) for _ in range(length))
        report = bytes([rid]) + body if decoder.digitizer.descriptor.uses_report_ids else body
        try:
            frames = decoder.feed(t, report)
        except ParseError:
            continue
        frames += decoder.tick(t + rng.random() * 0.2)
        for frame in frames:
            assert len({c.id for c in frame.contacts}) == len(frame.contacts)
            for c in frame.contacts:
                assert math.isfinite(c.x) and math.isfinite(c.y)


def test_mutated_corpus_descriptors(descriptors: list[bytes]) -> None:
    rng = random.Random(SEED)
    for _ in range(600):
        exercise(mutate(rng.choice(descriptors), rng), rng, reports=20)


def test_random_descriptors() -> None:
    rng = random.Random(SEED + 1)
    for _ in range(3000):
        exercise(random_descriptor(rng), rng, reports=5)


def test_random_reports_on_real_descriptors(descriptors: list[bytes]) -> None:
    rng = random.Random(SEED + 2)
    for descriptor in descriptors:
        exercise(descriptor, rng, reports=150)
