"""The one place firesight's exceptions live.

Every error raised on bad input is a :class:`FiresightError`, names the input it is about, and
reads as one line on the command line (the CLI prints ``str(error)`` and exits non-zero).
"""

from __future__ import annotations

__all__ = [
    "FiresightError",
    "InputError",
    "SourceError",
    "FrameError",
    "ConfigError",
    "MethodError",
]


class FiresightError(Exception):
    """Base class of every error firesight raises on purpose."""


class InputError(FiresightError, ValueError):
    """An array or value handed to the API has the wrong type, dtype, shape or content.

    Parameters
    ----------
    name:
        What the input is (argument name, file name, ...): it starts the message.
    problem:
        What is wrong with it.
    """

    def __init__(self, name: str, problem: str):
        self.name = name
        self.problem = problem
        super().__init__(f"{name}: {problem}")


class SourceError(FiresightError, OSError):
    """A video/frame source cannot be opened or read (missing, unreadable, empty)."""

    def __init__(self, source: str, problem: str):
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


class FrameError(SourceError):
    """One frame of an otherwise readable source cannot be decoded.

    Streams catch this, count the frame as bad and go on; folder and video readers raise it so a
    caller decides.
    """

    def __init__(self, source: str, index: int, problem: str):
        self.index = index
        super().__init__(source, f"frame {index}: {problem}")


class ConfigError(FiresightError, ValueError):
    """A configuration file or value is invalid; the message names the key."""

    def __init__(self, key: str, problem: str):
        self.key = key
        self.problem = problem
        super().__init__(f"config {key}: {problem}")


class MethodError(FiresightError, ValueError):
    """An unknown detection method or colour rule was asked for."""
