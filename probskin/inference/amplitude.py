"""The artefact's amplitude per trial and segment: a hierarchical scale on the discrepancy prior.

The cluster-to-bone discrepancy of :mod:`probskin.inference.discrepancy` has one size for every
trial, learned across labs, so it is set by the most violent recordings. Its amplitude is here a
scale ``a_k`` of each segment's rigid artefact (thigh, shank), one per trial, with a heavy-tailed
hyperprior, ``log a_k`` Student-t with ν degrees of freedom and scale ``s`` (``amplitude_nu``,
``amplitude_sd``: the spread of amplitudes between trials, learned from a few labs, so a trial
whose calibrations show an artefact far beyond theirs may follow its own evidence), and a
posterior given what the trial's calibrations show.

Evidence: the postures' mismatch. Each static posture's anatomical frames are built from its
own landmarks, so the cluster's local coordinates at two postures differ by the rigid motion of
the cluster on the bone between them, which is the artefact itself at those postures. Its
rotation (Kabsch, about the centroid) and translation between each posture and the first are,
under the discrepancy's Gaussian process (the same rates and length scales, plus the floor
drawn anew at each static), Gaussian with covariance ``a_k² κ_k² K`` per component (``κ_k``:
:data:`MISMATCH_RATIO`, how large the mismatch runs against the prior's prediction across the
labs it was learned on). A cluster that turns a lot between the postures gets a larger
amplitude, one that stays put a smaller one. With one posture there is no mismatch and the
amplitude keeps its hyperprior: the band is then a scale mixture, a little wider in its tails.

The amplitude, its spread and the mismatch ratio were learned on bone-level truth, where the two
postures of every trial differ in flexion and little in rotation. So the evidence is the mismatch
of the pairs of postures that do the same (:func:`flexion_pairs`: flexion at least
:data:`PAIR_MIN_FLEXION_DEG` apart, internal rotation at most :data:`PAIR_MAX_ROTATION_SHARE` of
that), and the amplitude scales the parts learned there, the flexion-driven rates and the floor
(the mismatch's covariance is ``κ_k² (a_k² K_scaled + K_fixed)``). The internal-rotation-driven
rates are the literature's and keep amplitude 1. Postures that differ in rotation (a rotation
model's internal and external, or the corners' rotation pairs) carry artefact the knee angles
predict poorly: on the simulators the thigh's axial turn between them runs 8 times the prior's
prediction, which read as evidence would have scaled every part of every band by 4–20.

The posterior is evaluated on a grid of ``log a`` and drawn from once per posterior draw
(:meth:`AmplitudePosterior.draws`), the same draws for every block of a trial. The hyperprior's
spread and the mismatch ratio are learned on the ISB STA open data's calibration mismatches
(``benchmarks/bench_bonetruth.py``, leave one lab out; docs/uncertainty.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import t as student_t

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.frozen import freeze_arrays
from probskin.inference.discrepancy.prior import INPUT_INDEX, DiscrepancyPrior

#: The grid each segment's posterior of ``log a`` is evaluated on: amplitudes 1/20 to 20.
LOG_GRID = np.linspace(-3.0, 3.0, 401)
#: A pair of postures is evidence on the amplitude if their flexion differs by at least this (deg)
#: and their internal rotation by at most :data:`PAIR_MAX_ROTATION_SHARE` of that difference.
PAIR_MIN_FLEXION_DEG = 20.0
#: See :data:`PAIR_MIN_FLEXION_DEG`.
PAIR_MAX_ROTATION_SHARE = 0.25


#: Which inputs of the discrepancy (flexion, internal rotation) each part holds: the whole, the part
#: the amplitude scales (with the floor) and the rest.
PART_INPUTS = {"all": (1.0, 1.0), "scaled": (1.0, 0.0), "fixed": (0.0, 1.0)}


def flexion_pairs(posture_angles: np.ndarray) -> list[tuple[int, int]]:
    """The pairs of postures (indices, in order) that differ in flexion as the bone-level trials'
    postures do: the evidence on the amplitude (module docstring).

    Parameters
    ----------
    posture_angles : ndarray, shape (P, 3), rad

    Returns
    -------
    list of (int, int)
    """
    deg = np.rad2deg(np.asarray(posture_angles, float))
    flex, rot = cv.ANGLE_NAMES.index("flexion"), cv.ANGLE_NAMES.index("internal_rotation")
    out = []
    for p in range(len(deg)):
        for q in range(p + 1, len(deg)):
            d_flex, d_rot = abs(deg[q, flex] - deg[p, flex]), abs(deg[q, rot] - deg[p, rot])
            if d_flex >= PAIR_MIN_FLEXION_DEG and d_rot <= PAIR_MAX_ROTATION_SHARE * d_flex:
                out.append((p, q))
    return out


def mismatch(calibrations: Sequence) -> np.ndarray:
    """The rigid motion of each cluster on its bone between each posture and the first.

    Parameters
    ----------
    calibrations : sequence of Calibration
        Two or more, in the shape model's order, with the same cluster markers.

    Returns
    -------
    ndarray, shape (2, n_postures - 1, 6)
        Per segment (thigh, shank) and later posture: the rotation vector (rad) that turns the
        first posture's cluster (about its centroid) onto this posture's, in the segment's
        anatomical frame, then the centroid's displacement (m).
    """
    out = np.zeros((2, len(calibrations) - 1, 6))
    for k, seg in enumerate(cv.SEGMENTS):
        first = np.asarray(calibrations[0].local[seg], float)
        c0 = first.mean(axis=0)
        for j, cal in enumerate(calibrations[1:]):
            other = np.asarray(cal.local[seg], float)
            c1 = other.mean(axis=0)
            turn, _ = Rotation.align_vectors(other - c1, first - c0)
            out[k, j] = np.concatenate([turn.as_rotvec(), c1 - c0])
    return out


def mismatch_covariance(prior: DiscrepancyPrior, posture_angles: np.ndarray, part: str = "all") -> np.ndarray:
    """The covariance of :func:`mismatch` under the discrepancy prior (amplitude 1).

    The rigid artefact of component c of segment k is a Gaussian process in the knee angles θ
    with kernel Σ_i ρ_kic² ℓ_i² exp(−Δθ_i² / 2ℓ_i²) (the prior's rates ρ and length scales ℓ;
    translation rates per axis), plus the floor, independent at each static. The mismatch of
    posture p is f(θ_p) − f(θ_1).

    Parameters
    ----------
    prior : DiscrepancyPrior
    posture_angles : ndarray, shape (P, 3), rad
        The calibrated postures' knee angles, in the order of :func:`mismatch`.
    part : {"all", "scaled", "fixed"}
        The whole covariance, the part the amplitude scales (the flexion input and the floor),
        or the rest (the internal-rotation input, which keeps amplitude 1: module docstring).

    Returns
    -------
    ndarray, shape (2, 6, P - 1, P - 1)
        Per segment and component (rotation x, y, z, translation x, y, z).
    """
    if part not in PART_INPUTS:
        raise InputError(f"Expected part 'all', 'scaled' or 'fixed', got {part!r}.")
    theta = np.asarray(posture_angles, float)[:, list(INPUT_INDEX)]  # (P, 2)
    rot = np.asarray(prior.rotation_rate, float)  # (2, 2, 3)
    tr = np.asarray(prior.translation_rate, float)  # (2, 2)
    ell = np.asarray(prior.length_scale, float)
    unit = np.stack([ell[i] ** 2 * np.exp(-0.5 * ((theta[:, None, i] - theta[None, :, i]) / ell[i]) ** 2)
                     for i in range(theta.shape[1])])  # (inputs, P, P)
    inputs = PART_INPUTS[part]
    floor = prior.floor_sd * (part != "fixed")  # (2, kind, 3)
    P = theta.shape[0]
    out = np.zeros((2, 6, P - 1, P - 1))
    for k in range(2):
        for c in range(6):
            rates2 = (rot[k, :, c] ** 2 if c < 3 else tr[k] ** 2) * inputs  # per input
            K = np.einsum("i,ipq->pq", rates2, unit) + floor[k, c // 3, c % 3] ** 2 * np.eye(P)
            diff = K[1:, 1:] - K[1:, :1] - K[:1, 1:] + K[0, 0]
            out[k, c] = 0.5 * (diff + diff.T)
    return out


@dataclass(frozen=True)
class AmplitudePosterior:
    """Each segment's artefact amplitude given a trial's calibrations.

    Attributes
    ----------
    log_grid : ndarray, shape (G,)
        Nodes of ``log a``.
    weights : ndarray, shape (2, G)
        Posterior mass at each node, thigh then shank (each row sums to 1).
    prior_sd : float
        The hyperprior's scale of ``log a``.
    prior_nu : float
        Its degrees of freedom.
    z : ndarray, shape (2, 6), or None
        The postures' mismatch per component in SDs of its prior prediction (amplitude 1; RMS
        over the pairs of :func:`flexion_pairs`); None without such a pair.
    """

    log_grid: np.ndarray
    weights: np.ndarray
    prior_sd: float
    prior_nu: float = np.inf
    z: np.ndarray | None = None

    def draws(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` draws of both amplitudes, shape (n, 2): inverse-CDF of the grid posterior,
        spread within each node's cell."""
        out = np.empty((n, 2))
        step = self.log_grid[1] - self.log_grid[0]
        for k in range(2):
            cdf = np.cumsum(self.weights[k])
            u = rng.uniform(size=n)
            i = np.minimum(np.searchsorted(cdf, u * cdf[-1]), self.log_grid.size - 1)
            out[:, k] = np.exp(self.log_grid[i] + step * (rng.uniform(size=n) - 0.5))
        return out

    def quantiles(self, q: Sequence[float]) -> np.ndarray:
        """Quantiles of each amplitude, shape (2, len(q))."""
        cdf = np.cumsum(self.weights, axis=1) - 0.5 * self.weights  # at the nodes, each cell's mass centred on it
        return np.exp(np.stack([np.interp(q, cdf[k], self.log_grid) for k in range(2)]))

    def to_dict(self) -> dict:
        """JSON-ready summary: median and 90 % interval per segment, the hyperprior's interval, and
        the evidence (mismatch z per component, or none)."""
        q = self.quantiles([0.5, 0.05, 0.95])
        hyper = float(np.exp(student_t.ppf(0.95, self.prior_nu) * self.prior_sd))
        out = {seg: {"median": float(q[k, 0]), "lower": float(q[k, 1]), "upper": float(q[k, 2])}
               for k, seg in enumerate(cv.SEGMENTS)}
        out["prior_interval"] = [1.0 / hyper, hyper]
        out["evidence"] = ("the postures' mismatch" if self.z is not None
                           else "none (no two postures that differ in flexion: the hyperprior)")
        if self.z is not None:
            out["mismatch_z"] = {seg: [float(v) for v in self.z[k]] for k, seg in enumerate(cv.SEGMENTS)}
        return out


