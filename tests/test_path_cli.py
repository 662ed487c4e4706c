"""fwd path FILE: JSON footprints in, the path out; bad input gives clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fwd.cli import main


def write(tmp_path: Path, body: object, name: str = "steps.json") -> str:
    path = tmp_path / name
    path.write_text(body if isinstance(body, str) else json.dumps(body))
    return str(path)


def steps(count: int = 6) -> list[dict]:
    """A walk: each contact (0.6 s) outlasts the 0.5 s between landings."""
    return [{"x": 40.0 * i, "y": 10.0 if i % 2 else -10.0, "t_down": 0.5 * i, "t_up": 0.5 * i + 0.6}
            for i in range(count)]


def test_path_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["path", write(tmp_path, {"footprints": steps()}), "--json", "--method", "body_centre"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["path"]["iterations"] == 1
    assert data["path"]["length_mm"] == pytest.approx(200.0)
    assert all(abs(y) < 1e-6 for _, y in data["path"]["points"])
    assert len(data["footprints"]) == 6


def test_double_stance_is_merged(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    footprints = steps(4)
    footprints.append({"x": 170.0, "y": -10.0, "t_down": 1.55, "t_up": 2.0})  # overlaps the 4th by > 50%
    footprints.append({"x": 200.0, "y": -10.0, "t_down": 2.5, "t_up": 2.9})
    assert main(["path", write(tmp_path, {"footprints": footprints}), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    merged = [f for f in data["footprints"] if f["merged"]]
    assert len(data["footprints"]) == 5 and len(merged) == 1
    assert (merged[0]["x"], merged[0]["y"]) == (145.0, 0.0)


def test_text_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["path", write(tmp_path, {"footprints": steps()}), "--method", "cpa_paper"]) == 0
    assert "method cpa_paper" in capsys.readouterr().out


def test_one_footprint_is_a_point(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["path", write(tmp_path, {"footprints": steps(1)}), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["path"] == {"points": [[0.0, -10.0]], "iterations": 0, "length_mm": 0.0}


@pytest.mark.parametrize("body,message", [
    ({"footprints": []}, "no footprints"),
    ("", "not JSON"),
    ({"steps": []}, "list under 'footprints'"),
    ({"footprints": [{"x": 1, "y": "a", "t_down": 0, "t_up": 1}]}, "footprint 0 needs a number for 'y'"),
    ('{"footprints": [{"x": NaN, "y": 0, "t_down": 0, "t_up": 1}, {"x": 1, "y": 0, "t_down": 1, "t_up": 2}]}',
     "non-finite position"),
])
def test_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str], body: object, message: str) -> None:
    assert main(["path", write(tmp_path, body)]) == 1
    err = capsys.readouterr().err
    assert message in err and err.startswith("fwd path: error:")


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["path", str(tmp_path / "nope.json")]) == 1
    assert "cannot read" in capsys.readouterr().err
