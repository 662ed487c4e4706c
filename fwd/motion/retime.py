"""Optional retiming toward the performance's duration (the paper's Figure 12 gap),
limited to what the same gait can do: cadence changes of at most +-30 % for cyclic gaits;
jumps keep their timing (ballistic flight is fixed by gravity)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fwd.model import Footprint
from fwd.motion.gaits import CYCLIC_TYPES
from fwd.motion.skeleton import Clip, resample

MAX_SPEED_CHANGE = 1.3  # within-gait cadence range (Kuo 2001; Grieve & Gear 1966): about +-30 %


def retime_factor(clip_duration: float, footprints: Sequence[Footprint], locomotion_type: str) -> float:
    """Playback speed factor (>1 = faster) that moves the clip toward the performance's duration."""
    if locomotion_type not in CYCLIC_TYPES or not footprints or clip_duration <= 0:
        return 1.0
    performance = max(f.t_up for f in footprints) - min(f.t_down for f in footprints)
    if not np.isfinite(performance) or performance <= 0:
        return 1.0
    return float(np.clip(clip_duration / performance, 1.0 / MAX_SPEED_CHANGE, MAX_SPEED_CHANGE))


def retime_clip(clip: Clip, footprints: Sequence[Footprint], locomotion_type: str) -> Clip:
    factor = retime_factor(clip.duration, footprints, locomotion_type)
    if abs(factor - 1.0) < 1e-6:
        return clip
    count = max(2, int(round((clip.frame_count - 1) / factor)) + 1)
    times = np.linspace(0.0, (clip.frame_count - 1) / clip.fps, count)
    result = resample(clip, times)
    result.meta["retime_factor"] = factor
    if "path_arc" in clip.meta:
        old = np.arange(clip.frame_count) / clip.fps
        result.meta["path_arc"] = np.interp(times, old, clip.meta["path_arc"])
    if "cycle_frames" in result.meta:
        result.meta["cycle_frames"] = int(round(result.meta["cycle_frames"] / factor))
    return result
