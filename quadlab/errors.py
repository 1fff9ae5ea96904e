"""The one base class of the errors that are the user's, not quadlab's.

Every error caused by input (a file, a field, an option, a formula, an
observation, a target path) is an :class:`InputError`: its message is one line
that names where the problem is.  The ``quadlab`` command reports it as
``quadlab: MESSAGE`` with status 2.  Any other exception is a bug in quadlab,
reported with its traceback and status 70.

Examples
--------
>>> from quadlab.errors import InputError
>>> from quadlab.io.writing import OutputError
>>> issubclass(OutputError, InputError)
True
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input, reported in one line (status 2 from the command)."""
