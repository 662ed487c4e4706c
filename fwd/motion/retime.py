"""Optional retiming toward the performance's duration and contact rate (the paper's
Figure 12 gap),
limited to what the same gait can plausibly do: a playback speed change of at most +-30 %
for cyclic gaits (a design limit: much faster a walk would be a run); jumps keep their
timing (ballistic flight time is fixed by gravity and jump height)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fwd.model import Footprint
from fwd.motion.contacts import ClipGeometry, foot_contacts, stances
from fwd.motion.gaits import CYCLIC_TYPES
from fwd.motion.skeleton import Clip

MAX_SPEED_CHANGE = 1.3


def retime_factor(
    clip_duration: float,
    footprints: Sequence[Footprint],
    locomotion_type: str,
    clip_steps_per_s: float | None = None,
) -> float:
    """Playback speed factor (>1 = faster) toward the performance: its duration and, with
    three or more footprints and the clip's step rate, its contact rate (geometric mean of
    the two), limited to +-30 %."""
    if locomotion_type not in CYCLIC_TYPES or not footprints or clip_duration <= 0:
        return 1.0
    performance = max(f.t_up for f in footprints) - min(f.t_down for f in footprints)
    if not np.isfinite(performance) or performance <= 0:
        return 1.0
    factors = [clip_duration / performance]
    downs = sorted(f.t_down for f in footprints)
    if clip_steps_per_s and len(downs) >= 3 and downs[-1] > downs[0]:
        performed_rate = (len(downs) - 1) / (downs[-1] - downs[0])
        factors.append(performed_rate / clip_steps_per_s)
    combined = float(np.exp(np.mean(np.log(factors))))
    return float(np.clip(combined, 1.0 / MAX_SPEED_CHANGE, MAX_SPEED_CHANGE))


def retime_clip(clip: Clip, footprints: Sequence[Footprint], locomotion_type: str) -> Clip:
    """The same frames played at a changed frame rate: every pose, plant and handle stays
    exactly where it was (no interpolation can loosen a planted foot); only time changes."""
    factor = retime_factor(clip.duration, footprints, locomotion_type, _steps_per_s(clip))
    if abs(factor - 1.0) < 1e-6:
        return clip
    result = clip.copy(fps=clip.fps * factor)
    result.meta["retime_factor"] = factor
    return result


def _steps_per_s(clip: Clip) -> float | None:
    """Foot strikes per second of the clip (both feet), from its contacts."""
    geometry = ClipGeometry.of(clip)
    strikes = sorted(s.start for s in stances(foot_contacts(geometry)) if s.start > 0)
    if len(strikes) < 2 or strikes[-1] <= strikes[0]:
        return None
    return (len(strikes) - 1) / ((strikes[-1] - strikes[0]) / clip.fps)