@dataclass(frozen=True)
class MismatchEvidence:
    """What a trial's calibrations say of each segment's amplitude: the mismatch of each pair of
    :func:`flexion_pairs`, with its covariance's two parts (mismatch ratio 1).

    Under amplitude ``a`` and mismatch ratio ``κ`` each component of a pair's mismatch is
    N(0, κ² (a² A + B)), pairs taken as independent. The sampler's posterior
    (:func:`amplitude_posterior`) and the fit of κ and the spread on bone-level truth
    (``benchmarks/bonetruth_fit.py``) both read the trial through :meth:`log_likelihood`.

    Attributes
    ----------
    squares : ndarray, shape (n, 2, 6), rad² or m²
        Each pair's squared mismatch per segment and component (rotation x, y, z, translation
        x, y, z).
    scaled, fixed : ndarray, shape (n, 2, 6)
        The parts A (scaled by the amplitude) and B (not) of its prior variance.
    """

    squares: np.ndarray
    scaled: np.ndarray
    fixed: np.ndarray

    def __post_init__(self):
        freeze_arrays(self, "squares", "scaled", "fixed", dtype=float)

    @property
    def n_pairs(self) -> int:
        """The number of pairs of postures that are evidence."""
        return self.squares.shape[0]

    def log_likelihood(self, ratio: Sequence[float], log_amplitude: np.ndarray) -> np.ndarray:
        """Log-likelihood of the mismatches at each amplitude, up to a constant, shape (2, G).

        Parameters
        ----------
        ratio : sequence of 2 float
            The mismatch ratio κ per segment (thigh, shank).
        log_amplitude : ndarray, shape (G,)
            Nodes of ``log a``.
        """
        a2 = np.exp(2.0 * np.asarray(log_amplitude, float))[:, None]  # (G, 1)
        out = np.zeros((2, a2.shape[0]))
        for k in range(2):
            r2 = float(ratio[k]) ** 2
            for sq, A, B in zip(self.squares[:, k], self.scaled[:, k], self.fixed[:, k]):
                keep = A + B > 0
                var = r2 * (a2 * A[keep] + B[keep])  # (G, components kept)
                out[k] += np.sum(-0.5 * sq[keep] / var - 0.5 * np.log(var), axis=1)
        return out

    def z(self, ratio: Sequence[float]) -> np.ndarray | None:
        """Each component's mismatch in SDs of its prediction (amplitude 1, mismatch ratio
        ``ratio`` per segment; RMS over the pairs), shape (2, 6); None without a pair."""
        if not self.n_pairs:
            return None
        total = np.asarray(ratio, float)[None, :, None] ** 2 * (self.scaled + self.fixed)
        q = np.divide(self.squares, total, out=np.zeros_like(total), where=total > 0)
        return np.sqrt(q.mean(axis=0))


