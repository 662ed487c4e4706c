"""The locomotion type of a performance still under way, from what is known so far.

The six features are computed over the footprints so far (their path estimated as at the
end) and the contact timing up to now, and the final classifier is asked. Too few
footprints say nothing: with fewer than ``MIN_FOOTPRINTS`` the guess is walk, with
confidence 0; after that the confidence is the classifier's probability of its guess,
shrunk while the evidence is thin (it reaches the full probability at ``FULL_EVIDENCE``
footprints). The final classification, at the end, is the paper's and is not this.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from fwd.analysis.features import compute_features
from fwd.analysis.model import LocomotionModel, load_default_model
from fwd.analysis.path import estimate_path
from fwd.errors import AnalysisError
from fwd.model import Footprint, Performance

DEFAULT_TYPE = "walk"
MIN_FOOTPRINTS = 3
FULL_EVIDENCE = 6


@dataclass(frozen=True, slots=True)
class Guess:
    locomotion_type: str
    confidence: float  # 0..1
    probability: float  # the classifier's own probability of the type (0 for the default)
    footprints: int
    probabilities: dict[str, float]
    evidence: float  # 0..1: how far the confidence is shrunk for want of footprints

    def confidence_of(self, locomotion_type: str) -> float:
        return self.probabilities.get(locomotion_type, 0.0) * self.evidence


def provisional_type(performance: Performance, footprints: Sequence[Footprint], now: float, finger_mm: float,
                     model: LocomotionModel | None = None) -> Guess:
    """The best guess for ``performance`` at stream time ``now``, given its ``footprints``
    so far (decided and just landed, in landing order)."""
    count = len(footprints)
    if count < MIN_FOOTPRINTS:
        return Guess(DEFAULT_TYPE, 0.0, 0.0, count, {}, 0.0)
    # a footprint whose finger is still down lasts until now, as far as anyone knows
    known = [f if math.isfinite(f.t_up) else replace(f, t_up=max(now, f.t_down)) for f in footprints]
    snapshot = Performance(performance.index, performance.device, performance.t_begin, max(now, performance.t_end),
                           touches=list(performance.touches), footprints=known)
    try:
        path = estimate_path(snapshot.footprints)
        features = compute_features(snapshot, path, finger_mm)
    except AnalysisError:
        return Guess(DEFAULT_TYPE, 0.0, 0.0, count, {}, 0.0)
    kind, probabilities = (model or load_default_model()).classify(features)
    probability = float(probabilities.get(kind, 0.0))
    evidence = min(1.0, (count - MIN_FOOTPRINTS + 1) / (FULL_EVIDENCE - MIN_FOOTPRINTS + 1))
    return Guess(kind, probability * evidence, probability, count, dict(probabilities), evidence)
