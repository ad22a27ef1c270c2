"""How to sample: :class:`SamplerSettings`, checked when made, and the chain options they give."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from probskin.errors import InputError
from probskin.inference.discrepancy.prior import DiscrepancyPrior
from probskin.inference.ensemble import walker_count

#: Draws kept per frame (over all walkers): a 90 % band's edge from 200 independent draws (the
#: tail ESS asked of 500) has a Monte Carlo SE of about 0.15 posterior SDs (:func:`monte_carlo`).
DEFAULT_DRAWS = 500
#: Default prior width of λ about λ(δ(R)); see docs/uncertainty.md.
DEFAULT_TAU = 0.07


@dataclass(frozen=True)
class SamplerSettings:
    """How to sample: the prior of λ, the noise model, the draws and the sampler's limits.

    Every value is checked when the settings are made (one sentence naming the parameter).

    Attributes
    ----------
    tau : float
        Prior standard deviation of λ about λ(δ(R)); τ → 0 is the seed's deterministic model.
    likelihood : {"gaussian", "student_t"}
        The markers' noise model: Gaussian, or Student's t, whose heavier tails weigh a
        marker far off its fit less.
    nu : float
        Student-t degrees of freedom (used with ``likelihood="student_t"``).
    n_walkers : int or None
        Walkers per frame (default from the dimension).
    draws : int
        Draws kept per frame (over all walkers, rounded up to a whole number per walker):
        what the bands, the stored posterior and leave-one-out use.
    target_ess_bulk, target_ess_tail : float
        Sampling of a block stops once every frame's knee angles reach this bulk and tail
        effective sample size, with R-hat below 1.05, on the kept draws; fewer draws than
        these can give lower them (:func:`ess_targets`), and the diagnostics state the band
        edges' Monte Carlo error (:func:`monte_carlo`).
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
#: Largest seed (it is written to JSON and read back as a 64-bit integer).
MAX_SEED = 2**63 - 1


#: Bulk and tail ESS asked of each kept draw when the targets are more than the draws can give:
#: the defaults' 400 and 200 of 500 draws. Kept draws are spaced evenly over a frame's run, so
#: they reach these once the run is a few autocorrelation times per draw long.
ESS_PER_DRAW = (0.8, 0.4)
#: The 90 % band's edges are the 5 % and 95 % quantiles: their Monte Carlo SE is
#: sqrt(p (1 − p) / ESS) / φ(z_p) posterior SDs for a Gaussian posterior, this over √ESS.
BAND_EDGE_SE = float(np.sqrt(0.05 * 0.95) / (np.exp(-0.5 * 1.6448536269514722 ** 2) / np.sqrt(2 * np.pi)))


def dimension(n_postures: int) -> int:
    """The posterior's dimension for a shape model of ``n_postures`` (1, 2 or 4): 9, 10 or 11."""
    return 9 + {1: 0, 2: 1}.get(int(n_postures), 2)


