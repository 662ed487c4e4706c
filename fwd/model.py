"""The data model shared by every stage.

Units: millimetres in table coordinates (origin top-left of the active area, +x right,
+y toward the user), radians, seconds on one monotonic clock per stream. Unknown
values are NaN in memory and ``null`` on the wire.

Time: ``Frame.t`` is when the device reported the frame; a frame holds every contact live
at that time. ``Contact.t`` is when that contact was last sampled, so ``Contact.t <=
Frame.t``: equal for a contact the frame reported, earlier for one it carried unchanged
(a serial HID panel reports one or a few contacts per report). Drivers keep this rule
(tests/driver_contract.py checks every driver); the tracker stamps every sample it emits
with its frame's time, so from touch events on (touches, footprints, the wire) a sample's
``t`` is its frame's.

Ids: ``Contact.id`` in a driver's frame names a contact while it is down (a HID slot's
contact, a TUIO session id, an evdev tracking id) and may be reused later; ``Touch.id``,
and the id of every sample the tracker emits, is the tracker's, unique in the stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:  # only for the annotations: the model imports no stage
    from fwd.analysis.path import PathEstimate
    from fwd.motion.animation import Animation

NAN = math.nan

#: the eight locomotion types fwd classifies and animates (section 5.1 of the paper)
LOCOMOTION_TYPES = ("walk", "jog", "run", "sneak", "march", "jump_up", "jump_short", "jump_long")
CYCLIC_TYPES = LOCOMOTION_TYPES[:5]
JUMP_TYPES = LOCOMOTION_TYPES[5:]

ContactKind = Literal["finger", "pen", "mouse"]
TouchEventKind = Literal["down", "move", "up"]


# Contact and Frame are built on every report and are treated as immutable values, but they
# are not frozen: a frozen dataclass's __init__ sets each field through object.__setattr__,
# measured here at 3.7 us per Contact against 0.6 us unfrozen. Derive changed copies with
# dataclasses.replace (or Contact.restamped on hot paths), never by assignment.
@dataclass(slots=True)
class Contact:
    """One sampled ellipse of one touch."""

    id: int
    t: float
    x: float
    y: float
    major: float = NAN
    minor: float = NAN
    angle: float = NAN
    pressure: float = NAN
    confidence: bool = True
    kind: ContactKind = "finger"

    def restamped(self, id: int, t: float) -> Contact:  # noqa: A002 - the field's name
        """This sample under another id at another time (the tracker's stable id, its
        frame's time): ``dataclasses.replace(self, id=id, t=t)`` in 0.19 us instead of 1.7,
        by setting every field on a bare instance. tests/test_tracker.py checks that
        every field is copied."""
        copy = object.__new__(Contact)
        copy.id = id
        copy.t = t
        copy.x = self.x
        copy.y = self.y
        copy.major = self.major
        copy.minor = self.minor
        copy.angle = self.angle
        copy.pressure = self.pressure
        copy.confidence = self.confidence
        copy.kind = self.kind
        return copy


@dataclass(slots=True)
class Frame:
    """Every contact present on one device at time ``t``."""

    t: float
    device: str
    contacts: tuple[Contact, ...] = ()


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    """What is known of a device; ``uri`` is the driver URI that opens it."""

    name: str
    uri: str
    bus: str = "virtual"
    vendor_id: int = 0
    product_id: int = 0
    width_mm: float = NAN
    height_mm: float = NAN
    max_contacts: int = 10
    report_rate_hz: float = NAN
    node: str | None = None
    backends: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {f.name: json_value(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_json(cls, data: dict[str, Any], default_uri: str | None = None) -> DeviceInfo:
        """Raises ValueError naming the field when a value has the wrong type (e.g. from a
        recording's header), so a bad description fails where it is read, not downstream.
        ``name`` is required; ``uri`` too unless ``default_uri`` is given; unknown keys are
        ignored (descriptions written by a newer fwd still read)."""
        if not isinstance(data, dict):
            raise ValueError(f"device must be an object, got {data!r}")
        if default_uri is not None and data.get("uri") is None:
            data = {**data, "uri": default_uri}
        for key in ("name", "uri"):
            if key not in data:
                raise ValueError(f"device.{key} is required")
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        for key in ("width_mm", "height_mm", "report_rate_hz"):
            if values.get(key) is None:
                values.pop(key, None)
        backends = values.get("backends") or ()
        if isinstance(backends, list | tuple):
            values["backends"] = tuple(backends)
        for key, value in values.items():
            if not _INFO_CHECKS[key](value):
                raise ValueError(f"device.{key} must be {_INFO_WANTED[key]}, got {value!r}")
        return cls(**values)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_size(value: Any) -> bool:
    """A size or rate: positive and finite (null, for unknown, never reaches the check)."""
    return _is_number(value) and math.isfinite(value) and value > 0


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


_INFO_CHECKS: dict[str, Any] = {
    "name": lambda v: isinstance(v, str), "uri": lambda v: isinstance(v, str), "bus": lambda v: isinstance(v, str),
    "vendor_id": _is_int, "product_id": _is_int, "max_contacts": _is_int,
    "width_mm": _is_size, "height_mm": _is_size, "report_rate_hz": _is_size,
    "node": lambda v: v is None or isinstance(v, str),
    "backends": lambda v: isinstance(v, tuple) and all(isinstance(b, str) for b in v),
}
_INFO_WANTED = {key: "text" for key in ("name", "uri", "bus")} | {
    key: "a whole number" for key in ("vendor_id", "product_id", "max_contacts")
} | {key: "a number above 0, or null" for key in ("width_mm", "height_mm", "report_rate_hz")} | {
    "node": "text or null", "backends": "a list of text",
}


# not frozen, for the reason Contact and Frame are not (above): the tracker makes one for
# every contact of every frame. It is a value all the same: never assign to its fields.
@dataclass(slots=True)
class TouchEvent:
    """A change of one touch, derived by the tracker from consecutive frames."""

    kind: TouchEventKind
    contact: Contact
    device: str
    touch: Touch | None = field(default=None, compare=False, repr=False)  # the whole touch so far


@dataclass(slots=True)
class Touch:
    """A contact's whole life, down to up."""

    id: int
    device: str
    samples: list[Contact] = field(default_factory=list)
    excluded: str | None = None  # reason the segmenter excluded it (palm, stray, ...)

    @property
    def footprint(self) -> Contact:
        """The first point of contact: the paper measures distances from there."""
        return self.samples[0]

    @property
    def t_down(self) -> float:
        return self.samples[0].t

    @property
    def t_up(self) -> float:
        return self.samples[-1].t

    @property
    def duration(self) -> float:
        return self.t_up - self.t_down


@dataclass(frozen=True, slots=True)
class Footprint:
    """A foot plant: one touch, or two merged double-stance touches at their midpoint."""

    x: float
    y: float
    t_down: float
    t_up: float
    touches: tuple[int, ...]
    merged: bool = False

    @property
    def duration(self) -> float:
        return self.t_up - self.t_down

    def to_json(self) -> dict[str, Any]:
        return {
            "x": self.x,
            "y": self.y,
            "t_down": self.t_down,
            "t_up": self.t_up,
            "touches": list(self.touches),
            "merged": self.merged,
        }


@dataclass(slots=True)
class Analysis:
    """What the analysis and motion stages made of one performance (empty until analysed).

    In-process results keep their own types (the path its numpy points, the animation its
    clip object); :meth:`to_json` is the public view that goes on the wire and into
    ``fwd analyze --json``. The animation's clip has its own ``animation`` topic and files.
    """

    path: PathEstimate | None = None
    features: dict[str, list[float]] = field(default_factory=dict)
    type: str | None = None
    probabilities: dict[str, float] = field(default_factory=dict)
    animation: Animation | None = None
    animation_clip: dict[str, Any] | None = None  # the clip as JSON, in the configured world scale
    animation_error: str = ""  # why there is no animation (e.g. a path shorter than one step)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.path is not None:
            out["path"] = self.path.to_json()
        if self.features:
            out["features"] = self.features
        if self.type is not None:
            out["type"] = self.type
            out["probabilities"] = self.probabilities
        if self.animation is not None:
            out["animation"] = self.animation.summary()
        elif self.animation_error:
            out["animation"] = {"error": self.animation_error}
        return out


@dataclass(slots=True)
class Performance:
    """The touches between idle periods, with what analysis made of them."""

    index: int
    device: str
    t_begin: float
    t_end: float
    touches: list[Touch] = field(default_factory=list)
    footprints: list[Footprint] = field(default_factory=list)
    excluded: dict[str, int] = field(default_factory=dict)
    finger_mm: float = NAN
    analysis: Analysis = field(default_factory=Analysis)
    #: why the segmenter set it aside instead of ending it (e.g. "stray"); "" when it ended
    discarded: str = ""

    @property
    def duration(self) -> float:
        return self.t_end - self.t_begin


def json_value(value: Any) -> Any:
    """Make a value JSON-safe: NaN and infinities become None, tuples become lists."""
    if type(value) is float:  # the usual case first: finite exactly when value - value is 0.0
        return value if value - value == 0.0 else None
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, dict):
        return {k: json_value(v) for k, v in value.items()}
    return value


def nan_if_none(value: Any) -> float:
    return NAN if value is None else float(value)
