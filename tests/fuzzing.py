"""Seeded mutators for the fuzz suites, and the rule they check: bad input raises fwd's own
typed errors (FwdError) and nothing else.

Mutators: byte flips, truncation, huge numbers, bytes that are not UTF-8, and (for JSON)
values of the wrong type. Every suite runs a fixed seed, so a failure names a trial that
fails again the same way.
"""

from __future__ import annotations

import json
import random
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from fwd.errors import FwdError

HUGE_NUMBERS = (b"1e308", b"-1e308", b"99999999999999999999999", b"-2147483649", b"4294967296", b"1e-320",
                b"nan", b"inf", b"-0", b"18446744073709551616")
WRONG_TYPES: tuple[Any, ...] = (None, True, "text", "", [], [1, 2], {}, {"x": 1}, -1, 1.5, 2**64, 1e308)
NUMBER = re.compile(rb"-?\d+(\.\d+)?")


def flip_bytes(data: bytes, rng: random.Random) -> bytes:
    buf = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        if buf:
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
    return bytes(buf)


def truncate(data: bytes, rng: random.Random) -> bytes:
    return data[: rng.randrange(len(data) + 1)]


def huge_number(data: bytes, rng: random.Random) -> bytes:
    numbers = list(NUMBER.finditer(data))
    if not numbers:
        return data + rng.choice(HUGE_NUMBERS)
    hit = rng.choice(numbers)
    return data[: hit.start()] + rng.choice(HUGE_NUMBERS) + data[hit.end():]


def not_utf8(data: bytes, rng: random.Random) -> bytes:
    at = rng.randrange(len(data) + 1)
    return data[:at] + rng.choice([b"\x80", b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x00\xfe"]) + data[at:]


def splice(data: bytes, rng: random.Random) -> bytes:
    """A piece of the input copied elsewhere (repeated fields, duplicated lines)."""
    if not data:
        return data
    start = rng.randrange(len(data))
    piece = data[start:start + rng.randint(1, 32)]
    at = rng.randrange(len(data) + 1)
    return data[:at] + piece + data[at:]


BYTE_MUTATORS: tuple[Callable[[bytes, random.Random], bytes], ...] = (flip_bytes, truncate, huge_number, not_utf8, splice)


def mutate_bytes(data: bytes, rng: random.Random, rounds: int = 2) -> bytes:
    for _ in range(rng.randint(1, rounds)):
        data = rng.choice(BYTE_MUTATORS)(data, rng)
    return data


def wrong_json_type(value: Any, rng: random.Random) -> Any:
    """``value`` (parsed JSON) with one value somewhere replaced by one of another type."""
    if isinstance(value, dict) and value and rng.random() < 0.8:
        key = rng.choice(list(value))
        return {**value, key: wrong_json_type(value[key], rng)}
    if isinstance(value, list) and value and rng.random() < 0.8:
        index = rng.randrange(len(value))
        return [*value[:index], wrong_json_type(value[index], rng), *value[index + 1:]]
    return rng.choice([v for v in WRONG_TYPES if type(v) is not type(value)])


def mutate_json_line(line: str, rng: random.Random) -> str:
    """A JSON line with a value of the wrong type, or its bytes mutated (then decoded back
    leniently, so the file gets the bytes that are not UTF-8 as they are)."""
    if rng.random() < 0.5:
        try:
            return json.dumps(wrong_json_type(json.loads(line), rng))
        except ValueError:
            pass
    return mutate_bytes(line.encode("utf-8", "surrogateescape"), rng).decode("utf-8", "surrogateescape")


@dataclass
class Outcomes:
    """What a suite saw: inputs accepted, typed errors, and untyped exceptions (the bugs)."""

    accepted: int = 0
    typed: int = 0
    untyped: list[str] = field(default_factory=list)

    def run(self, trial: int, action: Callable[[], object]) -> None:
        try:
            action()
        except FwdError:
            self.typed += 1
        except Exception as exc:  # noqa: BLE001 - exactly what the suite looks for
            self.untyped.append(f"trial {trial}: {type(exc).__name__}: {exc}"[:300])
        else:
            self.accepted += 1

    def check(self, trials: int) -> None:
        assert self.untyped == [], f"{len(self.untyped)} untyped exceptions in {trials} trials:\n" + "\n".join(self.untyped[:10])
        assert self.accepted + self.typed == trials
