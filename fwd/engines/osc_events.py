"""fwd's events as plain OSC messages, for TouchDesigner, Max, Unreal's OSC plugin and
Unity OSC packages (pure: a published message in, encoded OSC messages out).

Every message starts with the device; positions on the table are millimetres (x right, y
toward the user), times the stream's seconds, the root in the output world (metres, Y up,
fwd's axes; see the README's table).
"""

from __future__ import annotations

import math
from typing import Any

from fwd.engines import oscwire
from fwd.engines.performers import Character, heading

ADDRESSES = ("/fwd/contact", "/fwd/footprint", "/fwd/performance", "/fwd/class", "/fwd/root")
#: the kinds of published message :func:`event_messages` makes OSC messages of
CARRIED_KINDS = frozenset({"contact", "footprint", "performance", "class", "pose"})


def event_messages(kind: str, device: str, body: dict[str, Any], character: Character | None = None) -> list[bytes]:
    """The OSC messages of one published message (none for kinds OSC does not carry)."""
    if kind == "contact":
        return [oscwire.message("/fwd/contact", device, c["event"], int(c["id"]), float(c["x"]), float(c["y"]))
                for c in body["contacts"]]
    if kind == "footprint":
        t_up = body["t_up"]
        return [oscwire.message(
            "/fwd/footprint", device, int(body["performance"]), float(body["x"]), float(body["y"]),
            float(body["t_down"]), -1.0 if t_up is None else float(t_up), int(body["final"]), int(body["merged"]),
        )]
    if kind == "performance":
        state = "discarded" if body.get("discarded") else body["state"]
        return [oscwire.message(
            "/fwd/performance", device, int(body["performance"]), state, float(body["t_begin"]),
            float(body["t_end"]), len(body["footprints"]),
        )]
    if kind == "class":
        kind_name = body["type"]
        probability = float(body["probabilities"].get(kind_name, 0.0))
        return [oscwire.message("/fwd/class", device, int(body["performance"]), kind_name, probability)]
    if kind == "pose" and character is not None:
        return [_root(device, body, character)]
    return []


def _root(device: str, body: dict[str, Any], character: Character) -> bytes:
    x, y, _ = (float(v) for v in body["root"])
    world = character.hips(body["root"])
    facing = math.degrees(heading(*(float(v) for v in body["root_rotation"])))
    return oscwire.message(
        "/fwd/root", device, int(body["performance"]), int(body["frame"]), x, y, *world, facing,
        str(body["type"]), float(body["confidence"]), int(bool(body["provisional"])),
    )
