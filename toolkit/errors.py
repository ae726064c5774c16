"""The toolkit's exceptions.

Every error the library raises on bad input is a :class:`ToolkitError`. Its
message names the file, the place inside it (line, element, joint, vertex)
and what was expected, so the CLI can print it as it is.
"""
from __future__ import annotations

from os import PathLike


class ToolkitError(Exception):
    """Base class of all errors raised by the toolkit.

    Parameters
    ----------
    message : str
        What was wrong and what was expected.
    path : str or PathLike, optional
        The file concerned.
    where : str, optional
        The place inside the file or model: ``"line 12"``, ``"joint 'lHand'"``,
        ``"accessor 3"``.
    """

    #: Exit code the CLI returns for this kind of error.
    exit_code = 2

    def __init__(self, message: str, *, path: str | PathLike[str] | None = None,
                 where: str | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.where = where
        super().__init__(self._format())

    def _format(self) -> str:
        prefix = ""
        if self.path:
            prefix = self.path + ": "
        if self.where:
            prefix += self.where + ": "
        return prefix + self.message


class ReadError(ToolkitError):
    """An input file is missing, unreadable or malformed."""


class WriteError(ToolkitError):
    """An output could not be written."""


class ValidationError(ToolkitError):
    """Data is well-formed but violates the model's rules (shapes, weights, hierarchy)."""

    exit_code = 1


class UsageError(ToolkitError):
    """A function or command was called with invalid arguments."""


class MissingDependencyError(ToolkitError):
    """An optional dependency needed for the requested feature is not installed."""


class InternalError(ToolkitError):
    """The toolkit itself is broken (a data file it ships is missing or unreadable), not the input."""


class InvalidInputError(ReadError, ValidationError):
    """An input file breaks the model's rules or a limit while it is read: unreadable input (exit 2).

    It is both a :class:`ReadError` and a :class:`ValidationError`, so code catching either keeps working.
    """

    exit_code = 2
