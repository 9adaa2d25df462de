"""The one mark of an error that is the user's: a bad file, a bad value, a database that is not
there. A command that meets one prints its message in one line and exits with status 2; every
package's own errors of that kind derive from ``UserError``, so the command line needs no list."""

from __future__ import annotations


class UserError(ValueError):
    """An error in what the user gave (a file, a value, a database URL): said in one line."""
