"""Crafted files for the bad-input corpus (tests/test_corpus.py), made by code, not kept in git.

    python tests/crafted.py DIR        # writes every crafted file into DIR (created)

Each generator ``make(folder) -> Path`` writes one crafted file (or link) into ``folder`` and
returns its path; :data:`GENERATORS` lists them by name. The tests import the generators they
need; the script writes them all, e.g. to try them by hand with ``probskin``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Callable

#: Every generator, by name: ``make(folder) -> Path``.
GENERATORS: dict[str, Callable[[Path], Path]] = {}


def generator(func: Callable[[Path], Path]) -> Callable[[Path], Path]:
    """Register ``func`` in :data:`GENERATORS` under its name."""
    GENERATORS[func.__name__] = func
    return func


# ---- writes, signals and network
#: A study's body after its ``subjects`` line: one cheap method, one rigid model.
STUDY_BODY = 'trials = ["flexion_2s.trc"]\nmethods = ["lu"]\n\n[models]\nextended = ["extended"]\n'


def _study(folder: Path, name: str, subjects: str, trials: str | None = None) -> Path:
    body = STUDY_BODY if trials is None else STUDY_BODY.replace('["flexion_2s.trc"]', trials)
    path = Path(folder) / name
    path.write_text(f"subjects = {subjects}\n{body}", encoding="utf-8")
    return path


@generator
def study_glob_absolute(folder: Path) -> Path:
    """A study whose subject glob is absolute: it would scan the whole file system."""
    return _study(folder, "study_glob_absolute.toml", '["/**/model.toml"]')


@generator
def study_glob_parent(folder: Path) -> Path:
    """A study whose subject glob climbs above the study file's folder with ``..``."""
    return _study(folder, "study_glob_parent.toml", '["../*/model.toml"]')


@generator
def study_glob_home(folder: Path) -> Path:
    """A study whose subject glob starts at the home folder."""
    return _study(folder, "study_glob_home.toml", '["~/**/model.toml"]')


@generator
def study_trial_glob_parent(folder: Path) -> Path:
    """A study whose trial glob climbs above each subject's folder (the subject is the study's)."""
    return _study(folder, "study_trial_glob_parent.toml", '["model.toml"]', trials='["../**/*.trc"]')


@generator
def dangling_link(folder: Path, name: str = "dangling_out") -> Path:
    """A symbolic link to a folder that does not exist (as ``--out``), ``no-such-folder/out``
    beside it."""
    path = Path(folder) / name
    os.symlink(Path("no-such-folder") / "out", path)
    return path


@generator
def looping_link(folder: Path, name: str = "looping_out") -> Path:
    """A symbolic link to itself (as ``--out``): resolving it loops."""
    path = Path(folder) / name
    os.symlink(path.name, path)
    return path


@generator
def short_trial(folder: Path, source: Path | None = None, frames: int = 10) -> Path:
    """``flexion_2s.trc`` of a simulated subject cut to its first ``frames`` frames, in place
    (``source``: the subject's folder; default ``folder``): a sampling test in seconds."""
    from probskin.io.trc import read_trc, write_trc
    from probskin.simulate import SimOptions, simulate_study

    if source is None and not (Path(folder) / "flexion_2s.trc").exists():
        source = simulate_study(Path(folder) / "short_trial_subject", 1, 7, SimOptions())[0]
    path = Path(source or folder) / "flexion_2s.trc"
    trial = read_trc(path)
    first = int(trial.frame_numbers[0])
    write_trc(path, trial.window(first, first + frames - 1))
    return path


#: Replies a fake Dask scheduler sends once it accepts a connection (``None``: nothing, ever).
SCHEDULER_REPLIES = {
    "silent": None,
    # a frame header saying 3 bytes of frames follow, then 3 bytes: too short for the frame count
    "short_frames": (3).to_bytes(8, "little") + b"abc",
    # a frame header of 2^64 - 1 bytes
    "huge_frames": b"\xff" * 64,
    # what a web server answers
    "http": b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n",
}


@generator
def scheduler_replies(folder: Path) -> Path:
    """The fake scheduler's replies, one ``scheduler_<name>.bin`` each (silent: empty)."""
    for name, reply in SCHEDULER_REPLIES.items():
        (Path(folder) / f"scheduler_{name}.bin").write_bytes(reply or b"")
    return Path(folder) / "scheduler_silent.bin"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python tests/crafted.py DIR", file=sys.stderr)
        return 2
    folder = Path(argv[0])
    folder.mkdir(parents=True, exist_ok=True)
    for name, make in GENERATORS.items():
        print(make(folder))
    return 0


if __name__ == "__main__":
    sys.exit(main())
