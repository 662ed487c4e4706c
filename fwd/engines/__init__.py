"""Outputs in the protocols game engines and creative tools already read: VMC (a humanoid
over OSC/UDP) and plain OSC events. Pure encoders (``oscwire``, ``vmc``, ``osc_events``)
under a thin UDP edge (``sender``)."""
