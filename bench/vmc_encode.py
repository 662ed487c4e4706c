"""One VMC frame of fwd's character (21 bones), built and sent, next to python-osc's builders.

Rows:
  fwd encode          ``VmcStream.pose``: a daemon ``pose`` message (JSON-decoded) to the two
                      datagrams of its frame, every conversion included (world scale,
                      heading, rest-pose fix, Unity axes);
  fwd encode + send   the same plus ``sendto`` of both datagrams to a local UDP socket;
  python-osc build    ``OscMessageBuilder`` / ``OscBundleBuilder`` building the same two
                      bundles from numbers already converted (so it does less work than
                      the fwd rows);
  python-osc + send   the same plus ``sendto``.
Poses come from the daemon's live stage on a simulated walk. Each figure is the best of
five passes over every pose. Run: ``python bench/vmc_encode.py``.
"""

from __future__ import annotations

import platform
import socket
import sys
import time
from collections.abc import Callable
from typing import Any

from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.osc_packet import OscPacket

from fwd.daemon import Daemon
from fwd.engines.performers import Performers
from fwd.engines.vmc import VmcStream
from fwd.live import LiveStage
from fwd.motion.world import WorldScale

PASSES = 5
SIM = "sim:?type=walk&path=turn90&count=1&seed=5"
Message = tuple[str, list[Any]]


def poses() -> tuple[list[tuple[str, str, dict[str, Any]]], list[dict[str, Any]]]:
    seen: list[tuple[str, str, dict[str, Any]]] = []
    # a still host clock: poses paced by stream time alone, every frame of the walk
    Daemon([SIM], None, live=LiveStage(60.0), on_event=lambda k, d, b: seen.append((k, d, b)),
           clock=lambda: 0.0).run()
    return [m for m in seen if m[0] == "skeleton"], [b for k, _, b in seen if k == "pose"]


def best_us(run: Callable[[], int]) -> float:
    times = []
    for _ in range(PASSES):
        start = time.perf_counter()
        frames = run()
        times.append((time.perf_counter() - start) / frames * 1e6)
    return min(times)


def python_osc_bundles(bundles: list[list[Message]]) -> list[bytes]:
    out = []
    for messages in bundles:
        builder = OscBundleBuilder(IMMEDIATELY)
        for address, args in messages:
            message = OscMessageBuilder(address=address)
            for arg in args:
                message.add_arg(arg)
            builder.add_content(message.build())
        out.append(builder.build().dgram)
    return out


def decoded(datagrams: list[memoryview]) -> list[list[Message]]:
    return [[(m.message.address, list(m.message.params)) for m in OscPacket(bytes(d)).messages] for d in datagrams]


def main() -> int:
    skeletons, bodies = poses()
    performers = Performers(WorldScale())
    for kind, device, body in skeletons:
        performers.observe(kind, device, body)
    character = performers.followed()
    assert character is not None
    stream = VmcStream(performers)
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = receiver.getsockname()
    frames = [decoded(stream.pose(character, b)) for b in bodies]

    def fwd_encode() -> int:
        for body in bodies:
            stream.pose(character, body)
        return len(bodies)

    def fwd_send() -> int:
        for body in bodies:
            for datagram in stream.pose(character, body):
                sender.sendto(datagram, target)
        return len(bodies)

    def osc_build() -> int:
        for frame in frames:
            python_osc_bundles(frame)
        return len(frames)

    def osc_send() -> int:
        for frame in frames:
            for datagram in python_osc_bundles(frame):
                sender.sendto(datagram, target)
        return len(frames)

    sizes = [len(d) for d in stream.pose(character, bodies[0])]
    same = [bytes(d) for d in stream.pose(character, bodies[-1])] == python_osc_bundles(frames[-1])
    bones = sum(1 for bundle in frames[0] for address, _ in bundle if address == "/VMC/Ext/Bone/Pos")
    print(f"python {platform.python_version()} on {platform.machine()}; {len(bodies)} poses of a simulated walk, "
          f"{bones} bones, datagrams {sizes} bytes; python-osc's bytes identical: {same}")
    rows = [("fwd encode", fwd_encode), ("fwd encode + send", fwd_send),
            ("python-osc build", osc_build), ("python-osc + send", osc_send)]
    results = {name: best_us(run) for name, run in rows}
    print(f"\n{'path':<20}{'us/frame':>10}{'% of a core at 60 Hz':>24}")
    for name, us in results.items():
        print(f"{name:<20}{us:>10.1f}{us * 60 / 1e4:>23.2f}%")
    print(f"\npython-osc build / fwd encode: {results['python-osc build'] / results['fwd encode']:.1f}x")
    receiver.close(); sender.close()
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
