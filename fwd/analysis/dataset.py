"""Labelled datasets: a folder of ``.fwdrec`` recordings with type, subject and finger_mm labels.

Each recording's performances are segmented by the ordinary pipeline (replay), their paths
estimated and their four feature variants computed; every performance inherits its file's
labels. An unlabelled file is an error naming the file and the missing label.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fwd.analysis.features import FEATURE_PATH_METHOD, VARIANTS, compute_features
from fwd.analysis.path import estimate_path
from fwd.model import LOCOMOTION_TYPES
from fwd.errors import AnalysisError
from fwd.model import Performance

Progress = Callable[[int, int, str], None]


@dataclass
class Dataset:
    """Feature vectors (one row per performance) of every variant, with labels."""

    features: dict[str, np.ndarray] = field(default_factory=lambda: {v: np.zeros((0, 6)) for v in VARIANTS})
    labels: list[str] = field(default_factory=list)
    subjects: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
    skipped: int = 0  # performances without footprints

    def __len__(self) -> int:
        return len(self.labels)


@dataclass(frozen=True)
class Labels:
    type: str
    subject: str
    finger_mm: float


def recording_labels(path: Path) -> Labels:
    """The labels of one recording's header; missing or bad ones are an error naming the file."""
    from fwd.record import RecordingReader

    with RecordingReader(path) as reader:
        labels = dict(reader.header.labels)
    return parse_labels(labels, str(path))


def parse_labels(labels: dict, origin: str) -> Labels:
    missing = [key for key in ("type", "subject", "finger_mm") if labels.get(key) in (None, "")]
    if missing:
        raise AnalysisError(f"{origin}: unlabelled recording, missing label(s) {', '.join(missing)} "
                            f"(record with --label type=... --label subject=... --label finger_mm=...)")
    kind = str(labels["type"])
    if kind not in LOCOMOTION_TYPES:
        raise AnalysisError(f"{origin}: label type={kind!r} is not one of {', '.join(LOCOMOTION_TYPES)}")
    try:
        finger = float(labels["finger_mm"])
    except (TypeError, ValueError):
        finger = math.nan
    if not (math.isfinite(finger) and finger > 0.0):
        raise AnalysisError(f"{origin}: label finger_mm={labels['finger_mm']!r} is not a positive length in mm")
    return Labels(kind, str(labels["subject"]), finger)


def load_dataset(folder: Path, progress: Progress | None = None) -> Dataset:
    """Every ``*.fwdrec`` under ``folder`` (sorted), as feature vectors with labels."""
    from fwd.pipeline import performances_from_source

    if not folder.is_dir():
        raise AnalysisError(f"{folder}: " + ("not a folder: a dataset is a folder of .fwdrec recordings"
                                             if folder.exists() else "dataset folder not found"))
    files = sorted(folder.rglob("*.fwdrec"))
    if not files:
        raise AnalysisError(f"{folder}: no .fwdrec recordings in the dataset folder")
    rows: dict[str, list[np.ndarray]] = {v: [] for v in VARIANTS}
    dataset = Dataset()
    for number, path in enumerate(files, 1):
        labels = recording_labels(path)
        for perf in performances_from_source(f"replay:{path}"):
            if not add_performance(rows, dataset, perf, labels, str(path)):
                dataset.skipped += 1
        if progress is not None:
            progress(number, len(files), path.name)
    dataset.features = {v: np.array(rows[v], dtype=float).reshape(-1, 6) for v in VARIANTS}
    return dataset


def add_performance(rows: dict[str, list[np.ndarray]], dataset: Dataset, perf: Performance, labels: Labels,
                    origin: str) -> bool:
    if not perf.footprints:
        return False
    features = compute_features(perf, estimate_path(perf.footprints, FEATURE_PATH_METHOD), labels.finger_mm)
    for variant in VARIANTS:
        rows[variant].append(features[variant])
    dataset.labels.append(labels.type)
    dataset.subjects.append(labels.subject)
    dataset.files.append(origin)
    return True
