"""Compare shape models of one trial by PSIS-LOO on the pointwise marker log-likelihood.

Each candidate is a set of calibration postures (one: rigid, Lu's model; two: linear; four:
bilinear). Every candidate's posterior is sampled on the same trial; the pointwise
log-likelihood of every observed marker in every frame sampled by all candidates (gaps and
frames missing from any candidate left out, so all candidates are scored on the same data)
goes to ``arviz.loo`` and ``arviz.compare``.

Reading the table: ``elpd`` is the expected log pointwise predictive density (higher is
better), ``elpd_diff`` the difference to the best candidate (≤ 0) and ``dse`` its standard
error; a difference several times its ``dse`` is a real difference. Pareto k̂ > 0.7 for an
observation means its leave-one-out estimate is unreliable; the ``warning`` column says how
many such observations there are.

References
----------
Vehtari A, Gelman A, Gabry J (2017). Practical Bayesian model evaluation using leave-one-out
cross-validation and WAIC. Stat Comput 27:1413-1432.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from probskin import conventions as cv
from probskin.calibration import Calibration
from probskin.frozen import FrozenDict
from probskin.inference import SamplerSettings, sample
from probskin.io.markers import MarkerTrial

#: Pareto k̂ above which a leave-one-out estimate is unreliable (Vehtari et al. 2024).
KHAT_THRESHOLD = 0.7


def parse_candidate(text: str) -> tuple[str, tuple[str, ...]]:
    """``"two=extended,flexed"`` -> ``("two", ("extended", "flexed"))``.

    Raises
    ------
    ValueError
        If the text is not ``NAME=A[,B[,C,D]]`` with one, two or four postures.
    """
    name, sep, rest = text.partition("=")
    postures = tuple(p.strip() for p in rest.split(",") if p.strip())
    if not sep or not name.strip() or len(postures) not in (1, 2, 4):
        raise ValueError(
            f"Expected a candidate as NAME=A, NAME=A,B or NAME=A,B,C,D, got {text!r}; "
            "for example --candidate two=extended,flexed."
        )
    return name.strip(), postures


@dataclass(frozen=True)
class CompareResult:
    """PSIS-LOO comparison of candidate shape models on one trial.

    Attributes
    ----------
    table : list of dict
        One row per candidate, best first: candidate, elpd, se, elpd_diff, dse, p_loo,
        warning (plain words), n_high_khat.
    posteriors : Mapping[str, PosteriorResult]
    n_observations : int
        Marker observations scored (frames × visible markers).
    frames : ndarray of int
        Frames scored (sampled by every candidate).
    """

    table: list
    posteriors: Mapping
    n_observations: int
    frames: np.ndarray
    provenance: Mapping = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "posteriors", FrozenDict(dict(self.posteriors)))

    @property
    def best(self) -> str:
        return self.table[0]["candidate"]

    def angle_columns(self) -> dict[str, np.ndarray]:
        """Per frame: every candidate's posterior median angles and their difference to the best (deg)."""
        any_post = next(iter(self.posteriors.values()))
        cols = {"frame": any_post.frame_numbers, "time": any_post.time_s}
        best = np.rad2deg(self.posteriors[self.best].median)
        for name, post in self.posteriors.items():
            med = np.rad2deg(post.median)
            for i, angle in enumerate(cv.ANGLE_NAMES):
                cols[f"{name}_{angle}"] = med[:, i]
        for name, post in self.posteriors.items():
            if name != self.best:
                diff = np.rad2deg(post.median) - best
                for i, angle in enumerate(cv.ANGLE_NAMES):
                    cols[f"{name}_minus_{self.best}_{angle}"] = diff[:, i]
        return cols

    def save(self, folder) -> dict[str, str]:
        """Write ``compare.csv``, ``compare_angles.csv``, ``compare.json`` and each candidate's
        posterior in ``folder/<candidate>/``."""
        from probskin.io.tables import write_csv, write_json

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {"compare": folder / "compare.csv", "angles": folder / "compare_angles.csv",
                 "json": folder / "compare.json"}
        keys = ("candidate", "elpd", "se", "elpd_diff", "dse", "p_loo", "warning")
        write_csv(paths["compare"], {k: np.array([row[k] for row in self.table], dtype=object) for k in keys})
        write_csv(paths["angles"], self.angle_columns())
        for name, post in self.posteriors.items():
            post.save(folder / name)
        write_json(paths["json"], {"table": self.table, "n_observations": self.n_observations,
                                   "frames": self.frames, "best": self.best, "provenance": dict(self.provenance)})
        return {k: str(v) for k, v in paths.items()}


