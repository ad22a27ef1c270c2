"""Speed, memory, file size and honesty of the posterior bands on two simulator families.

Prints (1) the time of a 300-frame two-posture trial, with the full band and with the marker
model alone (wall and CPU time: the CPU time is what a loaded machine changes least);
(2) ``probskin sample``'s streaming path (draws written block by block into a compact
posterior.nc) at 300, 3,000 and 30,000 frames, each in a fresh process: frames/s, bulk ESS
per second, peak resident memory of the main process and of its workers, and bytes per
frame on disk; (3) per simulator family, trial and number of calibrated postures (1: extended;
2: extended/flexed, internal/external for rotation trials; 4: the corners), the coverage of
the 90 % equal-tailed bands against the simulated truth (mean over subjects with its standard
error, and how many subjects fall below 0.60 beside the most that an exactly honest band would
leave at 95 %: each subject's posterior draws taken in turn as its truth), the median band
width, its ratio to the RMSE of the posterior median, and the RMSE of the posterior median
against the MAP's.

Family "project" (probskin.simulate, with palpation error) is the one every default was
chosen on: in-sample. Family "modal" (probskin.simulate.modal, formulated independently) was
never used to choose anything: out-of-sample.

    python benchmarks/bench_sample.py [--subjects 30] [--frame-step 4] [--jobs 2] [--families project,modal]
                                      [--trials gait,...] [--postures 1,2,4] [--length-scale 1,1] [--lag 0.1]
                                      [--landmark-sd name=mm,...] [--session TRIAL] [--tau 0.07]
                                      [--lengths 300,3000,30000]
                                      [--no-speed] [--no-coverage]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _common import CORNERS, subjects, two_postures

from probskin.calibration import Calibration
from probskin.conventions import ANGLE_NAMES
from probskin.inference import DEFAULT_TAU, SamplerSettings, sample
from probskin.inference.discrepancy import LAG_S, LANDMARK_SD_MM, LENGTH_SCALE, DiscrepancyPrior
from probskin.readers.trial import MarkerTrial
from probskin.simulate import POSTURES, SimOptions, Subject
from probskin.simulate.modal import ModalOptions, ModalSubject

FAMILIES = {
    "project": ("in-sample: every default was chosen on this family",
                ("flexion_4s", "rotation_4s", "combined_6s", "swing_4s"), 2026),
    "modal": ("out-of-sample: formulated independently, never used to choose anything",
              ("flexion_4s", "rotation_4s", "combined_4s", "gait"), 4242),
}
N_POSTURES = (1, 2, 4)


def posture_counts(parser: argparse.ArgumentParser, text: str) -> tuple[int, ...]:
    """The numbers of calibrated postures of ``--postures`` (comma-separated, among :data:`N_POSTURES`);
    anything else is the parser's usage error."""
    try:
        counts = tuple(int(v) for v in text.split(","))
    except ValueError:
        counts = ()
    if not counts or set(counts) - set(N_POSTURES):
        parser.error(f"expected --postures among {', '.join(map(str, N_POSTURES))}, got {text!r}")
    return counts
#: The trials of the seed's protocol, the ones issue 12's acceptance names (by name prefix).
SEED_TRIALS = ("flexion", "rotation", "combined")


def postures(trial: str, n: int) -> tuple[str, ...]:
    """The calibrated postures of a trial for a model of ``n`` postures."""
    if n == 1:
        return ("extended",)
    if n == 4:
        return CORNERS
    return two_postures(trial)


def _rotation_trial():
    _, subject, cals, rng = next(subjects(1, seed=7))
    motion, _ = subject.motion("rotation_6s", rng)
    return motion, [cals["internal"], cals["external"]]


