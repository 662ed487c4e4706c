"""A source's steady cursor frames, read by compiled code (``_steadyframe.c``, optional).

While the same fingers stay down, a tracker's frames differ only in the cursors' positions
and the frame id: a frame layout (layout.py) reads them, and the source's stream
(stream.py) writes each position over its session's placement and makes the frame's
contacts. Once a stream has applied such a frame and nothing about it but positions can
change from the next one (:meth:`SourceStream.steady_plan`), a compiled reader does the
layout's read, the frame order's verdict for a frame in order, and the stream's apply, in
one call, on the same Python objects. Anything else (another layout, other sessions, a
value out of range, a frame out of order, a source silent for its release timeout, a
stream changed since) it leaves to Python, untouched. The Python path is the reference:
tests/test_tuio_steady.py compares the two.
"""

from __future__ import annotations

import os
from dataclasses import fields
from typing import Any

from fwd.drivers.tuio.geometry import NO_SHAPE
from fwd.drivers.tuio.layout import FrameLayout
from fwd.drivers.tuio.protocol import NAN, FrameUpdate
from fwd.drivers.tuio.stream import SourceStream
from fwd.model import Contact, Frame

STEADY_SPEC_VERSION = 2  # the spec steady_reader builds and how it is read; the extension must match
try:  # the compiled reader (drivers/tuio/_steadyframe.c), when it was built
    from fwd.drivers.tuio import _steadyframe
except ImportError:  # pragma: no cover - the Python path decodes the same
    _steadyframe = None
if os.environ.get("FWD_TUIO_PURE_PYTHON") or getattr(_steadyframe, "SPEC_VERSION", None) != STEADY_SPEC_VERSION:
    _steadyframe = None  # asked for, or a stale build from another checkout: decode in Python

_CONTACT_DEFAULTS = {f.name: f.default for f in fields(Contact)}
#: whether steady frames can be read by compiled code here
AVAILABLE = _steadyframe is not None


def steady_reader(layout: FrameLayout, stream: SourceStream, update: FrameUpdate, release_timeout: float,
                  max_contacts: int) -> Any | None:
    """A reader of ``stream``'s next frames of ``layout`` (``update``, which ``layout`` read,
    was just applied), made the stream's own (``stream.steady``); None when the stream is
    not steady or the extension is not built. Its ``read(data, t)`` is the frame, or None
    for Python to decode."""
    if _steadyframe is None:
        return None
    if update.duplicate_ids:
        return None  # an alive list's repeated ids are counted for each frame of the layout: Python counts them
    plan = stream.steady_plan(update)
    if plan is None or not plan or len(plan) > max_contacts:
        return None
    geometry, order = stream.geometry, stream.order
    spec = {
        "length": layout.length, "fixed": list(layout.fixed), "set_offsets": list(layout.set_offsets),
        "fseq_offset": layout.fseq_offset, "session_ids": list(update.samples["cursor"]),
        "contacts": plan, "flip_x": geometry.flip_x, "flip_y": geometry.flip_y,
        "width_mm": float(geometry.width_mm), "height_mm": float(geometry.height_mm),
        "release_timeout": release_timeout, "stream": stream, "order": order,
        "major": NO_SHAPE.major, "minor": NO_SHAPE.minor, "angle": NO_SHAPE.angle, "pressure": NAN,
        "confidence": _CONTACT_DEFAULTS["confidence"], "kind": _CONTACT_DEFAULTS["kind"],
        "contact_type": Contact, "frame_type": Frame,
    }
    reader = _steadyframe.SteadyReader(spec)
    stream.steady = reader
    return reader
