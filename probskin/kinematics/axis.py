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

A second way to find the tilt is functional (``method = "sara"`` in the model file,
:meth:`AxisCorrection.from_functional_trial`): the symmetrical axis of rotation approach (SARA,
Ehrig et al. 2007) finds the axis fixed in both segments over a flexion-extension trial
(:class:`FunctionalAxis`), and the correction turns the anatomical flexion axis onto it, about
the proximal axis only, with the same variance check. It finds the knee's mean axis of motion,
which is not the epicondyles' axis where the knee is no hinge: on the project's simulator, with
the epicondylar axis right and no artefact, its screw-home rotation puts the functional axis
2-6° off it (docs/real-data.md gives the measured cost).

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
Ehrig RM, Taylor WR, Duda GN, Heller MO (2007). A survey of formal methods for determining
functional joint axes. J Biomech 40:2150-2157.
Ehrig RM, Taylor WR, Duda GN, Heller MO (2006). A survey of formal methods for determining the
centre of rotation of ball joints. J Biomech 39:2798-2809.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from probskin.errors import InputError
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


def _trial_poses(R_lab_thigh, R_lab_shank, side: str, source: str, *positions):
    """The trial's frames where both orientations (and positions) are finite, and its cross-talk;
    refuses a trial too short or with too little flexion to find an axis on."""
    R_th, R_sh = np.asarray(R_lab_thigh, float), np.asarray(R_lab_shank, float)
    ok = np.isfinite(R_th).all(axis=(1, 2)) & np.isfinite(R_sh).all(axis=(1, 2))
    for p in positions:
        ok &= np.isfinite(np.asarray(p, float)).all(axis=1)
    trial = source or "the trial"
    if ok.sum() < MIN_FRAMES:
        raise InputError(
            f"Expected at least {MIN_FRAMES} frames with both clusters in {trial} to correct the "
            f"flexion axis, got {int(ok.sum())}; choose a longer trial for flexion_axis."
        )
    before = CrossTalk.from_angles(knee_angles(R_th[ok], R_sh[ok], side))
    if before.flexion_range_deg < MIN_FLEXION_RANGE_DEG:
        raise InputError(
            f"Expected a flexion range of at least {MIN_FLEXION_RANGE_DEG:.0f} deg in {trial} to correct the "
            f"flexion axis, got {before.flexion_range_deg:.1f} deg; choose a flexion-extension trial for "
            "flexion_axis."
        )
    return (R_th[ok], R_sh[ok], before, *(np.asarray(p, float)[ok] for p in positions))


def _tilts(direction: np.ndarray) -> tuple[float, float]:
    """Frontal (about x) and transverse (about y) tilts, rad, that turn z onto ``direction``."""
    x, y, z = direction
    return float(np.arctan2(-y, z)), float(np.arctan2(x, z))


