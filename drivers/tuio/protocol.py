"""TUIO 1.1 and 2.0 messages to per-frame updates (still normalised, no state).

A TUIO 1.1 frame ends with its ``fseq`` message; a TUIO 2.0 frame starts with
``/tuio2/frm``. Splitting on those keeps one update per frame even when a sender packs
several frames into one datagram (nested bundles). Problems with single messages are
returned as issues (the rest of the frame is still usable); a datagram without any TUIO
content raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from fwd.drivers.tuio.geometry import clamp_unit, in_unit_range
from fwd.drivers.tuio.osc import OscDatagram, OscItem, TuioDatagramError, ntp_seconds

NAN = math.nan
Version = Literal["tuio", "tuio2"]  # TUIO 1.1 or 2.0 (also the device id prefix)
Profile = Literal["cursor", "blob"]

TUIO1_PREFIX = "/tuio/"
TUIO2_PREFIX = "/tuio2/"
#: TUIO 1.1 profiles fwd decodes; every other profile (2Dobj, 25Dcur, 3D*, custom) is ignored
TUIO1_PROFILES: dict[str, Profile] = {"2Dcur": "cursor", "2Dblb": "blob"}
TUIO2_COMPONENTS: dict[str, Profile] = {"ptr": "cursor", "bnd": "blob"}
#: the same by full address (one look-up per message instead of a slice and a look-up)
_TUIO1_ADDRESSES: dict[str, Profile] = {TUIO1_PREFIX + name: p for name, p in TUIO1_PROFILES.items()}


@dataclass(slots=True)
class Sample:
    """One ``set`` / ``ptr`` / ``bnd`` record in normalised units."""

    x: float
    y: float
    box_width: float = NAN
    box_height: float = NAN
    box_angle: float = NAN
    radius: float = NAN
    pressure: float = NAN
    hover: bool = False


@dataclass(slots=True)
class FrameUpdate:
    """What one TUIO frame says: alive lists per profile and the samples it sets."""

    protocol: Version
    source: str | None = None
    fseq: int = -1
    device_time: float | None = None
    alive: dict[Profile, list[int]] = field(default_factory=dict)
    samples: dict[Profile, dict[int, Sample]] = field(
        default_factory=lambda: {"cursor": {}, "blob": {}}
    )
    ignored: int = 0
    duplicate_ids: int = 0
    out_of_range: int = 0


def updates_from(datagram: OscDatagram) -> tuple[list[FrameUpdate], list[TuioDatagramError]]:
    """Interpret a parsed datagram; raise when it holds no TUIO message at all."""
    issues: list[TuioDatagramError] = []
    updates: list[FrameUpdate] = []
    current: dict[Version, FrameUpdate] = {}  # the TUIO 2.0 frame under way
    seen_tuio = False
    tuio1: FrameUpdate | None = None
    for item in datagram.messages:
        address, args = item
        if address == CURSOR_ADDRESS and tuio1 is not None and _is_plain_cursor_set(args):
            # what _tuio1_message does for a well-formed 2Dcur set inside the unit square,
            # without its calls: ten of these a frame on a busy table
            samples, session = tuio1.samples["cursor"], args[1]
            if session in samples:
                tuio1.duplicate_ids += 1
            samples[session] = Sample(args[2], args[3])
        elif address.startswith(TUIO1_PREFIX):
            seen_tuio = True
            if tuio1 is None:
                tuio1 = FrameUpdate("tuio")
                updates.append(tuio1)
            if _tuio1_message(tuio1, item, issues):
                tuio1 = None  # fseq closed this frame
        elif address.startswith(TUIO2_PREFIX):
            seen_tuio = True
            if address == "/tuio2/frm" or "tuio2" not in current:
                current["tuio2"] = FrameUpdate("tuio2")
                updates.append(current["tuio2"])
            _tuio2_message(current["tuio2"], item, issues)
        else:
            issues.append(TuioDatagramError("tuio_not_tuio", f"non-TUIO OSC address {item.address!r}"))
    if not seen_tuio:
        raise TuioDatagramError(
            "tuio_not_tuio",
            f"no TUIO message in datagram ({len(datagram.messages)} OSC message(s))",
        )
    return updates, issues


# -- TUIO 1.1 -----------------------------------------------------------------------------
CURSOR_ADDRESS = TUIO1_PREFIX + "2Dcur"


def _is_plain_cursor_set(args: tuple[Any, ...]) -> bool:
    """``set s x y ...`` with an int32 session and float x, y in 0..1."""
    return (
        len(args) >= 4 and args[0] == "set" and type(args[1]) is int
        and type(args[2]) is float and type(args[3]) is float
        and 0.0 <= args[2] <= 1.0 and 0.0 <= args[3] <= 1.0
    )


def _tuio1_message(update: FrameUpdate, item: OscItem, issues: list[TuioDatagramError]) -> bool:
    """Apply one /tuio/ message; True when it was the frame's closing fseq."""
    args = item.args
    if not args or type(args[0]) is not str:
        issues.append(_args_error(item, "first argument must be a command string"))
        return False
    command = args[0]
    profile = _TUIO1_ADDRESSES.get(item.address)
    if command == "set" and profile is not None:  # by far the most frequent: first
        _take_tuio1_set(update, profile, item, args, issues)
    elif command == "source":
        _take_source(update, item, args[1:], issues)
    elif command == "fseq":
        if len(args) >= 2 and _is_int(args[1]):
            update.fseq = args[1]
        else:
            issues.append(_args_error(item, "fseq needs an int32 frame id"))
        return True
    elif profile is None:
        update.ignored += 1
    elif command == "alive":
        _take_alive(update, (profile,), item, args[1:], issues)
    else:
        issues.append(TuioDatagramError("tuio_command", f"{item.address}: unknown command {command!r}"))
    return False


