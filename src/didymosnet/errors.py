"""Errors raised for bad user input.

Library calls raise :class:`UserError` (a ``ValueError``) for anything the
user can fix: a missing file, a wrong shape, an unknown name. The CLI prints
such errors as one line and exits non-zero, never with a traceback.
"""


class UserError(ValueError):
    """Bad input the user can fix; the message is one line naming the problem."""
