"""Leave-one-subject-out evaluation (section 5.2, Figures 10 and 11) of every classifier on
every feature variant, with per-type accuracy and a confusion matrix."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from fwd.analysis.classify import CLASSIFIERS, fit_classifier
from fwd.analysis.dataset import Dataset
from fwd.analysis.features import VARIANTS
from fwd.model import LOCOMOTION_TYPES
from fwd.errors import AnalysisError

Progress = Callable[[int, int, str], None]


@dataclass
class Evaluation:
    accuracy: dict[str, dict[str, float]] = field(default_factory=dict)  # classifier -> variant -> share
    predictions: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)
    labels: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=object))
    subjects: list[str] = field(default_factory=list)
    types: tuple[str, ...] = LOCOMOTION_TYPES

    def per_type(self) -> dict[str, tuple[float, float]]:
        """Mean and standard deviation, over all classifiers and variants, of each type's accuracy."""
        result = {}
        for kind in self.types:
            mask = self.labels == kind
            if not mask.any():
                continue
            scores = [float(np.mean(pred[mask] == kind)) for pred in self.predictions.values()]
            result[kind] = (float(np.mean(scores)), float(np.std(scores)))
        return result

    def confusion(self, classifier: str, variant: str) -> np.ndarray:
        """Counts: rows are true types, columns predicted types (in ``types`` order)."""
        predicted = self.predictions[(classifier, variant)]
        index = {t: i for i, t in enumerate(self.types)}
        matrix = np.zeros((len(self.types), len(self.types)), dtype=int)
        for truth, guess in zip(self.labels, predicted):
            matrix[index[truth], index[guess]] += 1
        return matrix

    def best(self) -> tuple[str, str, float]:
        return max(((c, v, a) for c, row in self.accuracy.items() for v, a in row.items()), key=lambda x: x[2])

    def to_json(self, classifier: str, variant: str) -> dict:
        return {
            "performances": int(len(self.labels)),
            "subjects": sorted(set(self.subjects)),
            "accuracy": self.accuracy,
            "per_type": {k: {"mean": m, "std": s} for k, (m, s) in self.per_type().items()},
            "confusion": {
                "classifier": classifier,
                "variant": variant,
                "types": list(self.types),
                "counts": self.confusion(classifier, variant).tolist(),
            },
        }


def leave_one_subject_out(dataset: Dataset, classifiers: Sequence[str] = CLASSIFIERS,
                          variants: Sequence[str] = VARIANTS, progress: Progress | None = None) -> Evaluation:
    """Train on all subjects but one, test on that one, for every subject, classifier and variant."""
    subjects = sorted(set(dataset.subjects))
    if len(subjects) < 2:
        raise AnalysisError(f"leave-one-subject-out needs at least 2 subjects, the dataset has {len(subjects)}")
    labels = np.asarray(dataset.labels, dtype=object)
    groups = np.asarray(dataset.subjects)
    evaluation = Evaluation(labels=labels, subjects=list(dataset.subjects))
    total, done = len(classifiers) * len(variants), 0
    for classifier in classifiers:
        evaluation.accuracy[classifier] = {}
        for variant in variants:
            predicted = _cross_validate(classifier, dataset.features[variant], labels, groups, subjects)
            evaluation.predictions[(classifier, variant)] = predicted
            evaluation.accuracy[classifier][variant] = float(np.mean(predicted == labels))
            done += 1
            if progress is not None:
                progress(done, total, f"{classifier} {variant}")
    return evaluation


def _cross_validate(classifier: str, X: np.ndarray, y: np.ndarray, groups: np.ndarray,
                    subjects: list[str]) -> np.ndarray:
    predicted = np.empty(len(y), dtype=object)
    for subject in subjects:
        test = groups == subject
        model = fit_classifier(classifier, X[~test], y[~test].astype(str))
        predicted[test] = model.predict(X[test])
    return predicted
