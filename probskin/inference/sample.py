"""The sampler's orchestration: :func:`sample` and the per-block work it hands to the workers.

How the pieces fit is described in :mod:`probskin.inference`.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from probskin import conventions as cv
from probskin.calibration.static import Calibration
from probskin.errors import InputError
from probskin.estimation.estimate import calibration_list, estimate
from probskin.estimation.problem import N_POSE, reference_rotations
from probskin.inference.amplitude import amplitude_posterior
from probskin.inference.checks import ess_thresholds, frame_checks
from probskin.inference.discrepancy import (DiscrepancyPrior, draw_perturbations, has_landmarks, part_sds,
                                            perturbed_angles)
from probskin.inference.ensemble import SamplingWarning, sample_frames
from probskin.inference.evidence import angle_rate, session_evidence, trial_evidence
from probskin.inference.landmarks import landmark_posterior
from probskin.pool import held_interrupt, ordered_map
from probskin.inference.posterior import (build_posterior, knee_centre_sensitivity, model_constants, noise_sigma,
                                          prepare_model)
from probskin.inference.result import curve_parts, frame_summary
from probskin.inference.settings import SamplerSettings, chain_options, check_memory, check_settings
from probskin.inference.store import KEEPS, MARKERS_SUFFIX, SESSION_SUFFIX, FileStore, MemoryStore, StoreLayout
from probskin.readers.trial import MarkerTrial
from probskin.shapes import ShapeModel

#: Stream of ``numpy.random.SeedSequence([seed, DISCREPANCY_STREAM])`` that draws the shape
#: discrepancy and landmark error: the same draws for every block, so a draw index carries one
#: discrepancy function and one set of landmark offsets across the whole trial.
DISCREPANCY_STREAM = 7919
#: Stream of the landmark offsets' prior pool and their resampling (:func:`_landmark_offsets`).
LANDMARK_STREAM = 7927
#: Stream of the artefact amplitude's draws (:mod:`.amplitude`): one per posterior draw, the same
#: for every block.
AMPLITUDE_STREAM = 7937


def _sample_block(task):
    """Sample one block of frames; return what the store keeps and the frames' summaries."""
    posterior_args, seed, settings, context = task
    post = build_posterior(**posterior_args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SamplingWarning)
        chains = sample_frames(post.log_prob, post.center, post.chol, seed=seed, **chain_options(settings, post.d))
    samples = chains.samples
    keep = context["layout"].keep
    # the chains carry each kept draw's log density and knee angles, and λ is θ's last part;
    # only the pointwise log-likelihood needs the density evaluated again
    derived = {"logp": chains.log_prob, "angles": chains.aux, "lam": samples[..., N_POSE:]}
    if keep == "full":
        derived["loglik"] = post.evaluate(samples, outputs=("loglik",))["loglik"]
    total = derived["angles"]
    shape = posterior_args["shape"]
    map_angles = posterior_args["estimate"].angles
    sensitivity = np.full((post.n_frames, 3, 3), np.nan)
    if settings.discrepancy is not None:
        sensitivity = knee_centre_sensitivity(post, shape, settings.tau, settings.nu)
        w, d, n, _ = total.shape
        flat = total.reshape(w * d, n, 3)
        total, session, draws = _perturbed(settings.discrepancy, shape, context, map_angles, sensitivity, flat,
                                           settings.seed)
        total, session = total.reshape(w, d, n, 3), session.reshape(w, d, n, 3)
        parts = part_sds(flat, map_angles, sensitivity, shape, context["calibrations"], draws)
    else:
        session = total
        parts = {"markers": total.reshape(-1, *total.shape[2:]).std(axis=0)}
    summary = frame_summary(total, context["ci"])
    ok, failed = frame_checks(chains.rhat, chains.ess_bulk, chains.ess_tail, chains.acceptance, context["frames"],
                              **ess_thresholds(settings, post.d))
    curve_median, curve_sd, largest = curve_parts(total[:, :, ok])
    summary.update({
        "ok": ok, "failed": failed, "rhat": chains.rhat, "ess_bulk": chains.ess_bulk, "ess_tail": chains.ess_tail, "tau": chains.tau,
        "acceptance": chains.acceptance, "n_steps": int(chains.n_steps.max()),
        "curve_median": _on_frames(curve_median, ok), "curve_sd": _on_frames(curve_sd, ok),
        "curve_largest": largest, "warnings": [str(w.message) for w in caught],
        "part_sd": parts,
    })
    deg_total, deg_markers = np.rad2deg(total), np.rad2deg(derived["angles"])
    R_th, R_sh = reference_rotations(post.pf, post.layout)
    arrays = {("posterior", name): deg_total[..., i] for i, name in enumerate(cv.ANGLE_NAMES)}
    arrays.update({("posterior", f"{name}{MARKERS_SUFFIX}"): deg_markers[..., i]
                   for i, name in enumerate(cv.ANGLE_NAMES)})
    deg_session = np.rad2deg(session)
    arrays.update({("posterior", f"{name}{SESSION_SUFFIX}"): deg_session[..., i]
                   for i, name in enumerate(cv.ANGLE_NAMES)})
    if post.d > N_POSE:
        arrays[("posterior", "lambda")] = derived["lam"]
    if keep == "full":
        arrays.update({("posterior", "thigh_rotation"): samples[..., 0:3],
                       ("posterior", "thigh_translation"): samples[..., 3:6],
                       ("posterior", "shank_rotation"): samples[..., 6:9],
                       ("log_likelihood", "markers"): derived["loglik"]})
    arrays.update({
        ("sample_stats", "lp"): derived["logp"],
        ("observed_data", "markers"): posterior_args["observed"],
        ("constant_data", "R_map_thigh"): R_th,
        ("constant_data", "R_map_shank"): R_sh,
        ("constant_data", "map_angles"): np.rad2deg(map_angles),
        ("constant_data", "time"): context["time_s"],
        ("constant_data", "weights"): post.weights,
        ("constant_data", "knee_centre_sensitivity"): sensitivity,
    })
    return arrays, summary


