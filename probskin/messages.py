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


def short_number(value: float | int) -> str:
    """A number for a message: whole numbers up to 12 digits as they are, others in short form.

    ``short_number(100)`` is ``"100"``, ``short_number(int(1e300))`` and ``short_number(1e300)``
    are ``"1e+300"``, ``short_number(150.2)`` is ``"150.2"``.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value) if len(str(abs(value))) <= MAX_DIGITS else f"{float(value):.3g}"
    value = float(value)
    if math.isfinite(value) and value == int(value) and abs(value) < 10**MAX_DIGITS:
        return str(int(value))
    return f"{value:.6g}"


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
