"""Reading the trials a model is calibrated and estimated on: marker files, the model's
low-pass filter, and its virtual points (a regressed hip joint centre, midpoints, aliases).

The model's virtual points are added to each trial read here (:func:`with_virtual_points`,
:func:`read_trial`), so that calibration and estimation see them as extra marker labels.
"""

from __future__ import annotations

import difflib
import os
from typing import Iterable, Sequence

import numpy as np

from probskin.config.model import KneeModel, VirtualPoint
from probskin.errors import InputError
from probskin.kinematics.virtual import evaluate
from probskin.readers.markers import read_markers
from probskin.readers.trial import MarkerTrial


def needed_labels(model: KneeModel) -> list[str]:
    """The markers a calibration averages: the landmarks' (or their virtual points'), then the clusters'."""
    return list(dict.fromkeys([*model.landmark_labels.values(), *model.cluster_labels]))


def _required_virtual(model: KneeModel, labels: Iterable[str]) -> set[str]:
    """Virtual points needed, directly or through other virtual points, for ``labels``."""
    required = set(labels)
    for point in reversed(model.virtual.values()):
        if point.name in required:
            required.update(point.inputs)
    return required & set(model.virtual)


def _virtual_positions(point: VirtualPoint, trial: MarkerTrial, added: dict | None = None) -> np.ndarray:
    """A virtual point's positions (n_frames, 3) from the trial's markers and the points ``added`` so far."""
    added = added or {}
    inputs = np.stack([added[label] if label in added else trial.marker(label) for label in point.inputs], axis=1)
    try:
        return evaluate(point, inputs)
    except ValueError as err:
        raise InputError(f"In virtual point {point.name!r} on {trial.source or 'the trial'}: {err}") from None


def with_virtual_points(trial: MarkerTrial, model: KneeModel, required: Iterable[str] = ()) -> MarkerTrial:
    """The trial with the model's virtual points added as marker columns, in file order.

    A point whose inputs are not all labels of the trial (markers or points added before it)
    is left out, unless it is needed for ``required``. A point already in the trial with the
    same positions (the trial was completed before) is kept as it is.

    Parameters
    ----------
    trial : MarkerTrial
    model : KneeModel
    required : iterable of str
        Labels that must be available afterwards; their virtual points (and those these
        use) must be computable.

    Returns
    -------
    MarkerTrial
        A new trial (``trial`` itself if nothing was added).

    Raises
    ------
    InputError
        If a needed point has an input the trial lacks, a point's name is a marker of the
        trial with other positions, or pelvis markers are degenerate.
    """
    needed = _required_virtual(model, required)
    where = trial.source or "the trial"
    has = set(trial.labels)
    added: dict[str, np.ndarray] = {}  # appended once at the end: linear in the number of points
    for point in model.virtual.values():
        missing = next((label for label in point.inputs if label not in has), None)
        if missing is not None:
            if point.name in needed:
                close = difflib.get_close_matches(missing, trial.labels, n=3, cutoff=0.5)
                hint = f" Closest labels: {', '.join(close)}." if close else ""
                raise InputError(
                    f"Expected marker {missing!r}, an input of virtual point {point.name!r}, in {where}, "
                    f"but it has no such label.{hint}"
                )
            continue
        positions = _virtual_positions(point, trial, added)
        if point.name in has:
            if not np.array_equal(trial.marker(point.name), positions, equal_nan=True):
                raise InputError(
                    f"Expected virtual point {point.name!r} of {model.path or 'the model'} not to be a marker "
                    f"of {where}, got a marker of that name; rename the virtual point."
                )
            continue
        added[point.name] = positions
        has.add(point.name)
    if not added:
        return trial
    return trial.with_markers(list(added), np.stack(list(added.values()), axis=1))


def read_trial(path: str | os.PathLike, model: KneeModel) -> MarkerTrial:
    """Read a marker file (TRC or C3D), low-pass filter its markers if the model says so, and add
    the model's virtual points whose inputs it has.

    Parameters
    ----------
    path : str or path-like
    model : KneeModel
        Its ``lowpass_hz``, if set, filters every marker (:func:`probskin.readers.lowpass.lowpass`)
        before the virtual points are computed from them; statics are never filtered (a
        calibration averages its frames).

    Returns
    -------
    MarkerTrial

    Raises
    ------
    InputError
        As :func:`probskin.readers.markers.read_markers`, :func:`probskin.readers.lowpass.lowpass` and
        :func:`with_virtual_points`.

    Examples
    --------
    A simulated subject's model asks for no filter and no virtual points, so its trial is read
    as the file holds it.
    >>> import numpy as np
    >>> import probskin
    >>> from probskin.simulate import example_subject
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> model = probskin.load_model(subject / "model.toml")
    >>> trial = probskin.read_trial(subject / "flexion_4s.trc", model)
    >>> trial.labels == model.cluster_labels
    True
    >>> trial.positions_m.shape  # (n_frames, n_markers, 3), metres
    (200, 10, 3)
    >>> raw = probskin.read_markers(subject / "flexion_4s.trc")
    >>> np.array_equal(trial.positions_m, raw.positions_m, equal_nan=True)
    True
    """
    trial = read_markers(path).with_sentinels_as_gaps(model.cluster_labels)
    if model.lowpass_hz is not None:
        from probskin.readers.lowpass import lowpass

        trial = lowpass(trial, model.lowpass_hz, where=f"lowpass_hz in {model.path or 'the model'}")
    return with_virtual_points(trial, model)


def read_session(model: KneeModel, paths: Sequence[str | os.PathLike] = ()) -> tuple[tuple[MarkerTrial, ...], list[str]]:
    """The other trials of a session, as evidence on its landmark offsets: ``paths`` (other
    trials recorded with the same markers) and the model file's ``[functional]`` knee trial
    (windowed as declared), each read as :func:`read_trial` reads a trial.

    Parameters
    ----------
    model : KneeModel
    paths : sequence of path-like

    Returns
    -------
    trials : tuple of MarkerTrial
    notes : list of str
        What the user should know: a ``[functional]`` trial that is not used, and why.

    Raises
    ------
    InputError
        If a file is missing or unreadable (the message names it), or a window lies outside it.
    """
    trials = [read_trial(path, model) for path in paths]
    notes = []
    knee = model.functional.get("knee")
    if knee is not None:
        if not knee.file.is_file():
            raise InputError(f"Expected the functional knee trial of {model.path or 'the model file'} at {knee.file}, "
                             "got no such file; correct functional.knee.")
        trial = read_trial(knee.file, model)
        trials.append(trial if knee.frames is None else trial.window(*knee.frames))
    if "hip" in model.functional:
        notes.append(f"the functional hip trial ({model.functional['hip'].file.name}) is not used: the hip centre's "
                     "palpation error is drawn from its prior")
    return tuple(trials), notes
