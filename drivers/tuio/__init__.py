"""TUIO 1.1 / 2.0 over UDP and TCP: pure OSC-to-frame assembly under a thin socket driver.

Needs nothing beyond the standard library (OSC is read with ``struct``; python-osc is the
tests' reference only).
"""

from fwd.drivers.tuio.decoder import TuioDecoder, device_id
from fwd.drivers.tuio.driver import TuioDriver, decoder_params

__all__ = ["TuioDecoder", "TuioDriver", "decoder_params", "device_id"]
