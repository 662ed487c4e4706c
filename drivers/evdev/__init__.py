"""``evdev:/dev/input/eventN`` — Linux input devices (MT protocol A/B) through python-evdev.

The pure parts (:mod:`.decoder`, :mod:`.evemu`) need nothing; only the live driver needs
the optional ``evdev`` package (``pip install 'fwd[evdev]'``).
"""

from fwd.drivers.evdev.driver import EvdevDriver

__all__ = ["EvdevDriver"]
