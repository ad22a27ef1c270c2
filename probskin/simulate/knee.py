"""The simulated knee: a subject's range of motion and the 6-DOF coupling of the bones.

The bones are driven by a *prescribed flexion* ``f`` and a *voluntary internal rotation*
``r``. The knee then adds, as a function of ``f``: the screw-home internal rotation
(saturating, 8–15° from 0 to 90° flexion), a few degrees of ab/adduction, and the
tibio-femoral translation (femoral roll-back: the tibia moves anteriorly under the femur as
the knee flexes, 3–8 mm over the range, plus 1–2 mm of distraction). A spherical or hinge
knee would be wrong for the seed's method, which keeps the knee centre free to move
(Moltedo & Sakka, section III).

All angles in rad, lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.simulate.parameters import RANGES

RIGHT_ANGLE = np.pi / 2


def saturating(x: np.ndarray, scale: float, reference: float) -> np.ndarray:
    """``(1 - exp(-x / scale)) / (1 - exp(-reference / scale))``: 0 at 0, 1 at ``reference``."""
    return np.expm1(-np.asarray(x, float) / scale) / np.expm1(-reference / scale)


@dataclass(frozen=True)
class RangeOfMotion:
    """A subject's posture extremes, in prescribed flexion and voluntary rotation.

    Attributes
    ----------
    extension : float, rad
        Prescribed flexion of the fully extended posture (0–8°).
    flexion : float, rad
        Prescribed flexion of the fully flexed posture (105–130°).
    internal, external : float, rad
        Voluntary internal and external rotation (both positive) at 90° flexion (15–30°).
    lock : float
        Fraction of the 90° rotation range left at 0° flexion (screw-home lock, ~1/3).
    """

    extension: float
    flexion: float
    internal: float
    external: float
    lock: float

    @classmethod
    def random(cls, rng: np.random.Generator) -> "RangeOfMotion":
        return cls(*(float(RANGES[k].draw(rng)) for k in
                     ("full_extension", "full_flexion", "internal_range", "external_range",
                      "rotation_lock")))

    def rotation_scale(self, flexion: np.ndarray) -> np.ndarray:
        """Rotation range at ``flexion`` relative to the range at 90° (``lock`` at 0°, 1 from 90°)."""
        f = np.clip(flexion, 0.0, RIGHT_ANGLE)
        return self.lock + (1.0 - self.lock) * np.sin(f) ** 2

    def voluntary_rotation(self, flexion: np.ndarray, command: np.ndarray) -> np.ndarray:
        """Voluntary internal rotation, rad, for a command in [-1, 1] (+1 full internal, -1 full external)."""
        u = np.asarray(command, float)
        half_sum = 0.5 * (self.internal + self.external)
        half_diff = 0.5 * (self.internal - self.external)
        return self.rotation_scale(flexion) * (u * half_sum + u**2 * half_diff)

    def prescribed_flexion(self, level: np.ndarray) -> np.ndarray:
        """Prescribed flexion, rad, for a level in [0, 1] (0 full extension, 1 full flexion)."""
        return self.extension + np.asarray(level, float) * (self.flexion - self.extension)


@dataclass(frozen=True)
class KneeCoupling:
    """The knee's coupled motions as functions of the prescribed flexion.

    Attributes
    ----------
    screw_home : float, rad
        Internal rotation gained from 0° to 90° flexion.
    screw_home_scale : float, rad
        Flexion scale of its saturation, ``(1 - exp(-f / scale))``.
    rotation_offset, adduction_offset : float, rad
        Internal rotation and adduction at 0° flexion.
    adduction_gain : float, rad
        Adduction change from 0° to 90° flexion, ``x (1 - cos f)``.
    anterior_translation : float, m
        Anterior tibial translation at 90° flexion, ``x (1 - cos f)`` (femoral roll-back);
        0 when the knee translation is off.
    distal_translation : float, m
        Tibial distraction, ``x sin f``; 0 when the knee translation is off.
    """

    screw_home: float
    screw_home_scale: float
    rotation_offset: float
    adduction_offset: float
    adduction_gain: float
    anterior_translation: float
    distal_translation: float

    @classmethod
    def random(cls, rng: np.random.Generator, translation: bool, screw_home: bool = True) -> "KneeCoupling":
        """Draw a coupling. Every amplitude is drawn (so the generator's stream does not depend on
        the switches); the translations are then zeroed if ``translation`` is False, the
        screw-home rotation if ``screw_home`` is False."""
        values = [float(RANGES[k].draw(rng)) for k in
                  ("screw_home", "screw_home_scale", "rotation_offset", "adduction_offset",
                   "adduction_gain", "anterior_translation", "distal_translation")]
        if not translation:
            values[-2:] = [0.0, 0.0]
        if not screw_home:
            values[0] = 0.0
        return cls(*values)

    def _screw(self, flexion: np.ndarray) -> np.ndarray:
        return self.screw_home * saturating(flexion, self.screw_home_scale, RIGHT_ANGLE)

    @property
    def neutral_rotation(self) -> float:
        """Internal rotation at 90° flexion without voluntary rotation, rad."""
        return float(self.rotation_offset + self._screw(RIGHT_ANGLE))

    def angles(self, flexion: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Knee angles of the bones' relative rotation.

        Parameters
        ----------
        flexion, rotation : ndarray, shape (n,), rad
            Prescribed flexion and voluntary internal rotation.

        Returns
        -------
        ndarray, shape (n, 3), rad
            Flexion, adduction, internal rotation (Grood & Suntay, as used by
            :func:`probskin.kinematics.knee_rotation`).
        """
        f = np.asarray(flexion, float)
        adduction = self.adduction_offset + self.adduction_gain * (1.0 - np.cos(f))
        internal = self.rotation_offset + self._screw(f) + np.asarray(rotation, float)
        return np.stack([f, adduction, internal], axis=-1)

    def translation(self, flexion: np.ndarray) -> np.ndarray:
        """Origin of the tibia's bone frame relative to the femoral knee centre, in the tibia frame.

        Parameters
        ----------
        flexion : ndarray, shape (n,), rad

        Returns
        -------
        ndarray, shape (n, 3), m
            Anterior, proximal, lateral components (right-leg form).
        """
        f = np.asarray(flexion, float)
        zero = np.zeros_like(f)
        return np.stack([self.anterior_translation * (1.0 - np.cos(f)),
                         -self.distal_translation * np.sin(f), zero], axis=-1)
