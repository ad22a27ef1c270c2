"""The boundary between a user's mistake and a bug.

:class:`InputError` is raised for everything a user can fix: a missing or malformed file, wrong
labels, gaps, degenerate postures, an unknown option, a parameter out of range. Its message is
one sentence that starts with what was expected and names the parameter (a library user never
reads about a command-line flag; the command line adds its own flag names). Any other exception
is a bug in probskin: the command line exits 1 and says so, instead of blaming the input.

``InputError`` is a ``ValueError``, so code written against the library's earlier contract
(``except ValueError``) keeps working.
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input that the user can fix; the message is one plain sentence naming the problem."""