@dataclass(frozen=True)
class FunctionalAxis:
    """The axis fixed in both segments over a trial: SARA, the symmetrical axis of rotation approach.

    Attributes
    ----------
    direction_thigh, direction_shank : ndarray, shape (3,), read-only
        Unit direction of the axis in the thigh's and in the shank's frame, oriented like
        their z axes (towards the subject's right).
    point_thigh, point_shank : ndarray of shape (3,), m, read-only, or None
        A point of the axis in each frame: of the points the two frames' axes share, the one
        nearest both frames' origins (least squares, minimum norm); None without the
        segments' positions.
    hinge_ratio : float
        Smallest over second-smallest singular value of the rotation system: 0 for an exact
        hinge, 1 where no axis stands out (Ehrig et al. 2007).
    n_frames : int
        Frames used.
    """

    direction_thigh: np.ndarray
    direction_shank: np.ndarray
    point_thigh: np.ndarray | None
    point_shank: np.ndarray | None
    hinge_ratio: float
    n_frames: int

    def __post_init__(self):
        for name in ("direction_thigh", "direction_shank", "point_thigh", "point_shank"):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value, dtype=float).reshape(3)
                value.flags.writeable = False
                object.__setattr__(self, name, value)

    @classmethod
    def from_poses(
        cls,
        R_lab_thigh: np.ndarray,
        R_lab_shank: np.ndarray,
        p_lab_thigh: np.ndarray | None = None,
        p_lab_shank: np.ndarray | None = None,
    ) -> "FunctionalAxis":
        """The axis whose points keep their place in both segments, by least squares over frames.

        A point ``c_thigh`` of the thigh and ``c_shank`` of the shank coincide in the lab when
        ``R_thigh c_thigh + p_thigh = R_shank c_shank + p_shank``. Stacked over frames this is
        ``A [c_thigh; c_shank] = b`` with ``A = [R_thigh, -R_shank]``, shape (3 n, 6). For a
        hinge, ``A`` has a null vector, the axis direction in both frames (``R_thigh d_thigh =
        R_shank d_shank`` at every frame): the right singular vector of the smallest singular
        value. The point is the least-squares solution without that direction.

        Parameters
        ----------
        R_lab_thigh, R_lab_shank : ndarray, shape (n_frames, 3, 3)
            Segment orientations (columns: the frames' axes in the lab), finite.
        p_lab_thigh, p_lab_shank : ndarray, shape (n_frames, 3), m, optional
            Origins of the frames in the lab; without them no point is found.

        Returns
        -------
        FunctionalAxis

        References
        ----------
        Ehrig RM, Taylor WR, Duda GN, Heller MO (2007). J Biomech 40:2150-2157 (SARA, the axis).
        Ehrig RM, Taylor WR, Duda GN, Heller MO (2006). J Biomech 39:2798-2809 (SCoRE, the point).
        """
        R_th, R_sh = np.asarray(R_lab_thigh, float), np.asarray(R_lab_shank, float)
        A = np.concatenate([R_th, -R_sh], axis=2).reshape(-1, 6)
        U, s, Vt = np.linalg.svd(A, full_matrices=False)
        v = Vt[-1] * np.sign(Vt[-1, 2] or 1.0)
        d_thigh, d_shank = v[:3] / np.linalg.norm(v[:3]), v[3:] / np.linalg.norm(v[3:])
        point = (None, None)
        if p_lab_thigh is not None and p_lab_shank is not None:
            b = (np.asarray(p_lab_shank, float) - np.asarray(p_lab_thigh, float)).reshape(-1)
            c = Vt[:5].T @ ((U[:, :5].T @ b) / s[:5])
            point = (c[:3], c[3:])
        return cls(d_thigh, d_shank, *point, float(s[5] / s[4]), len(R_th))

    @property
    def tilts_rad(self) -> tuple[float, float]:
        """Frontal and transverse tilts of the thigh's direction from its z axis, rad: the angles
        of its projections on the y-z plane (a turn about the anterior x axis) and on the x-z
        plane (about the proximal y axis) from z."""
        return _tilts(self.direction_thigh)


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
        The tilt about the proximal axis found on the trial (fitted to adduction, or the
        functional axis's), applied or not; None for a correction given directly.
    method : {"rivest", "sara"}
        How the tilt was found (:data:`probskin.conventions.FLEXION_AXIS_METHODS`): by
        :meth:`from_trial` or :meth:`from_functional_trial`.
    functional_axis : FunctionalAxis or None
        The functional axis (``method="sara"``), else None.
    """

    tilt_rad: np.ndarray
    source: str = ""
    before: CrossTalk | None = None
    after: CrossTalk | None = None
    fitted_tilt_rad: float | None = None
    method: str = "rivest"
    functional_axis: FunctionalAxis | None = None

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
        InputError
            If fewer than :data:`MIN_FRAMES` frames have both orientations, or flexion ranges
            over less than :data:`MIN_FLEXION_RANGE_DEG`.

        References
        ----------
        Rivest LP (2005). J Biomech 38:1604-1611 (adduction's variance as the criterion).
        """
        R_th, R_sh, before = _trial_poses(R_lab_thigh, R_lab_shank, side, source)

        def unexplained(tilt):
            angles = cls([0.0, tilt[0]]).angles(R_th, R_sh, side)
            basis = np.column_stack([np.ones(len(angles)), 1.0 - np.cos(angles[:, 0])])
            coef = np.linalg.lstsq(basis, angles[:, 1], rcond=None)[0]
            return (angles[:, 1] - basis @ coef) / np.sqrt(len(angles))

        fitted = float(least_squares(unexplained, np.zeros(1), bounds=(-MAX_TILT, MAX_TILT), x_scale=0.1).x[0])
        return cls._checked(fitted, R_th, R_sh, side, source, before)

    @classmethod
    def _checked(cls, fitted: float, R_th, R_sh, side: str, source: str, before: CrossTalk, method: str = "rivest",
                 axis: "FunctionalAxis | None" = None) -> "AxisCorrection":
        """The tilt ``fitted`` (rad, about the proximal axis) if it lowers adduction's variance on
        the trial (Rivest's criterion as a check), no tilt otherwise; the fitted tilt is kept."""
        after = CrossTalk.from_angles(cls([0.0, fitted]).angles(R_th, R_sh, side))
        keep = after.adduction_sd_deg < before.adduction_sd_deg
        return cls([0.0, fitted if keep else 0.0], source, before, after if keep else before, fitted, method, axis)

    @classmethod
    def from_functional_trial(
        cls,
        R_lab_thigh: np.ndarray,
        R_lab_shank: np.ndarray,
        side: str,
        source: str = "",
        p_lab_thigh: np.ndarray | None = None,
        p_lab_shank: np.ndarray | None = None,
    ) -> "AxisCorrection":
        """The turn about the proximal axis that puts the flexion axis on the functional axis
        (SARA), if it lowers adduction's variance on the trial; no turn otherwise.

        The functional axis (:meth:`FunctionalAxis.from_poses`) is found in the thigh's frame,
        where Grood & Suntay's flexion axis is fixed: an epicondyle error turns the thigh's frame
        alone, and the shank's direction would then carry none of it. Only its transverse tilt
        is applied (about y, the direction an epicondyle error turns the axis). Its frontal tilt
        is kept out: on the project's simulator with the axis right and no artefact it was
        0.4-6.2°, coming from the knee's coupled varus-valgus and screw-home rotation, and
        applying it as well raised the worst subject's rotation RMSE by 8.2° (4.4° without it;
        docs/real-data.md). The tilt is then checked like :meth:`from_trial`'s.

        Parameters
        ----------
        R_lab_thigh, R_lab_shank : ndarray, shape (n_frames, 3, 3)
            Segment orientations over a flexion-extension trial; frames with NaN are left out.
        side : {"right", "left"}
        source : str
            The trial, for messages.
        p_lab_thigh, p_lab_shank : ndarray, shape (n_frames, 3), m, optional
            The frames' origins, for a point of the axis (reported, not used by the correction).

        Raises
        ------
        InputError
            As :meth:`from_trial`; and if the functional axis is more than :data:`MAX_TILT`
            from the anatomical flexion axis (not a flexion-extension trial, or swapped markers).

        References
        ----------
        Ehrig RM, Taylor WR, Duda GN, Heller MO (2007). J Biomech 40:2150-2157.
        """
        with_points = p_lab_thigh is not None and p_lab_shank is not None
        R_th, R_sh, before, *points = _trial_poses(
            R_lab_thigh, R_lab_shank, side, source, *((p_lab_thigh, p_lab_shank) if with_points else ()))
        axis = FunctionalAxis.from_poses(R_th, R_sh, *points)
        off = float(np.arccos(np.clip(axis.direction_thigh[2], -1.0, 1.0)))
        if off > MAX_TILT:
            raise InputError(
                f"Expected the functional axis of {source or 'the trial'} within {np.rad2deg(MAX_TILT):.0f} deg of "
                f"the thigh's anatomical flexion axis, got {np.rad2deg(off):.1f} deg; choose a flexion-extension "
                "trial for flexion_axis, and check the epicondyle labels of the static."
            )
        return cls._checked(axis.tilts_rad[1], R_th, R_sh, side, source, before, "sara", axis)

    def summary(self) -> dict:
        """The correction and its cross-talk before and after, for JSON (degrees)."""
        crosstalk = lambda ct: None if ct is None else {  # noqa: E731
            "slope": ct.slope, "correlation": ct.correlation,
            "adduction_range_deg": ct.adduction_range_deg, "flexion_range_deg": ct.flexion_range_deg,
            "adduction_sd_deg": ct.adduction_sd_deg,
        }
        axis = self.functional_axis
        functional = None if axis is None else {
            "direction_thigh": axis.direction_thigh.tolist(), "direction_shank": axis.direction_shank.tolist(),
            "frontal_tilt_deg": float(np.rad2deg(axis.tilts_rad[0])),
            "transverse_tilt_deg": float(np.rad2deg(axis.tilts_rad[1])),
            "point_thigh_mm": None if axis.point_thigh is None else (axis.point_thigh * 1000.0).tolist(),
            "hinge_ratio": axis.hinge_ratio,
        }
        return {"source": self.source, "method": self.method, "tilt_deg": [float(v) for v in np.rad2deg(self.tilt_rad)],
                "applied": self.applied,
                "fitted_tilt_deg": None if self.fitted_tilt_rad is None else float(np.rad2deg(self.fitted_tilt_rad)),
                "functional_axis": functional, "before": crosstalk(self.before), "after": crosstalk(self.after)}

    def sentence(self) -> str:
        """What the correction is and did, in words."""
        if not self.applied:
            if self.method == "sara":
                frontal, transverse = np.rad2deg(self.functional_axis.tilts_rad)
                found = (f"turning it onto the functional axis found there (SARA: {transverse:+.1f} deg about the "
                         f"proximal axis, {frontal:+.1f} deg about the anterior axis, not applied)")
                why = "the knee's axis of motion need not be the epicondyles'; soft-tissue artefact also moves it"
            else:
                found = ("the tilt that fits adduction's sine cross-talk there "
                         f"({np.rad2deg(self.fitted_tilt_rad):+.1f} deg about the proximal axis)")
                why = ("what the sine picks up is no fixed axis error; soft-tissue artefact that moves with flexion is "
                       "the usual cause")
            b = self.before
            return (
                f"flexion axis kept as calibrated after a check on {self.source or 'a trial'}: {found} would raise "
                f"adduction's standard deviation, so it would add cross-talk rather than remove it ({why})"
                + ("" if b is None else f"; there, adduction ranges over {b.adduction_range_deg:.1f} deg (SD "
                   f"{b.adduction_sd_deg:.1f}, slope {b.slope:+.2f} deg/deg on flexion, r = {b.correlation:+.2f})")
            )
        text = (
            f"flexion axis corrected on {self.source or 'a trial'}: turned {np.rad2deg(self.tilt_rad[1]):+.1f} deg "
            "about the proximal axis"
        )
        if self.method == "sara":
            text += (f" onto the functional axis (SARA; its {np.rad2deg(self.functional_axis.tilts_rad[0]):+.1f} deg "
                     "about the anterior axis not applied)")
        if self.before is not None and self.after is not None:
            text += (
                f"; there, adduction ranged over {self.before.adduction_range_deg:.1f} deg (SD "
                f"{self.before.adduction_sd_deg:.1f}, slope {self.before.slope:+.2f} deg/deg on flexion, r = "
                f"{self.before.correlation:+.2f}) before and {self.after.adduction_range_deg:.1f} deg (SD "
                f"{self.after.adduction_sd_deg:.1f}, slope {self.after.slope:+.2f}, r = {self.after.correlation:+.2f}) "
                "after"
            )
        return text
