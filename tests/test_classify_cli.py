"""fwd train / fwd evaluate on a small simulated dataset; analyze_performance; bad datasets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fwd.analysis import analyze_performance
from fwd.analysis.dataset import load_dataset
from fwd.analysis.model import LocomotionModel
from fwd.analysis.png import read_png_intensity
from fwd.cli import main
from fwd.errors import AnalysisError
from fwd.model import DeviceInfo
from fwd.pipeline import performances_from_source
from fwd.record import RecordingHeader, RecordingWriter

TYPES = ("walk", "run", "jump_up")


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("dataset")
    for s, subject in enumerate(("ana", "bo", "cy")):
        for t, kind in enumerate(TYPES):
            uri = f"sim:?type={kind}&subject={subject}&finger_mm={70 + 5 * s}&seed={10 * s + t}&count=2"
            assert main(["record", uri, "-o", str(folder / f"{subject}_{kind}.fwdrec")]) == 0
    return folder


def test_load_dataset_labels_every_performance(dataset_dir: Path) -> None:
    dataset = load_dataset(dataset_dir)
    assert len(dataset) == 18
    assert sorted(set(dataset.labels)) == sorted(TYPES)
    assert sorted(set(dataset.subjects)) == ["ana", "bo", "cy"]
    assert dataset.features["relative_path"].shape == (18, 6)


def test_train_writes_a_model_that_classifies(dataset_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "model.json"
    assert main(["train", str(dataset_dir), "-o", str(out), "--classifier", "knn3"]) == 0
    model = LocomotionModel.load(out)
    assert model.classifier == "knn3" and len(model.labels_) == 18
    perf = performances_from_source("sim:?type=run&subject=zed&finger_mm=75&seed=99")[0]
    result = analyze_performance(perf, 75.0, model)
    assert result["type"] == "run"
    assert set(result) == {"path", "features", "type", "probabilities"}
    assert set(result["path"]) == {"points", "iterations", "length_mm"}
    assert set(result["features"]) == {"absolute_direct", "absolute_path", "relative_direct", "relative_path"}
    json.dumps(result)  # JSON-ready


def test_evaluate_prints_the_tables(dataset_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(dataset_dir)]) == 0
    out = capsys.readouterr().out
    assert "knn1" in out and "svm_rbf" in out and "relative_path" in out
    assert "Confusion matrix" in out and "jump_up" in out


def test_evaluate_json_and_plot(dataset_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    plot = tmp_path / "figures.png"
    assert main(["evaluate", str(dataset_dir), "--json", "--classifier", "knn1", "--plot", str(plot)]) == 0
    assert read_png_intensity(plot).shape[1] > 1000  # two panels side by side
    data = json.loads(capsys.readouterr().out)
    assert set(data["accuracy"]) == {"knn1", "knn3", "knn5", "knn7", "mahalanobis", "svm_linear", "svm_rbf"}
    counts = data["confusion"]["counts"]
    assert sum(map(sum, counts)) == 18
    assert data["subjects"] == ["ana", "bo", "cy"]
    # three easily told apart types: nearest neighbour across subjects gets most right
    assert data["accuracy"]["knn1"]["relative_path"] >= 0.8


def test_unlabelled_recording_is_an_error_naming_it(tmp_path: Path) -> None:
    header = RecordingHeader(driver="sim", device=DeviceInfo(name="x", uri="sim:"), labels={"type": "walk"})
    RecordingWriter(tmp_path / "nolabel.fwdrec", header).close()
    with pytest.raises(AnalysisError, match=r"nolabel\.fwdrec: unlabelled recording, missing label\(s\) subject, finger_mm"):
        load_dataset(tmp_path)
    assert main(["evaluate", str(tmp_path)]) == 1


def test_empty_dataset_folder(tmp_path: Path) -> None:
    with pytest.raises(AnalysisError, match="no .fwdrec recordings"):
        load_dataset(tmp_path)


def test_analyze_performance_with_the_default_model() -> None:
    perf = performances_from_source("sim:?type=walk&path=turn90&finger_mm=80&seed=7&subject=new")[0]
    result = analyze_performance(perf, 80.0, None)
    assert result["type"] in result["probabilities"]
    assert sum(result["probabilities"].values()) == pytest.approx(1.0)
    assert result["path"]["length_mm"] > 100.0


def test_fwd_analyze_json_carries_the_analysis(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", "sim:?type=jog&path=turn90&count=2&seed=3&subject=gus", "--json"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert len(lines) == 2
    for body in lines:
        points = body["path"]["points"]
        steps = [((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5 for a, b in zip(points, points[1:])]
        assert max(steps) <= 2.0 + 1e-6 and body["path"]["iterations"] >= 1
        assert len(body["features"]["relative_path"]) == 6
        assert sum(body["probabilities"].values()) == pytest.approx(1.0)
        assert body["probabilities"][body["type"]] > 0.3
    assert "jog" in {body["type"] for body in lines}  # this simulated user's slow jog is also taken for a walk
