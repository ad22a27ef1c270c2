"""The artefact prior fitted to bone-level truth: linearised bands, their likelihood, calibration.

The machinery :mod:`bench_bonetruth` fits the defaults of :mod:`probskin.inference.discrepancy`
with. For each sample and number of postures one ``sample`` run (exact landmarks, the literature's
rates) gives every frame's marker-model SD, its MAP error against the truth and the knee-centre
sensitivity, from which the angle effect J of a unit of each of the 12 cluster-on-bone
components (rotation and translation of thigh and shank) follows by central differences of
:func:`~probskin.inference.discrepancy.perturbed_angles`. The band's variance of an angle is then
``σ_markers² + Σ_k a_k² Σ_c J_c² σ_c²``: the discrepancy model's component variances σ_c² (the
literature's rates scaled, times the effective distance with tissue lag, plus a floor) and each
segment's amplitude a_k of the trial (:mod:`probskin.inference.amplitude`), whose posterior given
the postures' mismatch makes the band a scale mixture.

The fit, in order: (1) the rates, lag, floors and flexion length scale by maximum likelihood of
the MAP errors with amplitude 1 (a composite likelihood: each trial counts as one observation
per angle, as its frames are not independent); (2) the amplitude's hyperparameters from the
training labs' calibration mismatches alone, read as the sampler reads them
(:class:`~probskin.inference.amplitude.MismatchEvidence`): the mismatch ratio κ per segment by maximum
likelihood, the spread s between trials as the posterior median under a half-normal(1)
hyperprior (a few similar labs cannot rule a spread out); (3) the rates again, with each trial's
amplitude posterior as a mixture; (4) one factor per segment axis (at least 1) that makes bands
fitted without a lab cover that lab as stated, on average over the labs left out in turn; κ is
then re-estimated against the calibrated rates.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize
from scipy.special import logsumexp
from scipy.stats import norm
from scipy.stats import t as student_t

from probskin import conventions as cv
from probskin.frozen import FrozenDict
from probskin.inference import DEFAULT_TAU, SamplerSettings, sample
from probskin.inference import discrepancy as dsc
from probskin.inference.amplitude import (LOG_GRID, PART_INPUTS, MismatchEvidence, amplitude_posterior,
                                         mismatch_evidence)
from probskin.inference.landmarks import AXIS_KEYS, axis_angles, flexion_slopes
from probskin.kinematics.axis import FunctionalAxis
from probskin.shapes import ShapeModel

CI = 0.9
Z = 1.6448536269514722  # the 95th percentile of the standard normal: a 90 % equal-tailed band
#: The tissue lag (s) and flexion length scale (rad) before the fit: the literature's first-order lags
#: of 0.05-0.15 s, and the length scale chosen on the project's simulator.
LITERATURE_LAG_S = 0.1
LITERATURE_LENGTH_SCALE = 1.0
#: The prior width τ of λ every ``sample`` run of the fit and the benchmark uses (``--tau``).
TAU = DEFAULT_TAU


def fmt(values, spec="{:.2f}") -> str:
    return " / ".join(spec.format(v) for v in values)


@dataclass
class Linearised:
    """What the linearised band of one case needs (frames scored, ok)."""

    case: object           # bench_bonetruth.Case
    n_postures: int
    err: np.ndarray        # (n, 3) MAP - truth, rad
    markers_sd: np.ndarray  # (n, 3) rad
    J: np.ndarray          # (n, 3, 12) rad per rad / per m
    rate2: np.ndarray      # (n, 2) squared rate of each input, (rad/s)²
    truth: np.ndarray      # (n, 3)
    map_angles: np.ndarray  # (n, 3)
    sigma_mm: np.ndarray   # (2,) the sampler's marker noise σ_k of thigh and shank, mm
    posture_angles: np.ndarray  # (P, 3) rad
    weights: np.ndarray    # (n, P) the shape model's posture weights
    calibrations: list     # the case's calibrations, in the shape model's order


def literature_prior(**kw) -> dsc.DiscrepancyPrior:
    """The literature's rates with no floor (the basis the fit scales)."""
    return dsc.DiscrepancyPrior(rotation_rate=dsc.LITERATURE_ROTATION_RATE,
                                translation_rate=dsc.LITERATURE_TRANSLATION_RATE,
                                floor_rotation=((0.0,) * 3,) * 2, floor_translation=(0.0, 0.0),
                                amplitude_sd=0.0, **kw)


