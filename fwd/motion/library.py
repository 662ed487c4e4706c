"""A user's own clip library: a folder of BVH files with a small manifest, used instead of
the generated canonical clips (e.g. clips cut from the CMU database).

``clips.json`` in the folder::

    {"clips": [
        {"type": "walk", "file": "walk.bvh", "loop": [64, 100]},
        {"type": "jump_long", "file": "long_jump.bvh", "unit_to_m": 0.01}
    ]}

``loop`` is the frame range [start, stop) of one gait cycle (frame ``stop`` must exist and
look like frame ``start``); without it a cycle is searched for. ``unit_to_m`` defaults to
detection from the skeleton's size. Jump types are never looped.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwd.errors import MotionError
from fwd.motion.bvh import read_bvh
from fwd.motion.gaits import CYCLIC_TYPES, LOCOMOTION_TYPES, canonical_clip
from fwd.motion.skeleton import Clip

MANIFEST = "clips.json"


@dataclass(frozen=True)
class LibraryEntry:
    locomotion_type: str
    path: Path
    loop: tuple[int, int] | None
    unit_to_m: float | None


class ClipLibrary:
    """Clips by locomotion type; types the folder lacks fall back to the canonical clips."""

    def __init__(self, entries: dict[str, LibraryEntry]) -> None:
        self.entries = entries
        self._cache: dict[str, Clip] = {}

    @classmethod
    def from_folder(cls, folder: str | Path) -> ClipLibrary:
        folder = Path(folder)
        manifest = folder / MANIFEST
        try:
            data = json.loads(manifest.read_text(encoding="utf-8"))
        except OSError as exc:
            raise MotionError(f"{manifest}: cannot read the clip manifest: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise MotionError(f"{manifest}:{exc.lineno}: not valid JSON: {exc.msg}") from None
        if not isinstance(data, dict) or not isinstance(data.get("clips"), list):
            raise MotionError(f"{manifest}: expected an object with a list under 'clips'")
        entries: dict[str, LibraryEntry] = {}
        for index, item in enumerate(data["clips"]):
            entry = _entry(item, index, folder, manifest)
            if entry.locomotion_type in entries:
                raise MotionError(f"{manifest}: clip {index}: a {entry.locomotion_type!r} clip is already listed")
            entries[entry.locomotion_type] = entry
        return cls(entries)

    def clip(self, locomotion_type: str) -> Clip:
        if locomotion_type not in LOCOMOTION_TYPES:
            raise MotionError(f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}")
        entry = self.entries.get(locomotion_type)
        if entry is None:
            return canonical_clip(locomotion_type)
        if locomotion_type not in self._cache:
            self._cache[locomotion_type] = load_user_clip(entry.path, locomotion_type, entry.loop, entry.unit_to_m)
        return self._cache[locomotion_type].copy()


def load_user_clip(
    path: str | Path, locomotion_type: str, loop: tuple[int, int] | None = None, unit_to_m: float | None = None
) -> Clip:
    """A BVH clip prepared for editing as ``locomotion_type`` (loop range checked)."""
    clip = read_bvh(Path(path), unit_to_m=unit_to_m)
    if clip.frame_count < 2:
        raise MotionError(f"{path}: a clip needs at least 2 frames, this one has {clip.frame_count}")
    cyclic = locomotion_type in CYCLIC_TYPES
    clip.meta["cyclic"] = cyclic
    if loop is not None and cyclic:
        start, stop = loop
        if not (0 <= start < stop < clip.frame_count):
            raise MotionError(
                f"{path}: loop range [{start}, {stop}) must lie inside the clip's {clip.frame_count} frames"
            )
        clip.meta["loop"] = (start, stop)
    return clip


def _entry(item: Any, index: int, folder: Path, manifest: Path) -> LibraryEntry:
    where = f"{manifest}: clip {index}"
    if not isinstance(item, dict):
        raise MotionError(f"{where}: expected an object")
    kind = item.get("type")
    if kind not in LOCOMOTION_TYPES:
        raise MotionError(f"{where}: unknown type {kind!r}; known: {', '.join(LOCOMOTION_TYPES)}")
    file = item.get("file")
    if not isinstance(file, str) or not file:
        raise MotionError(f"{where}: 'file' must name a BVH file in {folder}")
    path = (folder / file).resolve()
    if not path.is_file():
        raise MotionError(f"{where}: {path} does not exist")
    loop = item.get("loop")
    if loop is not None:
        if not (isinstance(loop, list) and len(loop) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in loop)):
            raise MotionError(f"{where}: 'loop' must be [start, stop] frame numbers, got {loop!r}")
        loop = (loop[0], loop[1])
    unit = item.get("unit_to_m")
    if unit is not None and (isinstance(unit, bool) or not isinstance(unit, (int, float)) or not unit > 0):
        raise MotionError(f"{where}: 'unit_to_m' must be a positive number, got {unit!r}")
    return LibraryEntry(kind, path, loop, float(unit) if unit is not None else None)
