"""Path editing of a canonical clip (paper section 4.3).

The character is scaled so its leg length equals the user's finger length. A cyclic clip
is repeated until its editing handles (foot plants, at motion extrema) can be laid along
the whole target path with their original spacing along the path ("bend, don't
stretch"); a jump is placed, not repeated. Every frame keeps its offset and heading in the path's moving frame
at its (handle-mapped) arc length (Gleicher 2001); then each planted foot is held where
it was put down (Kovar et al. 2002: drift removed, changes blended outside the stance)
with analytic two-bone IK.

Editing runs at the source clip's human scale; the result is scaled at the end.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d, uniform_filter1d

from fwd.errors import MotionError
from fwd.model import Footprint
from fwd.motion import quat
from fwd.motion.animation import Animation
from fwd.motion.contacts import SIDES, ClipGeometry, Stance, find_cycle, flights, foot_contacts, stances
from fwd.motion.gaits import CYCLIC_TYPES, LOCOMOTION_TYPES, canonical_clip
from fwd.motion.ik import MAX_REACH, solve_leg
from fwd.motion.looping import cycle_clip
from fwd.motion.metrics import marker_floors, planted
from fwd.motion.paths import GroundCurve, heading_of, rotate_ground, table_to_world
from fwd.motion.retime import retime_clip
from fwd.motion.skeleton import Clip, forward_kinematics

PATH_SMOOTHING_LEG = 0.25  # target path smoothing (sigma, leg lengths): rounds sharp corners
PATH_SPACING_LEG = 0.02
HAIRPIN_RADIUS_LEG = 0.2  # reversals tighter than this turn radius are walked as a loop
HAIRPIN_STRIDE_FRACTION = 0.15  # ... or than this fraction of the stride, for long strides
MARGIN_CYCLES = 1  # extra cycle before and after, so smoothing and cutting see whole cycles
REACH_BLEND_S = 0.1  # half-width of the root drop that keeps held feet within reach
PLACE_IN_PLACE_LEG = 0.25  # a jump path shorter than this is a jump on the spot
JUMP_DISTANCE_RANGE = 1.3  # a jump's travel follows the path's length within this factor


def animate_along_path(
    path_xy_mm: np.ndarray,
    locomotion_type: str,
    finger_mm: float,
    footprints: Sequence[Footprint] | None = None,
    clip: Clip | None = None,
    retime: bool = False,
) -> Animation:
    """Edit the canonical clip of ``locomotion_type`` (or ``clip``) along ``path_xy_mm``."""
    if locomotion_type not in LOCOMOTION_TYPES:
        raise MotionError(
            f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}"
        )
    if not (isinstance(finger_mm, (int, float)) and math.isfinite(finger_mm) and finger_mm > 0):
        raise MotionError(f"finger length must be a positive number of mm, got {finger_mm!r}")
    path = np.asarray(path_xy_mm, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) == 0:
        raise MotionError(f"path must be an (N, 2) array of table mm, got shape {path.shape}")
    if not np.all(np.isfinite(path)):
        raise MotionError("path has non-finite coordinates")
    source = clip if clip is not None else canonical_clip(locomotion_type)
    if source.frame_count < 2:
        raise MotionError(f"clip {source.name!r} has {source.frame_count} frames; editing needs at least 2")
    source_geometry = ClipGeometry.of(source)
    scale = (finger_mm / 1000.0) / source_geometry.leg
    target = GroundCurve(
        table_to_world(path) / scale,
        spacing=PATH_SPACING_LEG * source_geometry.leg,
        smoothing=PATH_SMOOTHING_LEG * source_geometry.leg,
        hairpin_radius=_turn_radius(source, source_geometry.leg),
    )
    cyclic = _is_cyclic(source, locomotion_type)
    if not cyclic and target.length < PLACE_IN_PLACE_LEG * source_geometry.leg:
        # a path this short has no meaningful direction: jump where it starts, up the table
        target = GroundCurve(table_to_world(path[:1]) / scale, spacing=1.0)
    if cyclic:
        edited = _edit_cyclic(source, target, scale)
    else:
        edited = _edit_placed(source, source_geometry, target)
    if retime and footprints:
        edited = retime_clip(edited, footprints, locomotion_type)
    result = edited.scaled(scale)
    result.meta["path_arc"] = np.asarray(edited.meta["path_arc"]) * scale
    result.name = f"{locomotion_type}_along_path"
    return Animation(
        clip=result,
        path_xy_mm=path,
        footprints=tuple(footprints or ()),
        locomotion_type=locomotion_type,
        scale=scale,
        human_leg_m=source_geometry.leg,
    )


def _turn_radius(clip: Clip, leg: float) -> float:
    """Tightest turn the gait takes: faster gaits with longer strides turn wider."""
    stride = float(clip.meta.get("stride_m", 0.0))
    return max(HAIRPIN_RADIUS_LEG * leg, HAIRPIN_STRIDE_FRACTION * stride)


def _is_cyclic(clip: Clip, locomotion_type: str) -> bool:
    if "cyclic" in clip.meta:
        return bool(clip.meta["cyclic"])
    return locomotion_type in CYCLIC_TYPES


def _loop_range(clip: Clip) -> tuple[int, int]:
    loop = clip.meta.get("loop")
    if loop is not None:
        return int(loop[0]), int(loop[1])
    return find_cycle(clip)


def _edit_cyclic(source: Clip, target: GroundCurve, scale: float) -> Clip:
    start, stop = _loop_range(source)
    cycle_geometry = ClipGeometry.of(cycle_clip(source, start, stop, 2))
    root = cycle_geometry.root_xz()
    cycle_travel = float(np.linalg.norm(root[stop - start] - root[0]))
    step = cycle_travel / 2.0
    if cycle_travel < 1e-3 * cycle_geometry.leg:
        raise MotionError("the gait cycle does not travel; a cyclic clip must move forward")
    if target.length < step:
        raise MotionError(
            f"path is {target.length * scale * 1000:.0f} mm long, shorter than one step "
            f"({step * scale * 1000:.0f} mm at this finger length) of {source.name or 'the clip'}"
        )
    repeats = int(np.ceil(target.length / cycle_travel)) + 2 * MARGIN_CYCLES + 1
    long_clip = cycle_clip(source, start, stop, repeats)
    geometry = ClipGeometry.of(long_clip)
    cycle = stop - start
    centre = _smoothed_path(geometry.root_xz(), cycle)
    first = MARGIN_CYCLES * cycle
    return _edit_with_path(long_clip, geometry, centre, first, target, stop_at_end=True)


def _edit_placed(source: Clip, geometry: ClipGeometry, target: GroundCurve) -> Clip:
    """A jump laid once along the path from its start. Its travel is matched to the path's
    length within +-30 % (the landing spot is what a finger jump says; the flight time,
    set by gravity and height, is kept); beyond that the clip's own distance is used."""
    root = geometry.root_xz()
    travel = root[-1] - root[0]
    distance = float(np.linalg.norm(travel))
    if distance > 0.3 * geometry.leg:
        direction = travel / distance
    else:
        facing = geometry.facing()[0]
        direction = np.array([math.sin(facing), math.cos(facing)])
    clip = source.copy()
    if distance > 0.3 * geometry.leg and target.length > 0:
        stretch = float(np.clip(target.length / distance, 1.0 / JUMP_DISTANCE_RANGE, JUMP_DISTANCE_RANGE))
        clip, geometry = _stretch_along(clip, geometry, root[0], direction, stretch)
        root = geometry.root_xz()
    along = (root - root[0]) @ direction
    centre = root[0] + along[:, None] * direction[None]
    return _edit_with_path(clip, geometry, centre, 0, target, stop_at_end=False)