def _perturbed(prior: DiscrepancyPrior, shape: ShapeModel, context: dict, map_angles: np.ndarray,
               sensitivity: np.ndarray, flat: np.ndarray, seed: int):
    """The marker model's draws ``flat`` (n_draws, n, 3) with what the markers cannot see added.

    The perturbations are zero-mean, but carried through the Grood & Suntay decomposition their
    effect on an angle drifts at second order (about σ²: a few tenths of a degree for one
    posture), with a sign that depends on whether the error is written on the bone's side or the
    cluster's, which nothing in the data can tell. So the effect is centred frame by frame on its
    median: the band widens without its median drifting. A landmark posterior
    (``context["landmark_posterior"]``) then moves the median by what the trial told
    (:meth:`~probskin.inference.landmarks.LandmarkPosterior.median_shift`: a first-order
    correction of the cross-talk the trial shows).

    Returns
    -------
    total : ndarray, shape (n_draws, n, 3), rad
    session : ndarray, shape (n_draws, n, 3), rad
        The within-session band's draws: ``flat`` with only what trials calibrated on the same
        statics do not share (:meth:`~probskin.inference.discrepancy.Perturbations.unshared`),
        centred alike; ``flat`` itself when the prior has no floor.
    draws : Perturbations
        The draws applied.
    """
    cals = context["calibrations"]
    posterior = context.get("landmark_posterior")
    rng = np.random.default_rng(np.random.SeedSequence([seed, DISCREPANCY_STREAM]))
    draws = draw_perturbations(prior, shape, cals, map_angles, context["angle_rate"], flat.shape[0], rng,
                               time_s=context["time_s"], landmark_offsets=None if posterior is None else posterior.offsets,
                               amplitude=context.get("amplitude"))
    effect = perturbed_angles(flat, map_angles, sensitivity, shape, cals, draws) - flat
    total = flat + effect - np.median(effect, axis=0)
    if posterior is not None:
        total = total + posterior.median_shift(np.median(flat, axis=0), map_angles, sensitivity, shape, cals)
    session = flat
    if draws.floor_omega is not None:
        effect = perturbed_angles(flat, map_angles, sensitivity, shape, cals, draws.unshared()) - flat
        session = flat + effect - np.median(effect, axis=0)
    return total, session, draws


