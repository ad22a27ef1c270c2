"""The landmark offsets' posterior: what a trial's motion tells about the palpation.

A misplaced landmark turns the anatomical frames, so the flexion axis the estimate uses is not
the knee's: flexion then leaks into adduction and internal rotation in proportion to the
misalignment (cross-talk; Rivest 2005, Baudet et al. 2014). Prior draws of the offsets
(:func:`probskin.inference.discrepancy.prior_landmark_offsets`) are weighed by how well the
knee's own coupling explains the trial once they are undone (:func:`landmark_weights`), and
resampled (:func:`landmark_posterior`). The prior itself, and how an offset propagates to the
angles, live in :mod:`probskin.inference.discrepancy`.

References
----------
Rivest LP (2005). A correction for axis misalignment in the joint angle curves representing
knee movement in gait analysis. J Biomech 38:1604-1611.
Baudet A et al. (2014). Cross-talk correction method for knee kinematics in gait analysis using
principal component analysis (PCA): a new proposal. PLoS One 9:e102098.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import FrozenDict
from probskin.inference.discrepancy import DiscrepancyPrior, Perturbations, perturbed_angles, prior_landmark_offsets
from probskin.shapes import ShapeModel

#: How much a slope fitted over a trial is blurred by what a straight line does not follow (true
#: non-linear coupling and artefact, correlated over the trial): its SD is this factor times the
#: residual SD over the flexion range (√12 ≈ 3.5 for one independent residual, less for several).
COUPLING_RESIDUAL_FACTOR = 2.0
#: Degrees of freedom of the Student-t the slopes are weighed with (:func:`landmark_weights`): the
#: coupling prior was learned from nine flexion-driven trials, and a trial unlike them (a rotation
#: trial, whose adduction follows its internal rotation and so looks coupled to the few degrees of
#: flexion that come with it) can show a slope far outside it that no landmark offset explains. A
#: Gaussian would then pick the most extreme offsets of the pool (on the modal simulator's
#: rotation trials it did, and cost up to 6 deg of adduction); the t's heavy tails let a slope that
#: far out leave the weights nearly uniform, and weigh a slope within a few SD as the Gaussian does.
COUPLING_NU = 4.0
#: Frames of a trial the landmark offsets' likelihood is evaluated on (evenly spaced).
COUPLING_FRAMES = 100
#: Prior draws of the landmark offsets weighed per posterior draw kept (importance resampling).
LANDMARK_POOL_FACTOR = 8
#: Pool draws the posterior's median shift is taken over (:meth:`LandmarkPosterior.median_shift`,
#: once per block of frames): weighted and unweighted medians of the same draws, so the shift
#: stays zero for uniform weights at any size; 2,000 keeps its cost below the sampler's.
MEDIAN_SHIFT_POOL = 2000


@dataclass(frozen=True)
class LandmarkPosterior:
    """Landmark offsets conditioned on the trial, and how much the trial told.

    The prior's offsets (palpation SDs) are drawn once into a pool and weighed by the
    trial's cross-talk and functional axis; the posterior's draws are resampled from it.

    Attributes
    ----------
    offsets : Mapping[str, ndarray of shape (n_draws, 3)], m
        Draws of the offsets (importance-resampled from the pool).
    pool : Mapping[str, ndarray of shape (K, 3)], m
        The prior draws weighed.
    weights : ndarray, shape (K,)
        Their normalised importance weights.
    slopes : Mapping[str, dict]
        Per coupled angle: the slope against flexion of the estimate (``estimate``), its SD
        under the model (``sd``: the knee's own coupling and what a line does not follow), and
        the SD of the slope the offsets induce under the prior and under the posterior (rad/rad).
    frames : int
        Frames the slopes were fitted on.
    evidence : tuple of dict
        What each trial of the placement told, the sampled trial first: its name, frames,
        slopes and functional axis (:func:`landmark_posterior`).
    """

    offsets: Mapping[str, np.ndarray]
    pool: Mapping[str, np.ndarray]
    weights: np.ndarray
    slopes: Mapping[str, dict]
    frames: int
    evidence: tuple = ()

    @property
    def ess(self) -> float:
        """Effective sample size of the weights, 1 / Σ w²."""
        return float(1.0 / np.sum(np.square(self.weights)))

    def median_shift(self, angles: np.ndarray, map_angles: np.ndarray, sensitivity: np.ndarray, shape: ShapeModel,
                     calibrations: Sequence) -> np.ndarray:
        """How far the posterior moves each frame's median from the prior's, (n, 3) rad.

        The weighted minus the unweighted median, over the pool, of the offsets' effect on
        ``angles`` (n, 3): both from the same draws, so the difference holds what the trial
        told and none of the pool's Monte Carlo noise (uniform weights give zero), nor the
        second-order drift both share."""
        k = min(len(self.weights), MEDIAN_SHIFT_POOL)  # the pool's draws are independent: its first k are a sample
        n = angles.shape[0]
        zero = np.zeros((k, n, 2, 3))
        pool = FrozenDict({name: v[:k] for name, v in self.pool.items()})
        effect = perturbed_angles(np.broadcast_to(angles, (k, n, 3)), map_angles, sensitivity, shape, calibrations,
                                  Perturbations(zero, zero, pool)) - angles
        weights = self.weights[:k] / self.weights[:k].sum()
        return weighted_median(effect, weights) - np.median(effect, axis=0)

    def to_dict(self) -> dict:
        """JSON-ready summary (without the draws)."""
        return {"ess": self.ess, "pool": len(self.weights), "frames": self.frames,
                "slopes": {k: dict(v) for k, v in self.slopes.items()},
                "evidence": [dict(e) for e in self.evidence]}


def weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The weighted median over the first axis of ``values`` (K, ...), weights (K,) summing to 1."""
    order = np.argsort(values, axis=0)
    cumulative = np.cumsum(np.asarray(weights)[order], axis=0)
    first = np.argmax(cumulative >= 0.5, axis=0)
    return np.take_along_axis(np.take_along_axis(values, order, axis=0), first[None], axis=0)[0]


def flexion_slopes(flexion: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Least-squares slopes of straight lines through ``values`` (..., n) against ``flexion`` (n,), rad/rad."""
    f = flexion - flexion.mean()
    return np.tensordot(values - values.mean(axis=-1, keepdims=True), f, axes=([-1], [0])) / np.sum(f * f)


def coupling_log_weights(prior: DiscrepancyPrior, shape: ShapeModel, calibrations: Sequence, map_angles: np.ndarray,
                         sensitivity: np.ndarray, pool: Mapping[str, np.ndarray],
                         artefact: Perturbations | None = None) -> tuple[np.ndarray, dict, dict]:
    """Log importance weights of prior landmark offsets given a trial's coupling to flexion.

    A misplaced landmark turns the anatomical frames, so the flexion axis the estimate uses is
    not the knee's: flexion then leaks into adduction and internal rotation in proportion to
    the misalignment (cross-talk). Each offset of the pool predicts what the estimate would be
    without it (:func:`perturbed_angles` of the MAP); the straight-line slope of its adduction
    and internal rotation against flexion over the trial should then be the knee's own
    coupling, ``μ ± σ`` (:data:`COUPLING_PRIOR`; weighed as a Student-t with :data:`COUPLING_NU`
    degrees of freedom, so a trial unlike those it was learned from cannot force extreme
    offsets), blurred by what a line does not follow and
    by the slope the artefact itself makes: ``SD² = σ² + (c · s_res / R_f)² + σ_art²`` with
    ``s_res`` the estimate's residual SD about its own line, ``R_f`` the trial's flexion range
    (5th to 95th percentile), ``c`` = :data:`COUPLING_RESIDUAL_FACTOR`, and ``σ_art`` the SD of
    the slope the discrepancy's draws (``artefact``) induce. A trial with little flexion, or
    whose artefact can tilt the line as much as a landmark can (one posture), leaves the offsets
    at their prior; one with a wide range and a well pinned shape narrows the part of them that
    tilts the flexion axis (the Bayesian form of Rivest's (2005) correction).

    Parameters
    ----------
    prior, shape, calibrations
        As for :func:`perturbed_angles`.
    map_angles : ndarray, shape (n, 3), rad
        The frames the slopes are fitted on.
    sensitivity : ndarray, shape (n, 3, 3), rad/m
    pool : mapping of str to ndarray (K, 3), m
        Prior draws of the offsets.
    artefact : Perturbations, optional
        Draws of the cluster-to-bone discrepancy on the same frames, without landmarks
        (:func:`draw_perturbations`): the slope they induce blurs the coupling's.

    Returns
    -------
    log_weights : ndarray, shape (K,)
        Up to a constant.
    slopes : dict
        As :attr:`LandmarkPosterior.slopes`, without the posterior's SD.
    induced : dict of str to ndarray (K,)
        The slope each offset leaves, per coupled angle.
    """
    k = next(iter(pool.values())).shape[0]
    n = map_angles.shape[0]
    zero = np.zeros((k, n, 2, 3))
    corrected = perturbed_angles(np.broadcast_to(map_angles, (k, n, 3)), map_angles, sensitivity, shape, calibrations,
                                 Perturbations(zero, zero, FrozenDict(pool)))
    flexion = map_angles[:, 0]
    lo, hi = np.percentile(flexion, [5.0, 95.0])
    span = max(hi - lo, 1e-3)
    shaped = None
    if artefact is not None:
        m = artefact.omega.shape[0]
        shaped = perturbed_angles(np.broadcast_to(map_angles, (m, n, 3)), map_angles, sensitivity, shape,
                                  calibrations, Perturbations(artefact.omega, artefact.translation, FrozenDict()))
    log_w = np.zeros(k)
    summary, slopes = {}, {}
    for name, (mu, sd_knee) in prior.coupling_prior.items():
        i = cv.ANGLE_NAMES.index(name)
        est = float(flexion_slopes(flexion, map_angles[:, i]))
        resid = map_angles[:, i] - map_angles[:, i].mean() - est * (flexion - flexion.mean())
        art = 0.0 if shaped is None else float(flexion_slopes(flexion, shaped[..., i]).std())
        sd = float(np.sqrt(sd_knee**2 + (COUPLING_RESIDUAL_FACTOR * resid.std() / span) ** 2 + art**2))
        slopes[name] = flexion_slopes(flexion, corrected[..., i])
        log_w += -0.5 * (COUPLING_NU + 1.0) * np.log1p(((slopes[name] - mu) / sd) ** 2 / COUPLING_NU)
        summary[name] = {"estimate": est, "sd": sd, "prior_sd": float(slopes[name].std())}
    return log_w, summary, slopes


def landmark_weights(prior: DiscrepancyPrior, shape: ShapeModel, calibrations: Sequence, map_angles: np.ndarray,
                     sensitivity: np.ndarray, pool: Mapping[str, np.ndarray],
                     artefact: Perturbations | None = None) -> tuple[np.ndarray, dict]:
    """Normalised importance weights of :func:`coupling_log_weights` and the slopes' summary, with
    the SD of the slope the offsets induce under the posterior (``posterior_sd``)."""
    log_w, summary, slopes = coupling_log_weights(prior, shape, calibrations, map_angles, sensitivity, pool, artefact)
    w = normalised(log_w)
    return w, _with_posterior_sd(summary, slopes, w)


def normalised(log_weights: np.ndarray) -> np.ndarray:
    """Weights summing to 1 of log weights (K,)."""
    w = np.exp(log_weights - np.max(log_weights))
    return w / w.sum()


def _with_posterior_sd(summary: dict, induced: Mapping[str, np.ndarray], weights: np.ndarray) -> dict:
    out = {}
    for name, values in induced.items():
        mean = float(np.sum(weights * values))
        out[name] = {**summary[name], "posterior_sd": float(np.sqrt(np.sum(weights * (values - mean) ** 2)))}
    return out


def axis_angles(direction: np.ndarray) -> np.ndarray:
    """Angles of unit directions (..., 3) from the z axis of their frame, rad, (..., 2): about the
    long (y) axis (axial, positive towards anterior x) and about the anterior (x) axis (frontal,
    positive towards distal -y)."""
    d = np.asarray(direction, float)
    return np.stack([np.arctan2(d[..., 0], d[..., 2]), np.arctan2(-d[..., 1], d[..., 2])], axis=-1)


#: The keys of :data:`~probskin.inference.discrepancy.AXIS_PRIOR`, in the order of
#: (thigh, shank) × :func:`axis_angles`.
AXIS_KEYS = ("thigh_axial", "thigh_frontal", "shank_axial", "shank_frontal")
#: A trial's functional axis counts as evidence only where the knee moved as a hinge through a
#: range: the axis's hinge ratio at most this (:class:`~probskin.kinematics.axis.FunctionalAxis`),
AXIS_MAX_HINGE_RATIO = 0.3
#: and the trial's flexion range (5th to 95th percentile) at least this, deg.
AXIS_MIN_FLEXION_RANGE_DEG = 40.0


def axis_log_weights(prior: DiscrepancyPrior, calibrations: Sequence, side: str, axis, posture_weights: np.ndarray,
                     pool: Mapping[str, np.ndarray]) -> tuple[np.ndarray, dict]:
    """Log importance weights of prior landmark offsets given a trial's functional flexion axis.

    The functional axis (SARA) is found from the clusters' motion, so it does not move with the
    landmarks; its direction in the anatomical frames does. Each offset of the pool turns the
    frames (the convention of :func:`~probskin.inference.discrepancy.perturbed_angles`: the
    frames without the offset are the estimated ones turned by the offset's frame error,
    interpolated between the postures with the trial's mean posture weights), and the axis's
    angles in the turned frames (:func:`axis_angles`) should then be a knee's, the prior's
    ``axis_prior``, weighed as a Student-t with ``axis_nu`` degrees of freedom.

    Parameters
    ----------
    prior : DiscrepancyPrior
    calibrations : sequence of Calibration
        In the shape model's order.
    side : {"right", "left"}
    axis : FunctionalAxis
        The trial's axis, in the estimated anatomical frames.
    posture_weights : ndarray, shape (P,)
        The shape model's posture weights, averaged over the trial's frames.
    pool : mapping of str to ndarray (K, 3), m

    Returns
    -------
    log_weights : ndarray, shape (K,)
    summary : dict
        The axis's angles in the estimated frames (``observed_deg``) and their prior (``prior_deg``,
        mean and SD), by :data:`AXIS_KEYS`, and the hinge ratio.
    """
    from probskin.inference.discrepancy.propagation import _landmark_frame_errors, _rotations

    rv_th, _, rv_sh, _ = _landmark_frame_errors(calibrations, side, pool)
    w = np.asarray(posture_weights, float)
    turned = [np.einsum("kij,j->ki", _rotations(np.einsum("p,kpa->ka", w, rv)), d)
              for rv, d in ((rv_th, axis.direction_thigh), (rv_sh, axis.direction_shank))]
    angles = np.concatenate([axis_angles(t) for t in turned], axis=-1)  # (K, 4)
    observed = np.concatenate([axis_angles(axis.direction_thigh), axis_angles(axis.direction_shank)])
    log_w = np.zeros(angles.shape[0])
    for j, key in enumerate(AXIS_KEYS):
        mu, sd = prior.axis_prior[key]
        log_w += -0.5 * (prior.axis_nu + 1.0) * np.log1p(((angles[:, j] - mu) / sd) ** 2 / prior.axis_nu)
    summary = {"observed_deg": dict(zip(AXIS_KEYS, np.rad2deg(observed).tolist())),
               "prior_deg": {k: [float(np.rad2deg(v)) for v in prior.axis_prior[k]] for k in AXIS_KEYS},
               "hinge_ratio": float(axis.hinge_ratio)}
    return log_w, summary


@dataclass(frozen=True)
class TrialEvidence:
    """What one trial of the placement can tell about the landmark offsets.

    The sampled trial and each companion (``session``) or functional trial of the model
    file give one; their log weights add, as independent evidence on offsets they share.

    Attributes
    ----------
    name : str
        The trial (its file name).
    map_angles : ndarray, shape (n, 3), rad
        The MAP of the frames the cross-talk is fitted on (up to :data:`COUPLING_FRAMES`).
    sensitivity : ndarray, shape (n, 3, 3), rad/m
        Derivative of the angles with respect to the shank's knee centre on those frames.
    artefact : Perturbations or None
        Draws of the cluster-to-bone discrepancy on those frames (:func:`coupling_log_weights`).
    axis : FunctionalAxis or None
        The trial's functional flexion axis in the estimated frames, where it counts
        (:data:`AXIS_MAX_HINGE_RATIO`, :data:`AXIS_MIN_FLEXION_RANGE_DEG`); None elsewhere.
    posture_weights : ndarray, shape (P,)
        The shape model's posture weights averaged over the trial's frames.
    axis_note : str
        Why the axis does not count, where it does not.
    """

    name: str
    map_angles: np.ndarray
    sensitivity: np.ndarray
    artefact: Perturbations | None
    axis: object | None
    posture_weights: np.ndarray
    axis_note: str = ""




def systematic_resample(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` draws resampled in proportion to ``weights`` (systematic resampling)."""
    positions = (rng.uniform() + np.arange(n)) / n
    return np.minimum(np.searchsorted(np.cumsum(weights), positions), len(weights) - 1)


def landmark_posterior(prior: DiscrepancyPrior, shape: ShapeModel, calibrations: Sequence,
                       evidence: Sequence[TrialEvidence], n_draws: int, rng: np.random.Generator) -> LandmarkPosterior:
    """Landmark offsets drawn from their posterior given the trials of one placement.

    The trials share the offsets (one palpation), so each one's likelihood multiplies: the
    cross-talk of each (:func:`coupling_log_weights`) and, where a trial moves as a hinge, its
    functional axis (:func:`axis_log_weights`). :data:`LANDMARK_POOL_FACTOR` × ``n_draws`` prior
    draws are weighed and ``n_draws`` of them kept by systematic resampling.

    Parameters
    ----------
    prior, shape, calibrations
        As for :func:`perturbed_angles` (``calibrations`` in ``shape.calibration_names`` order).
    evidence : sequence of TrialEvidence
        The sampled trial first, then the others of its placement (at least one).
    n_draws : int
    rng : numpy Generator

    Returns
    -------
    LandmarkPosterior
        Its ``slopes`` and ``frames`` are the sampled trial's.
    """
    pool = prior_landmark_offsets(prior, calibrations, LANDMARK_POOL_FACTOR * n_draws, rng)
    log_w = np.zeros(next(iter(pool.values())).shape[0])
    parts = []
    for trial in evidence:
        lw, summary, induced = coupling_log_weights(prior, shape, calibrations, trial.map_angles, trial.sensitivity,
                                                    pool, trial.artefact)
        log_w = log_w + lw
        axis = None
        if trial.axis is not None:
            lw_axis, axis = axis_log_weights(prior, calibrations, shape.side, trial.axis, trial.posture_weights, pool)
            log_w = log_w + lw_axis
        parts.append((trial, summary, induced, axis))
    weights = normalised(log_w)
    keep = systematic_resample(weights, n_draws, rng)
    records = [{"trial": trial.name, "frames": int(trial.map_angles.shape[0]),
                "slopes": _with_posterior_sd(summary, induced, weights),
                "axis": axis if axis is not None else trial.axis_note} for trial, summary, induced, axis in parts]
    return LandmarkPosterior(offsets=FrozenDict({k: v[keep] for k, v in pool.items()}), pool=FrozenDict(pool),
                             weights=weights, slopes=FrozenDict(records[0]["slopes"]),
                             frames=records[0]["frames"], evidence=tuple(records))


def landmark_sentence(summary: Mapping) -> str:
    """One line of what the trial told about the landmark offsets, as ``probskin sample`` prints it.

    Parameters
    ----------
    summary : mapping
        As ``diagnostics.json["landmark_posterior"]`` (:meth:`LandmarkPosterior.to_dict`).

    Raises
    ------
    InputError
        If the summary lacks its fields or holds no numbers there.
    """
    try:
        slopes = "; ".join(
            f"{name.replace('_', ' ')} {float(v['prior_sd']):.3f} -> {float(v['posterior_sd']):.3f}"
            for name, v in summary["slopes"].items())
        return (f"Landmark offsets given the trial's cross-talk ({int(summary['frames'])} frames): effective sample "
                f"size {float(summary['ess']):.0f} of {int(summary['pool'])} prior draws; SD of the slope against "
                f"flexion they induce, prior -> posterior (rad/rad): {slopes}.")
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
        raise InputError("Expected a landmark posterior summary with ess, pool, frames and slopes, got another "
                         "record.") from None


__all__ = ["AXIS_KEYS", "AXIS_MAX_HINGE_RATIO", "AXIS_MIN_FLEXION_RANGE_DEG", "COUPLING_FRAMES", "COUPLING_NU",
           "COUPLING_RESIDUAL_FACTOR", "LANDMARK_POOL_FACTOR", "LandmarkPosterior", "MEDIAN_SHIFT_POOL", "TrialEvidence",
           "axis_angles", "axis_log_weights", "coupling_log_weights", "flexion_slopes", "landmark_posterior",
           "landmark_sentence", "landmark_weights", "normalised", "systematic_resample", "weighted_median"]
