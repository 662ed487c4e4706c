"""The diagnostics plot: contacts over time and the number of active contacts.

Like the paper's Figure 3 (contact ellipses resampled at 30 Hz, centre paths) and Figure
4 (active contacts over time). matplotlib is the optional extra "plot", imported lazily.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fwd.errors import FwdError
from fwd.service.diag import ContactTrack, Diagnostics

RESAMPLE_HZ = 30.0


def _pyplot():  # noqa: ANN202 - matplotlib is optional, so no type to name
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise FwdError(f"--plot needs matplotlib ({exc}); install it with: pip install 'fwd[plot]'") from None
    return plt


def resample(track: ContactTrack, hz: float = RESAMPLE_HZ) -> np.ndarray:
    """Rows of (t, x, y, major, minor, angle) linearly resampled at ``hz`` (paper §3.3)."""
    if not track.samples:
        return np.empty((0, 6))
    raw = np.array([(c.t, c.x, c.y, c.major, c.minor, c.angle) for c in track.samples], dtype=float)
    if raw.shape[0] == 1 or raw[-1, 0] <= raw[0, 0]:
        return raw[:1]
    times = np.arange(raw[0, 0], raw[-1, 0] + 1e-9, 1.0 / hz)
    columns = [times] + [np.interp(times, raw[:, 0], raw[:, i]) for i in range(1, 6)]
    return np.column_stack(columns)


def active_counts(diagnostics: Diagnostics) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(diagnostics.frame_times), np.asarray(diagnostics.frame_counts)


def plot_diagnostics(diagnostics: Diagnostics, path: str | Path, title: str = "") -> Path:
    plt = _pyplot()
    from matplotlib.patches import Ellipse

    figure, (shapes, counts) = plt.subplots(
        2, 1, figsize=(9, 9), gridspec_kw={"height_ratios": [3, 1]}, constrained_layout=True
    )
    colours = plt.get_cmap("tab10")
    for index, track in enumerate(diagnostics.all_tracks):
        rows = resample(track)
        if rows.size == 0:
            continue
        colour = colours(index % 10)
        for t, x, y, major, minor, angle in rows:
            if math.isfinite(major) and math.isfinite(minor):
                shapes.add_patch(Ellipse(
                    (x, y), major, minor, angle=math.degrees(angle) if math.isfinite(angle) else 0.0,
                    fill=False, linewidth=0.6, edgecolor=colour, alpha=0.6,
                ))
        shapes.plot(rows[:, 1], rows[:, 2], "-", color="red", linewidth=0.8)
        shapes.plot(rows[0, 1], rows[0, 2], "o", color=colour, markersize=3)
    _frame_the_contacts(shapes, diagnostics)
    shapes.set_aspect("equal")
    shapes.set_xlabel("x (mm)")
    shapes.set_ylabel("y (mm)")
    shapes.set_title(title or "contacts (ellipses at 30 Hz, centre paths in red)")
    times, number = active_counts(diagnostics)
    if times.size:
        counts.step(times - times[0], number, where="post", color="black", linewidth=0.8)
    counts.set_xlabel("time (s)")
    counts.set_ylabel("active contacts")
    counts.set_ylim(bottom=0)
    counts.yaxis.get_major_locator().set_params(integer=True)
    target = Path(path)
    figure.savefig(target, dpi=110)
    plt.close(figure)
    return target


def _frame_the_contacts(axes, diagnostics: Diagnostics) -> None:  # noqa: ANN001 - matplotlib Axes
    """Zoom on the contacts, with the active area drawn as a grey outline."""
    from matplotlib.patches import Rectangle

    info = diagnostics.info
    if info is not None and math.isfinite(info.width_mm) and math.isfinite(info.height_mm):
        axes.add_patch(Rectangle((0, 0), info.width_mm, info.height_mm, fill=False, edgecolor="grey"))
    x0, y0, x1, y1 = diagnostics.extent
    if not math.isfinite(x0):
        axes.autoscale()
    else:
        margin = 0.1 * max(x1 - x0, y1 - y0, 50.0)
        axes.set_xlim(x0 - margin, x1 + margin)
        axes.set_ylim(y0 - margin, y1 + margin)
    axes.invert_yaxis()  # +y is toward the user: down on screen
