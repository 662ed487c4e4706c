"""The daemon's `animation` message says which world it carries, human scale by default."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from fwd import wire
from fwd.daemon import Daemon
from fwd.service.config import parse_settings
from fwd.service.stages import performance_hook

SIM = "sim:?type=walk&path=straight&count=1&seed=4&finger_mm=75"


def _animation(config: str) -> dict[str, Any]:
    events: list[tuple[str, dict[str, Any]]] = []
    settings = parse_settings(config, "<test>")
    daemon = Daemon([SIM], None, on_performance=performance_hook(settings, 75.0),
                    on_event=lambda kind, device, body: events.append((kind, body)))
    daemon.run(seconds=60)
    bodies = [body for kind, body in events if kind == "animation"]
    assert len(bodies) == 1
    body = {"v": wire.MINOR, "seq": 1, "device": "sim", **bodies[0]}
    assert wire.validate("animation", body) == []
    return body["clip"]


def test_animation_message_is_at_human_scale_unless_configured() -> None:
    human = _animation("")
    finger = _animation('[motion]\nscale = "finger"\n')
    assert human["scale"] == "human" and finger["scale"] == "finger"
    assert human["leg_m"] == pytest.approx(0.82) and finger["leg_m"] == pytest.approx(0.075)
    assert human["metres_per_table_mm"] == pytest.approx(0.82 / 75.0)
    hips_h = np.array([f["root_position"] for f in human["frames"]])
    hips_f = np.array([f["root_position"] for f in finger["frames"]])
    assert 0.8 < np.median(hips_h[:, 1]) < 1.0  # a person's hips, in metres
    assert np.allclose(hips_h, hips_f * 0.82 / 0.075, atol=1e-4)
