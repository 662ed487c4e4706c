"""The wire format: topics, message bodies and their schemas.

Every message is two ZeroMQ frames: the topic ``fwd.v1.<kind>.<device>.`` and a UTF-8 JSON
body ``{"v": 1, "seq": n, "t": seconds, ...}``. ``seq`` counts per topic, so a gap in it
means this subscriber lost messages. Readers ignore keys they do not know.

The schemas below are the documentation the README repeats and the tests check.
"""

from __future__ import annotations

import json
from typing import Any

import orjson

from fwd.model import Contact, DeviceInfo, Footprint, Performance, TouchEvent, json_value

MAJOR = 1
MINOR = 1
KINDS = ("contact", "footprint", "performance", "class", "path", "animation", "pose", "skeleton", "device", "hb",
         "snapshot")

NUMBER = (int, float)
NULLABLE_NUMBER = (int, float, type(None))

# kind -> required key -> accepted types (beyond the common v / seq / t / device)
SCHEMAS: dict[str, dict[str, tuple[type, ...]]] = {
    "contact": {"contacts": (list,)},
    "footprint": {
        "performance": (int,), "x": NUMBER, "y": NUMBER, "t_down": NUMBER,
        "t_up": NULLABLE_NUMBER, "touches": (list,), "merged": (bool,), "final": (bool,),
    },
    "performance": {
        "state": (str,), "performance": (int,), "t_begin": NUMBER, "t_end": NUMBER,
        "footprints": (list,), "excluded": (dict,),
    },
    "class": {"performance": (int,), "type": (str,), "probabilities": (dict,)},
    "path": {"performance": (int,), "points": (list,), "iterations": (int,), "length_mm": NUMBER},
    "animation": {"performance": (int,), "format": (str,), "clip": (dict,)},
    "pose": {
        "performance": (int,), "frame": (int,), "type": (str,), "confidence": NUMBER,
        "provisional": (bool,), "scale": (str,), "root": (list,), "feet": (dict,),
        "joints": (list,), "root_rotation": (list,),
    },
    "skeleton": {
        "performance": (int,), "scale": (str,), "joints": (list,), "parents": (list,),
        "offsets": (list,), "scale_factor": NUMBER, "units": (str,),
    },
    "device": {"state": (str,), "info": (dict,), "stats": (dict,)},
    "hb": {"uptime": NUMBER, "devices": (int,)},
    # a late subscriber's first message: the cached messages it missed, each {topic, body}
    "snapshot": {"messages": (list,)},
}
CONTACT_KEYS: dict[str, tuple[type, ...]] = {
    "event": (str,), "id": (int,), "x": NUMBER, "y": NUMBER, "major": NULLABLE_NUMBER,
    "minor": NULLABLE_NUMBER, "angle": NULLABLE_NUMBER, "pressure": NULLABLE_NUMBER,
}
PERFORMANCE_STATES = ("begin", "update", "end")
POSE_SCALES = ("finger",)  # pose positions and skeleton offsets: the performer's finger scale
#: why a performance ended: its idle gap passed, its device closed (a finite source ended),
#: was lost or failed, or the daemon reloaded or shut down
END_CAUSES = ("idle", "closed", "lost", "failed", "reload", "shutdown")
#: why an ended performance carries no (or only part of its) analysis: the analysis raised,
#: too many were waiting when it ended (a live source cannot wait), or the daemon stopped
#: before it finished
UNANALYSED_REASONS = ("failed", "overload", "unfinished")
DEVICE_STATES = ("open", "lost", "retrying", "closed", "failed")


def topic(kind: str, device: str) -> bytes:
    return f"fwd.v{MAJOR}.{kind}.{device}.".encode()


#: where a late subscriber's ``snapshot`` comes when its subscription matches this topic
SNAPSHOT_TOPIC = topic("snapshot", "fwd")
#: how the snapshot topic of any other subscription ends (no message topic does: theirs end in ".")
SNAPSHOT_SUFFIX = b"snapshot"


