"""The configured analysis model: shipped, from a file, refitted with another classifier."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fwd.errors import ModelError
from fwd.service.config import parse_settings
from fwd.service.stages import analysis_model


def test_default_settings_use_the_shipped_model_as_is() -> None:
    assert analysis_model(parse_settings("").analysis) is None


def test_classifier_refits_the_models_own_data() -> None:
    from fwd.analysis.model import load_default_model

    shipped = load_default_model()
    other = "knn1" if shipped.classifier != "knn1" else "svm_linear"
    model = analysis_model(parse_settings(f'[analysis]\nclassifier = "{other}"\n').analysis)
    assert model is not None and model is not shipped
    assert model.classifier == other and model.variant == shipped.variant
    assert np.array_equal(model.features_, shipped.features_)
    assert list(model.labels_) == list(shipped.labels_)


def test_model_file_relative_to_the_configuration(tmp_path: Path) -> None:
    from fwd.analysis.model import load_default_model

    load_default_model().save(tmp_path / "model.json")
    settings = parse_settings('[analysis]\nmodel = "model.json"\n', str(tmp_path / "fwd.toml"))
    model = analysis_model(settings.analysis)
    assert model is not None and model.classifier == load_default_model().classifier
    broken = parse_settings('[analysis]\nmodel = "absent.json"\n', str(tmp_path / "fwd.toml"))
    with pytest.raises(ModelError, match="absent.json: cannot read model"):
        analysis_model(broken.analysis)
