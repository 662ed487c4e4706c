"""TUIO facts for ``fwd diag`` on recordings: late (out-of-order ``fseq``) frames, restarts,
timeout releases, duplicate ids, out-of-range positions, and how the datagrams were read.

A live ``tuio:`` driver exposes its decoder's counters; for a replayed recording the
observer feeds the recorded OSC datagrams through a second decoder built with the
recording's decoder settings, as replay itself does. Pure: data and times come in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from fwd.errors import ParseError
from fwd.model import DeviceInfo

if TYPE_CHECKING:  # imported where a decoder is made: diag imports this module for every device
    from fwd.drivers.tuio.decoder import TuioDecoder


class TuioObserver:
    def __init__(self, settings: Mapping[str, Any], info: DeviceInfo) -> None:
        from fwd.drivers.replay import tuio_settings
        from fwd.drivers.tuio.decoder import TuioDecoder

        # counting late frames and restarts needs no real size: 1 m where it is unknown
        sized = replace(info, width_mm=info.width_mm if math.isfinite(info.width_mm) else 1000.0,
                        height_mm=info.height_mm if math.isfinite(info.height_mm) else 1000.0)
        self.decoder = TuioDecoder(**tuio_settings(dict(settings), sized))

    def feed(self, t: float, kind: str, data: bytes) -> None:
        if kind != "osc":
            return
        try:
            self.decoder.feed(t, data)
        except ParseError:
            pass  # counted by the decoder and by the driver

    def facts(self) -> dict[str, Any]:
        return tuio_facts(self.decoder)


def tuio_facts(decoder: TuioDecoder) -> dict[str, Any]:
    """The decoder's counters, named for the diagnosis (``late_frames`` are fseq gaps), and
    how it read: ``implementation`` (``compiled`` when the steady reader is built and used),
    the datagrams read by a frame layout and, of those, by the compiled steady reader."""
    facts = {key.replace(":", "_"): value for key, value in decoder.counters.items() if value}
    if "late_frames" in facts:
        facts["fseq_late_frames"] = facts.pop("late_frames")
    facts.update(implementation=decoder.implementation, layout_reads=decoder.layout_reads,
                 steady_reads=decoder.steady_reads)
    return facts
