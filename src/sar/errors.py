"""The errors sar raises for its users, as opposed to bugs.

A :class:`SarError` is the user's to fix: bad input, a bad config or option, a missing or corrupt file. Its
message names the problem and the fix in one line, which is all ``sar`` prints for it (exit code 2); any
other exception is a bug and keeps its traceback (:func:`sar.cli.user_error`). Both are ``ValueError`` s,
so code (and tests) that catch ``ValueError`` keep working.
"""

from __future__ import annotations


class SarError(ValueError):
    """A user error: bad input, config or files, with a message naming the problem and the fix."""


class RunBusy(SarError):
    """A run directory or phase locked by another live process: wait for it (a scheduler retries it later)
    or stop that process; nothing is wrong with the run itself."""


class RunInterrupted(Exception):
    """SIGINT or SIGTERM stopped a run (or a sweep) after it wrote its checkpoint: resume it later. Not a
    user error and not a bug (exit code 130)."""