def snapshot_topic(prefix: bytes) -> bytes:
    """The topic of the ``snapshot`` that catches up a subscriber of ``prefix``: one its own
    subscription lets through, so ``fwd.v1.snapshot.fwd.`` when that starts with ``prefix``,
    else ``prefix`` followed by ``snapshot`` (``fwd.v1.device`` -> ``fwd.v1.devicesnapshot``)."""
    return SNAPSHOT_TOPIC if SNAPSHOT_TOPIC.startswith(prefix) else prefix + SNAPSHOT_SUFFIX


def parse_topic(raw: bytes) -> tuple[str, str]:
    """(kind, device) of a topic; ValueError if it is not an fwd v1 topic. A snapshot's topic
    (see :func:`snapshot_topic`) is kind ``snapshot`` of device ``fwd``."""
    if raw.endswith(SNAPSHOT_SUFFIX) and raw.startswith(f"fwd.v{MAJOR}.".encode()):
        return "snapshot", "fwd"
    parts = raw.decode("utf-8").split(".")
    if len(parts) < 5 or parts[0] != "fwd" or parts[1] != f"v{MAJOR}" or parts[-1] != "":
        raise ValueError(f"not an fwd v{MAJOR} topic: {raw!r}")
    return parts[2], ".".join(parts[3:-1])


def unpack_snapshot(body: dict[str, Any]) -> list[tuple[bytes, dict[str, Any]]]:
    """The (topic, body) messages a ``snapshot`` carries, as if each had come on its own."""
    return [(item["topic"].encode(), item["body"]) for item in body.get("messages", [])
            if isinstance(item, dict) and isinstance(item.get("topic"), str) and isinstance(item.get("body"), dict)]


def encode(body: dict[str, Any]) -> bytes:
    """Compact UTF-8 JSON. orjson, because it encodes the wire's bodies 15-30 times faster than
    ``json`` (bench/encoding.py, one run: a 10-contact ``contact`` body 2.7 against 72.6 µs,
    a ``pose`` 3.1 against 101.5 µs, an ``animation`` clip 0.9 against 13.9 ms; msgspec
    4.5 / 4.5 / 2,100 µs). It writes NaN as null, where ``json`` would refuse the body; what
    it does not take (numpy floats, integers past 64 bits) goes through ``json``. Keys are
    text in nearly every body, and orjson's option for other keys slows every body it is
    given: it is asked for only when a body needs it."""
    try:
        return orjson.dumps(body)
    except TypeError:  # a key that is not text, or a value orjson does not take
        pass
    try:
        return orjson.dumps(body, option=orjson.OPT_NON_STR_KEYS)
    except TypeError:
        return json.dumps(body, separators=(",", ":"), allow_nan=False).encode()


def validate(kind: str, body: dict[str, Any]) -> list[str]:
    """Problems with a message body (empty when it matches its schema)."""
    problems = []
    if kind not in SCHEMAS:
        return [f"unknown kind {kind!r}"]
    common = {"v": (int,), "seq": (int,), "t": NUMBER, "device": (str,)}
    for key, types in {**common, **SCHEMAS[kind]}.items():
        if key not in body:
            problems.append(f"{kind}: missing {key!r}")
        elif not isinstance(body[key], types) or (isinstance(body[key], bool) and bool not in types):
            problems.append(f"{kind}: {key!r} has type {type(body[key]).__name__}")
    if kind == "contact":
        for i, contact in enumerate(body.get("contacts", [])):
            for key, types in CONTACT_KEYS.items():
                if not isinstance(contact, dict) or not isinstance(contact.get(key, ...), types):
                    problems.append(f"contact[{i}]: bad or missing {key!r}")
    if kind == "performance" and body.get("state") not in PERFORMANCE_STATES:
        problems.append(f"performance: state {body.get('state')!r} not in {PERFORMANCE_STATES}")
    if kind == "device" and body.get("state") not in DEVICE_STATES:
        problems.append(f"device: state {body.get('state')!r} not in {DEVICE_STATES}")
    if kind == "snapshot":
        for i, item in enumerate(body.get("messages", [])):
            if not (isinstance(item, dict) and isinstance(item.get("topic"), str) and isinstance(item.get("body"), dict)):
                problems.append(f"snapshot: messages[{i}] is not {{topic, body}}")
    if kind == "pose":
        problems += _pose_problems(body)
    if kind == "skeleton":
        problems += _skeleton_problems(body)
    return problems


