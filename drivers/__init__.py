"""Device drivers: each turns one source into timestamped ``Frame``s.

Use :func:`fwd.drivers.registry.open_driver` with a URI such as ``sim:?type=walk``.
"""

from fwd.drivers.base import Driver, DriverStats
from fwd.drivers.registry import available_schemes, open_driver, resolve_driver
from fwd.drivers.uri import DeviceURI

__all__ = ["DeviceURI", "Driver", "DriverStats", "available_schemes", "open_driver", "resolve_driver"]
