"""Data model owners: the locomotion types are a model word, analysis results have a typed
home, the stages are called directly."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from fwd import wire
from fwd.analyzing import make_analyzer, performance_json
from fwd.model import LOCOMOTION_TYPES, Analysis
from fwd.pipeline import performances_from_source


def test_drivers_do_not_import_the_analysis() -> None:
    code = ("import sys, fwd.drivers.sim, fwd.drivers.simgen, fwd.drivers.replay; "
            "print(sorted(m for m in sys.modules if m.startswith(('fwd.analysis', 'fwd.motion'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert LOCOMOTION_TYPES[0] == "walk" and len(LOCOMOTION_TYPES) == 8


def test_analysis_results_keep_their_types_and_only_the_public_view_goes_out() -> None:
    perf = performances_from_source("sim:?type=jog&count=1&seed=4")[0]
    make_analyzer(animate=True)(perf)
    analysis = perf.analysis
    assert isinstance(analysis, Analysis)
    assert isinstance(analysis.path.points, np.ndarray) and analysis.type in LOCOMOTION_TYPES
    assert analysis.animation is not None and analysis.animation_clip is not None
    end = wire.performance_body(perf, "end", perf.t_end, "idle")
    assert {"path", "features", "type", "probabilities", "animation"} <= set(end)
    assert "animation_clip" not in end and not any(key.startswith("_") for key in end)
    assert wire.validate("performance", {"v": 1, "seq": 1, "device": "d", **end}) == []
    kinds = [kind for kind, _ in wire.ended_bodies(perf, perf.t_end, "idle")]
    assert kinds == ["performance", "class", "path", "animation"]
    path = dict(wire.ended_bodies(perf, perf.t_end, "idle"))["path"]
    assert path["points"] == analysis.path.to_json()["points"]
    assert performance_json(perf)["type"] == analysis.type


def test_a_broken_analysis_import_is_an_error_not_no_analysis(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "fwd.analysis.analyze", None)  # as if the module failed to import
    with pytest.raises(ImportError):
        make_analyzer()(performances_from_source("sim:?type=walk&count=1&seed=1")[0])