def _cpu_s() -> float:
    """CPU time of this process and its finished children, s."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def speed(jobs: int = 1):
    motion, two = _rotation_trial()
    sample(motion, two, SamplerSettings(seed=0))  # compile and cache
    for label, settings in (("full band", SamplerSettings(seed=0, jobs=jobs)),
                            ("marker model alone", SamplerSettings(seed=0, jobs=jobs, discrepancy=None))):
        t, c = time.perf_counter(), _cpu_s()
        result = sample(motion, two, settings)
        dt, dc = time.perf_counter() - t, _cpu_s() - c
        print(f"Speed, {jobs} process(es), {motion.n_frames}-frame rotation_6s, two calibrations, {label}: {dt:.1f} s "
              f"wall, {dc:.1f} s CPU ({motion.n_frames / dt:.1f} frames/s); bands for "
              f"{result.diagnostics['n_ok']}/{motion.n_frames} frames", flush=True)


def _one_length(n_frames: int, jobs: int) -> dict:
    """Sample an ``n_frames`` trial (the 6-s rotation trial repeated) as ``probskin sample``
    does, streaming into a compact posterior.nc; measured in this (fresh) process."""
    from probskin.readers.trial import MarkerTrial

    motion, two = _rotation_trial()
    reps = -(-n_frames // motion.n_frames)
    positions = np.concatenate([motion.positions_m] * reps)[:n_frames]
    trial = MarkerTrial.from_arrays(motion.labels, positions, motion.rate_hz, source=f"rotation_x{reps}.trc")
    with tempfile.TemporaryDirectory() as tmp:
        t, c = time.perf_counter(), _cpu_s()
        result = sample(trial, two, SamplerSettings(seed=0, jobs=jobs), store=Path(tmp) / "posterior.nc",
                        keep="compact")
        result.save(tmp)
        dt, dc = time.perf_counter() - t, _cpu_s() - c
        size = (Path(tmp) / "posterior.nc").stat().st_size
        others = {f.name: f.stat().st_size for f in Path(tmp).iterdir() if f.is_file() and f.name != "posterior.nc"}
    per = result.diagnostics["per_frame"]
    bulk = np.min([per[f"ess_bulk_{a}"] for a in ("flexion", "adduction", "internal_rotation")], axis=0)
    return {"frames": n_frames, "wall_s": dt, "cpu_s": dc, "ok": result.diagnostics["n_ok"],
            "ess_per_s": float(np.sum(bulk) / dt), "bytes_per_frame": size / n_frames,
            "other_bytes_per_frame": sum(others.values()) / n_frames,
            "diagnostics_bytes_per_frame": others.get("diagnostics.json", 0) / n_frames,
            "rss_main_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "rss_worker_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}


def lengths(values: list[int], jobs: int):
    print(f"\nStreaming into a compact posterior.nc, {jobs} process(es), the 300-frame rotation_6s trial repeated "
          "(each length in a fresh process; RSS: peak resident memory; ESS/s: the smallest of the three angles' "
          "bulk ESS, summed over frames, per second; kB/frame: posterior.nc, others: every other file sample "
          "writes, diag.: diagnostics.json alone):")
    print(f"  {'frames':>7} {'wall s':>8} {'CPU s':>8} {'frames/s':>9} {'ESS/s':>9} {'RSS main MB':>12} "
          f"{'RSS worker MB':>14} {'kB/frame':>9} {'others':>7} {'diag.':>6} {'bands':>7}", flush=True)
    for n in values:
        out = subprocess.run([sys.executable, __file__, "--one-length", str(n), "--jobs", str(jobs)],
                             capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"  {r['frames']:>7} {r['wall_s']:>8.1f} {r['cpu_s']:>8.1f} {r['frames'] / r['wall_s']:>9.1f} "
              f"{r['ess_per_s']:>9.0f} {r['rss_main_mb']:>12.0f} {r['rss_worker_mb']:>14.0f} "
              f"{r['bytes_per_frame'] / 1000:>9.1f} {r['other_bytes_per_frame'] / 1000:>7.1f} "
              f"{r['diagnostics_bytes_per_frame'] / 1000:>6.1f} {r['ok'] / r['frames']:>7.1%}", flush=True)


def _subject(family: str, k: int, seed: int):
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(k + 1)[k])
    subject = (Subject.random(rng, SimOptions(palpation=True)) if family == "project"
               else ModalSubject.random(rng, ModalOptions()))
    model = subject.model(Path("memory"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cals = {p: Calibration.from_static(subject.static(p, rng), model, p) for p in POSTURES}
    return subject, cals, rng


def chosen_trials(subject, family: str, rng, chosen, step: int):
    """Yield (trial, motion, truth) of the ``chosen`` trials of a subject, every ``step``-th frame.

    Every trial of the family is simulated, in order, so the chosen ones see the same draws
    whichever are chosen; the artefact and lag are simulated at the full rate first."""
    for trial in FAMILIES[family][1]:
        motion, truth = subject.motion(trial, rng)
        if trial in chosen:
            yield trial, MarkerTrial.from_arrays(motion.labels, motion.positions_m[::step], motion.rate_hz / step,
                                                 source=motion.source), truth[::step]


def _band_draws(result) -> np.ndarray:
    """The absolute band's posterior draws of the frames with a band, (draws, frames, 3) rad."""
    post = result.datatree["posterior"]
    draws = np.stack([np.deg2rad(post[a].sel(band="absolute").values) for a in ANGLE_NAMES],
                     axis=-1)  # chain, draw, frame, angle
    return draws.reshape(-1, *draws.shape[2:])[:, result.frame_ok]


