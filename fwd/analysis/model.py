"""A saved locomotion model: the training feature vectors and settings, refitted on load.

The file is JSON, never pickle: ``{"fwd_model": version, "classifier", "settings",
"variant", "feature_names", "types", "features": [[...6 floats], ...], "labels": [...],
"subjects": [...], "source": "..."}``. Loading fits the classifier again from the stored
vectors, so a model file is portable across scikit-learn versions and safe to open.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fwd.analysis.classify import CLASSIFIERS, fit_classifier
from fwd.analysis.features import FEATURE_NAMES, VARIANTS
from fwd.model import LOCOMOTION_TYPES
from fwd.errors import ModelError

MODEL_FORMAT_VERSION = 1
DEFAULT_MODEL_RESOURCE = "default_model.json"


@dataclass(eq=False)
class LocomotionModel:
    """A classifier on one feature variant, fitted from stored feature vectors."""

    classifier: str = "svm_rbf"
    variant: str = "relative_path"
    settings: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        if self.classifier not in CLASSIFIERS:
            raise ModelError(f"unknown classifier {self.classifier!r}; known: {', '.join(CLASSIFIERS)}")
        if self.variant not in VARIANTS:
            raise ModelError(f"unknown feature variant {self.variant!r}; known: {', '.join(VARIANTS)}")
        self.features_: np.ndarray | None = None
        self.labels_: np.ndarray | None = None
        self.subjects_: list[str] = []
        self.estimator_: Any = None

    def fit(self, features: np.ndarray, labels: Sequence[str], subjects: Sequence[str] = ()) -> LocomotionModel:
        X = np.asarray(features, dtype=float)
        y = np.asarray(list(labels))
        if X.ndim != 2 or X.shape[1] != len(FEATURE_NAMES):
            raise ModelError(f"feature vectors must have {len(FEATURE_NAMES)} values each, got shape {X.shape}")
        if len(X) != len(y):
            raise ModelError(f"{len(X)} feature vectors but {len(y)} labels")
        if not np.isfinite(X).all():
            raise ModelError("feature vectors contain NaN or infinite values")
        unknown = sorted(set(y.tolist()) - set(LOCOMOTION_TYPES))
        if unknown:
            raise ModelError(f"unknown locomotion types in labels: {', '.join(unknown)}")
        self.estimator_ = fit_classifier(self.classifier, X, y, **self.settings)
        self.features_, self.labels_ = X, y
        self.subjects_ = [str(s) for s in subjects]
        return self

    @property
    def classes_(self) -> list[str]:
        self._check_fitted()
        return [str(c) for c in self.estimator_.classes_]

    def classify(self, variants: Mapping[str, Any]) -> tuple[str, dict[str, float]]:
        """The type and per-type probabilities of one performance's feature variants."""
        vector = np.asarray(variants[self.variant], dtype=float).reshape(1, -1)
        probabilities = self.predict_proba(vector)[0]
        predicted = str(self.predict(vector)[0])
        by_class = {c: float(p) for c, p in zip(self.classes_, probabilities)}
        return predicted, {kind: by_class.get(kind, 0.0) for kind in LOCOMOTION_TYPES}

    def predict(self, X: np.ndarray) -> np.ndarray:
        self._check_fitted()
        return self.estimator_.predict(np.asarray(X, dtype=float))

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        self._check_fitted()
        return self.estimator_.predict_proba(np.asarray(X, dtype=float))

    def _check_fitted(self) -> None:
        if self.estimator_ is None:
            raise ModelError("the locomotion model is not fitted")

    # --- JSON ------------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        self._check_fitted()
        assert self.features_ is not None and self.labels_ is not None
        return {
            "fwd_model": MODEL_FORMAT_VERSION,
            "classifier": self.classifier,
            "settings": self.settings,
            "variant": self.variant,
            "feature_names": list(FEATURE_NAMES),
            "types": list(LOCOMOTION_TYPES),
            "source": self.source,
            "features": [[round(float(v), 6) for v in row] for row in self.features_],
            "labels": [str(v) for v in self.labels_],
            "subjects": list(self.subjects_),
        }

    @classmethod
    def from_json(cls, data: Any, origin: str = "model") -> LocomotionModel:
        if not isinstance(data, dict) or "fwd_model" not in data:
            raise ModelError(f"{origin}: not a fwd model file (no 'fwd_model' version)")
        version = data["fwd_model"]
        if not isinstance(version, int) or version < 1:
            raise ModelError(f"{origin}: bad model format version {version!r}")
        if version > MODEL_FORMAT_VERSION:
            raise ModelError(
                f"{origin}: model format version {version} is newer than this fwd reads "
                f"({MODEL_FORMAT_VERSION}); upgrade fwd"
            )
        if list(data.get("feature_names", FEATURE_NAMES)) != list(FEATURE_NAMES):
            raise ModelError(f"{origin}: model features {data.get('feature_names')} differ from {list(FEATURE_NAMES)}")
        try:
            model = cls(
                classifier=str(data.get("classifier", "svm_rbf")),
                variant=str(data.get("variant", "relative_path")),
                settings=dict(data.get("settings") or {}),
                source=str(data.get("source", "")),
            )
            return model.fit(np.asarray(data["features"], dtype=float), data["labels"], data.get("subjects", ()))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"{origin}: malformed model ({exc})") from None
        except ModelError as exc:
            raise ModelError(f"{origin}: {exc}") from None

    def save(self, path: str | Path) -> None:
        Path(path).write_text(dumps_model(self.to_json()), encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> LocomotionModel:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise ModelError(f"{path}: cannot read model ({(exc.strerror or str(exc)).lower()})") from None
        except UnicodeDecodeError:
            raise ModelError(f"{path}: not a model (not UTF-8 text: is this a binary file?)") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ModelError(f"{path}:{exc.lineno}: not JSON ({exc.msg})") from None
        return cls.from_json(data, str(path))


def dumps_model(data: dict[str, Any]) -> str:
    """Model JSON with one key per line and one feature vector per line (small, diffable)."""
    lines = []
    for key, value in data.items():
        if key == "features":
            rows = ",\n  ".join(json.dumps(row) for row in value)
            lines.append(f'"features": [\n  {rows}\n]')
        else:
            lines.append(f"{json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


_default: LocomotionModel | None = None


def load_default_model() -> LocomotionModel:
    """The model shipped in fwd/data/default_model.json (trained on simulated users)."""
    global _default
    if _default is None:
        resource = resources.files("fwd").joinpath("data", DEFAULT_MODEL_RESOURCE)
        try:
            text = resource.read_text(encoding="utf-8")
        except (FileNotFoundError, OSError) as exc:
            raise ModelError(f"the default model fwd/data/{DEFAULT_MODEL_RESOURCE} is missing ({exc})") from None
        _default = LocomotionModel.from_json(json.loads(text), f"fwd/data/{DEFAULT_MODEL_RESOURCE}")
    return _default
