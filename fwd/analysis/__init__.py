"""Analysis: path estimation (Appendix A), features (section 4.1-4.2), classification (5.2).

``analyze_performance`` is what ``fwd analyze`` and the service call per performance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fwd.model import LOCOMOTION_TYPES

if TYPE_CHECKING:
    from fwd.analysis.model import LocomotionModel
    from fwd.model import Performance

__all__ = ["LOCOMOTION_TYPES", "analyze_performance"]


def analyze_performance(performance: Performance, finger_mm: float, model: LocomotionModel | None = None) -> dict[str, Any]:
    """Path, features, type and probabilities of one performance, JSON-ready.

    ``model`` None uses the shipped default model (trained on simulated users).
    """
    from fwd.analysis.analyze import analyze_performance as run

    return run(performance, finger_mm, model)
