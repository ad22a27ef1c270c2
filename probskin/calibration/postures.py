"""Calibrating a model's postures together: :func:`calibrate`, and the flexion-axis correction
(:func:`flexion_axis_correction`) that turns every posture's frames alike.
"""

from __future__ import annotations

from probskin import conventions as cv
from probskin.calibration.static import Calibration
from probskin.calibration.trials import read_trial
from probskin.config.model import KneeModel
from probskin.errors import InputError
from probskin.kinematics import fit_rigid
from probskin.kinematics.axis import AxisCorrection


def calibrate(model: KneeModel, names=None) -> dict[str, Calibration]:
    """Calibrate several postures of a model (all of them by default), in the order given.

    Parameters
    ----------
    model : KneeModel
    names : sequence of str, optional

    Returns
    -------
    dict of str to Calibration

    Raises
    ------
    InputError
        If ``names`` is a string rather than a list, a name is given twice, or as
        :meth:`Calibration.from_model`.

    Examples
    --------
    The extended and flexed statics of a simulated subject, and the knee angles each posture
    was calibrated at (degrees), beside the simulator's truth.
    >>> import numpy as np
    >>> import probskin
    >>> from probskin.simulate import example_subject
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> model = probskin.load_model(subject / "model.toml")
    >>> calibrations = probskin.calibrate(model, ["extended", "flexed"])
    >>> list(calibrations)
    ['extended', 'flexed']
    >>> np.round(np.degrees(calibrations["flexed"].angles), 1)
    array([107.9,  -4.5,   7.2])
    >>> (subject / "truth_postures.csv").read_text().splitlines()[2]
    'flexed,107.882300131,-4.465565880,7.199230917'
    """
    if isinstance(names, str):
        raise InputError(f"Expected a list of posture names, got the string {names!r}; write [{names!r}].")
    names = model.calibration_names if names is None else tuple(names)
    twice = next((name for k, name in enumerate(names) if name in names[:k]), None)
    if twice is not None:
        raise InputError(f"Expected distinct posture names, got {twice!r} twice; name each posture once.")
    calibrations = {name: Calibration.from_model(model, name) for name in names}
    if model.flexion_axis is None:
        return calibrations
    first = model.calibration_names[0]
    correction = flexion_axis_correction(model, calibrations.get(first) or Calibration.from_model(model, first))
    return {name: cal.with_axis_correction(correction) for name, cal in calibrations.items()}


def flexion_axis_correction(model: KneeModel, calibration: Calibration) -> AxisCorrection:
    """The flexion-axis correction on the model's ``flexion_axis`` trial.

    Each segment's cluster, in the shape of ``calibration`` (the model's first posture), is fitted
    rigidly to every frame of the trial; the correction is found on those poses, by the model's
    ``flexion_axis.method``: the tilt fitted to adduction (``"rivest"``,
    :meth:`AxisCorrection.from_trial`) or the functional axis (``"sara"``,
    :meth:`AxisCorrection.from_functional_trial`). It is no tilt at all where the tilt found
    there would raise adduction's variance (``AxisCorrection.applied`` is then False).

    Raises
    ------
    InputError
        If the trial is missing, unreadable, its window is outside it, fewer than ten of its
        frames show both clusters, or its flexion ranges over less than 20°; with ``"sara"``, if
        the functional axis is more than 30° from the anatomical one.
    """
    src = model.flexion_axis
    if not src.file.exists():
        raise InputError(
            f"Expected the trial of flexion_axis in {model.path or 'the model file'} at {src.file}, got no such "
            "file; correct the file name (relative to the model file)."
        )
    trial = read_trial(src.file, model)
    if src.frames is not None:
        try:
            trial = trial.window(*src.frames)
        except ValueError as err:
            raise InputError(f"In flexion_axis.frames of the model file: {err}") from None
    fits = {seg: fit_rigid(calibration.local[seg], trial.select(calibration.labels[seg])) for seg in cv.SEGMENTS}
    if src.method == "sara":
        return AxisCorrection.from_functional_trial(fits["thigh"].R, fits["shank"].R, model.side, trial.source,
                                                    fits["thigh"].t, fits["shank"].t)
    return AxisCorrection.from_trial(fits["thigh"].R, fits["shank"].R, model.side, source=trial.source)