def kept_draws(settings: SamplerSettings, d: int) -> int:
    """Draws kept per frame: ``settings.draws`` rounded up to a whole number per walker."""
    walkers = walker_count(d, settings.n_walkers)
    return walkers * -(-int(settings.draws) // walkers)


def ess_targets(settings: SamplerSettings, d: int) -> tuple[float, float]:
    """The bulk and tail ESS each frame is sampled to: the settings' targets, lowered to
    :data:`ESS_PER_DRAW` of the kept draws when those cannot reach them (fewer draws must never
    mean a longer run: below the target every frame would run to its step cap)."""
    n = kept_draws(settings, d)
    return (min(float(settings.target_ess_bulk), ESS_PER_DRAW[0] * n),
            min(float(settings.target_ess_tail), ESS_PER_DRAW[1] * n))


def monte_carlo(settings: SamplerSettings, d: int, tail_ess=None, band_width_deg=None) -> dict:
    """How much of a band edge is Monte Carlo error: the diagnostics' ``monte_carlo`` record.

    Parameters
    ----------
    settings : SamplerSettings
    d : int
        The posterior's dimension.
    tail_ess : array_like, shape (n_frames,), optional
        Each frame's smallest tail ESS (of the marker model's angles: a lower bound for the full
        band, whose other parts are independent draws).
    band_width_deg : array_like, shape (3,), optional
        The median width of each angle's band, for the error in degrees.

    Returns
    -------
    dict
        ``kept_draws``, ``target_ess_bulk``, ``target_ess_tail`` (:func:`ess_targets`),
        ``lowered`` (whether the draws lowered them), and with ``tail_ess`` its median over
        frames, ``band_edge_se_sd`` (:data:`BAND_EDGE_SE` over the root of that median, or of the
        kept draws if fewer: posterior SDs) and, with
        ``band_width_deg``, ``band_edge_se_deg`` (per angle, the band's SD taken as its width over
        2 × 1.645).
    """
    bulk, tail = ess_targets(settings, d)
    out = {"kept_draws": kept_draws(settings, d), "target_ess_bulk": bulk, "target_ess_tail": tail,
           "lowered": bool(bulk < settings.target_ess_bulk or tail < settings.target_ess_tail)}
    ess = np.asarray(tail_ess if tail_ess is not None else (), float)
    ess = ess[np.isfinite(ess)]
    if ess.size:
        out["median_tail_ess"] = float(np.median(ess))
        # an ESS above the draws (antithetic chains) is not trusted for the error: at most the draws
        out["band_edge_se_sd"] = BAND_EDGE_SE / float(np.sqrt(max(min(np.median(ess), out["kept_draws"]), 1.0)))
        if band_width_deg is not None:
            out["band_edge_se_deg"] = [float(w) / (2 * 1.6448536269514722) * out["band_edge_se_sd"]
                                       for w in band_width_deg]
    return out


def chain_options(settings: SamplerSettings, d: int) -> dict:
    """The :func:`~probskin.inference.ensemble.sample_frames` options of ``settings`` for a
    posterior of dimension ``d``: the ESS targets those of :func:`ess_targets`."""
    walkers = walker_count(d, settings.n_walkers)
    bulk, tail = ess_targets(settings, d)
    return dict(n_walkers=walkers, draws=-(-settings.draws // walkers), target_ess_bulk=bulk,
                target_ess_tail=tail, max_steps=settings.max_steps)


def _check_settings(s: SamplerSettings) -> None:
    from probskin.messages import short

    def number(name, value, advice):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not (isinstance(value, (int, np.integer)) or np.isfinite(value)) or not value > 0:
            raise InputError(f"Expected `{name}` to be a finite number above 0, got {short(value)}; {advice}.")

    def integer(name, value, low, high=None):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low \
                or (high is not None and value > high):
            within = f"of at most {short(high)}" if high is not None and value > high else f"of at least {low}"
            raise InputError(f"Expected `{name}` to be a whole number {within}, got {short(value)}.")

    number("tau", s.tau, "give the prior width of λ, e.g. 0.07")
    if s.likelihood not in ("gaussian", "student_t"):
        raise InputError(f"Expected `likelihood` 'gaussian' or 'student_t', got {s.likelihood!r}.")
    number("nu", s.nu, "give the Student-t degrees of freedom, e.g. 4")
    if s.n_walkers is not None:
        integer("n_walkers", s.n_walkers, MIN_WALKERS)
    number("target_ess_bulk", s.target_ess_bulk, "give e.g. 400")
    number("target_ess_tail", s.target_ess_tail, "give e.g. 200")
    integer("draws", s.draws, MIN_DRAWS)
    integer("max_steps", s.max_steps, 1)
    integer("frames_per_block", s.frames_per_block, 1)
    integer("seed", s.seed, 0, MAX_SEED)
    integer("jobs", s.jobs, 1)


def check_settings(settings) -> None:
    """Refuse, in one sentence, settings that are not a :class:`SamplerSettings` (a dict of them, say)."""
    if not isinstance(settings, SamplerSettings):
        raise InputError(f"Expected settings as a SamplerSettings, got a {type(settings).__name__}; pass "
                         "SamplerSettings(...) with the settings as keywords, e.g. SamplerSettings(seed=1).")


# --------------------------------------------------------------------------- memory
#: Bytes the sampler holds per kept draw per frame of a block at its peak (the stored chain,
#: its kept draws, their diagnostics and the band's perturbations), measured with a
#: two-posture model (d = 10) on a 50-frame block: 0.31 GB at 500 draws, 1.65 GB at 5,000,
#: 6.0 GB at 20,000 (about 6 kB per draw and frame); scaled by the dimension for other models.
BYTES_PER_DRAW_FRAME = 6_000
#: The same for a posterior held in memory (``compare``: every frame's draws of every
#: candidate, with the pointwise log-likelihood of each marker, until the comparison ends).
BYTES_PER_DRAW_FRAME_HELD = 1_000
#: What a sampling process needs besides the draws (libraries, the trial, the fit).
BASE_BYTES = 300 << 20


def available_memory() -> int:
    """Bytes this process may still use: the least of the system's available memory
    (``MemAvailable``), its cgroup's limit and its address-space limit."""
    import resource

    limits = []
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    if not limits:
        try:
            import os

            limits.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            limits.append(8 << 30)
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as fh:
            text = fh.read().strip()
        if text.isdigit():
            limits.append(int(text))
    except OSError:
        pass
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
        limits.append(soft)
    return min(limits)


def sampling_memory(settings: SamplerSettings, n_postures: int, n_frames: int, held: int = 0) -> int:
    """Bytes sampling a trial needs at its peak, about.

    Parameters
    ----------
    settings : SamplerSettings
    n_postures : int
        Calibrations of the shape model (1, 2 or 4): its dimension is 9, 10 or 11.
    n_frames : int
        Frames of the trial.
    held : int
        Posteriors held in memory at once (``compare``: the candidates); 0 when the draws
        stream to ``posterior.nc``.

    Returns
    -------
    int
        Every worker's block (:data:`BYTES_PER_DRAW_FRAME` per kept draw and frame, for the
        ``jobs`` blocks sampled at once), the posteriors held, and :data:`BASE_BYTES` per process.
    """
    d = dimension(n_postures)
    draws = kept_draws(settings, d)
    block = min(int(settings.frames_per_block), max(int(n_frames), 1))
    n_blocks = -(-max(int(n_frames), 1) // int(settings.frames_per_block))
    workers = min(int(settings.jobs), n_blocks)
    per_block = draws * block * BYTES_PER_DRAW_FRAME * d // 10
    return (workers * (per_block + BASE_BYTES) + held * draws * max(int(n_frames), 1) * BYTES_PER_DRAW_FRAME_HELD
            + BASE_BYTES)


def _gib(n: float) -> str:
    from probskin.messages import short_number

    gib = n / 2**30
    return f"{gib:.2g} GiB" if gib < 100 else f"{short_number(float(f'{gib:.2g}'))} GiB"


def check_memory(settings: SamplerSettings, n_postures: int, n_frames: int, held: int = 0,
                 available: int | None = None) -> None:
    """Refuse, before any work, settings whose draws would not fit in this machine's memory.

    Raises
    ------
    InputError
        ``Expected `draws` that fit in memory, got N, which needs about X GiB where this
        machine has Y GiB available; lower `draws` to at most M (…).``
    """
    from probskin.messages import short_number

    need = sampling_memory(settings, n_postures, n_frames, held)
    have = available_memory() if available is None else int(available)
    if need <= have:
        return
    fixed = sampling_memory(SamplerSettings(**{**_fields(settings), "draws": MIN_DRAWS}), n_postures, n_frames, held)
    per_draw = max((fixed - sampling_memory(SamplerSettings(**{**_fields(settings), "draws": MIN_DRAWS + 1000}),
                                            n_postures, n_frames, held)) / -1000, 1.0)
    most = int((have - fixed) / per_draw) + MIN_DRAWS
    workers = min(int(settings.jobs), -(-max(int(n_frames), 1) // int(settings.frames_per_block)))
    jobs = f" with {workers} blocks of frames sampled at once (`jobs`)" if workers > 1 else ""
    most = most - most % 100 if most > 1000 else most
    advice = (f"lower `draws` to at most {short_number(most)}{', or `jobs`' if workers > 1 else ''}"
              if most >= MIN_DRAWS else
              f"this machine cannot sample this trial even at {MIN_DRAWS} draws{jobs}; use one with more memory")
    raise InputError(
        f"Expected `draws` that fit in memory, got {short_number(settings.draws)}{jobs}, which needs about "
        f"{_gib(need)} where this machine has {_gib(have)} available; {advice}."
    )


def _fields(settings: SamplerSettings) -> dict:
    return {k: getattr(settings, k) for k in settings.__dataclass_fields__}