def _stretch_along(
    clip: Clip, geometry: ClipGeometry, origin: np.ndarray, direction: np.ndarray, factor: float
) -> tuple[Clip, ClipGeometry]:
    """Scale horizontal travel along ``direction`` by ``factor``: the root moves, and the
    joint positions the feet are re-planted from move with it (IK then makes legs reach)."""
    def stretch(points_xz: np.ndarray) -> np.ndarray:
        along = (points_xz - origin) @ direction
        return points_xz + ((factor - 1.0) * along)[..., None] * direction

    stretched = clip.copy()
    root = stretch(clip.positions[:, 0, [0, 2]])
    stretched.positions[:, 0, 0], stretched.positions[:, 0, 2] = root[:, 0], root[:, 1]
    joints = geometry.global_pos.copy()
    moved = stretch(joints[..., [0, 2]])
    joints[..., 0], joints[..., 2] = moved[..., 0], moved[..., 1]
    stretched.meta["jump_stretch"] = factor
    return stretched, ClipGeometry(stretched, geometry.legs, geometry.leg, geometry.global_rot, joints)


def _smoothed_path(root_xz: np.ndarray, window: int) -> np.ndarray:
    """Root ground path with the gait's periodic sway averaged out over one cycle."""
    return uniform_filter1d(root_xz, size=max(1, window), axis=0, mode="nearest")


