"""Virtual points: hip centre regressions, midpoints and Plug-in Gait's joint centres, per frame.

Pure numpy, vectorised over frames. A frame where an input marker is a gap (NaN) gives NaN.

Pelvic frame of the regressions (Harrington et al. 2007, Bell et al. 1990; the ISB pelvis
frame of Wu et al. 2002), with the same axis names as probskin's segment frames:

- origin: mid-ASIS, ``(RASIS + LASIS) / 2``;
- z: unit(RASIS − LASIS), to the subject's right;
- x: the component of ``mid-ASIS − mid-PSIS`` perpendicular to z, normalised: anterior;
- y: z × x, superior. Right-handed: x × y = z.

The mid-PSIS point is the midpoint of the two PSIS markers, or a sacral marker placed
between them (the usual substitute when only a sacrum marker exists).

With pelvic width PW = ‖RASIS − LASIS‖ and pelvic depth PD = ‖mid-ASIS − mid-PSIS‖, the
hip joint centre in that frame is, with s = +1 for the right hip and −1 for the left:

- ``harrington2007`` (Harrington et al. 2007, the single-predictor equations they propose
  for the supero-inferior and medio-lateral directions):
  x = −0.24 PD − 9.9 mm, y = −0.30 PW − 10.9 mm, z = s (0.33 PW + 7.3 mm);
- ``bell1990`` (Bell et al. 1990, from the ASIS distance only):
  x = −0.19 PW, y = −0.30 PW, z = s 0.36 PW.

The regressions were fitted to landmark positions; probskin uses the marker centres as they
are, without a correction for marker radius or skin thickness (see ``docs/real-data.md``).

Plug-in Gait (the Conventional Gait Model, Davis et al. 1991; Kadaba et al. 1990) has no medial
markers. Its knee and ankle centres come from the **chord function** (:func:`chord_centre`):
the joint centre J lies in the plane of a proximal joint centre P, the lateral marker L and
a wand marker W, at the offset d = (width + marker diameter) / 2 from L, with J − L
perpendicular to P − J (the knee: P the hip centre, L the KNE marker, W the THI wand, the
width the knee width measured with calipers; the ankle: P the knee centre, L ANK, W TIB, the
ankle width). Of the two such points the one on the far side of the line LP from the wand
is the centre (the wand stands lateral to that line). The **mirror** of L through J
(:func:`mirror`), 2 J − L, then stands where the medial marker would, so the epicondylar (or
malleolar) axis keeps its length and its midpoint is J. With a knee alignment device (KAD)
in the static, the lateral point is the device's apex (:func:`kad_apex`), the corner of the
three orthogonal arms that carry its markers, and the KAD's axis marker KAX takes the wand's
place.

References
----------
Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007). Prediction of the hip
joint centre in adults, children, and patients with cerebral palsy based on magnetic
resonance imaging. J Biomech 40:595-602.
Bell AL, Pedersen DR, Brand RA (1990). A comparison of the accuracy of several hip center
location prediction methods. J Biomech 23:617-621.
Davis RB, Õunpuu S, Tyburski D, Gage JR (1991). A gait analysis data collection and reduction
technique. Hum Mov Sci 10:575-587.
Kadaba MP, Ramakrishnan HK, Wootten ME (1990). Measurement of lower extremity kinematics
during level walking. J Orthop Res 8:383-392.
Baker R, Leboeuf F, Reay J, Sangeux M (2018). The conventional gait model: success and
limitations. In Müller B, Wolf SI (eds) Handbook of Human Motion, Springer.
Wu G et al. (2002). ISB recommendation on definitions of joint coordinate system of various
joints for the reporting of human joint motion - part I: ankle, hip, and spine. J Biomech
35:543-548.
"""

from __future__ import annotations

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError

__all__ = ["HIP_REGRESSIONS", "MARKER_DIAMETER_MM", "chord_centre", "chord_offset_m", "evaluate", "hip_joint_centre",
           "kad_apex", "midpoint", "mirror", "pelvic_frame"]

