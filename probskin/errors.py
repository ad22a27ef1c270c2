"""The boundary between a user's mistake and a bug.

:class:`InputError` is raised for everything a user can fix: a missing or malformed file, wrong
labels, gaps, degenerate postures, an unknown option, a parameter out of range. Its message is
one sentence that starts with what was expected and names the parameter as a library user
writes it, in backticks (```ci```, ```calibrations```): a Python user never reads about a
command-line flag. The command line puts its own flag names in their place
(:meth:`InputError.naming`). Any other exception is a bug in probskin: the command line exits 1
and says so, instead of blaming the input.

``InputError`` is a ``ValueError``, so code written against the library's earlier contract
(``except ValueError``) keeps working.

Examples
--------
>>> err = InputError("Expected `draws` that fit in memory, got 10000000; lower `draws` or `jobs`.")
>>> str(err)
'Expected `draws` that fit in memory, got 10000000; lower `draws` or `jobs`.'
>>> err.naming({"draws": "--draws", "jobs": "--jobs"})
'Expected --draws that fit in memory, got 10000000; lower --draws or --jobs.'
>>> InputError("Expected ci strictly between 0 and 1, got 1.5.", parameter="ci").naming({"ci": "--ci"})
'Expected --ci strictly between 0 and 1, got 1.5.'
"""

from __future__ import annotations

import re
from typing import Mapping

__all__ = ["InputError", "name_parameters"]


def name_parameters(text: str, names: Mapping[str, str]) -> str:
    """``text`` with each backticked parameter of ``names`` (```ci```) in a front end's name (``--ci``).

    Parameters
    ----------
    text : str
        A message or warning of the library's.
    names : mapping of str to str
        A front end's name for each library parameter, e.g. ``{"ci": "--ci"}``.

    Returns
    -------
    str
        ``text``; backticked names not in ``names`` stay as they are.
    """
    return re.sub(r"`([A-Za-z_][\w.]*)`", lambda m: names.get(m.group(1), m.group(0)), text)


class InputError(ValueError):
    """Bad input that the user can fix; the message is one plain sentence naming the problem.

    Parameters
    ----------
    message : str
        One sentence, starting with what was expected.
    parameter : str, optional
        The library parameter the message is about, as the sentence spells it without backticks
        (its first use is renamed by :meth:`naming`, as every backticked name is).
    """

    def __init__(self, message: str, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter

    def naming(self, names: Mapping[str, str]) -> str:
        """The message in a front end's names: each backticked parameter of ``names`` (```ci```)
        becomes ``names[...]`` (``--ci``), and so does the first plain use of :attr:`parameter`.

        Parameters
        ----------
        names : mapping of str to str
            A front end's name for each library parameter, e.g. ``{"ci": "--ci"}``.

        Returns
        -------
        str
            The message; names not in ``names`` stay as they are.
        """
        message = name_parameters(str(self), names)
        if self.parameter is None or self.parameter not in names:
            return message
        pattern = rf"(?<![\w`-]){re.escape(self.parameter)}(?![\w`-])"
        return re.sub(pattern, lambda _: names[self.parameter], message, count=1)
