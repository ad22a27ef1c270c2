"""The modal soft-tissue artefact of one CAST plate (Dumas et al. 2014's modal form).

Per plate, 3 rigid rotations and 3 translations about the plate centroid in the bone frame plus
3 in-plane homogeneous strain modes. Each mode's amplitude is a cubic function of knee flexion,
hip flexion and knee axial rotation (and a flexion × rotation product) with random coefficients
and shapes (:func:`draw_plate`). In a motion the inputs pass through a play (backlash) operator
(hysteresis), the quasi-static amplitudes through a first-order lag, and a damped second-order
oscillator per rigid mode, driven by the segment's linear / angular acceleration, adds wobble
(:func:`motion_modes`); a held posture has the quasi-static amplitudes at its command, with the
play's state after the approach from rest (:func:`held_modes`).

References
----------
Dumas R, Camomilla V, Bonci T, Cheze L, Cappozzo A (2014). Generalized mathematical
representation of the soft tissue artefact. J Biomech 47:476-481.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from probskin.simulate.modal.sources import DEG, MM

#: Mode order in a plate's amplitude vector.
MODE_NAMES = ("rot_x", "rot_y", "rot_z", "tr_x", "tr_y", "tr_z", "strain_uu", "strain_vv", "shear_uv")
#: Basis functions of the mode amplitudes.
BASIS_NAMES = ("knee_flexion", "hip_flexion", "knee_rotation", "flexion_x_rotation")
#: Reference inputs at which each basis function equals 1.
FLEXION_REF = 120 * DEG
HIP_REF = 90 * DEG
ROTATION_REF = 25 * DEG


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _cubic(u, w):
    """w[0] u + w[1] u^2 + w[2] u^3 (w sums to 1 so the value at u = 1 is 1)."""
    return w[0] * u + w[1] * u**2 + w[2] * u**3


def _play(x, half_width, y0):
    """Play (backlash) operator: the output moves only once the input is ``half_width`` away."""
    y = np.empty_like(x)
    prev = y0
    for k, xk in enumerate(x):
        prev = min(max(prev, xk - half_width), xk + half_width)
        y[k] = prev
    return y


def _approach(x_target, x_rest, half_width):
    """Play state after a monotone approach from ``x_rest`` to ``x_target``."""
    return float(np.clip(x_rest, x_target - half_width, x_target + half_width))


def _plate_geometry(rng, segment, length):
    """Plate markers (4, 3) in the bone frame, the centroid and the plate axes."""
    if segment == "thigh":
        height = rng.uniform(0.12, 0.22)
        r_knee, r_hip = rng.uniform(0.045, 0.055), rng.uniform(0.07, 0.09)
        radius = r_knee + (r_hip - r_knee) * height / length
        azimuth = rng.uniform(65, 90) * DEG
        y = height
    else:
        y = -rng.uniform(0.10, 0.22)
        radius = rng.uniform(0.040, 0.055)
        azimuth = rng.uniform(30, 60) * DEG
    normal = np.array([np.cos(azimuth), 0.0, np.sin(azimuth)])
    e_u = np.array([0.0, 1.0, 0.0])
    e_v = np.cross(normal, e_u)
    base = np.array([radius * np.cos(azimuth), y, radius * np.sin(azimuth)]) + 0.005 * normal
    a, b = rng.uniform(0.030, 0.045), rng.uniform(0.025, 0.035)
    corners = np.array([[a, b], [a, -b], [-a, -b], [-a, b]]) + rng.normal(0, 0.004, (4, 2))
    stems = rng.uniform(0.010, 0.025, 4)
    markers = base + corners[:, :1] * e_u + corners[:, 1:] * e_v + stems[:, None] * normal
    return {"markers": markers, "centroid": markers.mean(axis=0), "e_u": e_u, "e_v": e_v, "e_n": normal,
            "height_m": float(y), "radius_m": float(radius), "azimuth_rad": float(azimuth)}


def _direction(rng, mean, sd):
    return _unit(np.asarray(mean) + rng.normal(0, 1, 3) * np.asarray(sd))


def _draw_modes(rng, segment):
    """Coefficient matrix C (9 modes x 4 basis functions), SI units (rad, m, strain)."""
    C = np.zeros((9, 4))
    thigh = segment == "thigh"
    # knee flexion column (values at 120 deg)
    rot, tr = (rng.uniform(6, 14), rng.uniform(12, 24)) if thigh else (rng.uniform(4, 10), rng.uniform(10, 24))
    C[0:3, 0] = rot * DEG * _direction(rng, (0, 0, 0), (0.6, 1.0, 0.8))
    C[3:6, 0] = tr * MM * _direction(rng, (0, -0.5, 0), (0.6, 0.5, 0.3))
    C[6:9, 0] = rng.choice([-1, 1], 3) * rng.uniform(0.0, 0.015, 3)
    # hip flexion column (values at 90 deg), thigh only
    if thigh:
        C[0:3, 1] = rng.uniform(2, 5) * DEG * _direction(rng, (0, 0, 0), (0.8, 1.0, 0.8))
        C[3:6, 1] = rng.uniform(4, 10) * MM * _direction(rng, (0, 0, 0), (0.6, 1.0, 0.4))
        C[6:9, 1] = rng.choice([-1, 1], 3) * rng.uniform(0.0, 0.005, 3)
    # knee rotation column (values at 25 deg), excluding the shank's axial lag
    rot, tr = (rng.uniform(1, 4), rng.uniform(2, 6)) if thigh else (rng.uniform(0.5, 2), rng.uniform(2, 6))
    C[0:3, 2] = rot * DEG * _direction(rng, (0, 0, 0), (0.5, 1.0, 0.5))
    C[3:6, 2] = tr * MM * _direction(rng, (0, 0, 0), (1.0, 0.4, 0.8))
    C[6:9, 2] = rng.choice([-1, 1], 3) * rng.uniform(0.0, 0.005, 3)
    # flexion x rotation column
    rot, tr = (rng.uniform(0, 2), rng.uniform(0, 4)) if thigh else (rng.uniform(0, 1.5), rng.uniform(0, 3))
    C[0:3, 3] = rot * DEG * _direction(rng, (0, 0, 0), (1, 1, 1))
    C[3:6, 3] = tr * MM * _direction(rng, (0, 0, 0), (1, 1, 1))
    return C


def _dirichlet3(rng):
    w = rng.uniform(0, 1, 3)
    return w / w.sum()


def _oscillator(drive, fn_hz, zeta, gain, dt):
    """Damped 2nd-order response w'' + 2 zeta w_n w' + w_n^2 w = -gain * drive (ZOH, exact)."""
    wn = 2 * np.pi * fn_hz
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, 0], M[1, 1], M[1, 2] = -wn**2, -2 * zeta * wn, -gain
    E = expm(M * dt)
    Ad, Bd = E[:2, :2], E[:2, 2]
    state = np.zeros((2, drive.shape[1]))
    out = np.zeros_like(drive)
    for k in range(drive.shape[0]):
        state = Ad @ state + Bd[:, None] * drive[k][None, :]
        out[k] = state[0]
    return out


