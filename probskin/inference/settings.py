"""How to sample: :class:`SamplerSettings`, checked when made, and the chain options they give."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.inference.discrepancy import DiscrepancyPrior
from probskin.inference.ensemble import walker_count

#: Draws kept per frame (over all walkers): a 90 % band's end from 500 nearly independent
#: draws has a Monte Carlo SD of about 0.01 posterior SDs (docs/uncertainty.md).
DEFAULT_DRAWS = 500
#: Default prior width of λ about λ(δ(R)); see docs/uncertainty.md.
DEFAULT_TAU = 0.07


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
    draws : int
        Draws kept per frame (over all walkers, rounded up to a whole number per walker):
        what the bands, the stored posterior and leave-one-out use.
    target_ess_bulk, target_ess_tail : float
        Sampling of a block stops once every frame's knee angles reach this bulk and tail
        effective sample size, with R-hat below 1.05, on the kept draws.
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
    draws: int = DEFAULT_DRAWS
    target_ess_bulk: float = 400.0
    target_ess_tail: float = 200.0
    max_steps: int = 6000
    seed: int = 0
    jobs: int = 1
    frames_per_block: int = 50
    discrepancy: DiscrepancyPrior | None = DiscrepancyPrior()

    def __post_init__(self):
        """Refuse settings the sampler cannot use, before any work (``ValueError`` naming the option)."""
        _check_settings(self)

    def to_dict(self) -> dict:
        """JSON-ready record of the settings."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "discrepancy"}
        out["discrepancy"] = None if self.discrepancy is None else self.discrepancy.to_dict()
        return out


#: Fewest walkers per frame: the DE move draws two walkers from the other half of the ensemble.
MIN_WALKERS = 4
#: Fewest kept draws per frame: R-hat and ESS need at least 4 per split chain.
MIN_DRAWS = 100


def chain_options(settings: SamplerSettings, d: int) -> dict:
    """The :func:`~probskin.inference.ensemble.sample_frames` options of ``settings`` for a
    posterior of dimension ``d``."""
    walkers = walker_count(d, settings.n_walkers)
    return dict(n_walkers=walkers, draws=-(-settings.draws // walkers), target_ess_bulk=settings.target_ess_bulk,
                target_ess_tail=settings.target_ess_tail, max_steps=settings.max_steps)


def _check_settings(s: SamplerSettings) -> None:
    def number(name, flag, value, advice):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not np.isfinite(value) or not value > 0:
            raise ValueError(f"Expected {name} ({flag}) to be a finite number above 0, got {value!r}; {advice}.")

    def integer(name, flag, value, low):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"Expected {name} ({flag}) to be a whole number of at least {low}, got {value!r}.")

    number("tau", "--tau", s.tau, "give the prior width of λ, e.g. 0.07")
    if s.likelihood not in ("gaussian", "student_t"):
        raise ValueError(f"Expected likelihood (--likelihood) 'gaussian' or 'student_t', got {s.likelihood!r}.")
    number("nu", "--nu", s.nu, "give the Student-t degrees of freedom, e.g. 4")
    if s.n_walkers is not None:
        integer("n_walkers", "sampler.n_walkers", s.n_walkers, MIN_WALKERS)
    number("target_ess_bulk", "sampler.target_ess_bulk", s.target_ess_bulk, "give e.g. 400")
    number("target_ess_tail", "sampler.target_ess_tail", s.target_ess_tail, "give e.g. 200")
    integer("draws", "--draws", s.draws, MIN_DRAWS)
    integer("max_steps", "sampler.max_steps", s.max_steps, 1)
    integer("frames_per_block", "frames_per_block", s.frames_per_block, 1)
    integer("seed", "--seed", s.seed, 0)
    integer("jobs", "--jobs", s.jobs, 1)


def check_settings(settings) -> None:
    """Refuse, in one sentence, settings that are not a :class:`SamplerSettings` (a dict of them, say)."""
    if not isinstance(settings, SamplerSettings):
        raise ValueError(f"Expected settings as a SamplerSettings, got a {type(settings).__name__}; pass "
                         "SamplerSettings(...) with the settings as keywords, e.g. SamplerSettings(seed=1).")
