"""Drawing what the markers cannot see: the cluster-to-bone perturbation and the landmark offsets.

**Cluster-to-bone perturbation.** Per segment k, a rotation ω_k about the cluster centroid
c_k and a translation v_k of the cluster relative to the bone (segment frame). Each component
is a Gaussian process in the knee angles θ = (flexion, internal rotation) with an additive
squared-exponential kernel, Σ_i s_i² exp(−Δθ_i² / 2ℓ_i²), s_i = r_i ℓ_i where r_i is the
rate of rigid artefact per radian of angle i (from the literature). The shape model
interpolates the calibrated postures, f̂(θ) = Σ_c w_c(θ) f(θ_c), so the discrepancy
f(θ) − f̂(θ) has variance

    Var = Σ_i r_i² D_i(θ)²,   D_i² = ℓ_i² (1 − 2 wᵀk_i(θ) + wᵀK_i w) + (θ̇_i t_lag)²,

zero at each posture, smallest between postures, growing beyond the calibrated range (and
everywhere away from a single posture, where D_i ≈ |θ_i − θ_i^c| near it). D_i is the
"effective distance" of a frame from what the calibrations pin down; the lag term treats
tissue lag t_lag as an uncertainty in the input angle. The same standard-normal draw of
each component serves every frame of a posterior draw, so a draw is a smooth function of the
pose, as rigid artefact is. A floor adds to each component the rigid motion the knee angles do
not predict (muscle activity, impact, the hip), a smooth random function of time that does not
vanish at the postures (:func:`floor_draws`). The rates, lag, flexion length scale and floors
are the literature's shape fitted to bone-level truth (``benchmarks/bench_bonetruth.py``).

**Landmark error.** Each landmark is mislocated by an isotropic Gaussian offset in its bone
frame (SD per coordinate, literature defaults, overridable in the model file), the same for
every posture of the trial. Re-building the frames from the offset landmarks at each posture
gives that posture's frame error; the shape model interpolates them with the same weights.
The offsets have a posterior given the trial (:mod:`probskin.inference.landmarks`): a misplaced
landmark turns the flexion axis, which shows as cross-talk of flexion into adduction and
internal rotation, so prior draws are weighed by how well the knee's own coupling explains the
trial once they are undone.

References
----------
Rasmussen CE, Williams CKI (2006). Gaussian Processes for Machine Learning, MIT Press.
Rahimi A, Recht B (2007). Random features for large-scale kernel machines. NIPS 20.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import FrozenDict
from probskin.inference.discrepancy.prior import INPUT_INDEX, INPUTS, DiscrepancyPrior
from probskin.shapes import ShapeModel

#: Random Fourier features per component and draw of the floor process.
N_FOURIER = 48


def has_landmarks(calibrations: Sequence) -> bool:
    """Whether every calibration carries landmark coordinates, so landmark error can be drawn."""
    return all(cal.landmarks_local for cal in calibrations)


def effective_distance(shape: ShapeModel, angles: np.ndarray, angle_rate: np.ndarray,
                       prior: DiscrepancyPrior) -> np.ndarray:
    """Each frame's effective distance D_i from what the calibrations pin down, per input.

    Parameters
    ----------
    shape : ShapeModel
    angles : ndarray, shape (n, 3), rad
        The frames' knee angles (the MAP).
    angle_rate : ndarray, shape (n, 3), rad/s
        Their time derivatives (for the lag term).
    prior : DiscrepancyPrior

    Returns
    -------
    ndarray, shape (n, 2), rad
        For flexion and internal rotation; the discrepancy's SD is ``rate · D``.
    """
    angles = np.asarray(angles, float)
    weights = shape.posture_weights(angles)
    out = np.empty((angles.shape[0], len(INPUTS)))
    for i, (index, scale) in enumerate(zip(INPUT_INDEX, prior.length_scale)):
        x, xc = angles[:, index], shape.posture_angles[:, index]
        k_t = np.exp(-0.5 * ((x[:, None] - xc[None, :]) / scale) ** 2)
        K = np.exp(-0.5 * ((xc[:, None] - xc[None, :]) / scale) ** 2)
        q = 1.0 - 2.0 * np.sum(weights * k_t, axis=1) + np.einsum("np,pq,nq->n", weights, K, weights)
        out[:, i] = np.sqrt(scale**2 * np.maximum(q, 0.0) + (angle_rate[:, index] * prior.lag_s) ** 2)
    return out


@dataclass(frozen=True)
class Perturbations:
    """Draws of what the markers cannot see, one per posterior draw.

    Attributes
    ----------
    omega : ndarray, shape (n_draws, n_frames, 2, 3), rad
        Cluster rotation about its centroid relative to the bone, thigh then shank (segment
        frame, rotation vector).
    translation : ndarray, shape (n_draws, n_frames, 2, 3), m
        Cluster translation relative to the bone (segment frame).
    landmarks : Mapping[str, ndarray of shape (n_draws, 3)], m
        Offset of each landmark in its segment frame; empty: none.
    floor_omega, floor_translation : ndarray or None, shapes as ``omega`` and ``translation``
        The floor's share of ``omega`` and ``translation`` (the rigid artefact the knee angles do
        not predict, a random function of time: the one part trials calibrated on the same
        statics do not share); None: no floor.
    """

    omega: np.ndarray
    translation: np.ndarray
    landmarks: Mapping[str, np.ndarray]
    floor_omega: np.ndarray | None = None
    floor_translation: np.ndarray | None = None

    def unshared(self) -> "Perturbations":
        """What trials calibrated on the same statics do not share: the floor alone (zeros
        without one); the within-session band's perturbations."""
        if self.floor_omega is None:
            zero = np.zeros_like(self.omega)
            return Perturbations(zero, zero, FrozenDict())
        return Perturbations(self.floor_omega, self.floor_translation, FrozenDict())


