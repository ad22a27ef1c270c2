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

from probskin.inference.discrepancy.prior import DiscrepancyPrior
from probskin.inference.ensemble import SamplingWarning
from probskin.inference.sample import DISCREPANCY_STREAM, LANDMARK_STREAM, sample
from probskin.inference.settings import (
    DEFAULT_DRAWS,
    DEFAULT_TAU,
    MIN_DRAWS,
    MIN_WALKERS,
    SamplerSettings,
    chain_options,
    check_settings,
)

__all__ = ["SamplerSettings", "DiscrepancyPrior", "sample", "SamplingWarning", "DEFAULT_TAU"]