def _landmark_offsets(settings: SamplerSettings, trial: MarkerTrial, map_result, observed: np.ndarray,
                      shape: ShapeModel, sigma, calibrations: Sequence[Calibration], n_draws: int,
                      session: Sequence[MarkerTrial], method: str, delta: str | None, amplitude: np.ndarray | None):
    """The landmark offsets' posterior draws given the trial and the others of its placement
    (:mod:`.evidence`), or None when the prior is used."""
    prior = settings.discrepancy
    if prior is None or not prior.landmarks or not prior.landmark_posterior or not has_landmarks(calibrations):
        return None
    # one stream for the pool and its resampling, one per trial for its artefact's draws: a trial of
    # the session that tells nothing leaves the pool and its weights as they were
    streams = [np.random.default_rng(np.random.SeedSequence([settings.seed, LANDMARK_STREAM, k]))
               for k in range(2 + len(session))]
    main = trial_evidence(Path(str(trial.source)).name, map_result, observed, shape, calibrations, settings,
                          trial.time_s, n_draws, streams[1], sigma=sigma, amplitude=amplitude)
    if main is None:
        return None
    others = [found for k, other in enumerate(session)
              for found in session_evidence([other], calibrations, shape, settings, method, delta, n_draws,
                                            streams[2 + k], amplitude)]
    return landmark_posterior(prior, shape, calibrations, [main, *others], n_draws, streams[0])


