"""Knee-axis cross-talk: its diagnostic, and a flexion-axis correction found on a trial.

A flexion axis misaligned with the knee's own axis makes adduction follow flexion (Rivest 2005;
Baudet et al. 2014). :class:`CrossTalk` measures it: the slope and correlation of adduction on
flexion and the adduction range.

:class:`AxisCorrection` re-expresses the knee rotation in frames turned by one fixed rotation
``R_c``, applied to both segments' anatomical frames alike (``R_thigh R_c``, ``R_shank R_c``):
the relative rotation becomes ``R_cᵀ R R_c``, its axis turned and its angle kept, so a posture
without knee rotation keeps zero angles and the flexion zero stays. ``R_c`` tilts the flexion
(z) axis about the proximal (y) axis, the direction an error of the epicondyle markers turns it
(the thigh's y axis is fixed by the hip and knee centres). Turning the axis that way by ε adds
about ε·sin(flexion) to adduction, while a frontal-plane tilt adds ε·(1 − cos(flexion)), the same
shape as the knee's own coupled varus-valgus; so the tilt is the one that leaves the least
adduction unexplained by ``a + b (1 − cos(flexion))`` (a variant of Rivest's 2005 criterion,
which minimises adduction's variance outright and so also removes the knee's coupled adduction).

What it cannot correct: a frontal-plane tilt of the axis (confounded with coupled adduction),
and cross-talk of the soft-tissue artefact, which is no fixed tilt. On trials with little flexion
the sine and 1 − cos shapes are hard to tell apart and the tilt is poorly determined.

References
----------
Rivest LP (2005). A correction for axis misalignment in the joint angle curves representing
knee movement in gait analysis. J Biomech 38:1604-1611.
Baudet A, Morisset C, d'Athis P, Maillefert JF, Casillas JM, Ornetti P, Laroche D (2014).
Cross-talk correction method for knee kinematics in gait analysis using principal component
analysis (PCA): a new proposal. PLoS One 9:e102098.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from probskin.kinematics.angles import knee_angles

#: |correlation| of adduction with flexion above which adduction is said to follow flexion.
CROSSTALK_CORRELATION = 0.7
#: Adduction range (deg) above which adduction that follows flexion is warned about. The knee's
#: own varus-valgus spans a few degrees; the realistic simulator's soft-tissue artefact makes
#: adduction follow a 100° flexion over 11° with the right axis, so 15° leaves that unwarned
#: (first set at 10°, raised after that simulator trial warned).
CROSSTALK_RANGE_DEG = 15.0
#: Flexion range (deg) below which adduction against flexion says nothing.
MIN_FLEXION_RANGE_DEG = 20.0
#: Largest tilt the correction may find (rad): 30°, beyond any palpation error of the epicondyles.
MAX_TILT = np.deg2rad(30.0)
#: Fewest frames with an estimate the correction needs.
MIN_FRAMES = 10


@dataclass(frozen=True)
class CrossTalk:
    """Adduction against flexion over a trial's estimated frames (degrees).

    Attributes
    ----------
    slope : float
        Least-squares slope of adduction on flexion, deg/deg.
    correlation : float
        Pearson correlation of adduction with flexion.
    adduction_range_deg, flexion_range_deg : float
        Max − min over the frames.
    n_frames : int
    """

    slope: float
    correlation: float
    adduction_range_deg: float
    flexion_range_deg: float
    n_frames: int

    @classmethod
    def from_angles(cls, angles: np.ndarray) -> "CrossTalk | None":
        """From knee angles (rad, shape (n_frames, 3)); None with fewer than three finite frames."""
        ok = np.isfinite(angles).all(axis=1)
        if ok.sum() < 3:
            return None
        flexion, adduction = np.rad2deg(angles[ok, 0]), np.rad2deg(angles[ok, 1])
        df, da = flexion - flexion.mean(), adduction - adduction.mean()
        sf, sa = float(np.sqrt(np.sum(df**2))), float(np.sqrt(np.sum(da**2)))
        slope = float(np.sum(df * da) / sf**2) if sf > 0 else 0.0
        r = float(np.sum(df * da) / (sf * sa)) if sf > 0 and sa > 0 else 0.0
        return cls(slope, r, float(np.ptp(adduction)), float(np.ptp(flexion)), int(ok.sum()))

    @property
    def follows_flexion(self) -> bool:
        """Adduction follows flexion closely over a wide range: a misaligned flexion axis."""
        return (
            self.flexion_range_deg >= MIN_FLEXION_RANGE_DEG
            and abs(self.correlation) >= CROSSTALK_CORRELATION
            and self.adduction_range_deg > CROSSTALK_RANGE_DEG
        )

    def sentence(self) -> str:
        """The diagnostic in words, with a warning when adduction follows flexion."""
        text = (
            f"cross-talk: adduction against flexion has slope {self.slope:+.2f} deg/deg (r = {self.correlation:+.2f}); "
            f"adduction ranges over {self.adduction_range_deg:.1f} deg while flexion ranges over "
            f"{self.flexion_range_deg:.1f} deg"
        )
        if self.follows_flexion:
            text += (
                "; adduction follows flexion: cross-talk of a flexion axis misaligned with the knee's, or "
                "soft-tissue artefact that moves with flexion; check the epicondyle markers of the static and the "
                "residual notes, and see flexion_axis in docs/model-file.md for a correction"
            )
        return text


def _tilt_matrix(tilt) -> np.ndarray:
    return Rotation.from_rotvec([tilt[0], tilt[1], 0.0]).as_matrix()


@dataclass(frozen=True)
class AxisCorrection:
    """A fixed tilt of the flexion axis, applied to both segments' anatomical frames.

    Attributes
    ----------
    tilt_rad : ndarray, shape (2,), rad, read-only
        Rotation-vector components about the anterior (x) and proximal (y) axes; the correction
        found on a trial turns about y only.
    source : str
        The trial it was found on.
    before, after : CrossTalk or None
        Cross-talk on that trial in the anatomical and in the corrected frames.
    """

    tilt_rad: np.ndarray
    source: str = ""
    before: CrossTalk | None = None
    after: CrossTalk | None = None

    def __post_init__(self):
        tilt = np.array(self.tilt_rad, dtype=float).reshape(2)
        tilt.flags.writeable = False
        object.__setattr__(self, "tilt_rad", tilt)

    @property
    def matrix(self) -> np.ndarray:
        """``R_c``, shape (3, 3): columns are the corrected axes in the anatomical frame."""
        return _tilt_matrix(self.tilt_rad)

    @property
    def tilt_deg(self) -> float:
        """Angle between the corrected and the anatomical flexion axis, degrees."""
        return float(np.rad2deg(np.linalg.norm(self.tilt_rad)))

    def angles(self, R_lab_thigh: np.ndarray, R_lab_shank: np.ndarray, side: str) -> np.ndarray:
        """Knee angles in the corrected frames.

        Parameters
        ----------
        R_lab_thigh, R_lab_shank : ndarray, shape (..., 3, 3)
            Orientations of the anatomical frames.
        side : {"right", "left"}

        Returns
        -------
        ndarray, shape (..., 3), rad
            Flexion, adduction, internal rotation; NaN where the poses are NaN.
        """
        R = self.matrix
        return knee_angles(np.asarray(R_lab_thigh) @ R, np.asarray(R_lab_shank) @ R, side)

    @classmethod
    def from_trial(
        cls, R_lab_thigh: np.ndarray, R_lab_shank: np.ndarray, side: str, source: str = ""
    ) -> "AxisCorrection":
        """The tilt about the proximal axis that leaves the least adduction unexplained.

        Parameters
        ----------
        R_lab_thigh, R_lab_shank : ndarray, shape (n_frames, 3, 3)
            Segment orientations over the trial; frames with NaN are left out.
        side : {"right", "left"}
        source : str
            The trial, for messages.

        Raises
        ------
        ValueError
            If fewer than :data:`MIN_FRAMES` frames have both orientations.
        """
        R_th, R_sh = np.asarray(R_lab_thigh, float), np.asarray(R_lab_shank, float)
        ok = np.isfinite(R_th).all(axis=(1, 2)) & np.isfinite(R_sh).all(axis=(1, 2))
        if ok.sum() < MIN_FRAMES:
            raise ValueError(
                f"Expected at least {MIN_FRAMES} frames with both clusters in {source or 'the trial'} to correct the "
                f"flexion axis, got {int(ok.sum())}; choose a longer trial for flexion_axis."
            )
        R_th, R_sh = R_th[ok], R_sh[ok]

        def unexplained(tilt):
            angles = cls([0.0, tilt[0]]).angles(R_th, R_sh, side)
            basis = np.column_stack([np.ones(len(angles)), 1.0 - np.cos(angles[:, 0])])
            coef = np.linalg.lstsq(basis, angles[:, 1], rcond=None)[0]
            return (angles[:, 1] - basis @ coef) / np.sqrt(len(angles))

        fit = least_squares(unexplained, np.zeros(1), bounds=(-MAX_TILT, MAX_TILT), x_scale=0.1)
        tilt = [0.0, float(fit.x[0])]
        return cls(tilt, source, CrossTalk.from_angles(knee_angles(R_th, R_sh, side)),
                   CrossTalk.from_angles(cls(tilt).angles(R_th, R_sh, side)))

    def summary(self) -> dict:
        """The correction and its cross-talk before and after, for JSON (degrees)."""
        crosstalk = lambda ct: None if ct is None else {  # noqa: E731
            "slope": ct.slope, "correlation": ct.correlation,
            "adduction_range_deg": ct.adduction_range_deg, "flexion_range_deg": ct.flexion_range_deg,
        }
        return {"source": self.source, "tilt_deg": [float(v) for v in np.rad2deg(self.tilt_rad)],
                "before": crosstalk(self.before), "after": crosstalk(self.after)}

    def sentence(self) -> str:
        """What the correction is and did, in words."""
        text = (
            f"flexion axis corrected on {self.source or 'a trial'}: turned {np.rad2deg(self.tilt_rad[1]):+.1f} deg "
            "about the proximal axis"
        )
        if self.before is not None and self.after is not None:
            text += (
                f"; there, adduction ranged over {self.before.adduction_range_deg:.1f} deg (slope "
                f"{self.before.slope:+.2f} deg/deg on flexion, r = {self.before.correlation:+.2f}) before and "
                f"{self.after.adduction_range_deg:.1f} deg (slope {self.after.slope:+.2f}, r = "
                f"{self.after.correlation:+.2f}) after"
            )
        return text
