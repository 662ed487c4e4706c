"""The one error tree of fwd: every error fwd raises on purpose derives from FwdError.

Errors carry enough context (file and line, device, key) to be printed as one clear line.
"""

from __future__ import annotations


class FwdError(Exception):
    """Base of every error fwd raises deliberately."""


class ConfigError(FwdError):
    """A configuration file or option is wrong (names file, key and line when known)."""


class InvalidURI(FwdError):
    """A device URI cannot be understood (unknown scheme, bad parameter)."""


class UnknownScheme(InvalidURI):
    def __init__(self, scheme: str, known: list[str]) -> None:
        self.scheme = scheme
        super().__init__(
            f"unknown device scheme {scheme!r}; known schemes: {', '.join(sorted(known))}"
        )


class InvalidParameter(InvalidURI):
    """A URI query parameter has a bad name or value."""


class DriverError(FwdError):
    """A driver failed to open or read its source."""


class DriverUnavailable(DriverError):
    """A driver needs an optional dependency that is not installed."""

    def __init__(self, scheme: str, extra: str, reason: str = "") -> None:
        self.scheme = scheme
        self.extra = extra
        detail = f" ({reason})" if reason else ""
        super().__init__(
            f"driver {scheme!r} is unavailable{detail}; install it with: pip install 'fwd[{extra}]'"
        )


class DeviceGone(DriverError):
    """The device disappeared (unplugged, socket closed); the service may reconnect."""


class ParseError(FwdError):
    """Malformed input data: a report, descriptor, datagram or record."""

    kind: str = "parse"


class DescriptorError(ParseError):
    kind = "descriptor"


class ReportError(ParseError):
    kind = "report"


class DatagramError(ParseError):
    kind = "datagram"


class RecordingError(ParseError):
    """A recording file is malformed; names the file and line."""

    kind = "recording"

    def __init__(self, path: str, line: int | None, message: str) -> None:
        self.path = path
        self.line = line
        where = f"{path}:{line}" if line is not None else path
        super().__init__(f"{where}: {message}")


class PublishError(FwdError):
    """The publish endpoint cannot be bound or connected."""


class AnalysisError(FwdError):
    """Analysis input cannot be analysed (e.g. no footprints, NaN coordinates)."""


class ModelError(AnalysisError):
    """A saved classifier model is malformed or from an unsupported version."""


class MotionError(FwdError):
    """Motion data or editing input is unusable."""


class BVHError(MotionError):
    """A BVH file is malformed; names file and line."""


class ExtraMissing(FwdError, ImportError):
    """An optional extra (e.g. "plot" for matplotlib) is needed but not installed."""

    def __init__(self, what: str, extra: str, reason: str = "") -> None:
        self.extra = extra
        detail = f" ({reason})" if reason else ""
        super().__init__(f"{what} needs the optional extra {extra!r}{detail}; install it with: pip install 'fwd[{extra}]'")
