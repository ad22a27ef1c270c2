"""Names that become file and folder names or figure labels: one rule for all of them.

Candidate names (``--candidate NAME=…``), the study's model and curve names and the postures
a command uses become folder names, CSV cells and legend entries; so they are made of
ASCII letters, digits, ``_`` and ``-`` (not first), which no file system, shell or matplotlib's
mathtext (``$…$``) reads specially, and which no output file name (they all hold a ``.``)
can equal.
"""

from __future__ import annotations

import re

from probskin.errors import InputError

#: A safe name: ASCII letters, digits, ``_`` and ``-``, not starting with ``-``.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")
#: The longest name (most file systems allow 255 bytes per path component).
MAX_NAME = 100


def is_safe_name(name: object) -> bool:
    """Whether ``name`` is a string that :data:`NAME_PATTERN` matches whole, of at most :data:`MAX_NAME` characters."""
    return isinstance(name, str) and len(name) <= MAX_NAME and NAME_PATTERN.fullmatch(name) is not None


def check_name(name: object, what: str, advice: str = "rename it") -> str:
    """Return ``name`` if it is safe, else raise ``ValueError`` naming ``what`` (e.g. ``"--candidate name"``).

    Raises
    ------
    InputError
        "Expected <what> made of ASCII letters, digits, '_' and '-' (it becomes a file name), got <name>; <advice>."
    """
    if not is_safe_name(name):
        raise InputError(
            f"Expected {what} made of ASCII letters, digits, '_' and '-' (at most {MAX_NAME}, not starting with '-'; "
            f"it becomes a file name and a figure label), got {name!r}; {advice}."
        )
    return name
