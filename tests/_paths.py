"""Where the real-data files are, for tests that skip without them.

``PROBSKIN_SHARED_DATA`` names the shared data folder (the one holding ``real/``); by
default it is ``shared/data`` beside the repository. A recording that the shared folder lacks
(a user's clone, CI) is taken from where ``probskin fetch-example NAME`` put it (probskin's
cache, ``$PROBSKIN_DATA``), so these tests run wherever the examples were fetched.
"""

import os
from pathlib import Path

import pytest

from probskin.datasets.examples import cache_folder

SHARED_DATA = Path(
    os.environ.get("PROBSKIN_SHARED_DATA") or Path(__file__).resolve().parents[2] / "shared" / "data"
)
REAL_DATA = SHARED_DATA / "real"
#: The example (``probskin fetch-example NAME``) that holds each folder of the shared data; the lab
#: guide's statics are in no shared folder, only in the fetch cache, under their example's name.
EXAMPLE_OF = {"gait2354_subject01": "gait2354", "opensim_walking2": "walking2", "sta_opendata": "bone_truth",
              **{name: name for name in ("pig", "btk-pig", "btk-plates", "qualisys-cgm2", "rajagopal", "hamner")}}
#: Folders of the shared data that are not in ``REAL_DATA`` (the ISB STA open data sits beside it).
OUTSIDE_REAL = {"sta_opendata": SHARED_DATA}
#: Small excerpts of public statics, committed (sources in its README).
STATICS = Path(__file__).resolve().parent / "data" / "statics"


def real_path(relative: str) -> Path:
    """``REAL_DATA / relative`` (a folder of it, or ``folder/file``; ``sta_opendata`` is beside
    ``REAL_DATA``) if it is there, else the same in the fetch cache if the cache holds the whole
    example with its pinned hashes, else the shared data's path (absent)."""
    folder, _, rest = relative.partition("/")
    shared = OUTSIDE_REAL.get(folder, REAL_DATA) / relative
    if shared.exists() or folder not in EXAMPLE_OF:
        return shared
    cache = cache_folder() / EXAMPLE_OF[folder]
    return cache / rest if (cache / rest).exists() and _complete(EXAMPLE_OF[folder], cache) else shared


def _complete(name: str, folder: Path) -> bool:
    """Whether ``folder`` holds every file of the example with its pinned hash: a cache a user
    half-fetched, or edited, counts as absent (the notebooks and examples would try to fetch)."""
    from probskin.datasets.examples import check_example

    try:
        check_example(name, folder)
    except ValueError:
        return False
    return True


def real_file(relative: str):
    """A ``skipif`` mark for a test that needs :func:`real_path` ``(relative)``."""
    folder = relative.partition("/")[0]
    fetch = f"; run 'probskin fetch-example {EXAMPLE_OF[folder]}'" if folder in EXAMPLE_OF else ""
    return pytest.mark.skipif(not real_path(relative).is_file(),
                              reason=f"{relative} neither in {REAL_DATA} nor in {cache_folder()}{fetch}")