def _take_tuio1_set(
    update: FrameUpdate, profile: Profile, item: OscItem, args: tuple[Any, ...],
    issues: list[TuioDatagramError],
) -> None:
    """``args`` with the command: ``set s x y ...``."""
    if profile == "cursor":  # set s x y X Y m
        if not (len(args) >= 4 and type(args[1]) is int and _are_numbers(args[2:4])):
            issues.append(_args_error(item, "2Dcur set needs s_id(int) x y"))
            return
        sample = _sample(update, item, args[2], args[3], issues)
    else:  # set s x y a w h f X Y A m r
        if not (len(args) >= 7 and type(args[1]) is int and _are_numbers(args[2:7])):
            issues.append(_args_error(item, "2Dblb set needs s_id(int) x y angle width height"))
            return
        sample = _sample(update, item, args[2], args[3], issues)
        if sample is not None:
            sample.box_angle, sample.box_width, sample.box_height = map(float, args[4:7])
    if sample is not None:
        _store(update, profile, args[1], sample)


# -- TUIO 2.0 -----------------------------------------------------------------------------
def _tuio2_message(update: FrameUpdate, item: OscItem, issues: list[TuioDatagramError]) -> None:
    component = item.address[len(TUIO2_PREFIX) :]
    args = item.args
    if component == "frm":
        _take_tuio2_frame(update, item, args, issues)
    elif component == "alv":
        _take_alive(update, ("cursor", "blob"), item, args, issues)
    elif component == "ptr":
        _take_tuio2_pointer(update, item, args, issues)
    elif component == "bnd":
        _take_tuio2_bounds(update, item, args, issues)
    else:
        update.ignored += 1


def _take_tuio2_frame(
    update: FrameUpdate, item: OscItem, args: tuple[Any, ...], issues: list[TuioDatagramError]
) -> None:
    if not (args and _is_int(args[0])):
        issues.append(_args_error(item, "frm needs an int32 frame id"))
        return
    update.fseq = args[0]
    if len(args) >= 2:
        update.device_time = ntp_seconds(args[1])
    if len(args) >= 4:
        _take_source(update, item, args[3:4], issues)


