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


class Unsupported(Exception):
    """A technique cannot handle part of a scene: it reports ``status: "unsupported"`` with ``reason``, and the run goes on.

    Not a :class:`TexvalError`: the drivers (compare, sweep, score) catch it
    per technique and turn it into that technique's unsupported entries.
    ``reason`` is one sentence written for users (no module names).
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


class TechniqueFailure(TexvalError):
    """A library (Mitsuba, moderngl, flip-evaluator, OpenImageIO, ...) raised inside a technique's evaluation.

    One line, ``SCENE: TECHNIQUE: STEP: LIBRARY.Error: message`` (the
    library's message on one line), and exit code 1 (:attr:`exit_code`):
    not bad input, so not exit 2.
    """

    exit_code = 1

    def __init__(self, scene: str, technique: str, step: str, error: str):
        self.scene, self.technique, self.step, self.error = scene, technique, step, error
        super().__init__(f"{scene}: {technique}: {step}: {error}")

    def __reduce__(self):  # rebuilt from its parts after a trip through pickle (a Dask worker's failure)
        return type(self), (self.scene, self.technique, self.step, self.error)
