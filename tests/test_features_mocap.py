"""Features of real motion capture (corpus mocap/derived) against the figures in FACTS.md.

Full-body clips, scaled so leg length is a 75 mm finger: relative units are leg lengths.
FACTS.md: time with 0/1/2 feet down walk 0.00/0.58/0.42, jog 0.39/0.61/0.00, run
0.46/0.53/0.01, jumps about 0.15/0.01/0.84; footfalls per second walk ~1.7, jog 2.65,
march 1.38. Its proportions come from 4 s windows; these use whole clips.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fwd.analysis.features import FEATURE_PATH_METHOD, compute_features
from fwd.analysis.mocap import load_clips
from fwd.analysis.path import estimate_path

FACTS_PROPORTIONS = {
    "walk": (0.00, 0.58, 0.42),
    "jog": (0.39, 0.61, 0.00),
    "run": (0.46, 0.53, 0.01),
    "jump_up": (0.15, 0.01, 0.84),
    "jump_short": (0.15, 0.00, 0.85),
    "jump_long": (0.14, 0.05, 0.81),
}
FACTS_FREQUENCY = {"walk": 1.7, "jog": 2.65, "march": 1.38}


@pytest.fixture(scope="module")
def by_type(corpus: Path) -> dict[str, np.ndarray]:
    rows: dict[str, list[np.ndarray]] = {}
    for clip in load_clips(corpus / "mocap"):
        perf = clip.performance()
        features = compute_features(perf, estimate_path(perf.footprints, FEATURE_PATH_METHOD), 75.0)["relative_path"]
        rows.setdefault(clip.type, []).append(features)
    return {kind: np.array(values) for kind, values in rows.items()}


@pytest.mark.parametrize("kind", sorted(FACTS_PROPORTIONS))
def test_contact_proportions_match_full_body_figures(by_type: dict[str, np.ndarray], kind: str) -> None:
    measured = by_type[kind][:, :3].mean(axis=0)
    assert measured == pytest.approx(FACTS_PROPORTIONS[kind], abs=0.12)


@pytest.mark.parametrize("kind", sorted(FACTS_FREQUENCY))
def test_footfall_frequency_matches(by_type: dict[str, np.ndarray], kind: str) -> None:
    clips_with_steps = by_type[kind][by_type[kind][:, 4] > 0]
    assert np.median(clips_with_steps[:, 4]) == pytest.approx(FACTS_FREQUENCY[kind], abs=0.2)


def test_faster_gaits_travel_faster_and_further(by_type: dict[str, np.ndarray]) -> None:
    velocity = {k: np.median(v[v[:, 4] > 0, 3]) for k, v in by_type.items() if (v[:, 4] > 0).any()}
    step = {k: np.median(v[v[:, 4] > 0, 5]) for k, v in by_type.items() if (v[:, 4] > 0).any()}
    assert velocity["march"] < velocity["walk"] < velocity["jog"] < velocity["run"]
    assert step["walk"] < step["jog"] and step["walk"] < step["run"]
    assert 0.5 < step["walk"] < 1.0  # leg lengths per step