def linearise(c, n_postures: int, jobs: int) -> Linearised:
    """The linearised band's ingredients of case ``c`` (a :class:`bench_bonetruth.Case`) with
    ``n_postures`` postures: one ``sample`` run with the literature's prior, exact landmarks."""
    cals = c.calibrations(n_postures)
    trial = c.scored_trial()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sample(trial, cals, SamplerSettings(seed=1, tau=TAU, jobs=jobs,
                                                   discrepancy=literature_prior(landmarks=False)), ci=CI)
    ok = r.frame_ok
    dt = r.datatree
    markers = np.deg2rad(np.stack([np.asarray(dt["posterior"][a].sel(band="markers")) for a in cv.ANGLE_NAMES], -1))
    markers = markers.reshape(-1, *markers.shape[2:])[:, ok]
    sampled = np.asarray(dt["constant_data"]["frame"])  # the frames the sampler ran, some without a band
    S = np.asarray(dt["constant_data"]["knee_centre_sensitivity"])[np.isin(sampled, r.frame_numbers[ok])]
    shape = ShapeModel.from_calibrations(cals)
    m = r.map_angles[ok]
    n = m.shape[0]
    J = np.zeros((n, 3, 12))
    step = 1e-3
    for k in range(12):
        seg, kind, axis = k // 6, (k // 3) % 2, k % 3
        out = []
        for sign in (1.0, -1.0):
            arrays = [np.zeros((1, n, 2, 3)), np.zeros((1, n, 2, 3))]
            arrays[kind][0, :, seg, axis] = sign * step
            out.append(dsc.perturbed_angles(m[None], m, S, shape, cals,
                                            dsc.Perturbations(arrays[0], arrays[1], FrozenDict()))[0])
        J[:, :, k] = (out[0] - out[1]) / (2 * step)
    rate = np.gradient(r.map_angles, trial.time_s, axis=0)[ok]
    truth = c.truth()[c.kept][ok]
    by_name = {cal.name: cal for cal in cals}
    return Linearised(c, n_postures, m - truth, markers.std(0), J, rate[:, list(dsc.INPUT_INDEX)] ** 2, truth, m,
                      np.asarray(r.diagnostics["sigma_mm"]), shape.posture_angles, shape.posture_weights(m),
                      [by_name[name] for name in shape.calibration_names])


def pinned_distance2(x: np.ndarray, xc: np.ndarray, w: np.ndarray, scale: float) -> np.ndarray:
    """Squared effective distance of inputs ``x`` (n,) from postures at ``xc`` (P,) interpolated with
    weights ``w`` (n, P), for a squared-exponential kernel of length ``scale`` (as
    :func:`probskin.inference.discrepancy.effective_distance`)."""
    k = np.exp(-0.5 * ((x[:, None] - xc[None, :]) / scale) ** 2)
    K = np.exp(-0.5 * ((xc[:, None] - xc[None, :]) / scale) ** 2)
    return scale**2 * np.maximum(1 - 2 * np.sum(w * k, 1) + np.einsum("np,pq,nq->n", w, K, w), 0.0)


#: Parameters of the fit, in order: knee-rate scale, tissue lag (s), rotation floors (2 × 3, rad),
#: translation floors (2, m), the knee rates' factors about y and about z relative to x, and the
#: length scale of flexion (rad; internal rotation's stays at the simulator's 1 rad: the samples'
#: rotation ranges, under 15°, do not inform it).
N_PARAMS = 1 + 1 + 6 + 2 + 2 + 1


def prior_from(x: np.ndarray, base: dsc.DiscrepancyPrior | None = None) -> dsc.DiscrepancyPrior:
    """The discrepancy prior of fitted parameters ``x`` (log scale)."""
    v = np.exp(x)
    axes = np.array([1.0, v[10], v[11]])
    return replace(base or literature_prior(),
                   rotation_rate=_tuples(v[0] * axes * np.asarray(dsc.LITERATURE_ROTATION_RATE)),
                   translation_rate=_tuples(v[0] * v[11] * np.asarray(dsc.LITERATURE_TRANSLATION_RATE)),
                   lag_s=float(v[1]), floor_rotation=_tuples(v[2:8].reshape(2, 3)),
                   floor_translation=_tuples(v[8:10]), length_scale=(float(v[12]), dsc.LENGTH_SCALE[1]))


