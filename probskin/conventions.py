"""The one home of probskin's conventions: units, axes, frame recipes and knee-angle signs.

Nothing else in the package re-derives these. Everything here is pure numpy except
:func:`knee_angles_from_matrix`, which is written once against a tiny set of operations so
that it evaluates both on numpy arrays and on CasADi symbols (estimation differentiates
through it).

Conventions
-----------
- SI inside: metres, seconds, radians. Degrees and millimetres only at the I/O boundary.
- Arrays are time-first: positions ``(n_frames, n_markers, 3)``.
- Segment frames, both legs: x anterior, y proximal, z to the subject's right; right-handed.
  A rotation matrix's columns are the segment axes expressed in the lab frame.
  ``s = +1`` for a right leg, ``-1`` for a left leg.
- Thigh: origin KJC = (LE + ME)/2; y = unit(P - KJC); x = unit(s y x (LE - ME)); z = x x y.
- Shank: AJC = (LM + MM)/2; origin KJC; y = unit(KJC - AJC); x = unit(s y x (LM - MM));
  z = x x y.
- Credible levels (``ci``) are fractions of the posterior mass, strictly between 0 and 1
  (0.9, not 90): :func:`check_level`.
- Knee angles (Grood & Suntay 1983): R = R_thigh^T R_shank = Rz(a) Rx(b) Ry(c), intrinsic
  Z-X-Y. flexion = -a, adduction (varus) = s b, internal rotation = s c.

References
----------
Grood ES, Suntay WJ (1983). A joint coordinate system for the clinical description of
three-dimensional motions: application to the knee. J Biomech Eng 105:136-144.
Wu G, Cavanagh PR (1995). ISB recommendations for standardization in the reporting of
kinematic data. J Biomech 28:1257-1261.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from probskin.errors import InputError

SIDES = ("right", "left")
SIDE_SIGN = {"right": 1.0, "left": -1.0}

SEGMENTS = ("thigh", "shank")
ANGLE_NAMES = ("flexion", "adduction", "internal_rotation")
#: scipy ``Rotation`` sequence for the knee: uppercase = intrinsic Z, then X, then Y.
EULER_SEQUENCE = "ZXY"
#: Sign applied to each intrinsic Euler angle (a, b, c) to give (flexion, adduction,
#: internal rotation); the last two are multiplied by the side sign as well.
EULER_TO_ANGLE_SIGN = (-1.0, 1.0, 1.0)
ANGLE_USES_SIDE = (False, True, True)

#: Landmark names accepted in a model file's ``[landmarks]`` table.
DISTAL_THIGH_LANDMARKS = ("lateral_epicondyle", "medial_epicondyle")
SHANK_LANDMARKS = ("lateral_malleolus", "medial_malleolus")
PROXIMAL_THIGH_LANDMARKS = ("hip_centre", "greater_trochanter")
#: Ways of finding a flexion-axis correction on a trial (the model file's ``flexion_axis.method``),
#: the default first: the tilt fitted to adduction, and the functional axis (SARA;
#: :mod:`probskin.kinematics.axis`).
FLEXION_AXIS_METHODS = ("rivest", "sara")
#: Below this norm (m) a frame-defining vector is degenerate (coincident landmarks).
MIN_LANDMARK_DISTANCE_M = 5e-3
#: Below this sine of the angle between the two defining vectors a frame is degenerate.
MIN_AXIS_SINE = 0.05

MM_PER_M = 1000.0
#: Length units accepted in marker files, and how many of each make a metre.
UNITS_PER_M = {"mm": MM_PER_M, "cm": MM_PER_M / 10, "m": 1.0}
#: How lab systems spell the length units out, and the unit probskin reads them as: a unit
#: matches a word it starts with or that starts it (C3D's POINT:UNITS is often cut to 4
#: characters: "mete" for "meters", "mill" for "millimeters"; OpenSim reads "millimeters" in a TRC).
UNIT_WORDS = (("millimet", "mm"), ("centimet", "cm"), ("met", "m"))


def spelled_unit(unit: str) -> str | None:
    """The unit of :data:`UNITS_PER_M` that ``unit`` spells out or cuts short (``"Millimeters"``,
    ``"mete"``), or None for any other text (``"mm"`` itself included)."""
    unit = unit.strip().lower()
    if unit in UNITS_PER_M or len(unit) < 3:
        return None
    return next((short for word, short in UNIT_WORDS if word.startswith(unit) or unit.startswith(word)), None)


def units_per_metre(unit: str, where: str) -> float:
    """How many ``unit`` make a metre (``"mm"``, ``"cm"`` or ``"m"``, any case).

    Parameters
    ----------
    unit : str
        The unit as written in a file.
    where : str
        The file and field, for the error message.

    Raises
    ------
    InputError
        If the unit is not a length unit probskin accepts.
    """
    try:
        return UNITS_PER_M[unit.strip().lower()]
    except KeyError:
        raise InputError(
            f"Expected length units {', '.join(UNITS_PER_M)} in {where}, got {unit!r}; "
            "convert the file to one of these units."
        ) from None


def check_level(ci: float, name: str = "ci", source: str | None = None) -> float:
    """Check that a credible level is a fraction strictly between 0 and 1 (nan is refused).

    Parameters
    ----------
    ci : float
        The credible mass, e.g. 0.9.
    name : str
        The parameter or field the message names (``"ci"``, ``"sampler.ci"``).
    source : str, optional
        The file the value was read from; the message then names it as a file's field.

    Returns
    -------
    float
        ``ci``.

    Raises
    ------
    probskin.errors.InputError
        If ``ci`` is not in (0, 1); its ``parameter`` is ``name``.

    Examples
    --------
    >>> check_level(0.9)
    0.9
    >>> check_level(1.5)
    Traceback (most recent call last):
    ...
    probskin.errors.InputError: Expected ci strictly between 0 and 1, got 1.5; give the credible mass as a fraction, e.g. 0.9.
    """
    if not 0.0 < ci < 1.0:
        what = name if source is None else f"{name} in {source} to be"
        raise InputError(f"Expected {what} strictly between 0 and 1, got {ci}; give the credible mass as a "
                         "fraction, e.g. 0.9.", parameter=name)
    return ci


def side_sign(side: str) -> float:
    """Return +1.0 for ``"right"`` and -1.0 for ``"left"``.

    Raises
    ------
    InputError
        If ``side`` is neither.
    """
    try:
        return SIDE_SIGN[side]
    except KeyError:
        raise InputError(f"Expected side 'right' or 'left', got {side!r}.") from None


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(norm < MIN_LANDMARK_DISTANCE_M):
        raise InputError(
            f"Expected distinct landmarks for the {what}, got points less than "
            f"{MIN_LANDMARK_DISTANCE_M * MM_PER_M:.0f} mm apart; check the landmark labels."
        )
    return v / norm


def _frame(y_raw: np.ndarray, lateral_raw: np.ndarray, s: float, what: str) -> np.ndarray:
    y = _unit(y_raw, f"{what} long axis")
    lat = _unit(lateral_raw, f"{what} medio-lateral axis")
    cross = np.cross(y, lat)
    if np.any(np.linalg.norm(cross, axis=-1) < MIN_AXIS_SINE):
        raise InputError(
            f"Expected the {what} landmarks to span a plane, got collinear landmarks; "
            "check the landmark labels and positions."
        )
    x = _unit(s * cross, f"{what} anterior axis")
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def thigh_frame(
    proximal: np.ndarray, lateral_epicondyle: np.ndarray, medial_epicondyle: np.ndarray, side: str
) -> tuple[np.ndarray, np.ndarray]:
    """Thigh anatomical frame from its landmarks.

    Parameters
    ----------
    proximal : ndarray, shape (..., 3), m
        Hip joint centre, or greater trochanter where no hip centre is known.
    lateral_epicondyle, medial_epicondyle : ndarray, shape (..., 3), m
    side : {"right", "left"}

    Returns
    -------
    R_lab_thigh : ndarray, shape (..., 3, 3)
        Columns are the thigh axes (x anterior, y proximal, z right) in the lab frame.
    kjc : ndarray, shape (..., 3), m
        Knee joint centre, the frame's origin.

    Raises
    ------
    InputError
        If landmarks coincide or are collinear.
    """
    s = side_sign(side)
    le = np.asarray(lateral_epicondyle, dtype=float)
    me = np.asarray(medial_epicondyle, dtype=float)
    kjc = 0.5 * (le + me)
    return _frame(np.asarray(proximal, dtype=float) - kjc, le - me, s, "thigh"), kjc


def shank_frame(
    kjc: np.ndarray, lateral_malleolus: np.ndarray, medial_malleolus: np.ndarray, side: str
) -> tuple[np.ndarray, np.ndarray]:
    """Shank anatomical frame from the knee centre and the malleoli.

    Parameters
    ----------
    kjc : ndarray, shape (..., 3), m
        Knee joint centre (mid-epicondyles), the frame's origin.
    lateral_malleolus, medial_malleolus : ndarray, shape (..., 3), m
    side : {"right", "left"}

    Returns
    -------
    R_lab_shank : ndarray, shape (..., 3, 3)
    origin : ndarray, shape (..., 3), m
        The knee joint centre.
    """
    s = side_sign(side)
    lm = np.asarray(lateral_malleolus, dtype=float)
    mm = np.asarray(medial_malleolus, dtype=float)
    kjc = np.asarray(kjc, dtype=float)
    ajc = 0.5 * (lm + mm)
    return _frame(kjc - ajc, lm - mm, s, "shank"), kjc


NUMPY_OPS = SimpleNamespace(
    atan2=np.arctan2,
    asin=lambda x: np.arcsin(np.clip(x, -1.0, 1.0)),
    get=lambda R, i, j: R[..., i, j],
)


def knee_angles_from_matrix(R_thigh_shank, side: str, ops=NUMPY_OPS):
    """Grood & Suntay knee angles of a relative rotation.

    Parameters
    ----------
    R_thigh_shank : ndarray, shape (..., 3, 3), or a 3x3 CasADi symbol
        ``R_lab_thigh.T @ R_lab_shank``.
    side : {"right", "left"}
    ops : namespace with ``atan2``, ``asin`` and ``get(R, i, j)``
        Defaults to numpy; estimation passes CasADi's.

    Returns
    -------
    tuple of (flexion, adduction, internal_rotation), rad
        Each of shape ``(...)`` (or a CasADi scalar expression).
    """
    s = side_sign(side)
    g = ops.get
    a = ops.atan2(-g(R_thigh_shank, 0, 1), g(R_thigh_shank, 1, 1))
    b = ops.asin(g(R_thigh_shank, 2, 1))
    c = ops.atan2(-g(R_thigh_shank, 2, 0), g(R_thigh_shank, 2, 2))
    return -a, s * b, s * c
