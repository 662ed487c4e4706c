"""The six features in four variants on a performance built by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwd.analysis.features import FEATURE_NAMES, FEATURE_PATH_METHOD, VARIANTS, compute_features, contact_proportions
from fwd.analysis.path import estimate_path
from fwd.errors import AnalysisError
from fwd.model import Contact, Footprint, Performance, Touch


def touch(ident: int, x: float, y: float, t_down: float, t_up: float, excluded: str | None = None) -> Touch:
    samples = [Contact(ident, t, x + 2.0 * k, y) for k, t in enumerate(np.linspace(t_down, t_up, 5))]
    return Touch(ident, "test", samples, excluded)


def hand_built() -> Performance:
    touches = [
        touch(1, 0.0, -10.0, 0.0, 1.0),
        touch(2, 40.0, 10.0, 0.8, 2.0),
        touch(3, 80.0, -10.0, 2.5, 3.0),
        touch(9, 500.0, 500.0, 1.2, 2.8, excluded="palm"),  # must not count
    ]
    footprints = [Footprint(t.footprint.x, t.footprint.y, t.t_down, t.t_up, (t.id,)) for t in touches[:3]]
    return Performance(0, "test", 0.0, 3.0, touches, footprints)


def test_feature_names_and_variants() -> None:
    assert FEATURE_NAMES == ("p0", "p1", "p2", "velocity", "stride_frequency", "contact_distance")
    assert VARIANTS == ("absolute_direct", "absolute_path", "relative_direct", "relative_path")


def test_features_of_hand_built_performance() -> None:
    perf = hand_built()
    path = estimate_path(perf.footprints, FEATURE_PATH_METHOD)
    features = compute_features(perf, path, finger_mm=80.0)
    assert set(features) == set(VARIANTS)
    # active: 1 on [0,0.8), 2 on [0.8,1), 1 on [1,2), 0 on [2,2.5), 1 on [2.5,3]
    proportions = [0.5 / 3.0, 2.3 / 3.0, 0.2 / 3.0]
    step = math.hypot(40.0, 20.0)
    expected = {
        "absolute_direct": [*proportions, 2 * step / 3.0, 2 / 2.5, step],
        "absolute_path": [*proportions, 80.0 / 3.0, 2 / 2.5, 40.0],
        "relative_direct": [*proportions, 2 * step / 3.0 / 80.0, 2 / 2.5, step / 80.0],
        "relative_path": [*proportions, 80.0 / 3.0 / 80.0, 2 / 2.5, 40.0 / 80.0],
    }
    for name, values in expected.items():
        assert features[name] == pytest.approx(values, abs=1e-6), name


def test_proportions_sum_to_one_and_count_three_fingers_as_two() -> None:
    intervals = np.array([[0.0, 2.0], [0.5, 1.5], [1.0, 1.2]])
    p = contact_proportions(intervals, 0.0, 4.0)
    # 1 on [0,.5) and [1.5,2); 2+ on [.5,1.5) and [1.2,1.5); 0 on [2,4]
    assert p == pytest.approx((0.5, 0.25, 0.25))
    assert sum(p) == pytest.approx(1.0)


def test_single_footprint_performance_has_zero_motion() -> None:
    one = touch(1, 10.0, 10.0, 0.0, 0.5)
    perf = Performance(0, "t", 0.0, 0.5, [one], [Footprint(10.0, 10.0, 0.0, 0.5, (1,))])
    features = compute_features(perf, estimate_path(perf.footprints, FEATURE_PATH_METHOD), 75.0)
    assert features["relative_path"].tolist() == [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]


def test_bad_finger_length_raises() -> None:
    perf = hand_built()
    with pytest.raises(AnalysisError, match="finger length"):
        compute_features(perf, estimate_path(perf.footprints, FEATURE_PATH_METHOD), float("nan"))


def test_path_for_other_footprints_raises() -> None:
    perf = hand_built()
    other = estimate_path(perf.footprints[:2])
    with pytest.raises(AnalysisError, match="estimated for 2 footprints"):
        compute_features(perf, other, 75.0)


def test_footprints_only_performance_uses_footprint_intervals() -> None:
    perf = hand_built()
    bare = Performance(0, "json", 0.0, 3.0, [], list(perf.footprints))
    features = compute_features(bare, estimate_path(bare.footprints, FEATURE_PATH_METHOD), 80.0)
    assert features["absolute_path"][:3] == pytest.approx([0.5 / 3.0, 2.3 / 3.0, 0.2 / 3.0])