def mismatch_evidence(prior: DiscrepancyPrior, calibrations: Sequence) -> MismatchEvidence:
    """The evidence of a trial's calibrations on its amplitudes (:class:`MismatchEvidence`).

    Parameters
    ----------
    prior : DiscrepancyPrior
        The rates and length scales the mismatch is predicted with.
    calibrations : sequence of Calibration
        In the shape model's order.

    Returns
    -------
    MismatchEvidence
        With no pair when no two postures differ in flexion (:func:`flexion_pairs`).
    """
    angles = np.stack([np.asarray(c.angles, float) for c in calibrations])
    squares, scaled, fixed = [], [], []
    for p, q in flexion_pairs(angles):
        squares.append(mismatch([calibrations[p], calibrations[q]])[:, 0] ** 2)
        scaled.append(mismatch_covariance(prior, angles[[p, q]], "scaled")[:, :, 0, 0])
        fixed.append(mismatch_covariance(prior, angles[[p, q]], "fixed")[:, :, 0, 0])
    empty = np.zeros((0, 2, 6))
    return MismatchEvidence(*(np.array(v) if v else empty for v in (squares, scaled, fixed)))


def amplitude_posterior(prior: DiscrepancyPrior, calibrations: Sequence) -> AmplitudePosterior:
    """Each segment's artefact amplitude given the trial's calibrations (module docstring).

    Parameters
    ----------
    prior : DiscrepancyPrior
        Its ``amplitude_sd``, ``amplitude_nu`` and ``mismatch_ratio``, and the rates the mismatch is
        predicted with.
    calibrations : sequence of Calibration
        In the shape model's order; one posture, or none two that differ in flexion
        (:func:`flexion_pairs`), leaves the hyperprior.

    Returns
    -------
    AmplitudePosterior
    """
    s, nu = float(prior.amplitude_sd), float(prior.amplitude_nu)
    grid = LOG_GRID
    if s == 0:
        return AmplitudePosterior(grid, (grid == 0.0)[None].repeat(2, axis=0).astype(float), s, nu)
    log_w = np.broadcast_to(student_t.logpdf(grid / s, nu), (2, grid.size)).copy()
    evidence = mismatch_evidence(prior, calibrations)
    if evidence.n_pairs:
        log_w += evidence.log_likelihood(prior.mismatch_ratio, grid)
    w = np.exp(log_w - log_w.max(axis=1, keepdims=True))
    w /= w.sum(axis=1, keepdims=True)
    return AmplitudePosterior(grid, w, s, nu, evidence.z(prior.mismatch_ratio))