def _numbers(value: Any, count: int) -> bool:
    return isinstance(value, list) and len(value) == count and all(
        isinstance(v, NUMBER) and not isinstance(v, bool) for v in value)


def _pose_problems(body: dict[str, Any]) -> list[str]:
    problems = []
    if body.get("scale") not in POSE_SCALES:
        problems.append(f"pose: scale {body.get('scale')!r} not in {POSE_SCALES}")
    if not _numbers(body.get("root"), 3):
        problems.append("pose: 'root' must be [x, y, z]")
    feet = body.get("feet")
    if not (isinstance(feet, dict) and all(_numbers(feet.get(side), 3) for side in ("left", "right"))):
        problems.append("pose: 'feet' must be {\"left\": [x, y, z], \"right\": [x, y, z]}")
    joints = body.get("joints")
    if not (isinstance(joints, list) and joints and all(_numbers(q, 4) for q in joints)):
        problems.append("pose: 'joints' must be a list of [w, x, y, z]")
    if not _numbers(body.get("root_rotation"), 4):
        problems.append("pose: 'root_rotation' must be [w, x, y, z]")
    confidence = body.get("confidence")
    if isinstance(confidence, NUMBER) and not 0.0 <= confidence <= 1.0:
        problems.append(f"pose: confidence {confidence} outside 0..1")
    return problems


def _skeleton_problems(body: dict[str, Any]) -> list[str]:
    names, parents, offsets = body.get("joints"), body.get("parents"), body.get("offsets")
    if not (isinstance(names, list) and isinstance(parents, list) and isinstance(offsets, list)):
        return []  # the type checks above already said so
    problems = []
    if not (len(names) == len(parents) == len(offsets)):
        problems.append("skeleton: joints, parents and offsets differ in length")
    if not all(isinstance(p, int) and -1 <= p < i for i, p in enumerate(parents)):
        problems.append("skeleton: every parent must be -1 (the root) or an earlier joint")
    if not all(_numbers(o, 3) for o in offsets):
        problems.append("skeleton: 'offsets' must be [x, y, z] per joint")
    if body.get("scale") not in POSE_SCALES:
        problems.append(f"skeleton: scale {body.get('scale')!r} not in {POSE_SCALES}")
    return problems


# -- bodies (without v / seq, which the publisher adds) --------------------------------------
#: a contact's body with no shape, its keys in the wire's order: copied, then filled in, it is
#: made in half the time a dictionary of nine keys is built anew
_BARE_CONTACT: dict[str, Any] = {"event": "", "id": 0, "x": 0.0, "y": 0.0, "major": None, "minor": None,
                                 "angle": None, "pressure": None, "confidence": True}


def contact_body(t: float, events: list[TouchEvent]) -> dict[str, Any]:
    """A ``contact`` body: each event's contact in the wire's keys (a frame's ten at a time,
    at its rate: one loop, not a call per contact)."""
    contacts = []
    for event in events:
        c: Contact = event.contact
        major, minor, angle, pressure = c.major, c.minor, c.angle, c.pressure
        if major != major and minor != minor and angle != angle and pressure != pressure:
            # all four NaN (only NaN differs from itself): a bare point, as most trackers send
            body = _BARE_CONTACT.copy()
            body["event"], body["id"], body["x"], body["y"] = event.kind, c.id, c.x, c.y
            body["confidence"] = c.confidence
        else:
            # json_value's own test for a float, written out (a float is finite exactly when
            # it minus itself is 0, and NaN, a shape a tracker does not report, becomes null)
            body = {
                "event": event.kind, "id": c.id, "x": c.x, "y": c.y,
                "major": (major if major - major == 0.0 else None) if type(major) is float else json_value(major),
                "minor": (minor if minor - minor == 0.0 else None) if type(minor) is float else json_value(minor),
                "angle": (angle if angle - angle == 0.0 else None) if type(angle) is float else json_value(angle),
                "pressure": (pressure if pressure - pressure == 0.0 else None) if type(pressure) is float
                else json_value(pressure),
                "confidence": c.confidence,
            }
        contacts.append(body)
    return {"t": t, "contacts": contacts}


