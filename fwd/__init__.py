"""fwd — the finger walking daemon.

Turns finger walking on a touch table into full-body character animation.
The core (model, tracking, segmentation, analysis, motion) is pure; I/O lives in
``fwd.drivers`` (devices), ``fwd.publish`` (ZeroMQ), ``fwd.record`` (files) and the CLI.
"""

__version__ = "0.1.0"