def _body_accelerations(R, origin, point, dt):
    """Linear acceleration of a bone-fixed point and angular acceleration, both in the bone frame."""
    pos = origin + np.einsum("fij,j->fi", R, point)
    acc = np.gradient(np.gradient(pos, dt, axis=0), dt, axis=0)
    Rdot = np.gradient(R, dt, axis=0)
    W = np.swapaxes(R, 1, 2) @ Rdot  # skew(omega_body)
    omega = np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], axis=1) / 2
    alpha = np.gradient(omega, dt, axis=0)
    return np.einsum("fji,fj->fi", R, acc), alpha


def draw_plate(rng: np.random.Generator, segment: str, length: float) -> dict:
    """A plate of a random subject: its markers and axes, mode coefficients, basis shapes, lag
    and wobble.

    Parameters
    ----------
    rng : numpy Generator
    segment : {"thigh", "shank"}
    length : float
        The segment's length, m (the thigh tapers from hip to knee).

    Returns
    -------
    dict
        ``markers`` (4, 3), ``centroid``, ``e_u``, ``e_v``, ``e_n`` in the bone frame (m),
        ``C`` (9 modes × 4 basis functions, rad / m / strain at the reference inputs), the basis
        shapes, the axial follow fraction, ``lag_s``, and the wobble's frequency, damping and gain.
    """
    plate = _plate_geometry(rng, segment, length)
    plate["C"] = _draw_modes(rng, segment)
    plate["shape_flexion"] = _dirichlet3(rng)
    plate["shape_hip"] = _dirichlet3(rng)
    plate["shape_rotation_kappa"] = rng.uniform(0.0, 0.4)
    plate["axial_follow"] = rng.uniform(0.65, 0.85) if segment == "shank" else 1.0
    plate["lag_s"] = rng.uniform(0.05, 0.2)
    plate["wobble_hz"] = rng.uniform(8, 14) if segment == "thigh" else rng.uniform(10, 18)
    plate["wobble_damping"] = rng.uniform(0.3, 0.6)
    plate["wobble_rot_gain"] = rng.uniform(0.2, 0.5)
    return plate