def _edit_with_path(
    clip: Clip,
    geometry: ClipGeometry,
    centre: np.ndarray,
    first: int,
    target: GroundCurve,
    stop_at_end: bool,
) -> Clip:
    n = clip.frame_count
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    arc = arc - arc[first]
    source_heading = _path_heading(centre, geometry)
    contacts = foot_contacts(geometry)
    found = stances(contacts)
    handles = _handles(found, contacts, clip.fps, first, n)
    target_arc = _map_arc_lengths(arc, handles)
    last = n
    if stop_at_end:
        beyond = np.flatnonzero(target_arc >= target.length)
        last = max(first + 2, int(beyond[0])) if len(beyond) else n
    delta = target.heading(target_arc) - source_heading
    anchor = target.point(target_arc)

    def place(points_xz: np.ndarray, at: np.ndarray) -> np.ndarray:
        return anchor[at] + rotate_ground(points_xz - centre[at], delta[at])

    edited = clip.copy()
    ground = place(clip.positions[:, 0, [0, 2]], np.arange(n))
    edited.positions[:, 0, 0], edited.positions[:, 0, 2] = ground[:, 0], ground[:, 1]
    edited.rotations[:, 0] = quat.multiply(quat.yaw(delta), clip.rotations[:, 0])
    _replant_feet(edited, geometry, found, place, delta)
    out = edited.frames(first, last)
    out.meta.pop("loop", None)
    out.meta["path_arc"] = target_arc[first:last].copy()
    if "cycle_frames" not in out.meta:
        out.meta["cycle_frames"] = int(round(clip.fps))
    return out


def _path_heading(centre: np.ndarray, geometry: ClipGeometry) -> np.ndarray:
    tangent = np.gradient(centre, axis=0)
    moving = np.linalg.norm(tangent, axis=1) > 1e-4 * geometry.leg / geometry.clip.fps
    if np.count_nonzero(moving) < 2:
        return np.full(len(centre), geometry.facing()[0])
    heading = np.unwrap(heading_of(tangent[moving]))
    idx = np.flatnonzero(moving)
    return np.interp(np.arange(len(centre)), idx, heading)


def _handles(found: list[Stance], contacts: dict[str, np.ndarray], fps: float, first: int, n: int) -> np.ndarray:
    """Frames at motion extrema: mid-stance of every plant, take-off and landing of flights."""
    frames = {first}
    frames.update(s.middle for s in found)
    for a, b in flights(contacts, fps):
        frames.update((a - 1, b))
    return np.asarray(sorted(f for f in frames if 0 <= f < n))


def _map_arc_lengths(arc: np.ndarray, handles: np.ndarray) -> np.ndarray:
    """Target arc length of every frame. The path between consecutive handles bends but
    keeps its length (as-rigid-as-possible on a curve: segments rotate, never stretch), so
    handle spacing measured along the path is the source's; the first handle sits on the
    path start and frames between handles follow their handles linearly."""
    handles = np.unique(handles)
    knots = arc[handles]
    keep = np.concatenate([[True], np.diff(knots) > 1e-9])
    knots = knots[keep]
    placed = knots - knots[np.argmin(np.abs(knots))]
    if len(knots) == 1:
        return arc - knots[0] + placed[0]
    mapped = np.interp(arc, knots, placed)
    lo, hi = arc < knots[0], arc > knots[-1]
    mapped[lo] = placed[0] + (arc[lo] - knots[0])
    mapped[hi] = placed[-1] + (arc[hi] - knots[-1])
    return mapped


def _planted_drift(markers: np.ndarray, floors: np.ndarray, leg: float) -> np.ndarray:
    """(S, 2) accumulated horizontal slide of the planted markers over one stance."""
    low = planted(markers, floors, leg)
    both = low[1:] & low[:-1]
    steps = np.diff(markers[:, :, [0, 2]], axis=0)
    count = both.sum(axis=1)
    mean = np.where(count[:, None] > 0, (steps * both[..., None]).sum(axis=1) / np.maximum(count, 1)[:, None], 0.0)
    return np.concatenate([np.zeros((1, 2)), np.cumsum(mean, axis=0)])