def floor_draws(time_s: np.ndarray, n_draws: int, n_components: int, length_s: float,
                rng: np.random.Generator, active: np.ndarray | None = None) -> np.ndarray:
    """Draws of unit-variance stationary random functions of time, evaluated at ``time_s``.

    Each draw and component is a random Fourier feature expansion of a Gaussian process with
    a squared-exponential correlation of length ``length_s`` (Rahimi & Recht 2007): the same
    function whatever frames it is evaluated at, so blocks of one trial sampled apart see one
    draw.

    Parameters
    ----------
    time_s : ndarray, shape (n,), s
    n_draws, n_components : int
    length_s : float, s
    rng : numpy Generator
        Consumed in the same way whatever ``time_s`` and ``active`` are.
    active : ndarray of bool, shape (n_components,), optional
        The components to evaluate (those with a non-zero SD); the others are zero. The
        features are drawn for every component, so a draw does not depend on which are active.

    Returns
    -------
    ndarray, shape (n_draws, n, n_components)
    """
    omega = rng.standard_normal((n_draws, n_components, N_FOURIER)) / length_s
    phase = rng.uniform(0.0, 2.0 * np.pi, (n_draws, n_components, N_FOURIER))
    weight = rng.standard_normal((n_draws, n_components, N_FOURIER)) * np.sqrt(2.0 / N_FOURIER)
    t = np.asarray(time_s, float)
    on = np.ones(n_components, bool) if active is None else np.asarray(active, bool)
    out = np.zeros((n_draws, t.size, n_components))
    out[..., on] = np.einsum("dcm,dcmn->dnc", weight[:, on], np.cos(omega[:, on, :, None] * t + phase[:, on, :, None]))
    return out