def _tuples(a: np.ndarray):
    """Nested tuples of floats of an array (the prior's fields are tuples)."""
    return tuple(_tuples(x) for x in a) if np.ndim(a) else float(a)


def band_variance(d: Linearised, prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """The linearised band's variance of each angle with amplitude 1, (n, 3) rad²."""
    th, sh = segment_parts(d, prior)
    return d.markers_sd**2 + th + sh


def component_variances(prior: dsc.DiscrepancyPrior, angles: np.ndarray, posture_angles: np.ndarray,
                        weights: np.ndarray, rate2: np.ndarray, part: str = "all") -> tuple[np.ndarray, np.ndarray]:
    """Each cluster's rigid motion on its bone under ``prior`` (amplitude 1), frame by frame, as
    :func:`probskin.inference.discrepancy.draw_perturbations` draws it: the variance of the rotation
    about each segment axis, (n, 2, 3) rad², and of the translation along each axis, (n, 2) m²,
    thigh then shank. ``part``: all of it, the part the amplitude scales ("scaled": the flexion
    input and the floor) or the rest ("fixed": the internal-rotation input).

    ``angles`` (n, 3) rad are where the frames are, pinned at ``posture_angles`` (P, 3) rad with
    the shape model's ``weights`` (n, P); ``rate2`` (n, 2) the squared rates of the prior's inputs,
    (rad/s)²."""
    rot, tr = np.asarray(prior.rotation_rate), np.asarray(prior.translation_rate)
    # the effective distance of :func:`probskin.inference.discrepancy.effective_distance`
    q2 = np.stack([pinned_distance2(angles[:, i], posture_angles[:, i], weights, ell)
                   for i, ell in zip(dsc.INPUT_INDEX, prior.length_scale)], axis=1)
    dist2 = (q2 + rate2 * prior.lag_s**2) * np.array(PART_INPUTS[part])  # (n, 2)
    floor = float(part != "fixed")
    rotation = np.einsum("kia,ni->nka", rot**2, dist2) + floor * np.asarray(prior.floor_rotation)[None] ** 2
    translation = np.einsum("ki,ni->nk", tr**2, dist2) + floor * np.asarray(prior.floor_translation)[None] ** 2
    return rotation, translation


def segment_parts(d: Linearised, prior: dsc.DiscrepancyPrior, part: str = "all") -> tuple[np.ndarray, np.ndarray]:
    """Each segment's share of the discrepancy's linearised variance of each angle, thigh and shank,
    each (n, 3) rad², with amplitude 1: the ``part`` of :func:`component_variances` through the
    angle effect J."""
    rotation, translation = component_variances(prior, d.map_angles, d.posture_angles, d.weights, d.rate2, part)
    n = rotation.shape[0]
    comp = np.concatenate([rotation[:, 0], np.broadcast_to(translation[:, :1], (n, 3)),
                           rotation[:, 1], np.broadcast_to(translation[:, 1:], (n, 3))], axis=1)  # the order of J
    part = d.J**2 * comp[:, None, :]
    return part[:, :, :6].sum(axis=-1), part[:, :, 6:].sum(axis=-1)


#: Nodes each segment's amplitude posterior is represented by in the fit (its equal-mass quantiles).
AMPLITUDE_NODES = 7
#: What one trial counts as in the composite likelihood: one observation per angle (its frames are
#: not independent).
TRIAL_WEIGHT = 3.0


def amplitude_nodes(d: Linearised, prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """The case's amplitude posterior (:func:`probskin.inference.amplitude.amplitude_posterior`, given
    its postures' mismatch) as :data:`AMPLITUDE_NODES` equal-mass nodes per segment, shape (2, K)."""
    if prior.amplitude_sd == 0:
        return np.ones((2, 1))
    q = (np.arange(AMPLITUDE_NODES) + 0.5) / AMPLITUDE_NODES
    return amplitude_posterior(prior, d.calibrations).quantiles(q)


def amplitude_variance(d: Linearised, prior: dsc.DiscrepancyPrior, thigh, shank) -> np.ndarray:
    """The linearised band's variance at each segment's amplitude, ``thigh`` and ``shank`` arrays
    that broadcast against each other, shape (*their broadcast shape, n, 3) rad²."""
    (th, sh), (th_fixed, sh_fixed) = segment_parts(d, prior, "scaled"), segment_parts(d, prior, "fixed")
    thigh, shank = (np.asarray(a, float)[..., None, None] for a in (thigh, shank))
    return d.markers_sd**2 + thigh**2 * th + shank**2 * sh + th_fixed + sh_fixed


def _mixture_variance(d: Linearised, prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """The band's variance at every pair of amplitude nodes, (K, K, n, 3) rad²."""
    a = amplitude_nodes(d, prior)
    return amplitude_variance(d, prior, a[0][:, None], a[1][None, :])


def trial_loglik(d: Linearised, prior: dsc.DiscrepancyPrior) -> float:
    """The case's composite log-likelihood of its MAP errors, the amplitude integrated over its
    posterior (the trial counts as :data:`TRIAL_WEIGHT` observations)."""
    v = _mixture_variance(d, prior)
    ll = TRIAL_WEIGHT / 3 * np.sum(np.mean(-0.5 * d.err**2 / v - 0.5 * np.log(2 * np.pi * v), axis=2), axis=-1)
    return float(logsumexp(ll) - np.log(ll.size))


def coverage(d: Linearised, prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """The share of the case's frames whose error lies inside the 90 % band (the scale mixture's
    equal-tailed interval), per angle."""
    return mixture_coverage(_mixture_variance(d, prior), d.err)


def band_width(d: Linearised, prior: dsc.DiscrepancyPrior) -> np.ndarray:
    """Each frame's 90 % band width of the scale mixture, (n, 3) rad."""
    return mixture_width(_mixture_variance(d, prior))


def mixture_coverage(variance: np.ndarray, err: np.ndarray) -> np.ndarray:
    """The share of frames whose error ``err`` (n, 3) lies inside the 90 % equal-tailed interval of
    an equal-weight mixture of zero-mean normals of ``variance`` (..., n, 3), per angle."""
    sd = np.sqrt(variance).reshape(-1, *err.shape)
    inside = np.mean(2 * norm.cdf(np.abs(err) / sd) - 1, axis=0)  # P(|E| < |e|) under the mixture
    return np.mean(inside < CI, axis=0)


def mixture_width(variance: np.ndarray) -> np.ndarray:
    """Each frame's 90 % interval width of the mixture of :func:`mixture_coverage`, (n, 3) rad
    (bisection)."""
    sd = np.sqrt(variance).reshape(-1, *variance.shape[-2:])
    lo, hi = np.zeros(sd.shape[1:]), 10 * sd.max(axis=0)
    for _ in range(40):
        q = 0.5 * (lo + hi)
        low = np.mean(2 * norm.cdf(q / sd) - 1, axis=0) < CI
        lo, hi = np.where(low, q, lo), np.where(low, hi, q)
    return lo + hi  # twice the midpoint


def nll(x: np.ndarray, data: list[Linearised], hyper: tuple | None = None) -> float:
    """Minus the composite log-likelihood of the MAP errors of ``data`` under the prior of log
    parameters ``x`` and amplitude hyperparameters ``hyper`` = (κ, s, ν) (none: amplitude 1)."""
    prior = with_amplitude(prior_from(x[:N_PARAMS]), hyper)
    return -sum(trial_loglik(d, prior) for d in data)


#: Log parameters of "no floor" and of the literature's lag.
OFF = np.log(1e-9)
BOUNDS = ([(np.log(0.1), np.log(20.0)), (np.log(1e-3), np.log(0.5))] + [(np.log(1e-6), np.log(0.2))] * 8
          + [(np.log(0.1), np.log(10.0))] * 2 + [(np.log(0.1), np.log(3.0))])


def fit_prior(data: list[Linearised], free: list[int] | None = None, hyper: tuple | None = None,
              start: np.ndarray | None = None) -> np.ndarray:
    """Log parameters maximising the composite likelihood of the MAP errors of ``data``.

    ``free``: the parameters fitted (default all); the others stay at scale 1, the literature's
    lag and no floor. ``hyper``: the amplitude's (κ, s, ν), integrated over; none: amplitude 1.
    ``start``: a starting point (default two, the floors small and large)."""
    free = list(range(N_PARAMS)) if free is None else list(free)
    base = np.full(N_PARAMS, OFF)
    base[0], base[1], base[10:12], base[12] = 0.0, np.log(LITERATURE_LAG_S), 0.0, np.log(LITERATURE_LENGTH_SCALE)
    if not free:
        return base

    def f(z):
        x = base.copy()
        x[free] = z
        return nll(x, data, hyper)

    index = np.arange(N_PARAMS)
    starts = ([np.where((index >= 2) & (index < 10), s, base)[free] for s in (np.log(3e-3), np.log(3e-2))]
              if start is None else [np.clip(start, *np.array(BOUNDS).T)[free]])
    best = min((minimize(f, z0, method="L-BFGS-B", bounds=[BOUNDS[i] for i in free]) for z0 in starts),
               key=lambda r: r.fun)
    x = base.copy()
    x[free] = best.x
    return x


def with_amplitude(prior: dsc.DiscrepancyPrior, hyper: tuple | None) -> dsc.DiscrepancyPrior:
    """``prior`` with the amplitude's hyperparameters ``hyper`` = (κ per segment, s, ν); none: one
    amplitude for every trial."""
    if hyper is None:
        return replace(prior, amplitude_sd=0.0)
    kappa, s, nu = hyper
    return replace(prior, mismatch_ratio=tuple(map(float, kappa)), amplitude_sd=float(s), amplitude_nu=float(nu))


#: The grid of the spread s the hyperprior's posterior is evaluated on, and the SD of its
#: half-normal hyperprior.
SPREAD_GRID = np.linspace(0.0, 1.5, 31)
SPREAD_PRIOR_SD = 1.0


def _evidence(data: list[Linearised], prior: dsc.DiscrepancyPrior) -> list[MismatchEvidence]:
    """Per two-posture case, what its postures' mismatch says of its amplitudes under ``prior``: the
    sampler's own evidence (:func:`probskin.inference.amplitude.mismatch_evidence`)."""
    out = [mismatch_evidence(prior, d.calibrations) for d in data if d.n_postures == 2]
    return [e for e in out if e.n_pairs]


def _mismatch_nll(log_kappa: np.ndarray, s: float, evidence: list[MismatchEvidence], nu: float) -> float:
    """Minus the marginal log-likelihood of the mismatches (:func:`_evidence`) at mismatch ratio
    exp(``log_kappa``), log a integrated over the amplitude's hyperprior (Student-t, scale s, ν
    degrees of freedom) on the grid :data:`probskin.inference.amplitude.LOG_GRID`, as the sampler
    evaluates it."""
    log_prior = log_hyperprior(LOG_GRID, s, nu)
    kappa = np.exp(log_kappa)
    return -float(sum(logsumexp(e.log_likelihood(kappa, LOG_GRID) + log_prior, axis=1).sum() for e in evidence))


def log_hyperprior(grid: np.ndarray, s: float, nu: float) -> np.ndarray:
    """The amplitude's hyperprior on ``grid`` (nodes of log a): Student-t with scale ``s`` and ``nu``
    degrees of freedom, normalised over the grid; ``s`` 0 puts all of it at log a = 0."""
    if s == 0:
        return np.where(grid == 0.0, 0.0, -np.inf)
    log_prior = student_t.logpdf(grid / s, nu)
    return log_prior - logsumexp(log_prior)


def mismatch_hyper(data: list[Linearised], prior: dsc.DiscrepancyPrior) -> tuple[np.ndarray, float]:
    """The amplitude's hyperparameters from the calibration mismatches of ``data`` against ``prior``:
    the spread s as the posterior median under a half-normal(:data:`SPREAD_PRIOR_SD`) hyperprior
    (profile likelihood over :data:`SPREAD_GRID`), κ per segment by maximum likelihood at it; the
    amplitude's degrees of freedom are the prior's."""
    evidence = _evidence(data, prior)
    fits = [minimize(_mismatch_nll, np.zeros(2), args=(s, evidence, prior.amplitude_nu), method="Nelder-Mead",
                     options=dict(xatol=1e-4, fatol=1e-6)) for s in SPREAD_GRID]
    log_post = np.array([-f.fun for f in fits]) - 0.5 * (SPREAD_GRID / SPREAD_PRIOR_SD) ** 2
    w = np.exp(log_post - log_post.max())
    i = int(np.searchsorted(np.cumsum(w) / w.sum(), 0.5))
    return np.exp(fits[i].x), float(SPREAD_GRID[i])


def mismatch_ratio(data: list[Linearised], prior: dsc.DiscrepancyPrior, s: float) -> np.ndarray:
    """κ per segment by maximum likelihood of the mismatches of ``data`` against ``prior``, s fixed."""
    return np.exp(minimize(_mismatch_nll, np.zeros(2), args=(s, _evidence(data, prior), prior.amplitude_nu),
                           method="Nelder-Mead", options=dict(xatol=1e-4, fatol=1e-6)).x)


_FITS: dict = {}


def fit_learned(data: list[Linearised], nu: float = dsc.AMPLITUDE_NU) -> tuple[dsc.DiscrepancyPrior, np.ndarray]:
    """The uncalibrated prior learned from ``data`` (module docstring, steps 1 to 3), the amplitude's
    hyperprior with ``nu`` degrees of freedom, cached by the cases it is learned from: the prior
    with the amplitude's hyperparameters, and the log parameters."""
    key = (frozenset((d.case.name, d.n_postures) for d in data), nu)
    if key not in _FITS:
        x = fit_prior(data)
        kappa, s = mismatch_hyper(data, replace(prior_from(x), amplitude_nu=nu))
        x = fit_prior(data, hyper=(kappa, s, nu), start=x)
        kappa, s = mismatch_hyper(data, replace(prior_from(x), amplitude_nu=nu))
        _FITS[key] = (with_amplitude(prior_from(x, dsc.DiscrepancyPrior()), (kappa, s, nu)), x)
    return _FITS[key]


def calibrated(prior: dsc.DiscrepancyPrior, gamma: np.ndarray, data: list[Linearised] | None = None) -> dsc.DiscrepancyPrior:
    """``prior`` with its rotation SDs about each segment axis (x, y, z) scaled by ``gamma`` and its
    translation SDs by ``gamma[2]`` (both the knee-driven rates and the floors); with ``data``, the
    mismatch ratio re-estimated against the scaled rates (the spread kept)."""
    g = np.asarray(gamma, float)
    out = replace(prior, rotation_rate=_tuples(np.asarray(prior.rotation_rate) * g[None, None, :]),
                  floor_rotation=_tuples(np.asarray(prior.floor_rotation) * g[None, :]),
                  translation_rate=_tuples(np.asarray(prior.translation_rate) * g[2]),
                  floor_translation=_tuples(np.asarray(prior.floor_translation) * g[2]))
    if data is not None and prior.amplitude_sd > 0:
        out = replace(out, mismatch_ratio=tuple(map(float, mismatch_ratio(data, out, prior.amplitude_sd))))
    return out


def calibrate_across_labs(data: list[Linearised], nu: float = dsc.AMPLITUDE_NU) -> np.ndarray:
    """Per-axis factors (x, y, z), at least 1, that make bands fitted *without* a lab cover that lab
    as stated: each lab of ``data`` in turn is left out of the fit, and one set of factors brings
    the left-out labs' two-posture coverage, on average over all of them, closest to 90 % angle by
    angle (rotation about x moves adduction most, about y internal rotation, about z flexion). A
    new lab is what the defaults meet, so that is the error they are calibrated for (lab-to-lab
    differences included), not the fit's error on the labs it saw. It never narrows the bands: that
    would trust the few labs the fit has seen more than their likelihood does."""
    labs = sorted({d.case.lab for d in data})
    held = []
    for lab in labs:
        train = [d for d in data if d.case.lab != lab]
        held.append((fit_learned(train, nu)[0], train, [d for d in data if d.case.lab == lab and d.n_postures == 2]))

    def loss(log_g):
        g = np.exp(np.maximum(log_g, 0.0))
        cover = []
        for prior, train, test in held:
            p = calibrated(prior, g, train)
            cover += [coverage(d, p) for d in test]
        return float(np.sum((np.mean(cover, axis=0)[[1, 2, 0]] - CI) ** 2))

    start = np.zeros(3)
    simplex = np.vstack([start] + [start + 0.4 * e for e in np.eye(3)])  # coverage is a step function:
    res = minimize(loss, start, method="Nelder-Mead",                   # start with wide steps
                   options=dict(initial_simplex=simplex, xatol=1e-3, fatol=1e-6))
    return np.exp(np.maximum(res.x, 0.0))


def learn(data: list[Linearised], nu: float = dsc.AMPLITUDE_NU) -> tuple[dsc.DiscrepancyPrior, np.ndarray, np.ndarray]:
    """The artefact prior learned from ``data``: :func:`fit_learned` on all of it, then the per-axis
    calibration across its labs (:func:`calibrate_across_labs`), the mismatch ratio re-estimated.

    Returns the prior (the literature's landmark SDs and the default landmark posterior), the
    fitted log parameters and the calibration factors."""
    prior, x = fit_learned(data, nu)
    gamma = calibrate_across_labs(data, nu)
    return calibrated(prior, gamma, data), x, gamma


def coupling_prior(all_cases) -> dict[str, tuple[float, float]]:
    """The knee's own coupling to flexion, from the bone truth of ``all_cases``: mean and SD over
    the trials of the straight-line slope of adduction and of internal rotation against flexion."""
    slopes = {name: [] for name in dsc.COUPLING_PRIOR}
    for c in all_cases:
        truth = c.truth()[c.scored]
        for name in slopes:
            i = cv.ANGLE_NAMES.index(name)
            slopes[name].append(float(flexion_slopes(truth[:, 0], truth[:, i])))
    return {name: (float(np.mean(v)), float(np.std(v, ddof=1))) for name, v in slopes.items()}


def axis_prior(all_cases, skin_axes: dict) -> tuple[dict[str, tuple[float, float]], float, str]:
    """The functional axis's angles in the anatomical frames, from the bone truth of ``all_cases``.

    The spread between knees comes from the cases whose sample gives landmarks of its own (the
    others' landmarks are placed on the bone frames' axes: their angles are the labs' frame
    conventions, not anatomy): each knee (subject) its mean over its trials whose bone-truth axis
    is a hinge (:data:`~probskin.inference.landmarks.AXIS_MAX_HINGE_RATIO`), the SD over knees
    inflated as a predictive for a new one (× √(1 + 1/n)). The skin markers' error is the RMS over
    every case that passes the hinge rule of its skin-marker axis minus its bone axis
    (``skin_axes``: case name -> the four angles of the MAP's functional axis, or None where it
    does not count). The two add in quadrature; the Student-t's degrees of freedom are knees − 1.
    With fewer than two knees there is no spread to learn: the SD is then π (no evidence).

    Returns
    -------
    prior : dict
        By :data:`~probskin.inference.landmarks.AXIS_KEYS`: (mean, SD), rad.
    nu : float
    note : str
    """
    from probskin.inference.landmarks import AXIS_MAX_HINGE_RATIO

    knees, noise = {}, []
    for c in all_cases:
        R_th, R_sh = c.sample.truth_frames(c.placed)
        axis = FunctionalAxis.from_poses(R_th[c.scored], R_sh[c.scored])
        bone = np.concatenate([axis_angles(axis.direction_thigh), axis_angles(axis.direction_shank)])
        if c.sample.has_landmarks and axis.hinge_ratio <= AXIS_MAX_HINGE_RATIO:
            knees.setdefault((c.lab, c.sample.info.get("subject.ref_code", c.name)), []).append(bone)
        if skin_axes.get(c.name) is not None:
            noise.append(skin_axes[c.name] - bone)
    per_knee = np.array([np.mean(v, axis=0) for v in knees.values()])
    noise_sd = np.sqrt(np.mean(np.square(noise), axis=0)) if noise else np.zeros(4)
    n = len(per_knee)
    if n < 2:
        return ({k: (0.0, float(np.pi)) for k in AXIS_KEYS}, 1.0,
                f"{n} knee with landmarks of its own: no spread between knees to learn, the axis is no evidence")
    spread = per_knee.std(axis=0, ddof=1) * np.sqrt(1 + 1 / n)
    sd = np.sqrt(spread**2 + noise_sd**2)
    mean = per_knee.mean(axis=0)
    return ({k: (float(m), float(s)) for k, m, s in zip(AXIS_KEYS, mean, sd)}, float(n - 1),
            f"{n} knees with landmarks of their own, {len(noise)} trials' skin-marker axes")


def describe(x: np.ndarray, gamma: np.ndarray, prior: dsc.DiscrepancyPrior) -> str:
    v = np.exp(x)
    return (f"maximum likelihood: scale {v[0]:.2f} × literature rates (× {v[10]:.2f} about y, × {v[11]:.2f} about z "
            f"and in translation), flexion length scale {v[12]:.2f} rad, lag {v[1] * 1000:.0f} ms, rotation floor "
            f"thigh {fmt(np.rad2deg(v[2:5]), '{:.2f}')} shank {fmt(np.rad2deg(v[5:8]), '{:.2f}')} deg (x / y / z), "
            f"translation floor thigh {v[8] * 1000:.1f} shank {v[9] * 1000:.1f} mm; calibrated × "
            f"{fmt(gamma)} about x / y / z; amplitude spread s {prior.amplitude_sd:.2f}, mismatch ratio "
            f"{fmt(prior.mismatch_ratio)} (thigh / shank)")


def prior_line(p: dsc.DiscrepancyPrior) -> str:
    """The learned prior as the constants of :mod:`probskin.inference.discrepancy` take it."""
    rate = np.asarray(p.rotation_rate) / np.asarray(dsc.LITERATURE_ROTATION_RATE)
    return (f"rotation rate / literature per axis x, y, z: {fmt(rate[0, 0], '{:.3f}')}; translation rate / literature "
            f"{np.asarray(p.translation_rate)[0, 0] / np.asarray(dsc.LITERATURE_TRANSLATION_RATE)[0, 0]:.3f}; lag "
            f"{p.lag_s:.4f} s; LENGTH_SCALE {p.length_scale[0]:.3f}, {p.length_scale[1]:g} rad; "
            f"FLOOR_ROTATION {np.round(np.asarray(p.floor_rotation), 5).tolist()} rad; "
            f"FLOOR_TRANSLATION {np.round(np.asarray(p.floor_translation), 5).tolist()} m; "
            f"AMPLITUDE_SD {p.amplitude_sd:.3f}; MISMATCH_RATIO {tuple(round(v, 3) for v in p.mismatch_ratio)}")


def variants(data: list[Linearised], labs: list[str], learned: dict | None = None) -> None:
    """Leave-one-lab-out of the linearised bands for variants of the amplitude model, two postures.

    ``learned`` maps a left-out lab to the prior :func:`learn` gave without it at the default
    hyperprior (section 3's), which the variants with that hyperprior reuse instead of refitting."""
    learned = dict(learned or {})

    def fitted(lab: str, nu: float) -> dsc.DiscrepancyPrior:
        if nu == dsc.AMPLITUDE_NU and lab in learned:
            return learned[lab]
        prior = learn([d for d in data if d.case.lab != lab], nu)[0]
        if nu == dsc.AMPLITUDE_NU:
            learned[lab] = prior
        return prior

    print("\n## 6. Variants of the artefact's amplitude (leave one lab out, linearised bands, two postures)\n")
    print("| variant | coverage | lowest | mean width (deg) | widest trial, width / RMSE |")
    print("|---|---|---|---|---|")
    options = {"one amplitude for every trial (s = 0)": (lambda p: replace(p, amplitude_sd=0.0), False, dsc.AMPLITUDE_NU),
               "the hyperprior alone (no evidence)": (lambda p: p, True, dsc.AMPLITUDE_NU),
               "the amplitude given the postures' mismatch, Gaussian hyperprior": (lambda p: p, False, np.inf),
               "the amplitude given the postures' mismatch, Student-t hyperprior (adopted)": (
                   lambda p: p, False, dsc.AMPLITUDE_NU)}
    for name, (change, blind, nu) in options.items():
        rows = []
        for lab in labs:
            prior = change(fitted(lab, nu))
            for d in data:
                if d.case.lab == lab and d.n_postures == 2:
                    d = replace(d, calibrations=d.calibrations[:1]) if blind else d  # one posture: no mismatch
                    rows.append((coverage(d, prior), np.rad2deg(band_width(d, prior)).mean(0),
                                 np.rad2deg(rms(d.err))))
        cov, width, err = (np.array([r[i] for r in rows]) for i in range(3))
        print(f"| {name} | {fmt(cov.mean(0))} | {fmt(cov.min(0))} | {fmt(width.mean(0), '{:.1f}')} | "
              f"{fmt((width / err).max(0), '{:.1f}')} |", flush=True)


def rms(e: np.ndarray, axis=0) -> np.ndarray:
    return np.sqrt(np.nanmean(np.square(e), axis=axis))
