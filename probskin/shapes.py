"""Posture-dependent cluster shapes: rigid, linear (two postures) and bilinear (four).

A shape model gives each segment's local marker coordinates and local knee centre as a
function of the interpolation weights λ, which follow from the knee angles δ by an affine
map. All three kinds share one mechanism: a list of basis terms of λ and one coefficient
array per term,

    p_kj(λ) = Σ_b  basis_b(λ) · C_kjb

- rigid (one posture): basis (1,); λ is empty.
- linear (two postures along δ): basis (1, λ) with λ = (δ - δ1)/(δ2 - δ1), so
  p(λ) = p¹ + λ (p² - p¹) — eq. 6 of Moltedo & Sakka.
- bilinear (four postures, flexion × internal rotation): basis (1, λf, λr, λf λr), λ the
  flexion and rotation normalised to the postures' span; the coefficients are the unique
  bilinear interpolant through the four postures (the extension proposed in the seed's
  conclusion).

The evaluation is written once for numpy arrays and CasADi symbols: basis terms may be
numpy arrays (any leading shape) or CasADi scalar expressions; this module never imports
CasADi.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.calibration import Calibration
from probskin.errors import InputError
from probskin.frozen import FrozenDict, readonly

#: Two postures closer than this along δ cannot define a linear shape model (rad).
MIN_DELTA_SPAN = np.deg2rad(5.0)
#: Largest acceptable condition number of the four postures' bilinear design matrix.
MAX_BILINEAR_CONDITION = 1e3
KINDS = ("rigid", "linear", "bilinear")


def check_delta(delta: str | None, what: str = "delta", n_postures: int | None = None) -> None:
    """Refuse, in one sentence, an interpolation coordinate that is not a knee angle (None: the default),
    or one given for ``n_postures`` = 4, whose bilinear shape has its own two (flexion × internal rotation)."""
    if delta is not None and delta not in cv.ANGLE_NAMES:
        raise InputError(f"Expected {what} to be one of {', '.join(cv.ANGLE_NAMES)}, got {delta!r}.")
    if delta is not None and n_postures == 4:
        raise InputError(
            f"Expected no {what} for four postures, whose bilinear shape is interpolated over flexion × internal "
            f"rotation, got {delta!r}; leave it out, or name two postures for a shape along {delta}."
        )


def _basis_numeric(kind: str, lam: np.ndarray) -> np.ndarray:
    """Basis matrix of postures' λ: shape (n_postures, n_basis)."""
    ones = np.ones(lam.shape[0])
    if kind == "rigid":
        return ones[:, None]
    if kind == "linear":
        return np.column_stack([ones, lam[:, 0]])
    return np.column_stack([ones, lam[:, 0], lam[:, 1], lam[:, 0] * lam[:, 1]])


