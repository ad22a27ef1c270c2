"""A trial's posterior assembled from its sampled blocks: bands, simultaneous bands, diagnostics.

The result type, :class:`~probskin.results.sample.PosteriorResult` (its DataTree's groups,
variables and dimensions, and its folder), lives in :mod:`probskin.results.sample`, with its
``save`` and ``load``; it is re-exported here, as is :func:`load_posterior`.
"""

from __future__ import annotations

import numpy as np

from probskin import conventions as cv
from probskin.inference.checks import MAX_RHAT, MIN_ACCEPTANCE
from probskin.results.sample import PosteriorResult


def frame_summary(angles: np.ndarray, ci: float) -> dict[str, np.ndarray]:
    """Median, equal-tailed and highest-density bands of each frame's angle draws.

    Parameters
    ----------
    angles : ndarray, shape (chain, draw, n, 3)
    ci : float

    Returns
    -------
    dict
        ``median``, ``lower``, ``upper`` (equal-tailed, quantiles by linear interpolation),
        ``hdi_lower``, ``hdi_upper`` (the narrowest interval holding ⌊ci·N⌋ + 1 draws), each
        (n, 3) in the units of ``angles``; as ArviZ's ``eti`` and ``hdi``.
    """
    flat = np.sort(angles.reshape(-1, *angles.shape[2:]), axis=0)  # (N, n, 3)
    n_draws = flat.shape[0]
    edge = (1.0 - ci) / 2.0
    lower, median, upper = np.quantile(flat, [edge, 0.5, 1.0 - edge], axis=0)
    inc = min(int(np.floor(ci * n_draws)), n_draws - 1)
    widths = flat[inc:] - flat[: n_draws - inc]
    best = np.argmin(widths, axis=0)[None]
    return {"median": median, "lower": lower, "upper": upper,
            "hdi_lower": np.take_along_axis(flat, best, 0)[0], "hdi_upper": np.take_along_axis(flat, best + inc, 0)[0]}


