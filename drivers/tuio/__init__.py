"""TUIO 1.1 / 2.0 over UDP and TCP: pure OSC-to-frame assembly under a thin socket driver."""
