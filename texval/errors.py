"""Exceptions raised by texval.

Every error that a user or the machine can cause derives from
:class:`TexvalError`; the command line turns it into a one-line message and
the error's :attr:`~TexvalError.exit_code`: 2 for bad input and bad options,
3 for the environment (:class:`EnvironmentFailure`: a missing system
component, an output that cannot be written). Library code never calls
``sys.exit``.
"""

from __future__ import annotations

import errno as _errno

#: Error numbers of the machine's failures (a full disk, a quota, a file-size limit, a read-only file system, an I/O
#: error, no memory, too many open files): an :class:`OSError` with one of these is the environment's, wherever it
#: was raised (the command line prints it as one line, exit code 3).
ENVIRONMENT_ERRNOS = frozenset({_errno.ENOSPC, _errno.EDQUOT, _errno.EFBIG, _errno.EROFS, _errno.EIO, _errno.ENOMEM,
                                _errno.EMFILE, _errno.ENFILE})


class TexvalError(Exception):
    """Base class of errors caused by input or environment, shown without traceback."""

    #: The command line's exit code for this error.
    exit_code = 2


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


class EnvironmentFailure(TexvalError):
    """The machine, not the input, stopped the run (exit code 3)."""

    exit_code = 3


class EnvironmentMissing(EnvironmentFailure):
    """A system component (EGL, LLVM) is missing; the message names the Debian package."""


class OutputError(EnvironmentFailure, OSError):
    """A file cannot be written: a full disk, a quota, a file-size limit, a read-only file system, an I/O error.

    It is an :class:`OSError` too (``errno``, ``strerror``, ``filename``), so
    code that tolerates a failed write (a cache) still catches it.

    Parameters
    ----------
    path : str or Path
        The file that could not be written, as the user knows it (not a temporary name).
    reason : str
        The cause, the system's words for it (``No space left on device``).
    errno : int, optional
        The error number, when the system gave one.
    """

    def __init__(self, path, reason: str, errno: int | None = None):
        super().__init__(errno, reason, str(path))
        self.path = str(path)
        self.reason = reason

    def __str__(self) -> str:
        return f"cannot write {self.path}: {self.reason}"

    def __reduce__(self):
        return (type(self), (self.path, self.reason, self.errno))


class NonFiniteJSON(ValueError):
    """An internal error: a NaN or an infinity reached a JSON writer (a value that cannot be computed must be
    ``None`` beside a ``<key>_reason`` string, set where the value is made).

    Parameters
    ----------
    where : str
        The document being written (a file name, ``standard output``).
    key : str
        The key path of the value, for example ``reflectors[0].parallax_error_deg_mean``.
    value : float
    """

    def __init__(self, where: str, key: str, value: float):
        self.where, self.key, self.value = str(where), key, value
        super().__init__(f"internal error: {self.where}: {key or 'the document'} is {value!r}, which is not JSON; a value "
                         f"that cannot be computed must be null beside a {_reason_key(key)} string")

    def __reduce__(self):
        return (type(self), (self.where, self.key, self.value))


def _reason_key(key: str) -> str:
    last = key.rsplit(".", 1)[-1]
    return f"{last.split('[', 1)[0] or 'value'}_reason"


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
