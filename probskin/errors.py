"""The boundary between a user's mistake and a bug.

:class:`InputError` is raised for everything a user can fix: a missing or malformed file, wrong
labels, gaps, degenerate postures, an unknown option, a parameter out of range. Its message is
one sentence that starts with what was expected and names the parameter as a library user
writes it (``ci``, ``calibrations``): a Python user never reads about a command-line flag. The
command line adds its own flag names (:meth:`InputError.naming`). Any other exception is a bug
in probskin: the command line exits 1 and says so, instead of blaming the input.

``InputError`` is a ``ValueError``, so code written against the library's earlier contract
(``except ValueError``) keeps working.

Examples
--------
>>> err = InputError("Expected ci strictly between 0 and 1, got 1.5.", parameter="ci")
>>> str(err)
'Expected ci strictly between 0 and 1, got 1.5.'
>>> err.naming({"ci": "--ci"})
'Expected --ci strictly between 0 and 1, got 1.5.'
"""

from __future__ import annotations

import re
from typing import Mapping

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input that the user can fix; the message is one plain sentence naming the problem.

    Parameters
    ----------
    message : str
        One sentence, starting with what was expected.
    parameter : str, optional
        The library parameter the message names, as the sentence spells it (a word of it), so
        that a front end can name it its own way (see :meth:`naming`).
    """

    def __init__(self, message: str, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter

    def naming(self, names: Mapping[str, str]) -> str:
        """The message with the parameter's name replaced by ``names[parameter]`` (its first use).

        Parameters
        ----------
        names : mapping of str to str
            A front end's name for each library parameter, e.g. ``{"ci": "--ci"}``.

        Returns
        -------
        str
            The message, unchanged when the parameter is unnamed or not in ``names``.
        """
        message = str(self)
        if self.parameter is None or self.parameter not in names:
            return message
        pattern = rf"(?<![\w-]){re.escape(self.parameter)}(?![\w-])"
        return re.sub(pattern, lambda _: names[self.parameter], message, count=1)
