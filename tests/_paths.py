"""Where the shared real-data files are, for tests that skip without them.

``PROBSKIN_SHARED_DATA`` names the shared data folder (the one holding ``real/``); by
default it is ``shared/data`` beside the repository.
"""

import os
from pathlib import Path

import pytest

SHARED_DATA = Path(
    os.environ.get("PROBSKIN_SHARED_DATA") or Path(__file__).resolve().parents[2] / "shared" / "data"
)
REAL_DATA = SHARED_DATA / "real"


def real_file(relative: str):
    """A ``skipif`` mark for a test that needs ``REAL_DATA / relative``."""
    return pytest.mark.skipif(not (REAL_DATA / relative).is_file(), reason=f"{relative} not in {REAL_DATA}")
