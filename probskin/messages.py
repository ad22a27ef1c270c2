"""How values from a user's files appear in messages: short, whatever the file holds.

A message is one line. A 10 MB string from a model file, a 301-digit count from a TRC header
or a 255 × 255 parameter from a C3D file would make it unreadable, so every value a message
echoes from a file goes through :func:`shown` (cut to :data:`MAX_SHOWN` characters) or
:func:`short_number` (1e+300, not 301 digits).
"""

from __future__ import annotations

import math
from typing import Any

#: The most characters of a value a message shows.
MAX_SHOWN = 80
#: The most digits of a whole number written out in full.
MAX_DIGITS = 12


def clip(text: str, limit: int = MAX_SHOWN) -> str:
    """``text`` cut to ``limit`` characters, the last one "…", with the length it had."""
    return text if len(text) <= limit else f"{text[: limit - 1]}… ({len(text)} characters)"


def shown(value: Any, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` for a message, cut to ``limit`` characters (see :func:`clip`)."""
    return clip(repr(value), limit)


def short_number(value) -> str:
    """A number as a message shows it, whatever its size: the one rule of every message.

    Whole numbers up to 12 digits in full, longer ones in short form (``1e+13``, ``9.22e+18``,
    ``1e+300`` for a 301-digit count); floats as Python writes them when that takes at most 12
    characters (``0.0``, ``150.2``, ``1e-320``), else to 6 significant digits; booleans as
    ``True`` / ``False``.

    Examples
    --------
    >>> [short_number(v) for v in (100, 10**13, 2**63 - 1, 10**300, 0.0, 150.2, 1 / 3, 1e13, True)]
    ['100', '1e+13', '9.22e+18', '1e+300', '0.0', '150.2', '0.333333', '1e+13', 'True']
    """
    import numpy as np

    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        value = int(value)
        digits = str(abs(value))
        if len(digits) <= MAX_DIGITS:
            return str(value)
        mantissa = f"{digits[0]}.{digits[1:3]}".rstrip("0").rstrip(".")
        return f"{'-' if value < 0 else ''}{mantissa}e+{len(digits) - 1:02d}"
    value = float(value)
    if not math.isfinite(value):
        return str(value)
    text = repr(value)
    return text if len(text) <= MAX_DIGITS else f"{value:.6g}"


def short(value, limit: int = MAX_SHOWN) -> str:
    """``value`` as a message echoes a value read from a file: numbers by :func:`short_number`,
    strings quoted and cut at ``limit`` characters (with "…"), ``None`` as ``null``, anything
    else by its JSON type (``an object``, ``a list of 3``).

    Examples
    --------
    >>> short(None), short("x" * 3), short([1, 2]), short({"a": 1}), short(1e300)
    ('null', "'xxx'", 'a list of 2', 'an object', '1e+300')
    """
    from collections.abc import Mapping

    import numpy as np

    if value is None:
        return "null"
    if isinstance(value, (bool, int, float, np.integer, np.floating, np.bool_)):
        return short_number(value)
    if isinstance(value, str):
        return repr(value if len(value) <= limit else value[:limit] + "…")
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    return f"a {type(value).__name__}"


def with_article(noun: str) -> str:
    """``noun`` after "a" or "an", as it reads: "an `out` folder" (an --out folder), "a `dest` folder".

    Backticks around a parameter's name are passed over, and a flag's "-" takes "an".

    Examples
    --------
    >>> with_article("`out` folder"), with_article("`dest` folder"), with_article("--out folder")
    ('an `out` folder', 'a `dest` folder', 'an --out folder')
    """
    return f"{'an' if noun.strip('`')[:1] in tuple('aeiou-') else 'a'} {noun}"


def beyond(value: float, limit: float, digits: int = 0, significant: bool = False) -> str:
    """``value`` with the fewest digits (from ``digits``) that keep it on its side of ``limit``.

    A message "expected at most 150 mm, got 150 mm" contradicts itself; ``beyond(150.2, 150)``
    is ``"150.2"``. ``significant`` counts significant digits (``.3g``) instead of decimals.
    """
    for d in range(digits, digits + 8):
        text = f"{value:.{d}{'g' if significant else 'f'}}"
        if float(text) != limit and (float(text) > limit) == (value > limit):
            return text
    return repr(float(value))
