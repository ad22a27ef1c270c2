"""Posterior sampling of per-frame poses and interpolation weights, with knee-angle bands.

:func:`sample` runs the deterministic estimator (the seed method with two or four postures,
Lu's model with one), builds each frame's log posterior (:mod:`.posterior`), finds its MAP
and Laplace approximation, and samples all frames with one emcee ``EnsembleSampler`` per
block of frames (:mod:`.ensemble`, moves in :mod:`.moves`). Blocks are independent and seeded
from one ``numpy.random.SeedSequence``, so the result does not depend on ``jobs``.

References
----------
Foreman-Mackey D et al. (2013). emcee: the MCMC hammer. PASP 125:306-312.
Vehtari A, Gelman A, Simpson D, Carpenter B, Bürkner PC (2021). Rank-normalization,
folding, and localization: an improved R-hat. Bayesian Analysis 16:667-718.
"""

from __future__ import annotations

import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from probskin.calibration import Calibration
from probskin.estimation import estimate
from probskin.inference.discrepancy import DiscrepancyPrior, centred, draw_perturbations, perturbed_angles
from probskin.inference.ensemble import SamplingWarning, sample_frames
from probskin.inference.posterior import build_posterior, knee_centre_sensitivity, noise_sigma
from probskin.io.markers import MarkerTrial
from probskin.shapes import ShapeModel

#: Draws kept per walker after convergence (evenly thinned).
MAX_DRAWS = 100
#: Default prior width of λ about λ(δ(R)); see docs/uncertainty.md.
DEFAULT_TAU = 0.07
#: Stream of ``numpy.random.SeedSequence([seed, DISCREPANCY_STREAM])`` that draws the shape
#: discrepancy and landmark error: the same draws for every block, so a draw index carries one
#: discrepancy function and one set of landmark offsets across the whole trial.
DISCREPANCY_STREAM = 7919

__all__ = ["SamplerSettings", "DiscrepancyPrior", "sample", "SamplingWarning", "DEFAULT_TAU"]