def _replant_feet(
    edited: Clip,
    geometry: ClipGeometry,
    found: list[Stance],
    place: Callable[[np.ndarray, np.ndarray], np.ndarray],
    delta: np.ndarray,
) -> None:
    """Hold each planted foot where it was put down; blend the change outside stances."""
    n = edited.frame_count
    everything = np.arange(n)
    targets = {}
    for side in SIDES:
        leg = geometry.legs[side]
        ankle_src = geometry.global_pos[:, leg.ankle]
        markers = geometry.markers(side)
        floors = marker_floors(markers)
        follow = place(ankle_src[:, [0, 2]], everything)
        error = np.full((n, 2), np.nan)
        turn = np.full(n, np.nan)
        for stance in (s for s in found if s.side == side):
            # one frame more each side: the contact rule may see touch-down a frame late
            span = np.arange(max(0, stance.start - 1), min(n, stance.stop + 1))
            drift = _planted_drift(markers[span], floors, geometry.leg)
            m = stance.middle - span[0]
            held = ankle_src[span][:, [0, 2]] - (drift - drift[m])
            mid = np.full(len(span), stance.middle)
            error[span] = place(held, mid) - follow[span]
            turn[span] = delta[stance.middle] - delta[span]
        error = _fill_between(error)
        turn = _fill_between(turn[:, None])[:, 0]
        ankle = ankle_src.copy()
        ankle[:, 0], ankle[:, 2] = follow[:, 0] + error[:, 0], follow[:, 1] + error[:, 1]
        foot = quat.multiply(quat.yaw(delta + turn), geometry.global_rot[:, leg.ankle])
        targets[side] = (ankle, foot)
    _lower_root_to_reach(edited, geometry, targets)
    global_rot, global_pos = forward_kinematics(edited)
    for side in SIDES:
        ankle, foot = targets[side]
        solve_leg(edited, geometry.legs[side], global_rot, global_pos, ankle, foot, everything)


def _lower_root_to_reach(
    edited: Clip, geometry: ClipGeometry, targets: dict[str, tuple[np.ndarray, np.ndarray]]
) -> None:
    """Lower the root where a held foot is out of the leg's reach (Kovar et al. 2002),
    smoothly: the drop is widened by a max filter and then blurred, so it never pops."""
    _, pos = forward_kinematics(edited)
    drop = np.zeros(edited.frame_count)
    for side in SIDES:
        leg = geometry.legs[side]
        reach = MAX_REACH * (
            np.linalg.norm(edited.skeleton.offsets[leg.knee]) + np.linalg.norm(edited.skeleton.offsets[leg.ankle])
        )
        reach = min(reach, MAX_REACH * float(np.linalg.norm(edited.positions[0, leg.knee]) + np.linalg.norm(edited.positions[0, leg.ankle])))
        ankle = targets[side][0]
        hip = pos[:, leg.hip]
        horizontal = np.linalg.norm((ankle - hip)[:, [0, 2]], axis=1)
        vertical = hip[:, 1] - ankle[:, 1]
        allowed = np.sqrt(np.maximum(reach**2 - horizontal**2, 0.0))
        drop = np.maximum(drop, np.clip(vertical - allowed, 0.0, None))
    if not np.any(drop > 0):
        return
    width = max(3, int(round(REACH_BLEND_S * edited.fps)))
    smooth = gaussian_filter1d(maximum_filter1d(drop, size=2 * width + 1), sigma=width / 2.0)
    edited.positions[:, 0, 1] -= np.maximum(smooth, drop)


def _fill_between(values: np.ndarray) -> np.ndarray:
    """Fill NaN rows by smooth (smoothstep) blends between the known rows around them;
    rows before the first / after the last known row hold the nearest known value."""
    out = values.copy()
    known = np.flatnonzero(~np.isnan(values[:, 0]))
    if len(known) == 0:
        return np.zeros_like(values)
    out[: known[0]] = values[known[0]]
    out[known[-1] + 1 :] = values[known[-1]]
    gaps = np.flatnonzero(np.diff(known) > 1)
    for g in gaps:
        a, b = known[g], known[g + 1]
        t = (np.arange(a + 1, b) - a) / (b - a)
        w = t * t * (3.0 - 2.0 * t)
        out[a + 1 : b] = values[a] * (1 - w)[:, None] + values[b] * w[:, None]
    return out
