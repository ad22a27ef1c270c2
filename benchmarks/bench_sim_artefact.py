"""The simulators' artefact size against the fitted prior: the amplitude the calibration mismatch implies.

Both simulator families multiply each segment's rigid artefact by a per-subject amplitude
``a_k = m_k exp(s z)`` (:mod:`probskin.simulate.amplitude`; ``s`` the fitted prior's
``amplitude_sd``). This benchmark checks the constants ``m_k`` against the prior: per family it
draws N subjects with exact landmarks, calibrates their extended and flexed statics, and takes
each segment's calibration mismatch (:func:`probskin.inference.amplitude.mismatch`: the rigid
motion of the cluster on its bone between the postures) whitened by its prediction
``κ_k² · mismatch_covariance`` (the same evidence :func:`~probskin.inference.amplitude.amplitude_posterior`
weighs), summed over the six components. Under the prior that sum has mean ``6 E[a²]`` with
``log a ~ N(0, s²)``, so the implied amplitude ratio

    r_k = sqrt(mean over subjects of the sum / (6 exp(2 s²)))

is 1 when the family's artefact is as large as the prior says (its standard error by the delta
method over subjects). Printed per family and segment: ``r_k`` at the literature's size (every
amplitude 1, as the simulators were before amplitudes; then with no spread, ``sqrt(mean / 6)``),
``r_k`` with the constants in the code, and the ``m_k`` that would make ``r_k`` 1 on the same
subjects (found by fixed-point iteration, since the deformation and noise share of the mismatch
does not scale). Re-run it when the prior changes and copy the last column into
``probskin/simulate/parameters.py`` (``RIGID_AMPLITUDE_SCALE``) and ``probskin/simulate/modal/sources.py``
(``RIGID_AMPLITUDE_SCALE``).

    python benchmarks/bench_sim_artefact.py [--subjects 60] [--seed 31] [--families project,modal]
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

import numpy as np

from probskin.calibration import Calibration
from probskin.conventions import SEGMENTS
from probskin.inference.amplitude import amplitude_posterior
from probskin.inference.discrepancy import DiscrepancyPrior
from probskin.simulate import SimOptions, Subject
from probskin.simulate import parameters as project_parameters
from probskin.simulate.amplitude import RigidAmplitude
from probskin.simulate.modal import RIGID_AMPLITUDE_SCALE as MODAL_SCALE
from probskin.simulate.modal import ModalOptions, ModalSubject

FAMILIES = {"project": "probskin.simulate, realistic STA", "modal": "probskin.simulate.modal"}
#: The two statics whose mismatch is compared with the prediction.
POSTURES = ("extended", "flexed")


def scale_in_code(family: str) -> dict[str, float]:
    """The family's ``m_k`` as the code has them now."""
    return dict(project_parameters.RIGID_AMPLITUDE_SCALE if family == "project" else MODAL_SCALE)


def _with_amplitude(family: str, subject, amplitude: RigidAmplitude):
    if family == "project":
        return dataclasses.replace(subject, sta=dataclasses.replace(subject.sta, amplitude=amplitude))
    return ModalSubject(subject.options, {**subject.params, "rigid_amplitude": amplitude})


def subject_amplitude(subject) -> RigidAmplitude:
    """The amplitude a subject of either family was drawn with."""
    return subject.sta.amplitude if isinstance(subject, Subject) else subject.params["rigid_amplitude"]


def draw_subject(family: str, seed: np.random.SeedSequence, palpation: bool = False):
    """A subject of the family with exact landmarks (or palpated), and its generator for recordings."""
    rng = np.random.default_rng(seed)
    subject = (Subject.random(rng, SimOptions(palpation=palpation)) if family == "project"
               else ModalSubject.random(rng, ModalOptions(palpation=palpation)))
    return subject, rng


def subject_seeds(n: int, seed: int) -> list[np.random.SeedSequence]:
    """The seeds of subjects 0..n-1 (subject k the same whatever n)."""
    return np.random.SeedSequence(seed).spawn(n)


