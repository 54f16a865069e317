"""The project's one user-error type.

A :class:`UserError` is a mistake in what the user gave (a flag, a path, a dataset, a value), not a
bug. Its message names the offending field and the fix in one line. ``lerobot-equicontact`` prints
it as ``error: <message>`` and exits with status 2 (a traceback only with ``--debug``); Python
callers get it as a ``ValueError``. This module imports nothing, so any layer may raise it.
"""

from __future__ import annotations

__all__ = ["USER_ERROR_EXIT", "UserError"]

#: Exit status of a command stopped by a user error (argparse's own status for bad flags).
USER_ERROR_EXIT = 2


class UserError(ValueError):
    """A user mistake, reported as one line naming the field and the fix."""
