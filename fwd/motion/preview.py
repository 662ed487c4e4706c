"""Preview image of an animation: a top view of the table (footprints, estimated path, the
character's root and feet) and a 3/4 view strobe of the character along its path, as in
the paper's Figure 9. matplotlib is the optional extra "plot", imported lazily.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fwd.errors import ExtraMissing, MotionError
from fwd.model import Footprint
from fwd.motion.animation import Animation
from fwd.motion.contacts import ClipGeometry
from fwd.motion.skeleton import Clip

STROBE_POSES = 9
VIEW_ELEVATION_DEG = 22.0
VIEW_AZIMUTH_DEG = 40.0  # camera off the character's front, toward its left
LEFT, RIGHT, CENTRE = "#1f6fb4", "#c8402e", "#555555"


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ExtraMissing("the animation preview", "plot", str(exc)) from None
    return plt


def _bone_colours(names: Sequence[str]) -> list[str]:
    colours = []
    for name in names:
        lowered = name.lower()
        if lowered.startswith(("left", "l_")) or (lowered.startswith("l") and not lowered.startswith("lo")):
            colours.append(LEFT)
        elif lowered.startswith(("right", "r_")) or lowered.startswith("r"):
            colours.append(RIGHT)
        else:
            colours.append(CENTRE)
    return colours


def _camera(heading: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Screen right, screen up and toward-camera axes for a 3/4 view of a character
    travelling with ``heading`` (radians about +Y, 0 = +Z)."""
    az = heading + np.radians(VIEW_AZIMUTH_DEG)
    el = np.radians(VIEW_ELEVATION_DEG)
    toward = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    right = np.cross(np.array([0.0, 1.0, 0.0]), toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return right, up, toward


def render_preview(
    animation: Animation,
    path_xy_mm: np.ndarray | None,
    footprints: Sequence[Footprint] | None,
    out_png: Path,
    title: str = "",
) -> Path:
    """Write the preview PNG and return its path."""
    plt = _pyplot()
    fig = preview_figure(animation, path_xy_mm, footprints, title)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=72)
    plt.close(fig)
    return out_png


def preview_figure(
    animation: Animation, path_xy_mm: np.ndarray | None, footprints: Sequence[Footprint] | None, title: str = "",
) -> Any:
    """The preview as a matplotlib figure (closed by the caller)."""
    plt = _pyplot()
    clip = animation.clip
    if clip.frame_count == 0:
        raise MotionError("cannot preview an animation without frames")
    geometry = animation.geometry
    positions = geometry.global_pos * 1000.0  # mm, table scale
    path = np.asarray(path_xy_mm if path_xy_mm is not None else animation.path_xy_mm, dtype=float).reshape(-1, 2)
    prints = list(footprints if footprints is not None else animation.footprints)

    # the constrained layout makes room for the two-line title and every axis label (a tight
    # layout computed before the title was set clipped the x label of wide top views)
    fig, (top, side) = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [1, 1.5]},
                                    layout="constrained")
    _draw_top_view(top, positions, geometry, path, prints)
    _draw_strobe(side, clip, positions, geometry)
    summary = animation.summary()
    caption = (
        f"{animation.locomotion_type}: {summary['frames']} frames, {summary['duration_s']:.1f} s, "
        f"root to path {summary['path_adherence']['mean_mm']:.1f} mm, "
        f"foot skate {summary['foot_skate']['max_cm_human']:.1f} cm (human scale)"
    )
    fig.suptitle(f"{title}\n{caption}" if title else caption, fontsize=10)
    return fig


