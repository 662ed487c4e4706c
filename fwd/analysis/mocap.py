"""Motion-capture footfalls as finger-scale footprints, and path accuracy against the root.

Reads the derived per-clip data of the shared corpus (`mocap/derived/*.npz`): footprints are
the foot positions (mean of ankle and toe) at the first frame of each contact, contacts
already under way at the clip's start or still on at its end are skipped, and everything is
scaled so the clip's leg length becomes a finger of ``finger_mm``. The true path is the
root's ground track between the mid-times of the first and last contact.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fwd.analysis.footprints import merge_double_stances
from fwd.analysis.path import DEFAULT_BODY, PathEstimate, distance_to_polyline, estimate_path
from fwd.model import Contact, Footprint, Performance, Touch

FINGER_MM = 75.0
GROUPS = ("straight_walk", "turning_walk", "jog_run", "turn_sessions", "jumps")
# Clip classes by gait and path shape (march and sneak count as walks).
CLASSES = ("walk straight", "walk turn", "jog/run straight", "jog/run turn", "jumps")


@dataclass(frozen=True, eq=False)
class MocapClip:
    name: str
    type: str
    tags: tuple[str, ...]
    footprints: list[Footprint]
    true_path: np.ndarray  # (M, 2) mm, root ground track between first and last contact mid-times
    scale: float  # mm per metre
    contacts: np.ndarray  # (C, 2) every foot contact interval (s), including those cut by the clip's ends
    duration: float  # seconds from the first to the last frame

    def performance(self) -> Performance:
        """The clip as a performance: a touch per foot contact, the usable footprints."""
        touches = [
            Touch(i, "mocap", [Contact(i, float(t_down), 0.0, 0.0), Contact(i, float(t_up), 0.0, 0.0)])
            for i, (t_down, t_up) in enumerate(self.contacts)
        ]
        return Performance(0, "mocap", 0.0, self.duration, touches, list(self.footprints), finger_mm=FINGER_MM)

    @property
    def group(self) -> str:
        return clip_group(self.type, self.tags)

    @property
    def turning(self) -> bool:
        return any(tag.startswith(("turn", "curve")) for tag in self.tags)

    @property
    def path_class(self) -> str:
        """One of CLASSES: the gait (walk, jog/run, jump) and whether the clip turns."""
        if self.type.startswith("jump"):
            return "jumps"
        gait = "jog/run" if self.type in ("jog", "run") else "walk"
        return f"{gait} {'turn' if self.turning else 'straight'}"


def clip_group(kind: str, tags: tuple[str, ...]) -> str:
    if kind.startswith("jump"):
        return "jumps"
    if kind in ("jog", "run"):
        return "jog_run"
    if "session" in tags or "curve" in tags:
        return "turn_sessions"
    if any(tag.startswith("turn") for tag in tags):
        return "turning_walk"
    return "straight_walk"


def load_manifest(mocap_dir: Path) -> dict[str, dict]:
    """Manifest entries by derived file stem."""
    entries = json.loads((mocap_dir / "manifest.json").read_text())
    return {Path(entry["derived"]).stem: entry for entry in entries}


def load_clip(npz_path: Path, kind: str, tags: tuple[str, ...], finger_mm: float = FINGER_MM) -> MocapClip:
    with np.load(npz_path) as data:
        fps = float(data["fps"])
        scale = finger_mm / float(data["leg_length_m"])  # mm of table per metre of body
        footfalls = data["footfalls"]
        feet = data["feet_pos"]
        root = data["root_xz"]
    contacts = np.column_stack((footfalls[:, 0], footfalls[:, 1] - 1)) / fps
    usable = footfalls[(footfalls[:, 5] == 0) & (footfalls[:, 6] == 0)]
    raw: list[Footprint] = []
    for index, row in enumerate(usable):
        start, end, side = int(row[0]), int(row[1]), int(row[2])
        ground = feet[start, [2 * side, 2 * side + 1]][:, [0, 2]].mean(axis=0) * scale
        raw.append(Footprint(float(ground[0]), float(ground[1]), start / fps, end / fps, (index,)))
    footprints = merge_double_stances(raw)
    true_path = _true_path(root * scale, usable, fps)
    return MocapClip(npz_path.stem, kind, tags, footprints, true_path, scale, contacts, (len(root) - 1) / fps)


def _true_path(root_mm: np.ndarray, usable: np.ndarray, fps: float) -> np.ndarray:
    if len(usable) == 0:
        return np.zeros((0, 2))
    mids = 0.5 * (usable[:, 0] + usable[:, 1] - 1)
    first, last = int(np.ceil(mids.min())), int(np.floor(mids.max()))
    return root_mm[first : last + 1]


def load_clips(mocap_dir: Path, finger_mm: float = FINGER_MM) -> list[MocapClip]:
    manifest = load_manifest(mocap_dir)
    clips = []
    for stem, entry in sorted(manifest.items()):
        path = mocap_dir / entry["derived"]
        clips.append(load_clip(path, entry["type"], tuple(entry.get("tags", ())), finger_mm))
    return clips


def path_error(clip: MocapClip, estimate: PathEstimate, finger_mm: float = FINGER_MM) -> float:
    """Mean distance (finger lengths) from the clip's true path to the estimated path."""
    if len(clip.true_path) == 0 or len(estimate.points) == 0:
        return float("nan")
    return float(distance_to_polyline(estimate.points, clip.true_path).mean() / finger_mm)


NO_LEAN = "default_no_lean"  # ablation: the default estimator without its lean into turns


def evaluate_clip(clip: MocapClip, methods: tuple[str, ...]) -> dict[str, tuple[float, int, bool]]:
    """Error (finger lengths), iterations and convergence of each method on one clip."""
    results = {}
    for method in methods:
        if method == NO_LEAN:
            estimate = estimate_path(clip.footprints, "default", body=replace(DEFAULT_BODY, lean_gain=0.0))
        else:
            estimate = estimate_path(clip.footprints, method)
        results[method] = (path_error(clip, estimate), estimate.iterations, estimate.converged)
    return results


def leave_one_clip_out(errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cross-validate settings: ``errors[c, g]`` is clip c's error at setting g.

    For each clip, the setting with the lowest mean error on all the other clips, and the
    left-out clip's error at it. Returns (chosen setting per clip, error per clip).
    """
    errors = np.asarray(errors, dtype=float)
    if len(errors) < 2:
        raise ValueError("leave-one-clip-out needs at least two clips")
    others = (errors.sum(axis=0)[None, :] - errors) / (len(errors) - 1)
    chosen = np.argmin(others, axis=1)
    return chosen, errors[np.arange(len(errors)), chosen]
