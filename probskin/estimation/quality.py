"""Quality notes on an estimate: cluster residuals, knee-centre mismatch and knee-axis cross-talk.

Each check returns sentences for ``EstimateResult.notes``: what was measured, the threshold and
where it comes from, and what to check. They never change the estimate.

- **Cluster residual.** A rigid fit removes the rigid part of the soft-tissue artefact; what it
  leaves is the cluster's deformation, 4-16 mm at single thigh and shank markers in fluoroscopy
  (Akbarshahi et al. 2010), 2-5 mm once modelled (Andersen et al. 2012). A segment whose median
  RMS residual over the frames exceeds :data:`MAX_MEDIAN_RMS_MM` is deformed beyond that: a
  marker that slid or fell, a swapped label, a cluster mixing markers of two segments, or a
  static taken with the markers elsewhere.
- **Knee-centre mismatch.** Each segment's rigid fit carries the calibrated knee centre; the two
  copies part by the two clusters' rigid artefact, up to about 18 mm at the thigh and 17 mm at
  the shank (Akbarshahi et al. 2010), so about 25 mm together. A median above
  :data:`MAX_MEDIAN_MISMATCH_MM` means the calibration does not describe the trial: epicondyle
  or malleolus landmarks misplaced or mislabelled in the static, markers moved between static and
  trial, or the wrong side.
- **Cross-talk.** A flexion axis misaligned with the knee's makes adduction follow flexion
  (Rivest 2005; Baudet et al. 2014). The note appears only when it does, closely
  (:data:`CROSSTALK_CORRELATION`) over more than :data:`CROSSTALK_RANGE_DEG` of adduction
  and at least :data:`MIN_FLEXION_RANGE_DEG` of flexion (the knee's own coupled adduction
  spans a few degrees, and the realistic simulator's artefact alone 11° over a 100° flexion,
  so a correct estimate of a simulated trial has none); it gives the slope and correlation of
  adduction on flexion and the adduction range, and what to check.

References
----------
Akbarshahi M, Schache AG, Fernandez JW, Baker R, Banks S, Pandy MG (2010). Non-invasive
assessment of soft-tissue artifact and its effect on knee kinematics during functional
activity. J Biomech 43:1292-1301.
Andersen MS, Damsgaard M, Rasmussen J, Ramsey DK, Benoit DL (2012). A linear soft tissue
artefact model for human movement analysis: proof of concept using in vivo data. Gait Posture
35:606-611.
Rivest LP (2005). A correction for axis misalignment in the joint angle curves representing
knee movement in gait analysis. J Biomech 38:1604-1611.
Baudet A, Morisset C, d'Athis P, Maillefert JF, Casillas JM, Ornetti P, Laroche D (2014).
Cross-talk correction method for knee kinematics in gait analysis using principal component
analysis (PCA): a new proposal. PLoS One 9:e102098.
"""

from __future__ import annotations

import numpy as np

from probskin import conventions as cv
from probskin.kinematics.axis import CROSSTALK_CORRELATION, CROSSTALK_RANGE_DEG, MIN_FLEXION_RANGE_DEG, CrossTalk

__all__ = ["CrossTalk", "MAX_MEDIAN_MISMATCH_MM", "MAX_MEDIAN_RMS_MM", "MIN_FLEXION_RANGE_DEG", "CROSSTALK_CORRELATION",
           "CROSSTALK_RANGE_DEG", "mismatch_notes", "residual_notes"]

#: Median segment RMS residual (mm) above which a note warns: the upper end of the cluster
#: deformation measured in fluoroscopy (16 mm at single markers, Akbarshahi 2010) is a marker's
#: worst; a segment's RMS over its markers is smaller.
MAX_MEDIAN_RMS_MM = 10.0
#: Median knee-centre mismatch (mm) above which a note warns: about the thigh's and shank's rigid
#: cluster artefact combined, sqrt(18² + 17²) mm (Akbarshahi 2010).
MAX_MEDIAN_MISMATCH_MM = 25.0
def residual_notes(rms_mm: np.ndarray, ok: np.ndarray) -> list[str]:
    """Notes on segments whose median RMS residual exceeds :data:`MAX_MEDIAN_RMS_MM`.

    Parameters
    ----------
    rms_mm : ndarray, shape (n_frames, 2), mm
        Per-frame RMS marker residual of the thigh and the shank.
    ok : ndarray of bool, shape (n_frames,)
        Frames with an estimate.
    """
    notes = []
    for k, seg in enumerate(cv.SEGMENTS):
        values = rms_mm[ok, k]
        values = values[np.isfinite(values)]
        if values.size and np.median(values) > MAX_MEDIAN_RMS_MM:
            notes.append(
                f"quality: the {seg} cluster fits its markers with a median RMS residual of {np.median(values):.1f} mm "
                f"(95th percentile {np.percentile(values, 95):.1f} mm), above the {MAX_MEDIAN_RMS_MM:.0f} mm that "
                "cluster deformation explains (4-16 mm at single markers, Akbarshahi et al. 2010); check for a marker "
                f"that slid or fell off, swapped labels, a {seg} cluster holding a marker of the other segment, or a "
                "static recorded with the markers placed differently"
            )
    return notes


def mismatch_notes(mismatch_mm: np.ndarray, ok: np.ndarray) -> list[str]:
    """A note when the two segments' knee centres part by more than :data:`MAX_MEDIAN_MISMATCH_MM`.

    Parameters
    ----------
    mismatch_mm : ndarray, shape (n_frames,), mm
        Distance between the knee centre carried by the thigh's rigid fit and the shank's.
    ok : ndarray of bool, shape (n_frames,)
    """
    values = mismatch_mm[ok]
    values = values[np.isfinite(values)]
    if not values.size or np.median(values) <= MAX_MEDIAN_MISMATCH_MM:
        return []
    return [
        f"quality: the knee centres carried by the thigh and the shank clusters lie a median {np.median(values):.0f} mm "
        f"apart (95th percentile {np.percentile(values, 95):.0f} mm), more than the about {MAX_MEDIAN_MISMATCH_MM:.0f} mm "
        "the two clusters' rigid soft-tissue artefact explains (Akbarshahi et al. 2010); check the epicondyle and "
        "malleolus landmarks of the static (placement and labels), markers moved between the static and the trial, "
        "and the model's side"
    ]