def honest_coverage(result) -> np.ndarray:
    """Each posterior draw's coverage by the band, taken as the truth, shape (draws, 3): what the
    band's own model says this subject's coverage is, draw by draw.

    A draw is a whole trajectory (its landmark offset and discrepancy are shared by every frame,
    as a real subject's are), so how its coverage spreads depends on how much of the band is a
    per-trial offset, which is what a measured coverage is to be judged against."""
    ok, draws = result.frame_ok, _band_draws(result)
    return ((draws >= result.lower[ok]) & (draws <= result.upper[ok])).mean(axis=1)


def honest_low(result, threshold: float = 0.6) -> np.ndarray:
    """Per angle, the chance that this subject's coverage falls below ``threshold`` if the band
    were exactly honest (:func:`honest_coverage`), shape (3,)."""
    return (honest_coverage(result) < threshold).mean(axis=0)


def honest_wide(result, ratio: float = 6.0) -> np.ndarray:
    """Per angle, the chance that the band's mean width exceeds ``ratio`` × the posterior median's
    RMSE if the band were exactly honest: each posterior draw taken in turn as the truth, shape (3,).

    A trial's error is one draw of a smooth artefact, so even an exactly honest band is many
    times its own trial's RMSE when that draw happens to stay near the median (a shared offset
    that happens to be small); this is the chance of it, which a measured count of trials wider
    than ``ratio`` × their RMSE is to be judged against."""
    ok = result.frame_ok
    draws = _band_draws(result)
    width = np.mean((result.upper - result.lower)[ok], axis=0)
    rmse = np.sqrt(np.mean((result.median[ok] - draws) ** 2, axis=1))  # (draws, 3)
    return (width > ratio * rmse).mean(axis=0)


def tail_count(p: np.ndarray, q: float = 0.95) -> int:
    """The ``q`` quantile of the number of successes among independent trials of chances ``p``
    (the Poisson-binomial distribution, by convolution)."""
    dist = np.ones(1)
    for pk in p:
        dist = np.convolve(dist, [1.0 - pk, pk])
    return int(np.searchsorted(np.cumsum(dist), q))


def _one_subject(task):
    family, k, ci, step, chosen, prior, counts, session, tau = task
    subject, cals, rng = _subject(family, k, FAMILIES[family][2])
    rows = []
    trials = list(chosen_trials(subject, family, rng, chosen, step))
    others = ()
    if session:  # simulated after the family's trials, so theirs are the draws they are without it
        motion, _ = subject.motion(session, rng)
        others = (MarkerTrial.from_arrays(motion.labels, motion.positions_m[::step], motion.rate_hz / step,
                                          source=motion.source),)
    for trial, motion, truth in trials:
        for n in counts:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = sample(motion, [cals[p] for p in postures(trial, n)],
                           SamplerSettings(seed=1, tau=tau, discrepancy=prior), ci=ci, session=others)
            ok = r.frame_ok
            inside = (truth >= r.lower) & (truth <= r.upper)
            rows.append(dict(
                trial=trial, n=n, coverage=inside[ok].mean(axis=0), honest_low=honest_low(r),
                width=np.rad2deg(np.median((r.upper - r.lower)[ok], axis=0)),
                sq_median=np.rad2deg(r.median - truth)[ok] ** 2, sq_map=np.rad2deg(r.map_angles - truth)[ok] ** 2,
                ok=ok.mean(),
            ))
    return rows


