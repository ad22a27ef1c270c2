"""Knee-axis cross-talk: its diagnostic, and a flexion-axis correction found on a trial.

A flexion axis misaligned with the knee's own axis makes adduction follow flexion (Rivest 2005;
Baudet et al. 2014). :class:`CrossTalk` measures it: the slope and correlation of adduction on
flexion, adduction's range and standard deviation.

:class:`AxisCorrection` re-expresses the knee rotation in frames turned by one fixed rotation
``R_c``, applied to both segments' anatomical frames alike (``R_thigh R_c``, ``R_shank R_c``):
the relative rotation becomes ``R_cᵀ R R_c``, its axis turned and its angle kept, so a posture
without knee rotation keeps zero angles and the flexion zero stays. ``R_c`` tilts the flexion
(z) axis about the proximal (y) axis, the direction an error of the epicondyle markers turns it
(the thigh's y axis is fixed by the hip and knee centres). Turning the axis that way by ε adds
about ε·sin(flexion) to adduction, while a frontal-plane tilt adds ε·(1 − cos(flexion)), the same
shape as the knee's own coupled varus-valgus; so the tilt is the one that leaves the least
adduction unexplained by ``a + b (1 − cos(flexion))`` (a variant of Rivest's 2005 criterion,
which minimises adduction's variance outright and so also removes the knee's coupled adduction,
as does Baudet's principal-component correction).

The tilt is then checked with Rivest's own criterion: it is applied only if it lowers the
variance of adduction over the trial. Soft-tissue artefact that moves with flexion also
projects on the sine, and the sine and 1 − cos shapes are far from orthogonal over a trial's
flexion range, so the fit can return a tilt that splits artefact between the two and *adds*
adduction that follows flexion; such a tilt is not applied (the correction keeps the frames as
calibrated, and says so). The check was chosen on the project's simulator (its realistic
artefact, the axis right: the worst subject's adduction RMSE rose by 3.4° with ``local`` and
2.6° with ``lu`` without it, by 0.0° with it; rotation's by 3.0° and 2.5°, 1.6° and 2.0° with
it), where it leaves a 10° axis error's removal without artefact as it was (docs/real-data.md).

What it cannot correct: a frontal-plane tilt of the axis (confounded with coupled adduction),
and cross-talk of the soft-tissue artefact, which is no fixed tilt. A trial with less than
:data:`MIN_FLEXION_RANGE_DEG` of flexion cannot tell the tilt at all (a rotation trial at 90°
gave the 30° bound) and is refused.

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
#: Flexion range (deg) below which adduction against flexion says nothing, and the flexion axis
#: cannot be corrected: on the zero-artefact simulator a 13° range misses the tilt by up to
#: 4.2°, a 23° range by 1.2°, 33° and more by 0.5° at most.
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
    adduction_sd_deg : float
        Standard deviation of adduction over the frames (Rivest's 2005 criterion).
    """

    slope: float
    correlation: float
    adduction_range_deg: float
    flexion_range_deg: float
    n_frames: int
    adduction_sd_deg: float = float("nan")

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
        return cls(slope, r, float(np.ptp(adduction)), float(np.ptp(flexion)), int(ok.sum()), float(np.std(adduction)))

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
        Cross-talk on that trial in the anatomical and in the corrected frames (the same when
        the fitted tilt was not applied).
    fitted_tilt_rad : float or None
        The tilt about the proximal axis the fit found on the trial, applied or not; None for a
        correction given directly.
    """

    tilt_rad: np.ndarray
    source: str = ""
    before: CrossTalk | None = None
    after: CrossTalk | None = None
    fitted_tilt_rad: float | None = None

    def __post_init__(self):
        tilt = np.array(self.tilt_rad, dtype=float).reshape(2)
        tilt.flags.writeable = False
        object.__setattr__(self, "tilt_rad", tilt)

    @property
    def matrix(self) -> np.ndarray:
        """``R_c``, shape (3, 3): columns are the corrected axes in the anatomical frame."""
        return _tilt_matrix(self.tilt_rad)

    @property
    def applied(self) -> bool:
        """Whether the frames are turned: False where the fitted tilt failed the variance check."""
        return bool(np.any(self.tilt_rad != 0.0)) or self.fitted_tilt_rad is None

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
        """The tilt about the proximal axis that leaves the least adduction unexplained, if it
        lowers adduction's variance on the trial; no tilt otherwise.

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
            If fewer than :data:`MIN_FRAMES` frames have both orientations, or flexion ranges
            over less than :data:`MIN_FLEXION_RANGE_DEG`.

        References
        ----------
        Rivest LP (2005). J Biomech 38:1604-1611 (adduction's variance as the criterion).
        """
        R_th, R_sh = np.asarray(R_lab_thigh, float), np.asarray(R_lab_shank, float)
        ok = np.isfinite(R_th).all(axis=(1, 2)) & np.isfinite(R_sh).all(axis=(1, 2))
        trial = source or "the trial"
        if ok.sum() < MIN_FRAMES:
            raise ValueError(
                f"Expected at least {MIN_FRAMES} frames with both clusters in {trial} to correct the "
                f"flexion axis, got {int(ok.sum())}; choose a longer trial for flexion_axis."
            )
        R_th, R_sh = R_th[ok], R_sh[ok]
        before = CrossTalk.from_angles(knee_angles(R_th, R_sh, side))
        if before.flexion_range_deg < MIN_FLEXION_RANGE_DEG:
            raise ValueError(
                f"Expected a flexion range of at least {MIN_FLEXION_RANGE_DEG:.0f} deg in {trial} to correct the "
                f"flexion axis, got {before.flexion_range_deg:.1f} deg; choose a flexion-extension trial for "
                "flexion_axis."
            )

        def unexplained(tilt):
            angles = cls([0.0, tilt[0]]).angles(R_th, R_sh, side)
            basis = np.column_stack([np.ones(len(angles)), 1.0 - np.cos(angles[:, 0])])
            coef = np.linalg.lstsq(basis, angles[:, 1], rcond=None)[0]
            return (angles[:, 1] - basis @ coef) / np.sqrt(len(angles))

        fitted = float(least_squares(unexplained, np.zeros(1), bounds=(-MAX_TILT, MAX_TILT), x_scale=0.1).x[0])
        after = CrossTalk.from_angles(cls([0.0, fitted]).angles(R_th, R_sh, side))
        if after.adduction_sd_deg < before.adduction_sd_deg:
            return cls([0.0, fitted], source, before, after, fitted)
        return cls([0.0, 0.0], source, before, before, fitted)

    def summary(self) -> dict:
        """The correction and its cross-talk before and after, for JSON (degrees)."""
        crosstalk = lambda ct: None if ct is None else {  # noqa: E731
            "slope": ct.slope, "correlation": ct.correlation,
            "adduction_range_deg": ct.adduction_range_deg, "flexion_range_deg": ct.flexion_range_deg,
            "adduction_sd_deg": ct.adduction_sd_deg,
        }
        return {"source": self.source, "tilt_deg": [float(v) for v in np.rad2deg(self.tilt_rad)],
                "applied": self.applied,
                "fitted_tilt_deg": None if self.fitted_tilt_rad is None else float(np.rad2deg(self.fitted_tilt_rad)),
                "before": crosstalk(self.before), "after": crosstalk(self.after)}

    def sentence(self) -> str:
        """What the correction is and did, in words."""
        if not self.applied:
            b = self.before
            return (
                f"flexion axis kept as calibrated after a check on {self.source or 'a trial'}: the tilt that fits "
                f"adduction's sine cross-talk there ({np.rad2deg(self.fitted_tilt_rad):+.1f} deg about the proximal "
                "axis) would raise adduction's standard deviation, so it would add cross-talk rather than remove it "
                "(what the sine picks up is no fixed axis error; soft-tissue artefact that moves with flexion is the "
                "usual cause)"
                + ("" if b is None else f"; there, adduction ranges over {b.adduction_range_deg:.1f} deg (SD "
                   f"{b.adduction_sd_deg:.1f}, slope {b.slope:+.2f} deg/deg on flexion, r = {b.correlation:+.2f})")
            )
        text = (
            f"flexion axis corrected on {self.source or 'a trial'}: turned {np.rad2deg(self.tilt_rad[1]):+.1f} deg "
            "about the proximal axis"
        )
        if self.before is not None and self.after is not None:
            text += (
                f"; there, adduction ranged over {self.before.adduction_range_deg:.1f} deg (SD "
                f"{self.before.adduction_sd_deg:.1f}, slope {self.before.slope:+.2f} deg/deg on flexion, r = "
                f"{self.before.correlation:+.2f}) before and {self.after.adduction_range_deg:.1f} deg (SD "
                f"{self.after.adduction_sd_deg:.1f}, slope {self.after.slope:+.2f}, r = {self.after.correlation:+.2f}) "
                "after"
            )
        return text