def whitened_mismatch(family: str, seed: np.random.SeedSequence, amplitude=None,
                      prior: DiscrepancyPrior = DiscrepancyPrior()) -> np.ndarray:
    """A subject's whitened squared calibration mismatch per segment, shape (2,).

    Parameters
    ----------
    family : {"project", "modal"}
    seed : SeedSequence
        The subject's (:func:`subject_seeds`).
    amplitude : callable, optional
        Maps the subject's drawn :class:`RigidAmplitude` to the one to simulate with (default: as drawn).
    prior : DiscrepancyPrior
        Predicts the mismatch.
    """
    subject, rng = draw_subject(family, seed)
    if amplitude is not None:
        subject = _with_amplitude(family, subject, amplitude(subject_amplitude(subject)))
    model = subject.model(Path("memory"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cals = [Calibration.from_static(subject.static(p, rng), model, p) for p in POSTURES]
    z = amplitude_posterior(prior, cals).z  # (2, 6): each component in SDs of its prediction
    return np.sum(z**2, axis=1)


def implied_ratio(squares: np.ndarray, spread_sd: float) -> tuple[np.ndarray, np.ndarray]:
    """The implied amplitude ratio per segment and its standard error.

    Parameters
    ----------
    squares : ndarray, shape (n_subjects, 2)
        :func:`whitened_mismatch` of each subject.
    spread_sd : float
        SD of ``log a`` among the subjects (``s``; 0 for amplitudes all equal).

    Returns
    -------
    ratio, se : ndarray, shape (2,)
    """
    mean = squares.mean(axis=0)
    ratio = np.sqrt(mean / (6.0 * np.exp(2.0 * spread_sd**2)))
    se = 0.5 * ratio * squares.std(axis=0, ddof=1) / np.sqrt(squares.shape[0]) / mean
    return ratio, se


def mismatches(family: str, n: int, seed: int, scale=None, unit: bool = False) -> np.ndarray:
    """:func:`whitened_mismatch` of subjects 0..n-1, shape (n, 2): with the code's constants, with
    ``scale`` in their place, or (``unit``) with every amplitude 1."""
    if unit:
        amplitude = lambda a: RigidAmplitude(dict.fromkeys(SEGMENTS, 1.0), 0.0, a.z)  # noqa: E731
    elif scale is not None:
        amplitude = lambda a: a.rescaled(scale)  # noqa: E731
    else:
        amplitude = None
    return np.array([whitened_mismatch(family, child, amplitude) for child in subject_seeds(n, seed)])


def fitted_scale(family: str, n: int, seed: int, start: dict[str, float], tol: float = 1e-3,
                 max_iter: int = 30) -> tuple[dict[str, float], np.ndarray]:
    """The ``m_k`` that make the implied ratio 1 on these subjects, and that ratio (fixed point m ← m / r)."""
    s = DiscrepancyPrior().amplitude_sd
    scale = dict(start)
    for _ in range(max_iter):
        ratio, _ = implied_ratio(mismatches(family, n, seed, scale=scale), s)
        if np.all(np.abs(ratio - 1.0) < tol):
            break
        scale = {seg: scale[seg] / r for seg, r in zip(SEGMENTS, ratio, strict=True)}
    return scale, ratio


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=60)
    p.add_argument("--seed", type=int, default=31)
    p.add_argument("--families", default=",".join(FAMILIES))
    args = p.parse_args()
    families = args.families.split(",")
    if set(families) - set(FAMILIES):
        p.error(f"unknown family {', '.join(sorted(set(families) - set(FAMILIES)))}; the families are "
                f"{', '.join(FAMILIES)}")
    prior = DiscrepancyPrior()
    s = prior.amplitude_sd
    print(f"Prior: amplitude SD s = {s:g} (log a between trials), mismatch ratio kappa = "
          f"{' / '.join(f'{v:g}' for v in prior.mismatch_ratio)} (thigh / shank). {args.subjects} subjects per family "
          f"(seed {args.seed}), exact landmarks, statics {' and '.join(POSTURES)}. Implied amplitude ratio "
          "r = sqrt(mean whitened squared mismatch / (6 E[a^2] / m^2)) ± its standard error; 1: the artefact is as "
          "large as the fitted prior predicts.")
    print(f"  {'family':<8} {'segment':<7} {'literature size (a = 1)':>24} {'drawn, m in the code':>22} "
          f"{'m in the code':>14} {'m for r = 1':>12} {'log SD of a':>12}")
    for family in families:
        code = scale_in_code(family)
        unit = implied_ratio(mismatches(family, args.subjects, args.seed, unit=True), 0.0)
        drawn = implied_ratio(mismatches(family, args.subjects, args.seed), s)
        fitted, _ = fitted_scale(family, args.subjects, args.seed, code)
        drawn_amplitudes = [subject_amplitude(draw_subject(family, child)[0])
                            for child in subject_seeds(args.subjects, args.seed)]
        logs = np.array([[np.log(a[seg] / a.scale[seg]) for seg in SEGMENTS] for a in drawn_amplitudes])
        for j, seg in enumerate(SEGMENTS):
            print(f"  {family:<8} {seg:<7} {unit[0][j]:>17.3f} ± {unit[1][j]:.3f} {drawn[0][j]:>15.3f} ± "
                  f"{drawn[1][j]:.3f} {code[seg]:>14.3f} {fitted[seg]:>12.3f} {logs[:, j].std(ddof=1):>12.3f}",
                  flush=True)
    print("Set RIGID_AMPLITUDE_SCALE to the 'm for r = 1' column: the project family's in "
          "probskin/simulate/parameters.py, the modal family's in probskin/simulate/modal/sources.py.")


if __name__ == "__main__":
    main()
