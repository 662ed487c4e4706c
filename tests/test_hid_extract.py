"""The compiled HID value readers agree with the plain bit arithmetic on random layouts."""

from __future__ import annotations

import random

from fwd.drivers.hid.digitizer import Value
from fwd.drivers.hid.extract import compile_reader


def random_layout(rng: random.Random) -> tuple[dict[str, Value], dict[str, Value], int]:
    values: dict[str, Value] = {}
    flags: dict[str, Value] = {}
    bit = rng.choice([0, 0, rng.randrange(0, 16)])
    for n in range(rng.randint(1, 7)):
        size = rng.choice([1, 1, 4, 6, 8, 8, 12, 16, 16, 24, 32, rng.randint(1, 40)])
        signed = size > 1 and rng.random() < 0.3
        low, high = (-(1 << (size - 1)), (1 << (size - 1)) - 1) if signed else (0, (1 << size) - 1)
        value = Value(0x30 + n, bit, size, low, high, 0, 0, 0, 0)
        (flags if size == 1 and rng.random() < 0.6 else values)[f"v{n}"] = value
        bit += size + rng.choice([0, 0, 0, rng.randrange(0, 9)])
    return values, flags, (bit + 7) // 8 + rng.randrange(0, 3)


def test_compiled_readers_match_value_read() -> None:
    rng = random.Random(1234)
    for _ in range(3000):
        values, flags, payload_bytes = random_layout(rng)
        id_bytes = rng.choice([0, 1])
        reader = compile_reader(values, flags, payload_bytes, id_bytes)
        for _ in range(3):
            payload = bytes(rng.randrange(256) for _ in range(payload_bytes))
            report = (b"\x07" if id_bytes else b"") + payload
            number = int.from_bytes(payload, "little")
            got = reader.read(report, reader.offset)
            for name, value in values.items():
                assert got[reader.values[name]] == value.read(number), (name, value)
            for name, value in flags.items():
                index, bits = reader.flags[name]
                assert bool(got[index] & bits) == bool(value.read(number)), (name, value)