_MM = 1.0 / cv.MM_PER_M
#: Hip joint centre regressions: name -> ((x_PD, x_PW, x_0), (y_PD, y_PW, y_0), (z_PD, z_PW, z_0)),
#: the coordinate in the pelvic frame being c_PD · PD + c_PW · PW + c_0 (m), z before the side sign.
HIP_REGRESSIONS = {
    "harrington2007": ((-0.24, 0.0, -9.9 * _MM), (0.0, -0.30, -10.9 * _MM), (0.0, 0.33, 7.3 * _MM)),
    "bell1990": ((0.0, -0.19, 0.0), (0.0, -0.30, 0.0), (0.0, 0.36, 0.0)),
}


#: The marker diameter (mm) Plug-in Gait assumes where a file gives none: Vicon's 14 mm markers.
MARKER_DIAMETER_MM = 14.0


def _unit(v: np.ndarray, what: str, markers: str = "pelvis markers") -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(norm < cv.MIN_LANDMARK_DISTANCE_M):
        raise InputError(
            f"Expected distinct {markers} for the {what}, got points less than "
            f"{cv.MIN_LANDMARK_DISTANCE_M * cv.MM_PER_M:.0f} mm apart; check the {markers.split()[0]} marker labels."
        )
    return v / norm


def pelvic_frame(
    right_asis: np.ndarray, left_asis: np.ndarray, mid_psis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The regressions' pelvic frame (see the module docstring).

    Parameters
    ----------
    right_asis, left_asis : ndarray, shape (..., 3), m
    mid_psis : ndarray, shape (..., 3), m
        Midpoint of the PSIS markers, or a sacral marker.

    Returns
    -------
    R_lab_pelvis : ndarray, shape (..., 3, 3)
        Columns x (anterior), y (superior), z (right) in the lab; NaN where an input is NaN.
    origin : ndarray, shape (..., 3), m
        Mid-ASIS.

    Raises
    ------
    InputError
        If, in a frame without gaps, the ASIS markers coincide or the mid-PSIS point lies on
        the line through them.
    """
    right_asis, left_asis, mid_psis = (np.asarray(a, dtype=float) for a in (right_asis, left_asis, mid_psis))
    origin = 0.5 * (right_asis + left_asis)
    z = _unit(right_asis - left_asis, "pelvis medio-lateral axis")
    depth = origin - mid_psis
    x = _unit(depth - np.sum(depth * z, axis=-1, keepdims=True) * z, "pelvis anterior axis")
    return np.stack([x, np.cross(z, x), z], axis=-1), origin


def hip_joint_centre(
    method: str, right_asis: np.ndarray, left_asis: np.ndarray, mid_psis: np.ndarray, side: str
) -> np.ndarray:
    """Hip joint centre by a regression on the pelvis markers.

    Parameters
    ----------
    method : {"harrington2007", "bell1990"}
    right_asis, left_asis : ndarray, shape (..., 3), m
    mid_psis : ndarray, shape (..., 3), m
        Midpoint of the PSIS markers, or a sacral marker (``bell1990`` uses it only to orient
        the frame).
    side : {"right", "left"}
        Which hip.

    Returns
    -------
    ndarray, shape (..., 3), m
        The hip joint centre in the lab; NaN where an input is NaN.

    Raises
    ------
    InputError
        On an unknown method or side, or degenerate pelvis markers (see :func:`pelvic_frame`).
    """
    try:
        coefficients = np.array(HIP_REGRESSIONS[method])
    except KeyError:
        raise InputError(
            f"Expected a hip joint centre regression among {', '.join(HIP_REGRESSIONS)}, got {method!r}."
        ) from None
    s = cv.side_sign(side)
    R, origin = pelvic_frame(right_asis, left_asis, mid_psis)
    pw = np.linalg.norm(np.asarray(right_asis, float) - np.asarray(left_asis, float), axis=-1)
    pd = np.linalg.norm(origin - np.asarray(mid_psis, float), axis=-1)
    predictors = np.stack([pd, pw, np.ones_like(pw)], axis=-1)
    local = predictors @ coefficients.T * np.array([1.0, 1.0, s])
    return origin + np.einsum("...ij,...j->...i", R, local)


def midpoint(points: np.ndarray) -> np.ndarray:
    """Mean of several points per frame.

    Parameters
    ----------
    points : ndarray, shape (..., k, 3), m

    Returns
    -------
    ndarray, shape (..., 3), m
        NaN (all three coordinates) in a frame where any coordinate of any point is NaN.
    """
    points = np.asarray(points, dtype=float)
    gap = np.isnan(points).any(axis=(-2, -1))
    return np.where(gap[..., None], np.nan, np.mean(points, axis=-2))


def chord_centre(proximal: np.ndarray, lateral: np.ndarray, wand: np.ndarray, offset_m) -> np.ndarray:
    """Plug-in Gait's chord function: a joint centre from a proximal centre, a lateral marker and a wand.

    The centre J lies in the plane of ``proximal`` (P), ``lateral`` (L) and ``wand`` (W), at
    ``offset_m`` from L, with J − L perpendicular to P − J, on the side of the line LP away from
    the wand (see the module docstring). With u = unit(P − L), v the unit vector in the plane,
    perpendicular to u and away from W, and cos α = d / ‖P − L‖: J = L + d (cos α u + sin α v).

    Parameters
    ----------
    proximal, lateral, wand : ndarray, shape (..., 3), m
        E.g. the hip centre, the KNE marker and the THI wand for the knee.
    offset_m : float or ndarray, shape (...), m
        Half the joint's width plus half the marker diameter.

    Returns
    -------
    ndarray, shape (..., 3), m
        The joint centre J in every frame; NaN where an input is NaN.

    Raises
    ------
    InputError
        If, in a frame without gaps, the offset is not shorter than ‖P − L‖ or the wand lies on
        the line LP (no plane).

    Examples
    --------
    >>> import numpy as np
    >>> hip, knee_marker, wand = np.array([0.0, 0.4, 0.0]), np.array([0.05, 0.0, 0.0]), np.array([0.12, 0.2, 0.0])
    >>> np.round(chord_centre(hip, knee_marker, wand, 0.05), 6) + 0.0  # J - L is perpendicular to P - J
    array([0., 0., 0.])
    """
    P, L, W = (np.asarray(a, dtype=float) for a in (proximal, lateral, wand))
    d = np.asarray(offset_m, dtype=float)
    axis = P - L
    length = np.linalg.norm(axis, axis=-1)
    gap = np.isnan(axis).any(axis=-1) | np.isnan(W).any(axis=-1) | np.isnan(d)
    if np.any(~gap & ~(d < length)):
        raise InputError(
            f"Expected the chord function's offset (half the width plus half the marker diameter, "
            f"{1000 * float(np.nanmax(d)):.0f} mm) to be shorter than the distance from the lateral marker to the "
            f"proximal joint centre, got {1000 * float(np.nanmin(np.where(gap, np.nan, length))):.0f} mm; check the "
            "width (mm) and the marker labels."
        )
    u = axis / np.where(gap, 1.0, length)[..., None]
    away = W - L
    away = away - np.sum(away * u, axis=-1, keepdims=True) * u
    spread = np.linalg.norm(away, axis=-1)
    if np.any(~gap & (spread < cv.MIN_LANDMARK_DISTANCE_M)):
        raise InputError(
            "Expected the wand marker of the chord function off the line from the lateral marker to the proximal "
            f"joint centre, got it within {cv.MIN_LANDMARK_DISTANCE_M * cv.MM_PER_M:.0f} mm of that line; check the "
            "wand's label."
        )
    v = -away / np.where(gap, 1.0, spread)[..., None]
    cos = np.clip(d / np.where(gap, 1.0, length), -1.0, 1.0)[..., None]
    out = L + d[..., None] * (cos * u + np.sqrt(1.0 - cos**2) * v)
    return np.where(gap[..., None], np.nan, out)


def mirror(point: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The reflection of ``point`` through ``centre``, 2 centre − point (NaN where either is NaN).

    Parameters
    ----------
    point, centre : ndarray, shape (..., 3), m

    Returns
    -------
    ndarray, shape (..., 3), m
    """
    return 2.0 * np.asarray(centre, dtype=float) - np.asarray(point, dtype=float)


def kad_apex(axis_marker: np.ndarray, first: np.ndarray, second: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """The apex of a knee alignment device: the corner of its three orthogonal, equal arms.

    A KAD's three markers sit at the ends of arms of one length a, at right angles to each
    other, meeting at the apex that rests on the lateral knee; the markers are then a·√2 apart
    and the apex lies a / √3 from their centroid along the normal of their plane. Of the two
    sides of that plane, the apex is on the one nearer to ``toward`` (a point inside the limb,
    e.g. the mean of the hip centre and the ankle marker: the other candidate stands some
    12 cm off the knee).

    Parameters
    ----------
    axis_marker, first, second : ndarray, shape (..., 3), m
        KAX, KD1, KD2.
    toward : ndarray, shape (..., 3), m
        A point inside the limb, choosing the side of the markers' plane.

    Returns
    -------
    ndarray, shape (..., 3), m
        The apex (the KAD's virtual knee marker) in every frame; NaN where an input is NaN.

    Raises
    ------
    InputError
        If, in a frame without gaps, two of the markers coincide.
    """
    A, B, C, T = (np.asarray(a, dtype=float) for a in (axis_marker, first, second, toward))
    centroid = (A + B + C) / 3.0
    sides = np.stack([np.linalg.norm(A - B, axis=-1), np.linalg.norm(A - C, axis=-1), np.linalg.norm(B - C, axis=-1)])
    gap = np.isnan(sides).any(axis=0) | np.isnan(T).any(axis=-1)
    normal = np.cross(B - A, C - A)
    size = np.linalg.norm(normal, axis=-1)
    if np.any(~gap & (np.nanmin(np.where(gap, np.inf, sides), axis=0) < cv.MIN_LANDMARK_DISTANCE_M)):
        raise InputError(
            f"Expected the three knee alignment device markers to be apart, got two within "
            f"{cv.MIN_LANDMARK_DISTANCE_M * cv.MM_PER_M:.0f} mm; check the KAD marker labels."
        )
    normal = normal / np.where(gap | (size == 0), 1.0, size)[..., None]
    arm = np.mean(sides, axis=0) / np.sqrt(2.0)
    candidates = centroid[None] + np.array([1.0, -1.0]).reshape((2,) + (1,) * centroid.ndim) * (
        normal * (arm / np.sqrt(3.0))[..., None])
    nearer = np.linalg.norm(candidates[0] - T, axis=-1) <= np.linalg.norm(candidates[1] - T, axis=-1)
    out = np.where(nearer[..., None], candidates[0], candidates[1])
    return np.where(gap[..., None], np.nan, out)


def chord_offset_m(width_mm: float, marker_diameter_mm: float | None = None) -> float:
    """The chord function's offset: half the joint's width plus half the marker diameter, m."""
    diameter = MARKER_DIAMETER_MM if marker_diameter_mm is None else marker_diameter_mm
    return 0.5 * (width_mm + diameter) / cv.MM_PER_M


def evaluate(point, inputs: np.ndarray, width_change_m: float = 0.0) -> np.ndarray:
    """A virtual point's positions from its inputs' (the one place that dispatches on its kind).

    Parameters
    ----------
    point : probskin.config.model.VirtualPoint
    inputs : ndarray, shape (..., k, 3), m
        The positions of ``point.inputs``, in that order.
    width_change_m : float
        Added to a chord's width (m): how its uncertainty is propagated.

    Returns
    -------
    ndarray, shape (..., 3), m

    Raises
    ------
    InputError
        As the kind's function, for degenerate inputs.
    """
    inputs = np.asarray(inputs, dtype=float)
    if point.kind == "midpoint":
        return midpoint(inputs)
    if point.kind == "marker":
        return inputs[..., 0, :]
    if point.kind == "mirror":
        return mirror(inputs[..., 0, :], inputs[..., 1, :])
    if point.kind == "chord":
        offset = chord_offset_m(point.width_mm, point.marker_diameter_mm) + 0.5 * width_change_m
        return chord_centre(inputs[..., 0, :], inputs[..., 1, :], inputs[..., 2, :], offset)
    if point.kind == "kad":
        return kad_apex(inputs[..., 0, :], inputs[..., 1, :], inputs[..., 2, :], midpoint(inputs[..., 3:, :]))
    mid_psis = inputs[..., 2, :] if len(point.inputs) == 3 else midpoint(inputs[..., 2:4, :])
    return hip_joint_centre(point.method, inputs[..., 0, :], inputs[..., 1, :], mid_psis, point.side)