def footprint_body(performance: Performance, footprint: Footprint, final: bool, t: float | None = None) -> dict[str, Any]:
    """``t`` is when this was decided (stream time); a footprint's own times are in the body."""
    body = json_value(footprint.to_json())
    body.update({"t": footprint.t_down if t is None else t, "performance": performance.index, "final": final})
    return body


def performance_body(
    performance: Performance, state: str, t: float | None = None, ended_by: str = "", unanalysed: str = ""
) -> dict[str, Any]:
    """``t`` is when this was decided (stream time), ``t_begin``/``t_end`` the performance's
    own span. An ``end`` says why (``ended_by``) and, for a performance set aside instead of
    analysed, ``discarded`` with the reason; ``unanalysed`` (one of UNANALYSED_REASONS) when
    its analysis did not come through."""
    body: dict[str, Any] = {
        "t": performance.t_end if t is None else t,
        "state": state,
        "performance": performance.index,
        "t_begin": performance.t_begin,
        "t_end": performance.t_end,
        "footprints": [json_value(f.to_json()) for f in performance.footprints],
        "excluded": dict(performance.excluded),
    }
    if state == "end":
        if ended_by:
            body["ended_by"] = ended_by
        if performance.discarded:
            body["discarded"] = performance.discarded
        if unanalysed:
            body["unanalysed"] = unanalysed
    body.update(json_value(performance.analysis.to_json()))
    return body


def pose_body(t: float, performance: int, frame: int, locomotion_type: str, confidence: float,
              provisional: bool, root: list[float], feet: dict[str, list[float]], joints: list[list[float]],
              scale: str = "finger") -> dict[str, Any]:
    """One live pose: positions in table mm (z up), rotations wxyz (``joints[0]`` is the root's)."""
    return {
        "t": t, "performance": performance, "frame": frame, "type": locomotion_type,
        "confidence": confidence, "provisional": provisional, "scale": scale, "root": root,
        "feet": feet, "joints": joints, "root_rotation": joints[0],
    }


def skeleton_body(t: float, performance: int, skeleton: dict[str, Any], scale: str = "finger") -> dict[str, Any]:
    """The live character's skeleton, sent before its first pose (``skeleton`` as
    :meth:`fwd.motion.live.LiveCharacter.skeleton_json` gives it)."""
    return {"t": t, "performance": performance, "scale": scale, **skeleton}


def class_body(performance: Performance, t: float) -> dict[str, Any] | None:
    analysis = performance.analysis
    if analysis.type is None:
        return None
    return {"t": t, "performance": performance.index, "type": analysis.type,
            "probabilities": json_value(analysis.probabilities)}


def path_body(performance: Performance, t: float) -> dict[str, Any] | None:
    path = performance.analysis.path
    if path is None:
        return None
    return {"t": t, "performance": performance.index, **json_value(path.to_json())}


def animation_body(performance: Performance, t: float) -> dict[str, Any] | None:
    clip = performance.analysis.animation_clip
    if clip is None:
        return None
    return {"t": t, "performance": performance.index, "format": "fwd-clip-json", "clip": clip}


def ended_bodies(
    performance: Performance, t: float, ended_by: str, unanalysed: str = ""
) -> list[tuple[str, dict[str, Any]]]:
    """Every message a finished performance sends, in order: its ``end``, then what analysis
    made of it (``class``, ``path``, ``animation``; none for a discarded one)."""
    end = performance_body(performance, "end", t, ended_by, unanalysed)
    messages: list[tuple[str, dict[str, Any]]] = [("performance", end)]
    for kind, build in (("class", class_body), ("path", path_body), ("animation", animation_body)):
        body = build(performance, t)
        if body is not None:
            messages.append((kind, body))
    return messages


def device_body(t: float, info: DeviceInfo, state: str, stats: dict[str, Any], error: str = "") -> dict[str, Any]:
    return {"t": t, "state": state, "info": info.to_json(), "stats": stats, "error": error}