@dataclass(frozen=True)
class SamplerSettings:
    """How to sample.

    Attributes
    ----------
    tau : float
        Prior standard deviation of λ about λ(δ(R)); τ → 0 is the seed's deterministic model.
    likelihood : {"gaussian", "student_t"}
    nu : float
        Student-t degrees of freedom.
    n_walkers : int or None
        Walkers per frame (default from the dimension).
    min_tau_multiple : float
        Chains at least this many autocorrelation times long.
    max_steps : int
        Cap on production steps per block.
    seed : int
    jobs : int
        Processes for the blocks of frames.
    frames_per_block : int
        Frames per independent sampler: bounds memory and is the unit of parallel work. The
        result depends on it (each block has its own seed), not on ``jobs``.
    discrepancy : DiscrepancyPrior or None
        What the markers cannot see, added to the bands (:mod:`.discrepancy`); None gives
        bands of the marker model alone (conditional on the shape model and the landmarks).
    """

    tau: float = DEFAULT_TAU
    likelihood: str = "gaussian"
    nu: float = 4.0
    n_walkers: int | None = None
    min_tau_multiple: float = 50.0
    max_steps: int = 6000
    seed: int = 0
    jobs: int = 1
    frames_per_block: int = 100
    discrepancy: DiscrepancyPrior | None = DiscrepancyPrior()

    def to_dict(self) -> dict:
        """JSON-ready record of the settings."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "discrepancy"}
        out["discrepancy"] = None if self.discrepancy is None else self.discrepancy.to_dict()
        return out


def _sample_block(task):
    posterior_args, seed, settings, context = task
    post = build_posterior(**posterior_args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SamplingWarning)
        chains = sample_frames(
            post.log_prob, post.center, post.chol, seed=seed, n_walkers=settings.n_walkers,
            min_tau_multiple=settings.min_tau_multiple, max_steps=settings.max_steps,
        )
    keep = np.unique(np.linspace(0, chains.samples.shape[1] - 1, min(MAX_DRAWS, chains.samples.shape[1])).astype(int))
    samples = chains.samples[:, keep]
    derived = post.evaluate(samples, outputs=("logp", "loglik", "angles", "lam"))
    total = derived["angles"]
    sensitivity = np.full((post.n_frames, 3, 3), np.nan)
    if settings.discrepancy is not None:
        shape = posterior_args["shape"]
        sensitivity = knee_centre_sensitivity(post, shape, settings.tau, settings.nu)
        rng = np.random.default_rng(np.random.SeedSequence([settings.seed, DISCREPANCY_STREAM]))
        w, d, n, _ = total.shape
        map_angles = posterior_args["estimate"].angles
        draws = draw_perturbations(settings.discrepancy, shape, context["calibrations"], map_angles,
                                   context["angle_rate"], w * d, rng)
        flat = total.reshape(w * d, n, 3)
        total = centred(flat, perturbed_angles(flat, map_angles, sensitivity, shape, context["calibrations"],
                                               draws)).reshape(w, d, n, 3)
    return {
        "samples": samples,
        "lp": derived["logp"],
        "loglik": derived["loglik"],
        "angles": total,
        "angles_markers": derived["angles"],
        "sensitivity": sensitivity,
        "lam": derived["lam"],
        "tau": chains.tau,
        "acceptance": chains.acceptance,
        "reached": chains.reached,
        "n_steps": chains.n_steps,
        "thin": chains.thin * (keep[1] - keep[0] if keep.size > 1 else 1),
        "center": post.center,
        "chol": post.chol,
        "pf": post.pf,
        "warnings": [str(w.message) for w in caught],
    }


def sample(
    trial: MarkerTrial,
    calibrations: Sequence[Calibration],
    settings: SamplerSettings = SamplerSettings(),
    ci: float = 0.9,
    delta: str | None = None,
    progress: bool = False,
):
    """Posterior of every frame's knee angles.

    Parameters
    ----------
    trial : MarkerTrial
    calibrations : sequence of Calibration
        One (rigid shape: a posterior for Lu's model), two (linear) or four (bilinear).
    settings : SamplerSettings
    ci : float
        Credible mass of the reported bands, in (0, 1).
    delta : str, optional
        Driving angle of a two-posture model.
    progress : bool
        A progress bar over blocks of frames.

    Returns
    -------
    probskin.inference.result.PosteriorResult
    """
    from probskin.inference.result import assemble

    if not 0.0 < ci < 1.0:
        raise ValueError(f"Expected a credible mass --ci strictly between 0 and 1, got {ci}.")
    calibrations = list(calibrations)
    if len(calibrations) not in (1, 2, 4):
        raise ValueError(
            f"Expected one, two or four calibrations, got {len(calibrations)}; "
            "name one posture, two (A,B) or four (A,B,C,D) with --calibrations."
        )
    method = "lu" if len(calibrations) == 1 else "proposed"
    map_result = estimate(trial, calibrations, method=method, delta=delta)
    shape = ShapeModel.from_calibrations(calibrations, delta=delta)
    sigma = noise_sigma(map_result, calibrations)
    observed = trial.select([*shape.labels["thigh"], *shape.labels["shank"]])
    ok_idx = np.flatnonzero(map_result.ok)
    by_name = {cal.name: cal for cal in calibrations}
    ordered = [by_name[name] for name in shape.calibration_names]
    angle_rate = _angle_rate(map_result.angles, trial.time_s)
    size = settings.frames_per_block
    blocks = [ok_idx[i : i + size] for i in range(0, ok_idx.size, size)]
    seeds = np.random.SeedSequence(settings.seed).generate_state(max(len(blocks), 1))
    tasks = []
    for block, seed in zip(blocks, seeds):
        mask = np.zeros(trial.n_frames, bool)
        mask[block] = True
        sub = map_result.select(mask)
        tasks.append((
            dict(estimate=sub, observed=observed[mask], shape=shape, sigma=sigma, tau=settings.tau,
                 likelihood=settings.likelihood, nu=settings.nu),
            int(seed), settings, dict(calibrations=ordered, angle_rate=angle_rate[mask]),
        ))
    if settings.jobs > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(min(settings.jobs, len(tasks))) as pool:
            it = pool.map(_sample_block, tasks)
            parts = list(_progress(it, len(tasks), progress))
    else:
        parts = list(_progress(map(_sample_block, tasks), len(tasks), progress))
    for part in parts:
        for message in part["warnings"]:
            warnings.warn(message, SamplingWarning, stacklevel=2)
    return assemble(trial, map_result, shape, sigma, settings, ci, blocks, parts, observed, ordered)


def _angle_rate(angles: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Time derivative of the knee angles (n, 3) rad -> rad/s; zero where a neighbour is missing."""
    if angles.shape[0] < 2:
        return np.zeros_like(angles)
    with np.errstate(invalid="ignore"):
        rate = np.gradient(angles, time_s, axis=0)
    return np.nan_to_num(rate, nan=0.0)


def _progress(iterable, total, enabled):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc="sampling", unit="block")
