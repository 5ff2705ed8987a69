"""Exception types and the skip record shared by every reader and command."""

from __future__ import annotations

import errno
from dataclasses import dataclass
from pathlib import Path


class GraspdataError(Exception):
    """Base class: every error graspdata raises on purpose derives from it."""


class UsageError(GraspdataError):
    """The command was called wrongly (bad option value, DST inside SRC, ...): exit code 2."""


class DataError(GraspdataError):
    """A file's content is wrong. Carries the file and, where there is one, the 1-based line."""

    def __init__(self, message: str, file: str | Path | None = None, line: int | None = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.file or ""
        if self.file and self.line is not None:
            where += f":{self.line}"
        return f"{where}: {self.message}" if where else self.message


@dataclass(frozen=True)
class Skip:
    """One record a reader left out, and why. ``count`` grasps were lost with it."""

    file: str
    reason: str
    line: int | None = None
    count: int = 1

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{where}: {self.reason}"


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived; like KeyboardInterrupt, not caught by ``except Exception``,
    so every ``finally`` and staging clean-up still runs. Exit code 128 + ``signum``."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signum)


#: OSError numbers that mean "this path cannot be used as given" (exit 2), not "the run failed".
_USAGE_ERRNOS = frozenset(
    getattr(errno, n)
    for n in ("EACCES", "EPERM", "EROFS", "ENAMETOOLONG", "ENOTDIR", "EISDIR", "ELOOP", "EEXIST")
    if hasattr(errno, n)
)


def from_os_error(e: OSError) -> GraspdataError:
    """The graspdata error for an OSError: one line naming the file; UsageError for a path
    that cannot be used (permissions, read-only, too long, under a file, ...), DataError for a
    run that failed (disk full, file too large, I/O error)."""
    names = [str(n) for n in (e.filename, e.filename2) if n is not None]
    what = e.strerror or type(e).__name__
    msg = f"{' -> '.join(names)}: {what}" if names else what
    return UsageError(msg) if e.errno in _USAGE_ERRNOS else DataError(msg)