def draw_perturbations(prior: DiscrepancyPrior, shape: ShapeModel, calibrations: Sequence, map_angles: np.ndarray,
                       angle_rate: np.ndarray, n_draws: int, rng: np.random.Generator,
                       time_s: np.ndarray | None = None,
                       landmark_offsets: Mapping[str, np.ndarray] | None = None,
                       amplitude: np.ndarray | None = None) -> Perturbations:
    """Draw the discrepancy and landmark error for ``n_draws`` posterior draws.

    Every frame of a draw shares one standard-normal draw per component of the knee-driven
    part (scaled by that frame's SD), so a draw is a smooth function of the pose; the floor
    (the rigid artefact the knee angles do not predict) is a smooth random function of time
    (:func:`floor_draws`); landmark offsets are one per draw. The model file's
    ``[landmark_sd_mm]`` (carried by the calibrations) overrides the prior's.

    Parameters
    ----------
    prior : DiscrepancyPrior
    shape : ShapeModel
    calibrations : sequence of Calibration
    map_angles, angle_rate : ndarray, shape (n, 3), rad and rad/s
    n_draws : int
    rng : numpy Generator
        Consumed alike whatever ``landmark_offsets`` and ``time_s`` are, so a trial's blocks draw
        alike; the landmark offsets are drawn last, so a prior without them draws the same
        discrepancy.
    time_s : ndarray, shape (n,), s, optional
        The frames' times; needed when the prior has a floor.
    landmark_offsets : mapping of str to ndarray (n_draws, 3), m, optional
        Offsets to use instead of the prior's (the posterior's, :func:`probskin.inference.landmarks.landmark_posterior`).
    amplitude : ndarray, shape (n_draws, 2), optional
        Each draw's artefact amplitude of thigh and shank (:mod:`probskin.inference.amplitude`),
        scaling the segment's flexion-driven part and floor; default 1.

    Returns
    -------
    Perturbations
    """
    n = map_angles.shape[0]
    zeros = np.zeros((n_draws, n, 2, 3))
    omega, translation = zeros, zeros.copy()
    # the amplitude scales the flexion-driven part and the floor, not the internal-rotation-driven
    # part (probskin.inference.amplitude): per draw and segment
    a = np.ones((n_draws, 2)) if amplitude is None else np.asarray(amplitude, float).reshape(n_draws, 2)
    if prior.shape:
        dist2 = effective_distance(shape, map_angles, angle_rate, prior) ** 2  # (n, input)
        rot = np.einsum("kia,ni->inka", np.square(prior.rotation_rate), dist2)  # (input, n, 2, 3)
        tr = np.einsum("ki,ni->ink", np.square(prior.translation_rate), dist2)  # (input, n, 2)
        var_rot = a[:, None, :, None] ** 2 * rot[0] + rot[1]  # (draw, n, 2, 3)
        var_tr = a[:, None, :] ** 2 * tr[0] + tr[1]  # (draw, n, 2)
        omega = rng.standard_normal((n_draws, 1, 2, 3)) * np.sqrt(var_rot)
        translation = rng.standard_normal((n_draws, 1, 2, 3)) * np.sqrt(var_tr)[..., None]
    floor = (None, None)
    if prior.shape and prior.has_floor:
        if time_s is None:
            raise InputError("Expected the frames' times (`time_s`) for a discrepancy prior with a floor, got none.",
                             parameter="time_s")
        sd = prior.floor_sd
        unit = floor_draws(time_s, n_draws, 12, prior.floor_time_s, rng, active=sd.ravel() != 0)
        unit = unit.reshape(n_draws, n, 2, 2, 3) * a[:, None, :, None, None]
        floor = (unit[:, :, :, 0] * sd[:, 0], unit[:, :, :, 1] * sd[:, 1])
        omega, translation = omega + floor[0], translation + floor[1]
    landmarks = {}
    if prior.landmarks and has_landmarks(calibrations):
        landmarks = prior_landmark_offsets(prior, calibrations, n_draws, rng)
        if landmark_offsets is not None:
            landmarks = {key: np.asarray(landmark_offsets[key], float) for key in landmarks}
    return Perturbations(omega, translation, FrozenDict(landmarks), *floor)


def prior_landmark_offsets(prior: DiscrepancyPrior, calibrations: Sequence, n_draws: int,
                           rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Landmark offsets drawn from their prior: name -> (n_draws, 3), m, in the landmark's segment frame.

    The model file's ``[landmark_sd_mm]`` (carried by the calibrations) overrides the prior's SDs.
    Landmarks computed from others (Plug-in Gait's chord function) draw the errors they are
    computed from, shared between them (:mod:`probskin.landmark_sources`).
    """
    sd_mm = {**prior.landmark_sd_mm, **calibrations[0].landmark_sd_mm}
    sources = getattr(calibrations[0], "landmark_sources", None)
    if sources is not None:
        return sources.draw(sd_mm, n_draws, rng)
    return {key: rng.standard_normal((n_draws, 3)) * sd_mm.get(key, 0.0) / cv.MM_PER_M
            for key in calibrations[0].landmarks_local}
