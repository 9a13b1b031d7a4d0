"""
Errors that a command reports as a message (``sb3-lex <command>: error: ...``) and an exit status, never as a
traceback: bad input the user can fix, and an output folder that cannot be written (read-only, full, no
permission).
"""

import errno
import os
import tempfile
from pathlib import Path

__all__ = ["WRITE_ERRNOS", "CommandError", "check_writable", "write_error_message"]

#: the ``errno`` values of an output that cannot be written: read-only, full, over quota, no permission
WRITE_ERRNOS = frozenset({errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM})


class CommandError(Exception):
    """
    A command that cannot do what it was asked; the message says why and what to do.

    :param message: the message
    :param exit_code: the command's exit status (2: bad input, 1: a failure)
    """

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def write_error_message(error: OSError, what: str = "the output") -> str | None:
    """
    :param error: an error raised while writing
    :param what: what was being written, for the message
    :return: the message for an output that cannot be written (read-only, full, ...), None for any other error
    """
    if error.errno not in WRITE_ERRNOS:
        return None
    where = f" ({error.filename})" if error.filename else ""
    return f"cannot write {what}{where}: {error.strerror or os.strerror(error.errno or 0)}"


def check_writable(folder: str | os.PathLike, what: str = "the output folder") -> None:
    """
    Check, before any work, that ``folder`` (or the nearest existing folder above it, where it would be created)
    takes a file: a one-byte probe file is written, synced and removed. Nothing else is written.

    :param folder: the folder
    :param what: what the folder is, for the message
    :raises CommandError: naming the folder and the reason (read-only, full, no permission, a file in the way)
    """
    path = Path(folder).absolute()
    existing = next((candidate for candidate in (path, *path.parents) if candidate.exists()), None)
    if existing is None or not existing.is_dir():
        raise CommandError(f"{what} {path}: {existing} is a file, not a folder")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".sb3-lex-write-check-") as probe:
            probe.write(b"\0")
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as error:
        if error.errno not in WRITE_ERRNOS:
            raise
        raise CommandError(f"cannot write {what} {path}: {error.strerror or os.strerror(error.errno or 0)}") from None
