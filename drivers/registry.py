"""URI scheme -> driver class, imported lazily.

Built-in schemes live in a table of (module, class) strings so that importing fwd never
imports optional dependencies; third-party drivers register in the entry-point group
``fwd.drivers`` (name = scheme, value = ``module:Class``).
"""

from __future__ import annotations

import importlib
from dataclasses import replace
from importlib.metadata import entry_points

from fwd.drivers.base import Clock, Driver
from fwd.drivers.uri import DeviceURI, boolean
from fwd.errors import DriverUnavailable, InvalidParameter, UnknownScheme

BUILTIN_DRIVERS: dict[str, tuple[str, str]] = {
    "sim": ("fwd.drivers.sim", "SimDriver"),
    "replay": ("fwd.drivers.replay", "ReplayDriver"),
    "tuio": ("fwd.drivers.tuio", "TuioDriver"),
    "hidraw": ("fwd.drivers.hid.hidraw", "HidrawDriver"),
    "hidapi": ("fwd.drivers.hid.hidapi", "HidapiDriver"),
    "usb": ("fwd.drivers.hid.usb", "UsbDriver"),
    "evdev": ("fwd.drivers.evdev", "EvdevDriver"),
}

#: the pip extra whose absence most likely explains an ImportError for a scheme
EXTRAS: dict[str, str] = {"hidapi": "hid", "usb": "usb", "evdev": "evdev"}
GROUP = "fwd.drivers"


def _entry_point_targets() -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=GROUP)}


def available_schemes() -> list[str]:
    return sorted(set(BUILTIN_DRIVERS) | set(_entry_point_targets()))


def resolve_driver(scheme: str) -> type[Driver]:
    """The driver class for ``scheme``; imports its module now."""
    if scheme in BUILTIN_DRIVERS:
        module_name, class_name = BUILTIN_DRIVERS[scheme]
    else:
        target = _entry_point_targets().get(scheme)
        if target is None:
            raise UnknownScheme(scheme, available_schemes())
        module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise DriverUnavailable(scheme, EXTRAS.get(scheme, scheme), str(exc)) from exc
    return getattr(module, class_name)


def open_driver(uri: str | DeviceURI, *, clock: Clock | None = None) -> Driver:
    """Construct (but do not open) the driver a URI names.

    ``loop=1`` (any scheme, meant for finite ones) plays the source again each time it ends;
    ``rotation``, ``flip_x`` and ``flip_y`` (any scheme) go through the one orientation
    stage (``fwd.drivers.orient``), not the driver.
    """
    from fwd.drivers.orient import OrientedDriver, split_orientation

    parsed = uri if isinstance(uri, DeviceURI) else DeviceURI.parse(uri)
    cls = resolve_driver(parsed.scheme)
    inner, loop = split_loop(parsed)
    inner, orientation = split_orientation(inner)

    def make() -> Driver:
        driver = cls(inner) if clock is None else cls(inner, clock=clock)
        return driver if orientation.identity else OrientedDriver(driver, orientation)

    if loop:
        from fwd.drivers.looping import LoopingDriver

        return LoopingDriver(make)
    return make()


def split_loop(uri: DeviceURI) -> tuple[DeviceURI, bool]:
    """The URI without its ``loop`` parameter (every scheme's, handled here), and its value."""
    if "loop" not in uri.params:
        return uri, False
    try:
        loop = boolean(uri.params["loop"])
    except ValueError as exc:
        raise InvalidParameter(f"{uri.text!r}: bad value for 'loop': {exc}") from None
    return replace(uri, params={k: v for k, v in uri.params.items() if k != "loop"}), loop
