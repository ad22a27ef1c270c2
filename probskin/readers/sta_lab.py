"""A sample of the ISB STA open data written as a lab's files, for the command line (:func:`write_lab`).

The trial, one static per posture, a model file, the truth and the citation, written all at
once into a folder (:func:`probskin.storage.atomic.atomic_folder`), so that nothing of the user's
is replaced: the promise of ``docs/errors.md`` (*Write protection*) holds for it as for every
command.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.config.model import CalibrationSource
from probskin.errors import InputError
from probskin.readers.trial import MarkerTrial
from probskin.storage.atomic import write_text

__all__ = ["write_lab"]


def _check_consecutive(frames: np.ndarray, what: str) -> None:
    """Refuse frames that do not follow one another: a TRC file with a jump is not read back."""
    jumps = np.flatnonzero(np.diff(frames) != 1)
    if jumps.size:
        j = jumps[0]
        raise InputError(f"Expected consecutive frames for {what}, got {frames[j]} then {frames[j + 1]}; a TRC file's "
                         "frames follow one another, so give a window, range(first, last + 1).")


def write_lab(sample, folder: str | os.PathLike, postures: Mapping[str, Sequence[int]],
              placed: Mapping[str, np.ndarray] | None = None, frames: Sequence[int] | None = None) -> dict[str, str]:
    """Write a sample as a lab's files: the trial, one static per posture, a model file and the truth.

    ``truth.csv`` has ``frame, time``, the true angles (deg, :meth:`STASample.truth_angles`) and
    the tibia-fixed ones (``flexion_tibia_fixed`` …), whose knee centre is that of the first
    posture's first frame.

    Parameters
    ----------
    sample : STASample
    folder : path-like
        Created if needed. The files are written all at once (:func:`probskin.storage.atomic.atomic_folder`):
        those of an earlier ``write_lab`` there are replaced, and a file of the same name that
        probskin did not write (a user's ``model.toml``) is refused before anything is written.
    postures : mapping of posture name to 0-based frames
        The statics (:meth:`STASample.static`), each consecutive frames: a TRC file numbers its
        frames one after another.
    placed : mapping, optional
        As :meth:`STASample.landmarks`.
    frames : sequence of int, optional
        0-based consecutive frames of the trial written, a window (default all).

    Returns
    -------
    dict of str to str
        ``trial``, ``model``, ``truth`` and ``static_<name>`` paths.

    Raises
    ------
    InputError
        If no posture is given, a posture's or the trial's frames are outside the sample or not
        consecutive, or a file in the way is not one probskin wrote there (nothing is written).
    """
    from probskin.config.model import write_model
    from probskin.readers.trc import write_trc
    from probskin.storage.atomic import atomic_folder
    from probskin.storage.outputs import prepare_out
    from probskin.storage.tables import write_csv

    if not postures:
        raise InputError(f"Expected one or more postures (name -> frames) for the statics of {sample.name}, got none.")
    keep = np.arange(sample.n_frames) if frames is None else np.asarray(list(frames), int)
    outside = keep[(keep < 0) | (keep >= sample.n_frames)]
    if keep.size == 0 or outside.size:
        got = "none" if keep.size == 0 else ", ".join(str(k) for k in outside[:5]) + (" …" if outside.size > 5 else "")
        raise InputError(f"Expected trial frames of {sample.name} in 0-{sample.n_frames - 1}, got {got}.")
    _check_consecutive(keep, f"the trial of {sample.name}")
    statics = {name: sample.static(idx, placed) for name, idx in postures.items()}  # refused before writing
    for name, static in statics.items():
        _check_consecutive(static.frame_numbers - 1, f"posture {name!r} of {sample.name}")
    folder = Path(folder)
    names = ("trial.trc", "model.toml", "truth.csv", "SOURCE.txt", *(f"static_{name}.trc" for name in statics))
    prepare_out(folder, names, what="lab")  # before any work: a user's own model.toml is not replaced
    trial = sample.markers()
    trial = MarkerTrial(trial.labels, trial.rate_hz, trial.positions_m[keep], trial.time_s[keep],
                        trial.frame_numbers[keep], trial.source)
    truth = np.rad2deg(sample.truth_angles(placed))[keep]
    reference = int(next(iter(statics.values())).frame_numbers[0]) - 1  # the first posture's first frame
    tibia = np.rad2deg(sample.truth_angles(placed, tibia_fixed=True, reference_frame=reference))[keep]
    columns = {"frame": trial.frame_numbers, "time": trial.time_s}
    columns.update({name: truth[:, i] for i, name in enumerate(cv.ANGLE_NAMES)})
    columns.update({f"{name}_tibia_fixed": tibia[:, i] for i, name in enumerate(cv.ANGLE_NAMES)})
    with atomic_folder(folder) as stage:
        for name, static in statics.items():
            write_trc(stage / f"static_{name}.trc", static)
        write_trc(stage / "trial.trc", trial)
        # the statics beside the model file: written relative to it, they stay right once moved in
        sources = {name: CalibrationSource(name, (stage / f"static_{name}.trc").resolve()) for name in statics}
        write_model(stage / "model.toml", sample.knee_model(placed, sources))
        write_csv(stage / "truth.csv", columns)
        write_text(stage / "SOURCE.txt", f"Made by probskin.readers.sta_data.write_lab from {sample.source} "
                   f"({sample.subject}/{sample.trial}); cite Cereatti et al. 2017, doi:10.1016/j.jbiomech.2017.02.004.\n")
    return {**{f"static_{name}": str(folder / f"static_{name}.trc") for name in statics},
            "trial": str(folder / "trial.trc"), "model": str(folder / "model.toml"), "truth": str(folder / "truth.csv")}