def _draw_top_view(
    ax: Any, positions: np.ndarray, geometry: ClipGeometry, path: np.ndarray, prints: list[Footprint]
) -> None:
    """Table seen from above: x right, y toward the user (down the image)."""
    if len(path):
        ax.plot(path[:, 0], path[:, 1], color="#999999", lw=2.5, alpha=0.6, label="estimated path")
    if prints:
        xy = np.array([[f.x, f.y] for f in prints])
        ax.scatter(xy[:, 0], xy[:, 1], s=60, facecolors="none", edgecolors="#222222", lw=1.2, label="footprints", zorder=4)
        for i, (x, y) in enumerate(xy):
            # clipped to the plot: a number by a footprint at the edge never covers a title
            ax.annotate(str(i + 1), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, clip_on=True)
    ax.plot(positions[:, 0, 0], positions[:, 0, 2], color=CENTRE, lw=1.2, label="character root")
    for side, colour in (("left", LEFT), ("right", RIGHT)):
        ankle = positions[:, geometry.legs[side].ankle]
        ax.plot(ankle[:, 0], ankle[:, 2], color=colour, lw=0.8, alpha=0.8, label=f"{side} foot")
    _minimum_extent(ax, np.concatenate([positions[:, 0, [0, 2]], path.reshape(-1, 2)]), 3.0 * geometry.leg * 1000.0)
    ax.set_aspect("equal", adjustable="box")  # the limits were just set: keep them, shape the box
    ax.invert_yaxis()  # +y toward the user, at the bottom of the image
    ax.set_xlabel("table x (mm)")
    ax.set_ylabel("table y (mm, toward user)")
    ax.set_title("top view", fontsize=9)
    ax.legend(fontsize=7, loc="best")


def _minimum_extent(ax: Any, points: np.ndarray, extent: float) -> None:
    """Show at least ``extent`` mm around the points, so a jump in place is not a blur."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2.0, np.maximum((high - low) / 2.0, extent / 2.0) * 1.08
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])


def _strobe_frames(clip: Clip, root_xz: np.ndarray, leg_mm: float) -> np.ndarray:
    """Poses to draw: for a jump its key moments (crouch, take-off, apex, landing, absorb);
    otherwise poses evenly spaced along the distance travelled, about a leg length apart."""
    n = len(root_xz)
    take_off, landing = clip.meta.get("take_off_s"), clip.meta.get("landing_s")
    if take_off is not None and landing is not None:
        fps = clip.fps
        times = [0.0, take_off - 0.3, take_off - 0.05, (take_off + landing) / 2, landing, landing + 0.25, n / fps]
        return np.unique((np.asarray(times) * fps).round().astype(int).clip(0, n - 1))
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(root_xz, axis=0), axis=1))])
    if travelled[-1] < 0.5 * leg_mm:
        return np.unique(np.linspace(0, n - 1, STROBE_POSES).round().astype(int))
    count = int(np.clip(travelled[-1] / (0.9 * leg_mm) + 1, 3, STROBE_POSES))
    marks = np.linspace(0.0, travelled[-1], count)
    return np.unique(np.searchsorted(travelled, marks).clip(0, n - 1))


def _draw_strobe(ax: Any, clip: Clip, positions: np.ndarray, geometry: ClipGeometry) -> None:
    parents, names = clip.skeleton.parents, clip.skeleton.names
    leg_mm = geometry.leg * 1000.0
    root = positions[:, 0, [0, 2]]
    travel = root[-1] - root[0]
    jump = clip.meta.get("take_off_s") is not None
    # key poses of a jump overlap unless it travels far: draw them as a filmstrip then
    moving = np.linalg.norm(travel) > (2.5 if jump else 0.5) * leg_mm
    heading = float(np.arctan2(travel[0], travel[1])) if moving else float(geometry.facing()[0])
    right, up, toward = _camera(heading)
    colours = _bone_colours(names)
    frames = _strobe_frames(clip, root, leg_mm)
    # a pose sequence that stays in place is laid out as a filmstrip, side by side
    shift = np.zeros(len(positions))
    if not moving:
        shift[frames] = np.arange(len(frames)) * 1.1 * leg_mm
    ground = positions[:, 0].copy()
    ground[:, 1] = 0.0
    if moving:
        ax.plot(ground @ right, ground @ up, color="#bbbbbb", lw=1.0)
    depth = positions[frames, 0] @ toward
    for f in frames[np.argsort(depth)]:  # far poses first, near ones drawn over them
        alpha = 0.35 + 0.65 * (np.flatnonzero(frames == f)[0] + 1) / len(frames)
        for j, p in enumerate(parents):
            if p < 0:
                continue
            segment = positions[f, [p, j]]
            ax.plot(segment @ right + shift[f], segment @ up, color=colours[j], lw=1.6, alpha=alpha,
                    solid_capstyle="round")
        if not moving:
            foot = ground[f] @ right + shift[f]
            ax.plot([foot - 0.4 * leg_mm, foot + 0.4 * leg_mm], [ground[f] @ up] * 2, color="#bbbbbb", lw=1.0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.axis("off")
    ax.set_title("3/4 view, poses along the path" if moving else "3/4 view, poses in time", fontsize=9)