@dataclass(frozen=True)
class ShapeModel:
    """Local cluster coordinates and knee centre as functions of interpolation weights λ.

    Build with :meth:`rigid`, :meth:`linear`, :meth:`bilinear` or :meth:`from_calibrations`.

    Attributes
    ----------
    kind : {"rigid", "linear", "bilinear"}
    side : {"right", "left"}
    calibration_names : tuple of str
        Postures the model was built from, in the order given.
    delta : tuple of str
        Knee angles driving λ (names from ``conventions.ANGLE_NAMES``); empty for rigid.
    delta_offset, delta_scale : ndarray, shape (n_lambda,), rad
        λ_i = (δ_i - offset_i) / scale_i.
    labels : Mapping[str, tuple of str]
        Cluster marker labels per segment.
    coefficients : Mapping[str, ndarray of shape (n_basis, n_markers, 3)], m
    knee_centre_coefficients : Mapping[str, ndarray of shape (n_basis, 3)], m
    posture_lambda : ndarray, shape (n_postures, n_lambda)
        Each posture's own λ (0/1 for linear; its normalised coordinates for bilinear).
    posture_angles : ndarray, shape (n_postures, 3), rad
    """

    kind: str
    side: str
    calibration_names: tuple[str, ...]
    delta: tuple[str, ...]
    delta_offset: np.ndarray
    delta_scale: np.ndarray
    labels: Mapping[str, tuple[str, ...]]
    coefficients: Mapping[str, np.ndarray]
    knee_centre_coefficients: Mapping[str, np.ndarray]
    posture_lambda: np.ndarray
    posture_angles: np.ndarray

    # ---------------------------------------------------------------- constructors
    @classmethod
    def _build(cls, kind, calibrations: Sequence[Calibration], delta, offset, scale) -> "ShapeModel":
        first = calibrations[0]
        for cal in calibrations[1:]:
            if cal.labels != first.labels or cal.side != first.side:
                raise InputError(
                    f"Expected calibrations with the same side and cluster labels, got {first.name!r} "
                    f"and {cal.name!r} that differ."
                )
        idx = [cv.ANGLE_NAMES.index(d) for d in delta]
        angles = np.stack([cal.angles for cal in calibrations])
        lam = (angles[:, idx] - offset) / scale if idx else np.zeros((len(calibrations), 0))
        V = _basis_numeric(kind, lam)
        if kind == "bilinear":
            cond = np.linalg.cond(V)
            if not np.isfinite(cond) or cond > MAX_BILINEAR_CONDITION:
                raise InputError(
                    "Expected four postures spanning flexion × internal rotation (two flexions, each at an "
                    f"internal and an external rotation), got postures {', '.join(c.name for c in calibrations)} "
                    f"whose bilinear system has condition number {cond:.3g}; choose four corner postures."
                )
        Vinv = np.linalg.inv(V)
        coef = {
            seg: readonly(np.einsum("bp,pmi->bmi", Vinv, np.stack([c.local[seg] for c in calibrations])))
            for seg in cv.SEGMENTS
        }
        jcoef = {
            seg: readonly(Vinv @ np.stack([c.knee_centre[seg] for c in calibrations])) for seg in cv.SEGMENTS
        }
        return cls(
            kind=kind,
            side=first.side,
            calibration_names=tuple(c.name for c in calibrations),
            delta=tuple(delta),
            delta_offset=readonly(offset),
            delta_scale=readonly(scale),
            labels=first.labels,
            coefficients=FrozenDict(coef),
            knee_centre_coefficients=FrozenDict(jcoef),
            posture_lambda=readonly(lam),
            posture_angles=readonly(angles),
        )

    @classmethod
    def rigid(cls, calibration: Calibration) -> "ShapeModel":
        """The shape of one posture, whatever the pose (Lu & O'Connor's model)."""
        return cls._build("rigid", [calibration], (), np.zeros(0), np.ones(0))

    @classmethod
    def linear(cls, first: Calibration, second: Calibration, delta: str | None = None) -> "ShapeModel":
        """Linear interpolation between two postures along one knee angle (eq. 6).

        Parameters
        ----------
        first, second : Calibration
            λ = 0 at ``first``, 1 at ``second``.
        delta : str, optional
            ``"flexion"``, ``"adduction"`` or ``"internal_rotation"``; default: the angle that
            differs most between the two postures.

        Raises
        ------
        InputError
            If the postures' δ differ by less than 5°.
        """
        diff = second.angles - first.angles
        if delta is None:
            delta = cv.ANGLE_NAMES[int(np.argmax(np.abs(diff)))]
        check_delta(delta)
        i = cv.ANGLE_NAMES.index(delta)
        if abs(diff[i]) < MIN_DELTA_SPAN:
            raise InputError(
                f"Expected postures {first.name!r} and {second.name!r} to differ by at least "
                f"{np.rad2deg(MIN_DELTA_SPAN):.0f} deg of {delta}, got {abs(np.rad2deg(diff[i])):.1f} deg; "
                "calibrate two postures at the extremes of the motion."
            )
        return cls._build("linear", [first, second], (delta,), first.angles[[i]], diff[[i]])

    @classmethod
    def bilinear(cls, calibrations: Sequence[Calibration]) -> "ShapeModel":
        """Bilinear interpolation over flexion × internal rotation through four postures.

        Raises
        ------
        InputError
            If there are not four postures, or they do not span flexion × rotation.
        """
        calibrations = list(calibrations)
        if len(calibrations) != 4:
            raise InputError(f"Expected four postures for a bilinear shape model, got {len(calibrations)}.")
        delta = ("flexion", "internal_rotation")
        idx = [cv.ANGLE_NAMES.index(d) for d in delta]
        ang = np.stack([c.angles[idx] for c in calibrations])
        lo, span = ang.min(axis=0), np.ptp(ang, axis=0)
        if np.any(span < MIN_DELTA_SPAN):
            d = delta[int(np.argmin(span))]
            raise InputError(
                f"Expected four postures spanning at least {np.rad2deg(MIN_DELTA_SPAN):.0f} deg of {d}, got "
                f"{np.rad2deg(span.min()):.1f} deg; choose four corner postures."
            )
        return cls._build("bilinear", calibrations, delta, lo, span)

    @classmethod
    def from_calibrations(cls, calibrations: Sequence[Calibration], delta: str | None = None) -> "ShapeModel":
        """Rigid for one posture, linear for two, bilinear for four."""
        calibrations = list(calibrations)
        if len(calibrations) == 1:
            return cls.rigid(calibrations[0])
        if len(calibrations) == 2:
            return cls.linear(*calibrations, delta=delta)
        if len(calibrations) == 4:
            check_delta(delta, n_postures=4)
            return cls.bilinear(calibrations)
        raise InputError(
            f"Expected one, two or four calibrations, got {len(calibrations)}; "
            "name one posture, two (A,B) or four (A,B,C,D) with `calibrations`."
        )

    # ---------------------------------------------------------------- evaluation
    @property
    def n_lambda(self) -> int:
        return len(self.delta)

    @property
    def delta_index(self) -> tuple[int, ...]:
        """Positions of the driving angles in ``conventions.ANGLE_NAMES``."""
        return tuple(cv.ANGLE_NAMES.index(d) for d in self.delta)

    def lambda_of(self, deltas: Sequence) -> list:
        """Interpolation weights from the driving angles.

        Parameters
        ----------
        deltas : sequence of length n_lambda
            Values of the angles named in ``delta`` (rad): numpy arrays or CasADi scalars.

        Returns
        -------
        list of length n_lambda
        """
        return [(d - o) / s for d, o, s in zip(deltas, self.delta_offset, self.delta_scale)]

    def lambda_from_angles(self, angles: np.ndarray) -> np.ndarray:
        """λ from knee angles, numpy: ``angles`` (..., 3) rad -> (..., n_lambda)."""
        angles = np.asarray(angles, float)
        return (angles[..., list(self.delta_index)] - self.delta_offset) / self.delta_scale

    def posture_weights(self, angles: np.ndarray) -> np.ndarray:
        """Weight of each posture's shape in the interpolated shape at given knee angles.

        The interpolated shape is ``Σ_c w_c(δ) · shape_c``: (1 − λ, λ) for two postures, the
        bilinear Lagrange weights for four (outside the calibrated range some weights are
        negative or above one), 1 for a rigid shape.

        Parameters
        ----------
        angles : ndarray, shape (..., 3), rad

        Returns
        -------
        ndarray, shape (..., n_postures), in :attr:`calibration_names` order; each row sums to 1.
        """
        angles = np.asarray(angles, float)
        lead = angles.shape[:-1]
        lam = self.lambda_from_angles(angles.reshape(-1, 3))
        weights = _basis_numeric(self.kind, lam) @ np.linalg.inv(_basis_numeric(self.kind, self.posture_lambda))
        return weights.reshape(lead + (weights.shape[-1],))

    def basis(self, lam: Sequence) -> list:
        """Basis terms of λ (numpy arrays or CasADi scalars)."""
        if self.kind == "rigid":
            return [1.0]
        if self.kind == "linear":
            return [1.0, lam[0]]
        return [1.0, lam[0], lam[1], lam[0] * lam[1]]

    def _combine(self, lam, coef: np.ndarray):
        terms = self.basis(lam)
        numeric = all(isinstance(t, (float, int, np.ndarray, np.floating)) for t in terms)
        if numeric:
            terms = np.broadcast_arrays(*[np.asarray(t, float) for t in terms])
            extra = (None,) * (coef.ndim - 1)
            return sum(t[(...,) + extra] * c for t, c in zip(terms, coef))
        # symbolic (CasADi): the scalar expression on the left keeps CasADi in charge
        return sum(t * c[:, None] for t, c in zip(terms, coef.reshape(coef.shape[0], -1)))

    def local_points(self, segment: str, lam: Sequence):
        """Local marker coordinates of ``segment`` at λ.

        Parameters
        ----------
        segment : {"thigh", "shank"}
        lam : sequence of length n_lambda (numpy arrays of a common shape S, or CasADi scalars)

        Returns
        -------
        ndarray of shape S + (n_markers, 3), m; or a CasADi column of length 3·n_markers
        (x, y, z of each marker in turn).
        """
        return self._combine(lam, self.coefficients[segment])

    def knee_centre(self, segment: str, lam: Sequence):
        """Local knee centre of ``segment`` at λ: shape S + (3,) m, or a CasADi 3-vector."""
        return self._combine(lam, self.knee_centre_coefficients[segment])
