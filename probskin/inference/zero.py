"""A standing zero: knee angles expressed relative to a static posture.

probskin's angles are anatomical: zero when the thigh's and the shank's landmark frames align.
Labs often read gait curves relative to the subject's standing static instead (Vicon's and
Visual3D's "offsets"), which removes what the landmark frames get wrong by a constant — a
misplaced hip centre tilts the thigh axis, tibial torsion turns the malleolar axis — and also
whatever the subject's standing posture really was. :func:`relative_to` subtracts the angles of
one calibration (:attr:`Calibration.angles`, the static's own Grood & Suntay angles) from every
frame of an estimate or a posterior, and records it in the provenance (``zero``).

For a posterior the medians, band edges, MAP and simultaneous band move by the same constants,
so the bands keep their width: the landmark error that the zero partly cancels (a palpation
offset shifts the static's angles and the trial's alike) is still counted, which errs on the
wide side. ``posterior.nc`` keeps the anatomical draws; :func:`zero_deg` gives the constants
that the exports (key values, cycle curves) subtract from them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError

#: Provenance key of the zero.
ZERO = "zero"
#: The PosteriorResult fields that hold angles (rad) at every frame.
_POSTERIOR_ANGLES = ("map_angles", "median", "lower", "upper", "hdi_lower", "hdi_upper", "curve_lower", "curve_upper")


def relative_to(result, calibration):
    """``result``'s knee angles relative to ``calibration``'s posture.

    Parameters
    ----------
    result : EstimateResult or PosteriorResult
        Anatomical angles (one that already has a zero is refused).
    calibration : Calibration
        The posture whose angles become zero, e.g. the standing static; it need not be one of
        those the result was estimated with.

    Returns
    -------
    EstimateResult or PosteriorResult
        The same result with every angle minus the posture's (per angle, constant over frames),
        and ``provenance["zero"] = {"posture", "angles_deg", "source"}``.

    Raises
    ------
    InputError
        If ``result`` has a zero already, or is neither kind of result.

    Examples
    --------
    >>> lu = estimate(walk, [standing], method="lu")     # doctest: +SKIP
    >>> zeroed = relative_to(lu, standing)              # doctest: +SKIP
    >>> np.allclose(zeroed.angles, lu.angles - standing.angles, equal_nan=True)  # doctest: +SKIP
    True
    """
    if ZERO in dict(result.provenance):
        raise InputError(f"Expected anatomical angles, got a result already relative to posture "
                         f"{dict(result.provenance)[ZERO].get('posture')!r}; apply one zero only.")
    offset = np.asarray(calibration.angles, float)
    record = {**dict(result.provenance), ZERO: {"posture": calibration.name,
                                                 "angles_deg": [float(v) for v in np.rad2deg(offset)],
                                                 "source": str(calibration.source)}}
    if hasattr(result, "median"):  # a posterior
        shifted = {name: np.asarray(getattr(result, name)) - offset for name in _POSTERIOR_ANGLES}
        return replace(result, provenance=record, **shifted)
    if hasattr(result, "angles") and hasattr(result, "method"):
        return replace(result, angles=np.asarray(result.angles) - offset, provenance=record)
    raise InputError(f"Expected an estimate or a posterior, got a {type(result).__name__}.")


def zero_deg(result) -> np.ndarray:
    """The angles (flexion, adduction, internal rotation; deg, shape (3,)) ``result`` is relative to:
    its zero's, or zeros for anatomical angles."""
    zero = dict(getattr(result, "provenance", {}) or {}).get(ZERO)
    if not zero:
        return np.zeros(len(cv.ANGLE_NAMES))
    return np.asarray(zero["angles_deg"], float)


def zero_sentence(result) -> str:
    """One sentence naming the result's zero, ``""`` for anatomical angles."""
    zero = dict(getattr(result, "provenance", {}) or {}).get(ZERO)
    if not zero:
        return ""
    values = " / ".join(f"{v:.1f}" for v in zero["angles_deg"])
    return (f"Angles are relative to posture {zero['posture']!r}: its flexion / adduction / internal rotation, "
            f"{values} deg, are subtracted from every frame.")


__all__ = ["ZERO", "relative_to", "zero_deg", "zero_sentence"]
