"""One exception type for every user-facing failure.

Library code raises :class:`DechoiError` (or a subclass) with a message that
names the offending file or value; the CLI and the ROS nodes print that one
line instead of a traceback from deep inside a dependency.
"""
from __future__ import annotations


class DechoiError(Exception):
    """A bad input or missing resource, explained in one line."""


class DataFileError(DechoiError):
    """A data file is missing, unreadable or malformed."""


class BodyModelError(DechoiError):
    """A body-model file is missing or malformed."""


class ObjectError(DechoiError):
    """An unknown object name or an unreadable mesh."""


class MessageError(DechoiError):
    """A ROS message is malformed: one line naming the field."""