#: What ``probskin sample`` adds when the trial's statics are no evidence on its amplitude: the
#: bone-level trials' mean band widths, each lab left out, with one posture and with two
#: (docs/validation.md, "Leave one lab out": 13.4 / 14.1 / 16.4° against 7.2 / 7.5 / 9.3°).
SECOND_STATIC_ADVICE = ("A second static at another flexion (60-90 deg) pins the artefact there and gives the trial "
                        "its own amplitude: on the bone-level trials, each lab left out, it about halved the bands.")


def amplitude_sentence(summary) -> str:
    """One line of the artefact's amplitude per segment, as ``probskin sample`` prints it.

    Parameters
    ----------
    summary : mapping
        As ``diagnostics.json["artefact_amplitude"]`` (:meth:`AmplitudePosterior.to_dict`).

    Raises
    ------
    InputError
        If the summary lacks its fields.
    """
    try:
        cells = "; ".join(f"{seg} {float(summary[seg]['median']):.2f} [{float(summary[seg]['lower']):.2f}, "
                          f"{float(summary[seg]['upper']):.2f}]" for seg in cv.SEGMENTS)
        lo, hi = summary["prior_interval"]
        advice = "" if "mismatch_z" in summary else " " + SECOND_STATIC_ADVICE
        return (f"Artefact amplitude against the prior learned across labs (median [90 %], given "
                f"{summary['evidence']}): {cells}; across trials it spans [{float(lo):.2f}, {float(hi):.2f}]."
                + advice)
    except (KeyError, TypeError, ValueError):
        raise InputError("Expected an artefact amplitude summary with thigh, shank, prior_interval and evidence, "
                         "got another record.") from None


__all__ = ["PART_INPUTS", "AmplitudePosterior", "MismatchEvidence", "amplitude_posterior", "amplitude_sentence",
           "flexion_pairs", "mismatch", "mismatch_covariance", "mismatch_evidence"]
