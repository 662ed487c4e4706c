"""TUIO 1.1 / 2.0 over UDP and TCP: pure OSC-to-frame assembly under a thin socket driver.

Needs python-osc (extra ``tuio``); without it importing this package raises
:class:`fwd.errors.DriverUnavailable`.
"""

from fwd.drivers.tuio.decoder import TuioDecoder, device_id
from fwd.drivers.tuio.driver import TuioDriver, decoder_params

__all__ = ["TuioDecoder", "TuioDriver", "decoder_params", "device_id"]