def coverage(family: str, n_subjects: int, jobs: int, step: int, ci: float = 0.9, only: tuple[str, ...] = (),
             prior: DiscrepancyPrior = DiscrepancyPrior(), counts: tuple[int, ...] = N_POSTURES, session: str = "",
             tau: float = DEFAULT_TAU):
    label, trials, _ = FAMILIES[family]
    trials = tuple(t for t in trials if not only or t in only)
    tasks = [(family, k, ci, step, trials, prior, counts, session, tau) for k in range(n_subjects)]
    with ProcessPoolExecutor(jobs) as pool:
        runs = [row for rows in pool.map(_one_subject, tasks) for row in rows]
    print(f"\nFamily {family!r} ({label}); {n_subjects} subjects, every {step}th frame; length scales "
          f"{', '.join(f'{v:g}' for v in prior.length_scale)} rad, tissue lag {prior.lag_s:g} s"
          + "".join(f", {k} SD {v:g} mm (default {LANDMARK_SD_MM[k]:g})" for k, v in prior.landmark_sd_mm.items()
                    if v != LANDMARK_SD_MM[k])
          + (f"; the subject's {session} given as another trial of the session" if session else "")
          + (f"; λ's prior width τ {tau:g} (default {DEFAULT_TAU:g})" if tau != DEFAULT_TAU else "")
          + ". Coverage of the "
          f"{ci:.0%} bands: mean over subjects ± its standard error (the SD over subjects / sqrt(subjects): a "
          "systematic error makes a subject's coverage nearly all or nothing, so the number of subjects, not of "
          "frames, sets it); "
          "<0.6: subjects below 0.60 / the most an exactly honest band leaves at 95 %; "
          "width: median, deg; w/rmse: width over the RMSE of the posterior median; "
          "rmse med/map: posterior median and MAP against the truth, deg (flexion, adduction, internal rotation).")
    print(f"  {'trial':<12}{'n':>2}{'coverage':>36}{'<0.6 (of bound)':>18}{'width':>17}{'w/rmse':>16}{'rmse med':>19}"
          f"{'rmse map':>19}{'ok':>6}")
    fmt = lambda v, f: " ".join(f"{x:{f}}" for x in v)  # noqa: E731
    tally = {trial: [] for trial in trials}  # per cell: subjects below 0.60, their honest chances, over the bound
    for trial in trials:
        for n in counts:
            sel = [r for r in runs if r["trial"] == trial and r["n"] == n]
            cs = np.array([r["coverage"] for r in sel])
            se = cs.std(axis=0, ddof=1) / np.sqrt(len(cs))
            w = np.median([r["width"] for r in sel], axis=0)
            e = np.sqrt(np.mean(np.concatenate([r["sq_median"] for r in sel]), axis=0))
            em = np.sqrt(np.mean(np.concatenate([r["sq_map"] for r in sel]), axis=0))
            cov = " ".join(f"{c:.2f}±{s:.2f}" for c, s in zip(cs.mean(axis=0), se))
            hp = np.array([r["honest_low"] for r in sel])  # (subjects, 3)
            count, bound = (cs < 0.6).sum(axis=0), [tail_count(hp[:, j]) for j in range(3)]
            low = " ".join(f"{k:>2}/{b:<2}" for k, b in zip(count, bound))
            tally[trial].append((count, hp, count > bound))
            print(f"  {trial:<12}{n:>2}  {cov}  {low}  {fmt(w, '5.1f')}  {fmt(w / e, '4.1f')}  {fmt(e, '5.2f')}  "
                  f"{fmt(em, '5.2f')}  {np.mean([r['ok'] for r in sel]):.0%}")
    print("  Subjects below 0.60 against an exactly honest band (each subject's posterior draws taken in turn as "
          "its truth; the <0.6 column gives measured/95 % bound per angle), summed over postures and angles:")
    groups = list(tally.items())
    seed = [(trial, cells) for trial, cells in groups if trial.startswith(SEED_TRIALS)]
    if len(seed) > 1:
        groups.append(("seed's trials", [cell for _, cells in seed for cell in cells]))
    for trial, cells in groups:
        measured = sum(int(c.sum()) for c, _, _ in cells)
        chances = np.concatenate([hp.ravel() for _, hp, _ in cells])
        over = sum(int(o.sum()) for _, _, o in cells)
        print(f"    {trial:<13} measured {measured:3d}; honest band {chances.sum():5.1f}, "
              f"at most {tail_count(chances):3d} at 95 % (cells taken as independent); cells over their bound: "
              f"{over} of {3 * len(cells)} (by chance alone {0.05 * 3 * len(cells):.1f} on average)")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=30)
    p.add_argument("--frame-step", type=int, default=4,
                   help="coverage: sample every k-th frame of each trial (more subjects for the same time)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--families", default="project,modal")
    p.add_argument("--trials", default="", help="coverage: only these trials (comma-separated; default all)")
    p.add_argument("--postures", default=",".join(str(n) for n in N_POSTURES),
                   help="coverage: the numbers of calibrated postures to sample with (comma-separated, among "
                        f"{', '.join(map(str, N_POSTURES))})")
    p.add_argument("--length-scale", default=",".join(f"{v:g}" for v in LENGTH_SCALE),
                   help="coverage: the discrepancy's length scales, flexion and internal rotation, rad (how the "
                        "defaults were chosen, on the project family)")
    p.add_argument("--lag", type=float, default=LAG_S, help="coverage: the discrepancy's tissue lag, s")
    p.add_argument("--tau", type=float, default=DEFAULT_TAU,
                   help="coverage: the prior width τ of the interpolation weights λ about λ(δ(R))")
    p.add_argument("--landmark-sd", default="",
                   help="coverage: landmark palpation SDs in place of the defaults, mm per coordinate "
                        "(e.g. lateral_malleolus=5,medial_malleolus=5), as a lab's [landmark_sd_mm] would")
    p.add_argument("--session", default="", metavar="TRIAL",
                   help="coverage: give each subject's TRIAL (e.g. flexion_4s) to sample as another trial of the "
                        "session, evidence on the landmark offsets")
    p.add_argument("--lengths", default="300,3000,30000", help="trial lengths of the streaming table ('' for none)")
    p.add_argument("--no-speed", dest="speed", action="store_false")
    p.add_argument("--no-coverage", dest="coverage", action="store_false")
    p.add_argument("--one-length", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    only = tuple(filter(None, args.trials.split(",")))
    counts = posture_counts(p, args.postures)
    families = args.families.split(",")
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        p.error(f"unknown family {', '.join(unknown)}; the families are {', '.join(FAMILIES)}")
    known = {t for f in families for t in FAMILIES[f][1]}
    if set(only) - known:
        p.error(f"no family asked for has trial {', '.join(sorted(set(only) - known))}; "
                f"they have {', '.join(sorted(known))}")
    try:
        items = (item.split("=") for item in filter(None, args.landmark_sd.split(",")))
        landmark_sd = {k.strip(): float(v) for k, v in items}
        prior = DiscrepancyPrior(length_scale=tuple(float(v) for v in args.length_scale.split(",")), lag_s=args.lag,
                                 landmark_sd_mm={**LANDMARK_SD_MM, **landmark_sd})
    except ValueError as err:
        p.error(str(err))
    if args.one_length:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            print(json.dumps(_one_length(args.one_length, args.jobs)))
        return
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start", flush=True)
    if args.speed:
        for jobs in sorted({1, args.jobs}):
            speed(jobs)
    if args.lengths:
        lengths([int(v) for v in args.lengths.split(",")], args.jobs)
    if args.coverage:
        for family in families:
            coverage(family, args.subjects, args.jobs, args.frame_step, only=only, prior=prior, counts=counts,
                     session=args.session, tau=args.tau)


if __name__ == "__main__":
    main()
