"""The one error tree of epicycle.

Every error a user can cause derives from :class:`EpicycleError`; where a built-in exception
means the same thing the class derives from it too, so ``except ValueError`` keeps working
(the python-can habit, see docs/style.md).
"""

from __future__ import annotations


class EpicycleError(Exception):
    """Base class of all errors raised by epicycle on bad input or impossible requests."""


class ConfigError(EpicycleError, ValueError):
    """A configuration is invalid; ``key`` is the dotted path of the offending key."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}" if key else message)


class AcquisitionError(EpicycleError):
    """A recording or stream could not be read or written."""


class UnknownFormatError(AcquisitionError, ValueError):
    """No adapter is registered for this file extension or URI scheme."""


class MissingDependencyError(EpicycleError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""

    def __init__(self, package: str, extra: str, purpose: str = "") -> None:
        self.package = package
        self.extra = extra
        what = f" for {purpose}" if purpose else ""
        super().__init__(
            f"{package} is needed{what}: install it with `pip install 'epicycle[{extra}]'`"
        )


class CorruptFileError(AcquisitionError, ValueError):
    """A file is truncated or malformed.

    Parameters
    ----------
    path : str
        The file.
    offset : int or str or None
        Byte offset, record or frame number where the problem was found.
    reason : str
        What is wrong.
    """

    def __init__(self, path: str, offset: int | str | None, reason: str) -> None:
        self.path = str(path)
        self.offset = offset
        self.reason = reason
        where = f" at {offset}" if offset is not None else ""
        super().__init__(f"{self.path}{where}: {reason}")


class SignalError(EpicycleError, ValueError):
    """A signal cannot support the requested processing (e.g. a tacho with too few pulses)."""


class ModelError(EpicycleError, RuntimeError):
    """The lumped-parameter model cannot be built or integrated (e.g. divergence)."""
