"""One performance through path estimation, features and classification."""

from __future__ import annotations

from typing import Any

from fwd.analysis.features import FEATURE_PATH_METHOD, compute_features
from fwd.analysis.model import LocomotionModel, load_default_model
from fwd.analysis.path import estimate_path
from fwd.model import Analysis, Performance


def analyse(performance: Performance, finger_mm: float, model: LocomotionModel | None = None) -> Analysis:
    """Path, features, type and probabilities of one performance, as their own types.

    ``path`` is the default (body-aware root) path; the features measure steps along
    FEATURE_PATH_METHOD's. ``model`` None uses the shipped default model.
    """
    path = estimate_path(performance.footprints)
    features = compute_features(performance, estimate_path(performance.footprints, FEATURE_PATH_METHOD), finger_mm)
    chosen = model if model is not None else load_default_model()
    kind, probabilities = chosen.classify(features)
    return Analysis(
        path=path,
        features={name: [float(v) for v in values] for name, values in features.items()},
        type=kind,
        probabilities=probabilities,
    )


def analyze_performance(performance: Performance, finger_mm: float, model: LocomotionModel | None = None) -> dict[str, Any]:
    """``{"path": {...}, "features": {variant: [6 floats]}, "type": str, "probabilities": {type: p}}``:
    :func:`analyse` in its JSON form."""
    return analyse(performance, finger_mm, model).to_json()