def _take_tuio2_pointer(
    update: FrameUpdate, item: OscItem, args: tuple[Any, ...], issues: list[TuioDatagramError]
) -> None:
    # ptr s_id tu_id c_id x y angle shear radius press [velocities...]
    if not (len(args) >= 5 and all(_is_int(a) for a in args[:3]) and _are_numbers(args[3:5])):
        issues.append(_args_error(item, "ptr needs s_id tu_id c_id (int) x y"))
        return
    extras = args[5:9]
    if not _are_numbers(extras):
        issues.append(_args_error(item, "ptr angle/shear/radius/press must be numbers"))
        return
    sample = _sample(update, item, args[3], args[4], issues)
    if sample is None:
        return
    if len(extras) >= 3:
        sample.radius = float(extras[2])
    if len(extras) >= 4:
        press = float(extras[3])
        sample.hover = press < 0.0  # negative pressure = hovering above the surface
        sample.pressure = press if press > 0.0 else NAN  # 0 = no pressure data
    _store(update, "cursor", args[0], sample)


def _take_tuio2_bounds(
    update: FrameUpdate, item: OscItem, args: tuple[Any, ...], issues: list[TuioDatagramError]
) -> None:
    # bnd s_id x y angle width height area [velocities...]
    if not (len(args) >= 6 and _is_int(args[0]) and _are_numbers(args[1:6])):
        issues.append(_args_error(item, "bnd needs s_id(int) x y angle width height"))
        return
    sample = _sample(update, item, args[1], args[2], issues)
    if sample is not None:
        sample.box_angle, sample.box_width, sample.box_height = map(float, args[3:6])
        _store(update, "blob", args[0], sample)


# -- shared -------------------------------------------------------------------------------
def _take_source(
    update: FrameUpdate, item: OscItem, args: tuple[Any, ...], issues: list[TuioDatagramError]
) -> None:
    if not (args and isinstance(args[0], str) and args[0]):
        issues.append(_args_error(item, "source needs a non-empty string"))
        return
    if update.source is not None and update.source != args[0]:
        issues.append(
            TuioDatagramError("tuio_source", f"{item.address}: source {args[0]!r} inside a frame of {update.source!r}")
        )
        return
    update.source = args[0]


def _take_alive(
    update: FrameUpdate, profiles: tuple[Profile, ...], item: OscItem, ids: tuple[Any, ...],
    issues: list[TuioDatagramError],
) -> None:
    if not all(type(i) is int for i in ids):
        issues.append(_args_error(item, "alive session ids must be int32"))
        return
    unique = list(dict.fromkeys(ids))
    update.duplicate_ids += len(ids) - len(unique)
    for profile in profiles:
        update.alive[profile] = unique


def _sample(
    update: FrameUpdate, item: OscItem, x: Any, y: Any, issues: list[TuioDatagramError]
) -> Sample | None:
    x, y = float(x), float(y)
    if 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0:  # the usual case: one test
        return Sample(x, y)
    if not (math.isfinite(x) and math.isfinite(y)):
        update.out_of_range += 1
        issues.append(_args_error(item, f"non-finite position ({x}, {y})"))
        return None
    if not (in_unit_range(x) and in_unit_range(y)):
        update.out_of_range += 1
        x, y = clamp_unit(x), clamp_unit(y)
    return Sample(x, y)


def _store(update: FrameUpdate, profile: Profile, session: int, sample: Sample) -> None:
    samples = update.samples[profile]
    if session in samples:
        update.duplicate_ids += 1  # two sets for one session in one frame: the last wins
    samples[session] = sample


# exact type tests: the OSC reader returns plain int / float / bool / str, and bool is an int
def _is_int(value: Any) -> bool:
    return type(value) is int


def _are_numbers(values: tuple[Any, ...]) -> bool:
    for value in values:
        if type(value) is not float and type(value) is not int:
            return False
    return True


def _args_error(item: OscItem, problem: str) -> TuioDatagramError:
    return TuioDatagramError("tuio_args", f"{item.address} {item.args[:3]!r}...: {problem}")
