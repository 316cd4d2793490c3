"""Exceptions raised by texval.

Every error that a user can cause derives from :class:`TexvalError`; the
command line turns it into a one-line message and exit code 2. Library code
never calls ``sys.exit``.
"""

from __future__ import annotations


class TexvalError(Exception):
    """Base class of errors caused by input or environment, shown without traceback."""


class SceneError(TexvalError):
    """A scene file breaks a rule of scene format 1.

    Parameters
    ----------
    file : str
        The scene file (or mesh/texture file) at fault.
    key : str
        The key path, for example ``objects[2].rotate``; empty for the file itself.
    message : str
        What was wrong.
    """

    def __init__(self, file: str, key: str, message: str):
        self.file = str(file)
        self.key = key
        self.message = message
        where = f"{self.file}: {key}: " if key else f"{self.file}: "
        super().__init__(where + message)


class OptionError(TexvalError):
    """A command-line option or technique setting has a bad value."""

    def __init__(self, option: str, message: str):
        self.option = option
        super().__init__(f"option {option}: {message}")


class EnvironmentMissing(TexvalError):
    """A system component (EGL, LLVM) is missing; the message names the Debian package."""