def curve_parts(draws: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pieces of :func:`simultaneous_band` that blocks of frames can compute alone.

    Parameters
    ----------
    draws : ndarray, shape (chain, draw, n, 3)

    Returns
    -------
    median, sd : ndarray, shape (n, 3)
    largest : ndarray, shape (chain · draw, 3)
        Each draw's largest standardised distance from the median over the n frames
        (-inf with no frames); the trial's is the largest over its blocks.
    """
    flat = draws.reshape(draws.shape[0] * draws.shape[1], *draws.shape[2:])
    if flat.shape[1] == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.full((flat.shape[0], 3), -np.inf)
    median = np.median(flat, axis=0)
    sd = np.maximum(flat.std(axis=0), 1e-12)
    return median, sd, np.max(np.abs(flat - median) / sd, axis=1)


def assemble(trial, map_result, settings, ci, sigma, blocks, summaries, tree, calibrations,
             posterior_file=None, landmark_posterior=None, amplitude=None) -> PosteriorResult:
    """Collect the sampled blocks' summaries and the stored draws into a :class:`PosteriorResult`.

    Parameters
    ----------
    trial : MarkerTrial
    map_result : EstimateResult
    settings : SamplerSettings
    ci : float
    sigma : ndarray, shape (2,), m
    blocks : list of ndarray of int
        Frame indices of each block, in order.
    summaries : list of dict
        Per block, from the sampler: ``median`` … (n, 3) rad, ``ok`` and ``failed``
        (:func:`~.checks.frame_checks`), ``rhat``, ``ess_bulk``, ``ess_tail``, ``tau``, ``acceptance``,
        ``curve_median``, ``curve_sd``, ``curve_largest``
        (:func:`curve_parts` of the ok frames), ``part_sd`` (each part's SD per frame,
        :func:`probskin.inference.discrepancy.part_sds`; only ``markers`` without a
        discrepancy prior), ``n_steps``.
    tree : xarray.DataTree or None
        The stored draws (None when no frame was sampled).
    calibrations : sequence of Calibration
    posterior_file : path-like, optional
        The file ``tree`` was read from.
    landmark_posterior : LandmarkPosterior, optional
        The landmark offsets' posterior the bands used (its summary goes to the diagnostics).
    amplitude : AmplitudePosterior, optional
        The artefact's amplitude per segment the bands used (likewise).
    """
    from probskin.inference.checks import ess_thresholds
    from probskin.inference.discrepancy import band_statement, has_landmarks
    from probskin.inference.settings import dimension, monte_carlo
    from probskin.provenance import provenance
    from probskin.results.sample import diagnostics_group

    n = trial.n_frames
    nan3 = np.full((n, 3), np.nan)
    idx = np.concatenate(blocks) if blocks else np.zeros(0, int)
    frames = trial.frame_numbers[idx]
    result_kw = {k: nan3.copy() for k in ("median", "lower", "upper", "hdi_lower", "hdi_upper", "curve_lower",
                                           "curve_upper")}
    diagnostics = {"n_frames": int(n), "n_sampled": int(idx.size), "sigma_mm": (np.asarray(sigma) * 1000).tolist(),
                   "settings": settings.to_dict(), "ci": ci,
                   "band_includes": band_statement(settings.discrepancy, has_landmarks(calibrations)),
                   "thresholds": {"max_rhat": MAX_RHAT, **ess_thresholds(settings, dimension(len(calibrations))),
                                  "min_acceptance": MIN_ACCEPTANCE}}
    if landmark_posterior is not None:
        diagnostics["landmark_posterior"] = landmark_posterior.to_dict()
    if amplitude is not None:
        diagnostics["artefact_amplitude"] = amplitude.to_dict()
    frame_ok = np.zeros(n, bool)
    if idx.size:
        cat = lambda key: np.concatenate([b[key] for b in summaries])  # noqa: E731
        R, B, T, acc, ok = cat("rhat"), cat("ess_bulk"), cat("ess_tail"), cat("acceptance"), cat("ok")
        failed = [f for b in summaries for f in b["failed"]]
        okc = ok[:, None]
        for key in ("median", "lower", "upper", "hdi_lower", "hdi_upper"):
            result_kw[key][idx] = np.where(okc, cat(key), np.nan)
        largest = np.max(np.stack([b["curve_largest"] for b in summaries]), axis=0)  # (draws, 3)
        if ok.any():
            q = np.quantile(largest, ci, axis=0)
            med, sd = cat("curve_median"), cat("curve_sd")
            result_kw["curve_lower"][idx[ok]] = (med - q * sd)[ok]
            result_kw["curve_upper"][idx[ok]] = (med + q * sd)[ok]
        frame_ok[idx] = ok
        width = np.nanmedian(np.rad2deg(result_kw["upper"] - result_kw["lower"]), axis=0) if ok.any() else None
        diagnostics["monte_carlo"] = monte_carlo(settings, dimension(len(calibrations)), T.min(axis=1)[ok], width)
        parts = {part: np.rad2deg(np.concatenate([b["part_sd"][part] for b in summaries]))
                 for part in summaries[0]["part_sd"]}
        if ok.any():
            diagnostics["band_parts_sd_deg"] = {part: np.median(sd[ok], axis=0).tolist() for part, sd in parts.items()}
        diagnostics.update({
            "n_ok": int(ok.sum()),
            "failed_frames": failed,
            "n_steps_per_block": [int(b["n_steps"]) for b in summaries],
            "per_frame": {
                "frame": [int(f) for f in frames],
                **{f"rhat_{a}": R[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)},
                **{f"ess_bulk_{a}": B[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)},
                **{f"ess_tail_{a}": T[:, j].tolist() for j, a in enumerate(cv.ANGLE_NAMES)},
                "tau_steps": cat("tau").tolist(),
                "acceptance": acc.tolist(),
                **{f"band_sd_{part}_{a}": np.where(ok, sd[:, j], np.nan).tolist()
                   for part, sd in parts.items() for j, a in enumerate(cv.ANGLE_NAMES)},
            },
        })
    unsampled = [{"frame": int(f), "reasons": [f"not sampled: {s}"]}
                 for f, s in zip(trial.frame_numbers[~map_result.ok], map_result.status[~map_result.ok])]
    diagnostics["failed_frames"] = diagnostics.get("failed_frames", []) + unsampled
    diagnostics["n_failed"] = len(diagnostics["failed_frames"])
    diagnostics["notes"] = list(getattr(map_result, "notes", ()))
    if tree is not None and "per_frame" in diagnostics:  # the tree is the store's, fresh: made whole here
        tree["diagnostics"] = diagnostics_group(diagnostics["per_frame"])
    record = _merged_provenance(map_result.provenance, provenance(
        seed=settings.seed,
        options={"tau": settings.tau, "likelihood": settings.likelihood, "nu": settings.nu, "ci": ci}))
    return PosteriorResult(
        datatree=tree, frame_numbers=trial.frame_numbers, time_s=trial.time_s, map_angles=np.array(map_result.angles),
        ci=ci, frame_ok=frame_ok, diagnostics=diagnostics, provenance=record,
        posterior_file=None if posterior_file is None else str(posterior_file), **result_kw,
    )


def simultaneous_band(draws: np.ndarray, ci: float) -> tuple[np.ndarray, np.ndarray]:
    """A band that holds a whole curve with probability ``ci``: median ± q · SD per frame.

    q is the ``ci`` quantile, over draws, of each draw's largest standardised distance from
    the median across frames (Ruppert, Wand & Carroll 2003, sec. 6.5). The marker model's
    draws of different frames come from independent chains, so that part of a draw does not
    move as one curve and q is somewhat larger than a truly joint draw would give
    (conservative); the shape discrepancy and landmark error are shared by every frame of a
    draw. :func:`sample` computes it block by block (:func:`curve_parts`).

    Parameters
    ----------
    draws : ndarray, shape (chain, draw, n_frames, 3), rad
    ci : float

    Returns
    -------
    lower, upper : ndarray, shape (n_frames, 3), rad
    """
    if draws.shape[2] == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    median, sd, largest = curve_parts(draws)
    q = np.quantile(largest, ci, axis=0)  # (3,)
    return median - q * sd, median + q * sd


def _merged_provenance(estimate_provenance, sampling_provenance) -> dict:
    """The MAP's provenance (inputs and their hashes, estimator options) with the sampler's seed
    and options added: the sampler's own record has no inputs and must not replace them."""
    merged = dict(estimate_provenance)
    merged["versions"] = sampling_provenance["versions"]
    merged["seed"] = sampling_provenance["seed"]
    merged["options"] = {**dict(merged.get("options", {})), **sampling_provenance["options"]}
    return merged


def load_posterior(path) -> PosteriorResult:
    """Read back a saved posterior: :meth:`PosteriorResult.load <probskin.results.sample.PosteriorResult.load>`.

    Parameters
    ----------
    path : path-like
        The folder ``probskin sample`` (or :meth:`PosteriorResult.save`) wrote, or the
        ``posterior.nc`` inside it.

    Returns
    -------
    PosteriorResult
        As :func:`~probskin.inference.sample` returned it; ``datatree`` read lazily from
        ``posterior.nc`` (None when no frame was sampled). The draws alone, without the
        folder around them, are :func:`probskin.inference.store.open_datatree`.

    Raises
    ------
    InputError
        If ``path`` is not a path, names nothing, is a folder of an earlier layout, or is not
        a sample folder (or a file in one) whose files are complete.
    """
    return PosteriorResult.load(path)


__all__ = ["PosteriorResult", "assemble", "load_posterior", "simultaneous_band"]
