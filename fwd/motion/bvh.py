"""BVH read/write: case-insensitive channel names, per-joint rotation order, position
channels on any joint, End Sites, units converted to metres (Y up, as BVH is).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwd.errors import BVHError, MotionError
from fwd.motion import quat
from fwd.motion.skeleton import Clip, Skeleton, find_leg

_CHANNELS = {
    f"{axis}{kind}" for axis in "xyz" for kind in ("position", "rotation")
}
# (unit in metres, name): typical source units; auto-detection picks the one that makes
# the rest skeleton about as tall as a person
KNOWN_UNITS = ((1.0, "m"), (0.01, "cm"), (0.001, "mm"), (0.0254, "inch"), (0.056444, "CMU mb2"))
_HUMAN_LEG_M = 0.82
_HUMAN_REST_SPAN_M = 1.6


@dataclass
class _Token:
    text: str
    line: int


class _Tokens:
    def __init__(self, lines: list[str], source: str) -> None:
        self.source = source
        self.items: list[_Token] = []
        self.motion_line = len(lines)
        for number, line in enumerate(lines, start=1):
            words = line.split()
            if words and words[0].upper() == "MOTION":
                self.motion_line = number
                break
            self.items.extend(_Token(w, number) for w in words)
        self.pos = 0
        self.last_line = self.items[-1].line if self.items else 1

    def error(self, message: str, line: int | None = None) -> BVHError:
        where = line if line is not None else self.peek_line()
        return BVHError(f"{self.source}:{where}: {message}")

    def peek_line(self) -> int:
        return self.items[self.pos].line if self.pos < len(self.items) else self.last_line

    def next(self, what: str) -> _Token:
        if self.pos >= len(self.items):
            raise self.error(f"unexpected end of hierarchy, expected {what}")
        token = self.items[self.pos]
        self.pos += 1
        return token

    def expect(self, word: str) -> _Token:
        token = self.next(repr(word))
        if token.text.upper() != word.upper():
            raise self.error(f"expected {word!r}, found {token.text!r}", token.line)
        return token

    def number(self, what: str) -> float:
        token = self.next(what)
        try:
            value = float(token.text)
        except ValueError:
            raise self.error(f"expected {what}, found {token.text!r}", token.line) from None
        if not math.isfinite(value):
            raise self.error(f"{what} is not finite: {token.text!r}", token.line)
        return value


class _Builder:
    def __init__(self) -> None:
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[tuple[float, float, float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_sites: list[bool] = []


def read_bvh(source: str | Path, unit_to_m: float | None = None, name: str = "") -> Clip:
    """Parse a BVH file (path) or BVH text; ``unit_to_m`` None detects cm/m/inch/mb2 units."""
    if isinstance(source, Path) or "\n" not in source:  # BVH text always spans lines
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise BVHError(f"{path}: cannot read: {exc.strerror or exc}") from None
        label, name = str(path), name or path.stem
    else:
        text, label = str(source), name or "<bvh text>"
    lines = text.splitlines()
    tokens = _Tokens(lines, label)
    builder = _Builder()
    if not tokens.items:
        raise BVHError(f"{label}:1: empty file, expected HIERARCHY")
    tokens.expect("HIERARCHY")
    root = tokens.next("ROOT")
    if root.text.upper() != "ROOT":
        raise tokens.error(f"expected 'ROOT', found {root.text!r}", root.line)
    _parse_joint(tokens, builder, parent=-1)
    if tokens.pos < len(tokens.items):
        extra = tokens.items[tokens.pos]
        if extra.text.upper() == "ROOT":
            raise tokens.error("more than one ROOT is not supported", extra.line)
        raise tokens.error(f"unexpected {extra.text!r} after the hierarchy", extra.line)
    if tokens.motion_line >= len(lines) + 1 or tokens.motion_line == len(lines):
        raise BVHError(f"{label}:{len(lines)}: missing MOTION section")
    channel_count = sum(len(c) for c in builder.channels)
    data, fps = _parse_motion(lines, tokens.motion_line, channel_count, label)
    offsets = np.asarray(builder.offsets, dtype=float).reshape(-1, 3)
    skeleton = Skeleton(
        tuple(builder.names), tuple(builder.parents), offsets, tuple(builder.channels),
        tuple(builder.end_sites),
    )
    unit = unit_to_m if unit_to_m is not None else detect_unit(skeleton)
    clip = _clip_from_channels(skeleton, data, fps, name)
    clip = clip.scaled(unit)
    clip.meta["unit_to_m"] = unit
    clip.meta["source"] = label
    return clip


def _parse_joint(tokens: _Tokens, b: _Builder, parent: int) -> None:
    name_token = tokens.next("joint name")
    index = len(b.names)
    b.names.append(name_token.text)
    b.parents.append(parent)
    b.end_sites.append(False)
    b.channels.append(())
    b.offsets.append((0.0, 0.0, 0.0))
    tokens.expect("{")
    tokens.expect("OFFSET")
    b.offsets[index] = tuple(tokens.number("OFFSET value") for _ in range(3))  # type: ignore[assignment]
    if tokens.pos < len(tokens.items) and tokens.items[tokens.pos].text.upper() == "CHANNELS":
        tokens.next("CHANNELS")
        count_token = tokens.next("channel count")
        if not count_token.text.isdigit():
            raise tokens.error(f"expected a channel count, found {count_token.text!r}", count_token.line)
        names = []
        for _ in range(int(count_token.text)):
            token = tokens.next("channel name")
            lowered = token.text.lower()
            if lowered not in _CHANNELS:
                raise tokens.error(f"unknown channel {token.text!r}", token.line)
            names.append(lowered)
        b.channels[index] = tuple(names)
    while True:
        token = tokens.next("JOINT, End Site or '}'")
        word = token.text.upper()
        if word == "}":
            return
        if word == "JOINT":
            _parse_joint(tokens, b, index)
        elif word == "END":
            tokens.expect("Site")
            _parse_end_site(tokens, b, index)
        else:
            raise tokens.error(f"expected JOINT, End Site or '}}', found {token.text!r}", token.line)


def _parse_end_site(tokens: _Tokens, b: _Builder, parent: int) -> None:
    tokens.expect("{")
    tokens.expect("OFFSET")
    offset = tuple(tokens.number("OFFSET value") for _ in range(3))
    tokens.expect("}")
    b.names.append(f"{b.names[parent]}_End")
    b.parents.append(parent)
    b.offsets.append(offset)  # type: ignore[arg-type]
    b.channels.append(())
    b.end_sites.append(True)


def _header_value(line: str, key: str, label: str, number: int) -> str:
    head, _, value = line.partition(":")
    if head.strip().lower() != key.lower() or not value.strip():
        raise BVHError(f"{label}:{number}: expected '{key}: value', found {line.strip()!r}")
    return value.strip()


def _parse_motion(lines: list[str], motion_line: int, channels: int, label: str) -> tuple[np.ndarray, float]:
    rest = [(n, l) for n, l in enumerate(lines[motion_line:], start=motion_line + 1) if l.strip()]
    if len(rest) < 2:
        raise BVHError(f"{label}:{motion_line}: MOTION needs 'Frames:' and 'Frame Time:' lines")
    (n_frames_line, frames_text), (n_time_line, time_text) = rest[0], rest[1]
    frames_value = _header_value(frames_text, "Frames", label, n_frames_line)
    time_value = _header_value(time_text, "Frame Time", label, n_time_line)
    try:
        frames = int(frames_value)
        if frames < 0:
            raise ValueError
    except ValueError:
        raise BVHError(f"{label}:{n_frames_line}: bad frame count {frames_value!r}") from None
    try:
        frame_time = float(time_value)
    except ValueError:
        raise BVHError(f"{label}:{n_time_line}: bad frame time {time_value!r}") from None
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise BVHError(f"{label}:{n_time_line}: frame time must be positive, got {time_value!r}")
    body = rest[2:]
    values = _frame_values(body, label)
    needed = frames * channels
    if values.size < needed:
        last = body[-1][0] if body else n_time_line
        complete = values.size // channels if channels else 0
        raise BVHError(
            f"{label}:{last}: 'Frames: {frames}' declared but only {complete} complete frames of "
            f"{channels} channels follow"
        )
    if values.size > needed:
        line = _line_of_value(body, needed)
        raise BVHError(f"{label}:{line}: more motion data than 'Frames: {frames}' x {channels} channels")
    return values.reshape(frames, channels), 1.0 / frame_time


def _frame_values(body: list[tuple[int, str]], label: str) -> np.ndarray:
    try:
        values = np.array(" ".join(l for _, l in body).split(), dtype=float)
    except ValueError:
        for number, line in body:
            for word in line.split():
                try:
                    float(word)
                except ValueError:
                    raise BVHError(f"{label}:{number}: bad motion value {word!r}") from None
        raise
    if not np.all(np.isfinite(values)):
        index = int(np.flatnonzero(~np.isfinite(values))[0])
        raise BVHError(f"{label}:{_line_of_value(body, index)}: motion value is not finite")
    return values


def _line_of_value(body: list[tuple[int, str]], index: int) -> int:
    count = 0
    for number, line in body:
        count += len(line.split())
        if count > index:
            return number
    return body[-1][0] if body else 0


def _clip_from_channels(skeleton: Skeleton, data: np.ndarray, fps: float, name: str) -> Clip:
    frames = data.shape[0]
    joints = skeleton.joint_count
    rotations = quat.identity((frames, joints))
    positions = np.broadcast_to(skeleton.offsets, (frames, joints, 3)).copy()
    column = 0
    for j, names in enumerate(skeleton.channels):
        block = data[:, column : column + len(names)]
        column += len(names)
        order = skeleton.rotation_order(j)
        rot_cols = [i for i, c in enumerate(names) if c.endswith("rotation")]
        if rot_cols:
            rotations[:, j] = quat.from_euler(order, block[:, rot_cols]) if frames else quat.identity((0,))
        for i, c in enumerate(names):
            if c.endswith("position"):
                positions[:, j, "xyz".index(c[0])] = block[:, i]
    return Clip(skeleton, fps, rotations, positions, name=name)


def detect_unit(skeleton: Skeleton) -> float:
    """Unit (metres per BVH unit) that gives the skeleton human leg length (or height)."""
    legs = [_one_leg_length(skeleton, side) for side in ("left", "right")]
    legs = [x for x in legs if x is not None]
    if legs:
        size, target = float(np.mean(legs)), _HUMAN_LEG_M
    else:
        rest = skeleton.rest_positions()
        size, target = float(rest[:, 1].max() - rest[:, 1].min()), _HUMAN_REST_SPAN_M
    if not size > 0:
        return 1.0
    return min((u for u, _ in KNOWN_UNITS), key=lambda u: abs(math.log(size * u / target)))


def _one_leg_length(skeleton: Skeleton, side: str) -> float | None:
    try:
        leg = find_leg(skeleton, side)
    except MotionError:
        return None
    return float(np.linalg.norm(skeleton.offsets[leg.knee]) + np.linalg.norm(skeleton.offsets[leg.ankle]))


def write_bvh(clip: Clip, decimals: int = 6) -> str:
    """BVH text of ``clip`` in metres; every joint keeps its channels and rotation order."""
    lines = ["HIERARCHY"]
    _write_joint(clip, 0, 0, lines, decimals)
    lines.append("MOTION")
    lines.append(f"Frames: {clip.frame_count}")
    lines.append(f"Frame Time: {1.0 / clip.fps:.{max(decimals, 7)}f}")
    # rounding first, then adding 0.0, prints tiny negatives as "0.000000", not "-0.000000"
    columns = np.round(_channel_columns(clip), decimals) + 0.0
    fmt = f"%.{decimals}f"
    for row in columns:
        lines.append(" ".join(fmt % v for v in row))
    return "\n".join(lines) + "\n"


def _write_joint(clip: Clip, joint: int, depth: int, lines: list[str], decimals: int) -> None:
    sk = clip.skeleton
    pad = "\t" * depth
    fmt = f"%.{decimals}f"
    offset = " ".join(fmt % v for v in np.round(sk.offsets[joint], decimals) + 0.0)
    if sk.end_sites[joint]:
        lines += [f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {offset}", f"{pad}}}"]
        return
    keyword = "ROOT" if sk.parents[joint] < 0 else "JOINT"
    lines += [f"{pad}{keyword} {sk.names[joint]}", f"{pad}{{", f"{pad}\tOFFSET {offset}"]
    if sk.channels[joint]:
        names = " ".join(c[0].upper() + c[1:] for c in sk.channels[joint])
        lines.append(f"{pad}\tCHANNELS {len(sk.channels[joint])} {names}")
    for child in sk.children(joint):
        _write_joint(clip, child, depth + 1, lines, decimals)
    lines.append(f"{pad}}}")


def _channel_columns(clip: Clip) -> np.ndarray:
    sk = clip.skeleton
    blocks = []
    for j, names in enumerate(sk.channels):
        if not names:
            continue
        order = sk.rotation_order(j)
        euler = quat.to_euler(order, clip.rotations[:, j]) if order else None
        block = np.empty((clip.frame_count, len(names)))
        rot_index = 0
        for i, c in enumerate(names):
            if c.endswith("position"):
                block[:, i] = clip.positions[:, j, "xyz".index(c[0])]
            else:
                block[:, i] = euler[:, rot_index]  # type: ignore[index]
                rot_index += 1
        blocks.append(block)
    return np.concatenate(blocks, axis=1) if blocks else np.zeros((clip.frame_count, 0))
