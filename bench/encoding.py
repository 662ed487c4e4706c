"""Encoding the wire's message bodies: json against orjson and msgspec, per message kind.

Bodies are real: a 10-contact ``contact`` body from ``fwd.wire.contact_body``, and the
first ``pose`` and the ``animation`` clip that ``fwd run``'s daemon publishes for one
simulated walk. Every encoder must give bytes that decode to the same value as the
standard library's (the wire stays UTF-8 JSON); a row says "differs" otherwise.
Figures are µs per body, best of 7 alternating runs. Run: ``python bench/encoding.py``.
"""

from __future__ import annotations

import importlib
import json
import math
import sys
import time
from collections.abc import Callable
from typing import Any

from fwd import wire
from fwd.model import Contact, TouchEvent

Encoder = Callable[[dict[str, Any]], bytes]
ROUNDS = 7


def stdlib_json(body: dict[str, Any]) -> bytes:
    return json.dumps(body, separators=(",", ":"), allow_nan=False).encode()


def encoders() -> dict[str, Encoder]:
    found: dict[str, Encoder] = {"json": stdlib_json, "fwd.wire.encode": wire.encode}
    try:
        found["orjson"] = importlib.import_module("orjson").dumps
    except ImportError:
        pass
    try:
        found["msgspec"] = importlib.import_module("msgspec.json").Encoder().encode
    except ImportError:
        pass
    return found


def contact_body(contacts: int = 10) -> dict[str, Any]:
    events = [TouchEvent("move", Contact(i + 1, 12.5, 40.0 + 31.7 * i, 210.25 + 0.001 * i, 11.2, 9.8, 0.61, math.nan),
                         "tuio-table", None) for i in range(contacts)]
    return {"v": wire.MINOR, "seq": 1234, "device": "tuio-table", **wire.contact_body(12.5, events)}


def daemon_bodies() -> dict[str, dict[str, Any]]:
    """The first pose and the animation the daemon publishes for one simulated walk."""
    from fwd.analyzing import make_analyzer
    from fwd.daemon import Daemon
    from fwd.live import LiveStage

    bodies: dict[str, dict[str, Any]] = {}

    def keep(kind: str, device: str, body: dict[str, Any]) -> None:
        bodies.setdefault(kind, {"v": wire.MINOR, "seq": 1, "device": device, **body})

    daemon = Daemon(["sim:?type=walk&count=1&seed=2"], None, on_event=keep, live=LiveStage(),
                    on_performance=make_analyzer(animate=True))
    daemon.run(seconds=120)
    return {kind: bodies[kind] for kind in ("pose", "animation") if kind in bodies}


def best_us(encode: Encoder, body: dict[str, Any], repeat: int) -> float:
    start = time.perf_counter()
    for _ in range(repeat):
        encode(body)
    return (time.perf_counter() - start) / repeat * 1e6


def main() -> int:
    bodies = {"contact (10)": contact_body(), **daemon_bodies()}
    chosen = encoders()
    print(f"python {sys.version.split()[0]}; µs per body, best of {ROUNDS} alternating runs")
    print(f"{'body':<14}{'bytes':>8}" + "".join(f"{name:>17}" for name in chosen))
    for name, body in bodies.items():
        reference = stdlib_json(body)
        repeat = max(20, int(2e5 / len(reference)))
        best = {encoder: math.inf for encoder in chosen}
        for _ in range(ROUNDS):
            for encoder, encode in chosen.items():
                best[encoder] = min(best[encoder], best_us(encode, body, repeat))
        cells = []
        for encoder, encode in chosen.items():
            same = json.loads(encode(body)) == json.loads(reference)
            cells.append(f"{best[encoder]:9.1f} ({best['json'] / best[encoder]:4.1f}×)" if same else f"{'differs':>17}")
        print(f"{name:<14}{len(reference):8d}" + "".join(f"{c:>17}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