def _on_frames(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Values of the ok frames spread back to all frames of the block (NaN elsewhere)."""
    out = np.full(ok.shape + values.shape[1:], np.nan)
    out[ok] = values
    return out


def sample(
    trial: MarkerTrial,
    calibrations: Sequence[Calibration],
    settings: SamplerSettings = SamplerSettings(),
    ci: float = 0.9,
    delta: str | None = None,
    progress: bool = False,
    store: str | os.PathLike | None = None,
    keep: str = "full",
    session: Sequence[MarkerTrial] = (),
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
        Progress bars for the deterministic fit and over the frames sampled.
    store : path-like, optional
        Stream the draws block by block into this ``posterior.nc`` instead of holding them
        in memory (memory then stays bounded by a block; :mod:`.store`). The file appears
        only when sampling has finished; an error or an interrupt leaves none.
    keep : {"full", "compact"}
        What the draws keep (:mod:`.store`): ``full`` adds the pose parameters and the
        pointwise log-likelihood that leave-one-out needs.
    session : sequence of MarkerTrial
        Other trials recorded with the same marker placement (a session's other walks, a
        functional flexion trial), with the model's cluster markers: evidence on the landmark
        offsets the trials share (:mod:`.evidence`). They are estimated, not sampled.

    Returns
    -------
    probskin.inference.result.PosteriorResult
        Angles in radians, shape (n_frames, 3): the median and the bands (``lower``,
        ``upper``), the MAP fit (``map_angles``), and the draws in ``datatree``.

    Examples
    --------
    Twelve frames of a simulated flexion trial, with 100 draws per frame to be quick (the
    default is :data:`~probskin.inference.settings.DEFAULT_DRAWS`, 500); the simulator's true
    flexion lies inside the 90 % band in every frame.
    >>> import numpy as np
    >>> import probskin
    >>> from probskin import SamplerSettings
    >>> from probskin.simulate import example_subject
    >>> subject = example_subject()  # a simulated subject's folder (simulate_study, seed 0)
    >>> model = probskin.load_model(subject / "model.toml")
    >>> calibrations = probskin.calibrate(model, ["extended", "flexed"])
    >>> trial = probskin.read_trial(subject / "flexion_4s.trc", model).window(41, 52)
    >>> posterior = probskin.sample(trial, list(calibrations.values()), SamplerSettings(draws=100, seed=0))
    >>> posterior.median.shape, posterior.ci
    ((12, 3), 0.9)
    >>> round(float(np.degrees(posterior.map_angles[0, 0])), 1)  # MAP flexion at frame 41, degrees
    72.4
    >>> truth = np.loadtxt(subject / "truth_flexion_4s.csv", delimiter=",", skiprows=1)
    >>> flexion = np.radians(truth[40:52, 2])
    >>> bool(np.all((posterior.lower[:, 0] <= flexion) & (flexion <= posterior.upper[:, 0])))
    True
    """
    from probskin.inference.result import assemble

    check_settings(settings)
    cv.check_level(ci)
    calibrations = calibration_list(calibrations)
    if len(calibrations) not in (1, 2, 4):
        raise InputError(
            f"Expected one, two or four calibrations, got {len(calibrations)}; "
            "name one posture, two (A,B) or four (A,B,C,D) with `calibrations`."
        )
    if keep not in KEEPS:
        raise InputError(f"Expected the stored posterior to be one of {', '.join(KEEPS)}, got {keep!r}.")
    check_memory(settings, len(calibrations), trial.n_frames, held=0 if store is not None else 1)
    method = "lu" if len(calibrations) == 1 else "proposed"
    map_result = estimate(trial, calibrations, method=method, delta=delta, progress=progress)
    shape = ShapeModel.from_calibrations(calibrations, delta=delta)
    sigma = noise_sigma(map_result, calibrations)
    labels = [*shape.labels["thigh"], *shape.labels["shank"]]
    observed = trial.with_sentinels_as_gaps(()).select(labels)  # as the fit that seeds it sees them
    ok_idx = np.flatnonzero(map_result.ok)
    by_name = {cal.name: cal for cal in calibrations}
    ordered = [by_name[name] for name in shape.calibration_names]
    rates = angle_rate(map_result.angles, trial.time_s)
    size = settings.frames_per_block
    blocks = [ok_idx[i : i + size] for i in range(0, ok_idx.size, size)]
    seeds = np.random.SeedSequence(settings.seed).generate_state(max(len(blocks), 1))
    model_layout = model_constants(shape, settings.tau, settings.nu)[0]
    d = model_layout.n_x
    options = chain_options(settings, d)
    layout = StoreLayout(
        n_chain=options["n_walkers"], n_draw=options["draws"], frames=trial.frame_numbers[ok_idx],
        markers=tuple(labels), lambda_dims=tuple(shape.delta) if d > N_POSE else (), keep=keep,
        attrs={"probskin_shape": shape.kind, "probskin_calibrations": list(shape.calibration_names),
               "probskin_units": "angles deg, rotations rad (chart about the MAP), translations m"},
    )
    n_draws = options["n_walkers"] * options["draws"]
    amplitude, amplitude_draws = None, None
    if settings.discrepancy is not None and settings.discrepancy.shape:
        amplitude = amplitude_posterior(settings.discrepancy, ordered)
        amplitude_draws = amplitude.draws(n_draws, np.random.default_rng(np.random.SeedSequence([settings.seed,
                                                                                                 AMPLITUDE_STREAM])))
    posterior_landmarks = _landmark_offsets(settings, trial, map_result, observed, shape, sigma, ordered, n_draws,
                                            tuple(session), method, delta, amplitude_draws) if blocks else None
    tasks = []
    for block, seed in zip(blocks, seeds):
        mask = np.zeros(trial.n_frames, bool)
        mask[block] = True
        tasks.append((
            dict(estimate=map_result.select(mask), observed=observed[mask], shape=shape, sigma=sigma,
                 tau=settings.tau, likelihood=settings.likelihood, nu=settings.nu),
            int(seed), settings, dict(calibrations=ordered, angle_rate=rates[mask], ci=ci, layout=layout,
                                      time_s=trial.time_s[mask], frames=trial.frame_numbers[mask],
                                      landmark_posterior=posterior_landmarks, amplitude=amplitude_draws),
        ))
    sink = None
    if blocks:
        prepare_model(model_layout, settings.likelihood)  # before the workers fork: they inherit it
    summaries = []
    starts = np.cumsum([0] + [len(b) for b in blocks])
    try:
        if blocks:
            sink = FileStore(store, layout, sigma, size) if store is not None else MemoryStore(layout, sigma)
        # closing: a failed write also stops the workers at once; Ctrl-C is held as a flag
        # and raised between two blocks (pool.held_interrupt says why)
        with held_interrupt() as interrupted, contextlib.closing(_run_blocks(tasks, settings.jobs, progress)) as parts:
            for (arrays, summary), start in zip(parts, starts):
                sink.write(int(start), arrays)
                summaries.append(summary)
                if interrupted():
                    raise KeyboardInterrupt
        tree = sink.close() if sink is not None else None
    except BaseException:
        if sink is not None:
            sink.discard()
        raise
    for summary in summaries:
        for message in summary["warnings"]:
            warnings.warn(message, SamplingWarning, stacklevel=2)
    return assemble(trial, map_result, settings, ci, sigma, blocks, summaries, tree, ordered,
                    posterior_file=store if tree is not None else None, landmark_posterior=posterior_landmarks,
                    amplitude=amplitude)


def _run_blocks(tasks, jobs: int, progress: bool):
    """Sampled blocks in order, as they finish (worker processes when ``jobs`` > 1)."""
    bar = _progress(sum(len(t[0]["observed"]) for t in tasks), progress)
    try:
        for task, part in zip(tasks, ordered_map(_sample_block, tasks, jobs)):
            bar.update(len(task[0]["observed"]))
            yield part
    finally:
        bar.close()


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc="sampling", unit="frame", disable=not enabled)