def _pointwise(post, frames):
    """(chain, draw, obs) log-likelihood of the visible markers of ``frames``."""
    ll = post.datatree["log_likelihood"]["markers"].sel(frame=frames)
    obs = post.datatree["observed_data"]["markers"].sel(frame=frames)
    visible = np.asarray(np.isfinite(obs).all("axis")).reshape(-1)
    values = np.asarray(ll).reshape(ll.shape[0], ll.shape[1], -1)[..., visible]
    return values


def _warning(n_high: int, n_obs: int) -> str:
    if n_high == 0:
        return ""
    return (f"{n_high} of {n_obs} observations have Pareto k > {KHAT_THRESHOLD}: their leave-one-out "
            "estimates are unreliable, so treat small ELPD differences with caution")


def compare(
    trial: MarkerTrial,
    candidates: Mapping[str, Sequence[Calibration]],
    settings: SamplerSettings = SamplerSettings(),
    ci: float = 0.9,
    progress: bool = False,
) -> CompareResult:
    """Sample every candidate and compare them by PSIS-LOO.

    Parameters
    ----------
    trial : MarkerTrial
    candidates : Mapping[str, sequence of Calibration]
        Name -> postures (1, 2 or 4). At least two candidates.
    settings : SamplerSettings
    ci : float
    progress : bool
        A progress bar per candidate.

    Returns
    -------
    CompareResult
    """
    import arviz as az

    if len(candidates) < 2:
        raise ValueError(f"Expected at least two candidates to compare, got {len(candidates)}.")
    posteriors = {}
    for name, cals in candidates.items():
        if progress:
            print(f"candidate {name}: {', '.join(c.name for c in cals)}", flush=True)
        posteriors[name] = sample(trial, cals, settings, ci=ci, progress=progress)
    frames = None
    for post in posteriors.values():
        f = np.asarray(post.datatree["posterior"]["frame"]) if post.datatree is not None else np.zeros(0, int)
        frames = f if frames is None else np.intersect1d(frames, f)
    if frames.size == 0:
        raise ValueError("Expected frames sampled by every candidate, got none; check the trial's gaps.")
    trees = {}
    for name, post in posteriors.items():
        ll = _pointwise(post, frames)
        trees[name] = az.from_dict(
            {"log_likelihood": {"markers": ll}, "observed_data": {"markers": np.zeros(ll.shape[-1])},
             "posterior": {"lp": np.asarray(post.datatree["sample_stats"]["lp"].sel(frame=frames)).sum(-1)}},
            dims={"markers": ["observation"]},
        )
    n_obs = next(iter(trees.values()))["log_likelihood"]["markers"].shape[-1]
    with warnings.catch_warnings():
        # high Pareto k is reported per candidate in words (the table's warning column)
        warnings.filterwarnings("ignore", message="Estimated shape parameter of Pareto", category=UserWarning)
        loos = {name: az.loo(tree, pointwise=True) for name, tree in trees.items()}
        table = az.compare(loos, round_to="none")
    rows = []
    for name in table.index:
        khat = np.asarray(loos[name].pareto_k)
        n_high = int(np.sum(khat > KHAT_THRESHOLD))
        rows.append({
            "candidate": str(name),
            "elpd": float(table.loc[name, "elpd"]),
            "se": float(table.loc[name, "se"]),
            "elpd_diff": float(table.loc[name, "elpd_diff"]),
            "dse": float(table.loc[name, "dse"]),
            "p_loo": float(table.loc[name, "p"]),
            "warning": _warning(n_high, n_obs),
            "n_high_khat": n_high,
            "postures": [c.name for c in candidates[name]],
        })
    # every candidate's inputs (their calibrations differ), one record
    first = dict(next(iter(posteriors.values())).provenance)
    inputs = {}
    for post in posteriors.values():
        inputs.update(post.provenance.get("inputs", {}))
    provenance = {**first, "inputs": inputs,
                  "candidates": {name: [c.name for c in cals] for name, cals in candidates.items()}}
    return CompareResult(table=rows, posteriors=posteriors, n_observations=int(n_obs), frames=frames,
                         provenance=provenance)
