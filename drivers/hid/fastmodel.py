"""Building model values fast on the report hot path.

fwd.model's frozen dataclasses spend most of their construction time in their generated
``__init__`` (object.__setattr__ per field: 2.3 us for a Contact on the bench machine).
Setting the slots through their descriptors builds the identical object in half the time.
If the model's fields ever differ from what is wired here, the plain constructors are used.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from fwd.model import Contact, ContactKind, Frame

_CONTACT_FIELDS = ("id", "t", "x", "y", "major", "minor", "angle", "pressure", "confidence", "kind")
_FRAME_FIELDS = ("t", "device", "contacts")


def _setters(cls: type, names: tuple[str, ...]) -> tuple[Any, ...] | None:
    if tuple(f.name for f in fields(cls)) != names:
        return None
    try:
        return tuple(cls.__dict__[name].__set__ for name in names)
    except (KeyError, AttributeError):
        return None


_C = _setters(Contact, _CONTACT_FIELDS)
_F = _setters(Frame, _FRAME_FIELDS)


if _C is not None:
    _c_id, _c_t, _c_x, _c_y, _c_major, _c_minor, _c_angle, _c_pressure, _c_conf, _c_kind = _C

    def make_contact(
        ident: int, t: float, x: float, y: float, major: float, minor: float, angle: float,
        pressure: float, confidence: bool, kind: ContactKind, _new: Any = object.__new__,
    ) -> Contact:
        c = _new(Contact)
        _c_id(c, ident)
        _c_t(c, t)
        _c_x(c, x)
        _c_y(c, y)
        _c_major(c, major)
        _c_minor(c, minor)
        _c_angle(c, angle)
        _c_pressure(c, pressure)
        _c_conf(c, confidence)
        _c_kind(c, kind)
        return c

    def retime(c: Contact, t: float) -> Contact:
        """The same contact at time ``t``."""
        return make_contact(c.id, t, c.x, c.y, c.major, c.minor, c.angle, c.pressure, c.confidence, c.kind)

else:  # pragma: no cover - only if fwd.model changes shape

    def make_contact(ident, t, x, y, major, minor, angle, pressure, confidence, kind, _new=None):  # type: ignore[no-untyped-def]
        return Contact(ident, t, x, y, major, minor, angle, pressure, confidence, kind)

    def retime(c: Contact, t: float) -> Contact:
        return Contact(c.id, t, c.x, c.y, c.major, c.minor, c.angle, c.pressure, c.confidence, c.kind)


if _F is not None:
    _f_t, _f_device, _f_contacts = _F

    def make_frame(t: float, device: str, contacts: tuple[Contact, ...], _new: Any = object.__new__) -> Frame:
        f = _new(Frame)
        _f_t(f, t)
        _f_device(f, device)
        _f_contacts(f, contacts)
        return f

else:  # pragma: no cover

    def make_frame(t: float, device: str, contacts: tuple[Contact, ...], _new: Any = None) -> Frame:
        return Frame(t, device, contacts)
