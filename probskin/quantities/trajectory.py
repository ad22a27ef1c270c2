"""Whole-trajectory draws of a trial's knee angles: the marker model's part smoothed in time.

The sampler treats the frames as independent given the calibrations, so the marker model's part
of draw ``k`` (``band="markers"``) is an independent draw at every
frame. A per-frame band is right about each frame, but a quantity of the whole curve is not: the
largest minus the smallest of a curve with independent noise at every frame picks up the noise
twice (the range of motion of a draw is biased upward by about four of the marker part's SDs over
a gait cycle), and the posterior median's curve carries the same noise once. The knee's motion is
smooth at the frame rates of motion capture, and that is the information that removes it.

:func:`smooth_marker_part` combines, angle by angle, the marker part's per-frame posterior
(mean ``m_t`` and variance ``s_t²`` over the draws) with a smoothness prior on the trajectory
``f``: a second-order random walk over frames, ``f_{t+1} − 2 f_t + f_{t−1} ~ N(0, 1/λ)`` (the
prior of a cubic smoothing spline; Wahba 1978; Rue & Held 2005, ch. 3). The posterior of ``f`` is
Gaussian with precision ``Q = λ D₂ᵀD₂ + diag(1/s²)`` (pentadiagonal) and mean ``Q⁻¹ diag(1/s²) m``;
draws are ``f̂ + U⁻¹ z`` with ``Q = UᵀU`` (banded Cholesky), so everything is linear in frames.
``λ`` is chosen per angle and trial by the marginal likelihood of ``m`` (type-II maximum
likelihood of the improper prior: the restricted likelihood), so nothing is tuned on a benchmark.
Frames without draws get weight zero: the smoother bridges them, and :func:`trajectory_draws`
puts NaN back there.

A trajectory draw is then ``f_k + (a_k − m_k)``: the smoothed marker part, plus what draw ``k``
adds to its marker part (``a_k`` its full-band angles, ``m_k`` its marker-model angles): the
landmark offset and the shape discrepancy, which the sampler already draws as one function per
draw (:mod:`probskin.inference`). Within-session draws (``band="session"``) add only what is not
shared by trials calibrated on the same statics (the artefact's floor, a random function of
time); the landmark offset and the discrepancy, both functions of posture pinned by the statics,
are left out, as a comparison of two such trials needs (:mod:`probskin.quantities.contrast`).

The angles' per-frame bands of ``angles.csv`` stay the sampler's own; the key values, the cycle
curves and the contrasts use these trajectories. NumPy and SciPy only.

References
----------
Wahba, G. (1978). Improper priors, spline smoothing and the problem of guarding against model
errors in regression. J R Stat Soc B 40, 364-372.
Rue, H., Held, L. (2005). Gaussian Markov Random Fields: Theory and Applications. Chapman & Hall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize

from probskin import conventions as cv
from probskin.errors import InputError

#: Stream of ``numpy.random.SeedSequence([seed, TRAJECTORY_STREAM])`` drawing the smoothed
#: marker part: the same trajectories for the absolute and the within-session band.
TRAJECTORY_STREAM = 7933
#: Bands of :func:`trajectory_draws`.
BANDS = ("absolute", "session")
#: Smallest per-frame SD of the marker part used as its weight (deg).
_MIN_SD_DEG = 1e-3
#: Search range of log10 λ (λ in deg⁻² per frame⁴ of second difference).
_LOG10_LAMBDA = (-8.0, 8.0)


@dataclass(frozen=True)
class Smoothing:
    """How each angle's marker part was smoothed.

    Attributes
    ----------
    lam : ndarray, shape (3,), deg⁻²
        Precision of the second difference per frame, chosen by the marginal likelihood.
    sd_before, sd_after : ndarray, shape (3,), deg
        Median over frames of the marker part's SD before and after smoothing.
    """

    lam: np.ndarray
    sd_before: np.ndarray
    sd_after: np.ndarray

    def to_dict(self) -> dict:
        return {"second_difference_sd_deg": [float(v) for v in 1.0 / np.sqrt(self.lam)],
                "markers_sd_deg": [float(v) for v in self.sd_before],
                "smoothed_sd_deg": [float(v) for v in self.sd_after]}


def _gram(n: int) -> np.ndarray:
    """D₂ᵀD₂ of n points in upper banded form, shape (3, n) (scipy's ``ab[2 + i - j, j]``): the
    diagonals 1 5 6 … 6 5 1, −2 −4 … −4 −2 and 1 … 1."""
    ab = np.zeros((3, n))
    if n < 3:
        return ab
    main = np.full(n, 6.0)
    main[[0, -1]], main[[1, -2]] = 1.0, 5.0
    off = np.full(n - 1, -4.0)
    off[[0, -1]] = -2.0
    ab[2], ab[1, 1:], ab[0, 2:] = main, off, 1.0
    if n == 3:
        ab[2] = [1.0, 4.0, 1.0]
    return ab


def _posterior(lam: float, gram: np.ndarray, w: np.ndarray, y: np.ndarray):
    """Banded Cholesky U of Q = λ D₂ᵀD₂ + diag(w), and the posterior mean."""
    ab = lam * gram
    ab[2] = ab[2] + w
    U = linalg.cholesky_banded(ab, lower=False)
    mean = linalg.cho_solve_banded((U, False), w * y)
    return U, mean


def _neg_log_marginal(log10_lam: float, gram: np.ndarray, w: np.ndarray, y: np.ndarray) -> float:
    """−log p(y | λ) up to a constant: the restricted likelihood of the improper RW2 prior."""
    lam = 10.0 ** log10_lam
    n_obs = w.size
    U, mean = _posterior(lam, gram, w, y)
    log_det_q = 2.0 * np.sum(np.log(U[-1]))
    quad = np.sum(w * y * y) - np.sum(w * y * mean)  # yᵀW y − f̂ᵀ Q f̂, and Q f̂ = W y
    return -0.5 * ((n_obs - 2) * np.log(lam) - log_det_q - quad)


def smooth_marker_part(markers_deg: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, Smoothing]:
    """Draws of the marker model's part smoothed in time (module docstring).

    Parameters
    ----------
    markers_deg : ndarray, shape (n_draws, n_frames, 3), deg
        The marker model's angle draws; NaN at frames without draws. Frames are equally spaced.
    rng : numpy Generator

    Returns
    -------
    draws : ndarray, shape (n_draws, n_frames, 3), deg
        Smooth in time; finite at every frame (gaps bridged).
    smoothing : Smoothing

    Raises
    ------
    InputError
        If fewer than three frames have draws.
    """
    x = np.asarray(markers_deg, float)
    n_draws, n, _ = x.shape
    seen = np.isfinite(x).all(axis=(0, 2))
    if seen.sum() < 3:
        raise InputError(f"Expected draws at three frames or more to smooth a trajectory, got {int(seen.sum())}.")
    mean = np.zeros((n, 3))
    sd = np.full((n, 3), np.inf)
    mean[seen], sd[seen] = x[:, seen].mean(axis=0), np.maximum(x[:, seen].std(axis=0), _MIN_SD_DEG)
    gram = _gram(n)
    out = np.empty_like(x)
    lams, after = np.empty(3), np.empty(3)
    z = rng.standard_normal((3, n, n_draws))
    for j in range(3):
        w = np.where(seen, 1.0 / sd[:, j] ** 2, 0.0)
        y = mean[:, j]
        found = optimize.minimize_scalar(_neg_log_marginal, bounds=_LOG10_LAMBDA, args=(gram, w, y), method="bounded",
                                         options={"xatol": 1e-3})
        lams[j] = 10.0 ** found.x
        U, f = _posterior(lams[j], gram, w, y)
        dev = linalg.solve_banded((0, 2), U, z[j])  # U⁻¹ z: covariance Q⁻¹
        out[..., j] = (f[:, None] + dev).T
        after[j] = np.median(dev.std(axis=1)[seen])
    return out, Smoothing(lams, np.median(sd[seen], axis=0), after)


def trajectory_draws(result, band: str = "absolute", seed: int | None = None) -> tuple[np.ndarray, Smoothing]:
    """A posterior's knee-angle draws as whole, smooth trajectories (module docstring), and how
    they were smoothed (:func:`posterior_draws` gives the draws alone).

    Parameters
    ----------
    result : PosteriorResult
    band : {"absolute", "session"}
        ``absolute``: everything ``sample``'s bands carry; ``session``: without the parts that
        trials calibrated on the same statics share (the landmark offset and the discrepancy).
    seed : int, optional
        Seeds the smoothed draws; default the sampler's seed.

    Returns
    -------
    draws : ndarray, shape (n_chain · n_draw, n_frames, 3), deg
        NaN at frames that were not sampled.
    smoothing : Smoothing

    Raises
    ------
    InputError
        For an unknown band, or a posterior without the marker model's angles.
    """
    draws, smoothing = band_draws(result, (band,), seed)
    return draws[band], smoothing


def band_draws(result, bands=BANDS, seed: int | None = None) -> tuple[dict[str, np.ndarray], Smoothing]:
    """:func:`trajectory_draws` of several bands at once: the posterior's angles are read and the
    marker part smoothed once for all of them (the same smoothed draws, as with one band at a time).

    Returns
    -------
    draws : dict of str to ndarray, shape (n_chain · n_draw, n_frames, 3), deg
        By band, in the order of ``bands``.
    smoothing : Smoothing
    """
    for band in bands:
        if band not in BANDS:
            raise InputError(f"Expected a band of {' or '.join(BANDS)}, got {band!r}.")
    post = result.datatree["posterior"]
    first = post[cv.ANGLE_NAMES[0]]
    if "band" not in first.dims:
        raise InputError("Expected the posterior's angles with their band dimension (absolute, markers, session), "
                         "got a posterior without it; sample the trial again with this version.")
    frames = np.asarray(post["frame"].values)
    index = np.searchsorted(result.frame_numbers, frames)
    n = first.sizes["chain"] * first.sizes["draw"]
    kinds = set(np.asarray(post["band"]).astype(str))

    def read(kind: str) -> np.ndarray:
        out = np.full((n, result.frame_numbers.size, 3), np.nan)
        for j, name in enumerate(cv.ANGLE_NAMES):
            out[:, index, j] = post[name].sel(band=kind).transpose("chain", "draw", "frame").values.reshape(n, -1)
        return out

    markers = read("markers")
    if seed is None:
        seed = int(result.provenance.get("seed", 0) or 0)
    rng = np.random.default_rng(np.random.SeedSequence([seed, TRAJECTORY_STREAM]))
    smooth, smoothing = smooth_marker_part(markers, rng)
    out = {}
    for band in bands:
        if band == "absolute":
            full = read("absolute")
        elif "session" in kinds:
            full = read("session")
        else:  # a posterior without a floor, or sampled without a discrepancy: nothing unshared to add
            full = markers
        out[band] = smooth + (full - markers)  # NaN where the frame was not sampled
    return out, smoothing


def posterior_draws(result, band: str = "absolute", seed: int | None = None) -> np.ndarray:
    """The draws of :func:`trajectory_draws`: shape (n_chain · n_draw, n_frames, 3), deg, NaN at
    frames that were not sampled."""
    return trajectory_draws(result, band, seed)[0]


__all__ = ["BANDS", "Smoothing", "TRAJECTORY_STREAM", "band_draws", "posterior_draws", "smooth_marker_part",
           "trajectory_draws"]
