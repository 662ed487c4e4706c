"""Classifiers, the JSON locomotion model, the default model and LOSO evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fwd.analysis.classify import CLASSIFIERS, MahalanobisClassifier, fit_classifier, make_classifier
from fwd.analysis.dataset import Dataset
from fwd.analysis.evaluation import leave_one_subject_out
from fwd.analysis.features import VARIANTS
from fwd.analysis.model import MODEL_FORMAT_VERSION, LocomotionModel, load_default_model
from fwd.model import LOCOMOTION_TYPES
from fwd.errors import AnalysisError, ModelError

CENTRES = {
    "walk": [0.1, 0.6, 0.3, 0.7, 1.7, 0.45],
    "run": [0.35, 0.65, 0.0, 2.6, 3.8, 0.75],
    "jump_up": [0.2, 0.05, 0.75, 0.02, 1.1, 0.03],
}


def blobs(per_class: int = 12, seed: int = 0, spread: float = 0.03) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X, y, subjects = [], [], []
    for kind, centre in CENTRES.items():
        for i in range(per_class):
            X.append(np.asarray(centre) * (1.0 + rng.normal(0.0, spread, 6)))
            y.append(kind)
            subjects.append(f"s{i % 4}")
    return np.array(X), np.array(y), np.array(subjects)


@pytest.mark.parametrize("name", CLASSIFIERS)
def test_every_classifier_separates_clear_types(name: str) -> None:
    X, y, _ = blobs()
    estimator = make_classifier(name)
    assert estimator.fit(X, y) is estimator
    test_X, test_y, _ = blobs(per_class=5, seed=1)
    assert (estimator.predict(test_X) == test_y).all()
    probabilities = estimator.predict_proba(test_X)
    assert probabilities.shape == (15, 3)
    assert np.allclose(probabilities.sum(axis=1), 1.0)
    # the most probable class is the true one for these clear cases
    assert (estimator.classes_[probabilities.argmax(axis=1)] == test_y).all()


def test_mahalanobis_uses_each_class_covariance() -> None:
    rng = np.random.default_rng(3)
    wide = np.column_stack((rng.normal(0.0, 5.0, 200), rng.normal(0.0, 0.1, 200)))
    tight = np.column_stack((rng.normal(3.0, 0.1, 200), rng.normal(0.0, 0.1, 200)))
    X = np.vstack((wide, tight))
    y = np.array(["walk"] * 200 + ["run"] * 200)
    model = MahalanobisClassifier(shrinkage=0.0).fit(X, y)
    assert model.means_.shape == (2, 2)
    # (2, 0) is nearer the tight class's mean (3, 0) in mm, but well inside the wide class's spread
    assert model.predict([[2.0, 0.0]])[0] == "walk"
    assert model.predict([[3.0, 0.0]])[0] == "run"


def test_knn_k_is_capped_by_the_training_set() -> None:
    X, y, _ = blobs(per_class=1)
    model = fit_classifier("knn7", X, y)
    assert model[-1].n_neighbors == 3
    assert set(model.predict(X)) <= set(y)


def test_unknown_classifier_raises() -> None:
    with pytest.raises(ModelError, match="unknown classifier"):
        make_classifier("tree")


def test_model_json_round_trip_refits(tmp_path: Path) -> None:
    X, y, subjects = blobs()
    model = LocomotionModel("knn3", "relative_path", source="unit test").fit(X, y, subjects)
    path = tmp_path / "model.json"
    model.save(path)
    data = json.loads(path.read_text())
    assert data["fwd_model"] == MODEL_FORMAT_VERSION
    assert data["classifier"] == "knn3" and data["variant"] == "relative_path"
    assert len(data["features"]) == len(y) and data["labels"] == y.tolist()
    loaded = LocomotionModel.load(path)
    test_X, _, _ = blobs(per_class=4, seed=9)
    assert loaded.predict(test_X).tolist() == model.predict(test_X).tolist()
    kind, probabilities = loaded.classify({"relative_path": X[0]})
    assert kind == "walk"
    assert list(probabilities) == list(LOCOMOTION_TYPES)
    assert probabilities["sneak"] == 0.0 and sum(probabilities.values()) == pytest.approx(1.0)


def test_newer_model_version_raises(tmp_path: Path) -> None:
    X, y, _ = blobs(per_class=3)
    data = LocomotionModel("knn1").fit(X, y).to_json()
    data["fwd_model"] = MODEL_FORMAT_VERSION + 1
    path = tmp_path / "new.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ModelError, match="newer than this fwd reads"):
        LocomotionModel.load(path)


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d.pop("features"), "malformed"),
    (lambda d: d.update(labels=["walk"]), "labels"),
    (lambda d: d.update(classifier="tree"), "unknown classifier"),
    (lambda d: d.update(labels=["fly"] * len(d["labels"])), "unknown locomotion types"),
    (lambda d: d.pop("fwd_model"), "not a fwd model"),
])
def test_malformed_model_files_raise(tmp_path: Path, mutate, message: str) -> None:
    X, y, _ = blobs(per_class=3)
    data = LocomotionModel("knn1").fit(X, y).to_json()
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ModelError, match=message):
        LocomotionModel.load(path)


def test_model_file_that_is_not_json(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    path.write_text("{not json")
    with pytest.raises(ModelError, match="x.json:1: not JSON"):
        LocomotionModel.load(path)


def test_default_model_is_simulated_and_knows_all_types() -> None:
    model = load_default_model()
    assert model.classes_ == sorted(LOCOMOTION_TYPES)
    assert "simulated" in model.source
    assert len(set(model.subjects_)) >= 8


def test_leave_one_subject_out_tables() -> None:
    X, y, subjects = blobs(per_class=8, spread=0.02)
    dataset = Dataset(features={v: X for v in VARIANTS}, labels=y.tolist(), subjects=subjects.tolist())
    evaluation = leave_one_subject_out(dataset, classifiers=("knn1", "mahalanobis"))
    assert set(evaluation.accuracy) == {"knn1", "mahalanobis"}
    assert evaluation.accuracy["knn1"]["relative_path"] == 1.0
    matrix = evaluation.confusion("knn1", "relative_path")
    assert matrix.shape == (8, 8) and matrix.sum() == len(y) and np.trace(matrix) == len(y)
    assert evaluation.per_type()["run"] == (1.0, 0.0)
    assert evaluation.to_json("knn1", "absolute_direct")["performances"] == len(y)


def test_leave_one_subject_out_needs_two_subjects() -> None:
    X, y, _ = blobs(per_class=2)
    dataset = Dataset(features={v: X for v in VARIANTS}, labels=y.tolist(), subjects=["only"] * len(y))
    with pytest.raises(AnalysisError, match="at least 2 subjects"):
        leave_one_subject_out(dataset)