def mode_amplitudes(plate: dict, hip, flexion, rotation) -> np.ndarray:
    """Quasi-static mode amplitudes (n, 9) of a plate from (play-filtered) inputs (n,), rad."""
    bf = _cubic(flexion / FLEXION_REF, plate["shape_flexion"])
    bh = _cubic(hip / HIP_REF, plate["shape_hip"])
    v = rotation / ROTATION_REF
    kappa = plate["shape_rotation_kappa"]
    br = (1 - kappa) * v + kappa * v**3
    B = np.stack([bf, bh, br, bf * br], axis=1)
    m = B @ plate["C"].T
    m[:, 1] += -(1.0 - plate["axial_follow"]) * rotation  # skin lags the tibia's axial rotation
    return m


def displacement(plate: dict, rigid_amplitude: float, modes: np.ndarray) -> np.ndarray:
    """Marker displacements (n, 4, 3) in the bone frame, m, from mode amplitudes (n, 9), the rigid
    modes times the subject's amplitude ``rigid_amplitude``."""
    r = plate["markers"] - plate["centroid"]
    modes = np.concatenate([rigid_amplitude * modes[:, :6], modes[:, 6:]], axis=1)
    R = Rotation.from_rotvec(modes[:, 0:3]).as_matrix()
    eu, ev = plate["e_u"], plate["e_v"]
    E = (modes[:, 6, None, None] * np.outer(eu, eu) + modes[:, 7, None, None] * np.outer(ev, ev)
         + modes[:, 8, None, None] * 0.5 * (np.outer(eu, ev) + np.outer(ev, eu)))
    rot_part = np.einsum("fij,mj->fmi", R, r) - r[None]
    return rot_part + modes[:, None, 3:6] + np.einsum("fij,mj->fmi", E, r)


def held_modes(plate: dict, play: dict, command, rest, n: int) -> np.ndarray:
    """Mode amplitudes (n, 9) of a held posture: the quasi-static value at ``command`` (hip
    flexion, knee flexion, knee rotation; rad), the play's state after a monotone approach from
    ``rest``; ``play`` holds the half-widths by input (``"hip"``, ``"flexion"``, ``"rotation"``)."""
    x = [_approach(c, r, play[key]) for c, r, key in zip(command, rest, ("hip", "flexion", "rotation"))]
    return np.repeat(mode_amplitudes(plate, *(np.array([v]) for v in x)), n, axis=0)


def motion_modes(plate: dict, play: dict, inputs, rest, R: np.ndarray, origin: np.ndarray, dt: float) -> np.ndarray:
    """Mode amplitudes (n, 9) in a motion: the inputs (hip flexion, knee flexion, knee rotation;
    each (n,), rad) through the play from ``rest``, the quasi-static amplitudes through the lag,
    and the wobble driven by the bone's pose (``R`` (n, 3, 3), ``origin`` (n, 3), m) at steps of
    ``dt`` s."""
    xs = []
    for series, r_, key in zip(inputs, rest, ("hip", "flexion", "rotation")):
        xs.append(_play(series, play[key], _approach(series[0], r_, play[key])))
    qs = mode_amplitudes(plate, *xs)
    alpha = 1 - np.exp(-dt / plate["lag_s"])
    modes = np.empty_like(qs)
    modes[0] = qs[0]
    for k in range(1, qs.shape[0]):
        modes[k] = modes[k - 1] + alpha * (qs[k] - modes[k - 1])
    lin, ang = _body_accelerations(R, origin, plate["centroid"], dt)
    wob_t = _oscillator(lin, plate["wobble_hz"], plate["wobble_damping"], 1.0, dt)
    wob_r = _oscillator(ang, plate["wobble_hz"], plate["wobble_damping"], plate["wobble_rot_gain"], dt)
    modes = modes.copy()
    modes[:, 0:3] += wob_r
    modes[:, 3:6] += wob_t
    return modes
