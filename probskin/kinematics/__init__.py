"""Kinematics: anatomical frames, Grood & Suntay knee angles and weighted rigid fits.

Pure numpy/scipy; no optimisation library is imported here.
"""

from probskin.kinematics.angles import knee_angles, knee_rotation
from probskin.kinematics.rigid import RigidFit, fit_rigid, transform_points

__all__ = ["knee_angles", "knee_rotation", "RigidFit", "fit_rigid", "transform_points"]
