"""Results of a simulated trial scored against the simulator's bone truth.

The simulator writes each trial's true knee angles (``truth_<trial>.csv``: frame, time and
the three angles in degrees, from the bones, not the skin), and with palpation error the truth
as the palpated landmarks define it (``truth_palpated_<trial>.csv``: the true bone poses in the
anatomical frames the palpated landmarks build). :func:`errors_against_truth` scores finished
results of that trial — anything with an ``angles.csv``-like ``columns()``, in memory or read
back from a folder — by their RMSE per angle against either truth and, for posteriors, by how
often their bands hold the bones' truth. The first is what a user gets; the second is what
compensating the soft-tissue artefact alone can reach, since no method sees a landmark's
palpation offset; :func:`truth_at` gives the true angles at a result's frames,
for a figure to draw them; :func:`save_truth` writes the table as a result folder of its own
(kind ``truth``, with a copy of the truth and the trial it belongs to), which the report shows
as a section and whose truth it draws in the figures of that trial. Nothing here re-runs anything.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError

#: The files of a truth folder: the errors, the record, and a copy of the truth scored against.
TABLE_FILE = "truth_errors.csv"
META_FILE = "truth.json"
ANGLES_FILE = "truth_angles.csv"


def _matched(cols: Mapping, truth: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``cols`` and of ``truth`` with the same frame number."""
    frames = np.asarray(cols["frame"], float)
    truth_frames = np.asarray(truth["frame"], float)
    common, rows, truth_rows = np.intersect1d(frames, truth_frames, return_indices=True)
    if not common.size:
        raise InputError("Expected results and truth of the same trial, got no frame number in common.")
    return rows, truth_rows


def _truth_table(truth) -> Mapping:
    """``truth`` itself if it is a mapping, else the ``truth_<trial>.csv`` it names, read."""
    if isinstance(truth, Mapping):
        return truth
    from probskin.storage.tables import read_csv

    path = Path(truth)
    if not path.is_file():
        raise InputError(f"Expected a truth table (truth_<trial>.csv) at {path}, but there is no such file.")
    return read_csv(path)


def truth_at(truth, frames) -> dict[str, np.ndarray]:
    """The true knee angles at a result's frames, to be drawn against its time.

    Parameters
    ----------
    truth : path or Mapping[str, array_like]
        A truth table as the simulator writes it (``truth_<trial>.csv``: frame, time and the
        three angles, deg), read or its path; or a mapping of each angle name to its values
        (deg), with a ``frame`` column, or else one value per frame of the result.
    frames : array_like, shape (n_frames,)
        The result's frame numbers.

    Returns
    -------
    dict of str to ndarray, shape (n_frames,)
        Angle name -> its true value at each of ``frames``, deg.

    Raises
    ------
    InputError
        If the truth lacks an angle, or does not hold every one of ``frames`` (without a
        ``frame`` column: has another number of values).

    Examples
    --------
    >>> truth = {"frame": [1, 2, 3], "flexion": [10, 20, 30], "adduction": [0, 1, 2],
    ...          "internal_rotation": [5, 5, 5]}
    >>> truth_at(truth, [2, 3])["flexion"]
    array([20., 30.])
    """
    truth = _truth_table(truth)
    frames = np.asarray(frames, float)
    missing = [a for a in cv.ANGLE_NAMES if a not in truth]
    if missing:
        raise InputError(f"Expected a truth with the angles {', '.join(cv.ANGLE_NAMES)}, got one without "
                         f"{', '.join(missing)}; give the trial's truth_<trial>.csv or a mapping of every angle.")
    if "frame" not in truth:
        n = {len(np.asarray(truth[a])) for a in cv.ANGLE_NAMES}
        if n != {frames.size}:
            raise InputError(f"Expected a truth of one value per frame of the result ({frames.size}), got "
                             f"{', '.join(map(str, sorted(n)))} values and no frame column; give the truth of the "
                             "same frames, or its frame numbers.")
        return {a: np.asarray(truth[a], float) for a in cv.ANGLE_NAMES}
    truth_frames = np.asarray(truth["frame"], float)
    rows = {f: i for i, f in enumerate(truth_frames)}
    absent = [f for f in frames if f not in rows]
    if absent:
        shown = ", ".join(f"{f:g}" for f in absent[:3]) + (", …" if len(absent) > 3 else "")
        raise InputError(f"Expected a truth that covers every frame of the result ({frames[0]:g}-{frames[-1]:g}), "
                         f"got one without {len(absent)} of them ({shown}); give the truth of the same trial.")
    index = np.array([rows[f] for f in frames], int)
    return {a: np.asarray(truth[a], float)[index] for a in cv.ANGLE_NAMES}


def errors_against_truth(results: Mapping[str, object], truth: Mapping[str, np.ndarray],
                         palpated: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Each result's error against the true knee angles, frame by frame.

    Parameters
    ----------
    results : Mapping[str, result]
        Name (a method, e.g. "local", "lu", "proposed (linear)", "posterior median") -> an
        estimate or posterior of the trial (``columns()`` with ``frame`` and the angles, deg;
        a posterior's ``<angle>_lower``/``_upper`` bands too).
    truth : Mapping[str, ndarray]
        The simulator's ``truth_<trial>.csv`` columns: frame, time, the angles (deg).
    palpated : Mapping[str, ndarray], optional
        Its ``truth_palpated_<trial>.csv`` columns, the truth as the palpated landmarks define it.

    Returns
    -------
    dict of str to ndarray
        One row per result: ``method``; ``n_frames`` (frames with an estimate);
        ``rmse_<angle>`` (deg); for banded results ``coverage_<angle>`` (fraction of the
        frames with a band whose band holds the truth) and ``band_width_<angle>`` (median
        width, deg), NaN otherwise; with ``palpated``, ``rmse_palpated_<angle>`` (deg, against it).

    Raises
    ------
    InputError
        If a result shares no frame number with a truth.
    """
    table = {"method": [], "n_frames": []}
    for key in ("rmse", "coverage", "band_width", *(("rmse_palpated",) if palpated is not None else ())):
        for angle in cv.ANGLE_NAMES:
            table[f"{key}_{angle}"] = []
    truths = {"rmse": truth, **({"rmse_palpated": palpated} if palpated is not None else {})}
    for name, result in results.items():
        cols = result.columns()
        matched = {key: _matched(cols, t) for key, t in truths.items()}
        rows = matched["rmse"][0]
        estimated = np.zeros(rows.size, bool)
        for angle in cv.ANGLE_NAMES:
            for key, (these, truth_rows) in matched.items():
                value = np.asarray(cols[angle], float)[these]
                true = np.asarray(truths[key][angle], float)[truth_rows]
                ok = np.isfinite(value)
                table[f"{key}_{angle}"].append(float(np.sqrt(np.mean((value[ok] - true[ok]) ** 2))) if ok.any()
                                               else np.nan)
            true = np.asarray(truth[angle], float)[matched["rmse"][1]]
            estimated |= np.isfinite(np.asarray(cols[angle], float)[rows])
            if f"{angle}_lower" in cols:
                lower = np.asarray(cols[f"{angle}_lower"], float)[rows]
                upper = np.asarray(cols[f"{angle}_upper"], float)[rows]
                banded = np.isfinite(lower) & np.isfinite(upper)
                inside = (lower <= true) & (true <= upper)
                table[f"coverage_{angle}"].append(float(inside[banded].mean()) if banded.any() else np.nan)
                table[f"band_width_{angle}"].append(float(np.median((upper - lower)[banded])) if banded.any()
                                                    else np.nan)
            else:
                table[f"coverage_{angle}"].append(np.nan)
                table[f"band_width_{angle}"].append(np.nan)
        table["method"].append(str(name))
        table["n_frames"].append(int(estimated.sum()))
    return {k: np.asarray(v) for k, v in table.items()}


def format_truth_table(table: Mapping[str, np.ndarray]) -> list[str]:
    """The table as aligned lines for a terminal: a line of group titles, a line of column names,
    then one line per method — RMSE per angle against the bones' truth, against the palpated
    landmarks' truth where the table has it, and how often the bands hold the bones' truth."""
    short = {"flexion": "flex", "adduction": "add", "internal_rotation": "int rot"}
    groups = [("RMSE, bones (°)", "rmse", "{:.2f}")]
    if f"rmse_palpated_{cv.ANGLE_NAMES[0]}" in table:
        groups.append(("RMSE, palpated landmarks (°)", "rmse_palpated", "{:.2f}"))
    groups.append(("bands hold the bones", "coverage", "{:.0%}"))
    widths = [max(9, -(-(len(title) + 2) // 3)) for title, _, _ in groups]
    lead = f"  {'':<26} {'':>6}"
    titles = lead + "".join(f"  {title:^{3 * w}}" for (title, _, _), w in zip(groups, widths))
    names = f"  {'method':<26} {'frames':>6}" + "".join(
        "  " + "".join(f"{short[a]:>{w}}" for a in cv.ANGLE_NAMES) for w in widths)
    lines = [titles.rstrip(), names]
    for i, method in enumerate(table["method"]):
        cells = "".join("  " + "".join(
            f"{fmt.format(v) if np.isfinite(v := table[f'{key}_{a}'][i]) else '–':>{w}}" for a in cv.ANGLE_NAMES)
            for (_, key, fmt), w in zip(groups, widths))
        lines.append(f"  {method:<26} {int(table['n_frames'][i]):>6d}{cells}")
    return lines


def describe_pick(best: str, table: Mapping[str, np.ndarray]) -> str:
    """Whether a comparison's pick is also the candidate closest to the truth, as one sentence.

    Parameters
    ----------
    best : str
        The candidate the ELPD ranks first.
    table : Mapping[str, ndarray]
        :func:`errors_against_truth` of the candidates (``method`` = candidate name).

    Returns
    -------
    str

    Examples
    --------
    >>> table = {"method": np.array(["four", "two"]), "rmse_flexion": np.array([0.5, 0.6]),
    ...          "rmse_adduction": np.array([0.4, 0.3]), "rmse_internal_rotation": np.array([1.0, 8.3])}
    >>> describe_pick("four", table)
    "Against the truth, the ELPD's pick four has the lowest RMSE in flexion and internal rotation; two in adduction."
    """
    methods = [str(m) for m in table["method"]]
    closest = {}
    for angle in cv.ANGLE_NAMES:
        rmse = np.asarray(table[f"rmse_{angle}"], float)
        if np.isfinite(rmse).any():
            closest[angle] = methods[int(np.nanargmin(rmse))]

    def words(angles):
        names = [a.replace("_", " ") for a in angles]
        return " and ".join([", ".join(names[:-1]), names[-1]] if len(names) > 1 else names)

    mine = [a for a, name in closest.items() if name == best]
    if len(mine) == len(closest):
        return f"Against the truth, the ELPD's pick {best} has the lowest RMSE in every angle."
    others = "; ".join(f"{name} in {words([a for a in closest if closest[a] == name])}"
                       for name in dict.fromkeys(n for n in closest.values() if n != best))
    return (f"Against the truth, the ELPD's pick {best} has the lowest RMSE in "
            f"{words(mine) if mine else 'no angle'}; {others}.")


def save_truth(folder, table: Mapping[str, np.ndarray], truth_path, ci: float | None = None,
               trial=None, palpated_path=None) -> dict[str, Path]:
    """Write a truth folder: ``truth_errors.csv``, a copy of the truth, and ``truth.json``.

    Parameters
    ----------
    folder : path
    table : Mapping[str, ndarray]
        :func:`errors_against_truth`.
    truth_path : path
        The ``truth_<trial>.csv`` the table was scored against; copied byte for byte into
        ``truth_angles.csv``, so that the report can draw it.
    ci : float, optional
        Credible mass of the bands scored (their nominal coverage).
    trial : path, optional
        The trial file (``<trial>.trc``) whose truth this is, recorded with its SHA-256 like
        the results' trial: the report draws the truth in the figures of results of that file.
        Without it no figure gets the truth.
    palpated_path : path, optional
        The ``truth_palpated_<trial>.csv`` the table's ``rmse_palpated_<angle>`` were scored
        against, recorded with its SHA-256.

    Returns
    -------
    dict of str to pathlib.Path
        ``"table"``, ``"angles"`` and ``"meta"``.
    """
    from probskin.provenance import provenance
    from probskin.storage.atomic import atomic_path
    from probskin.storage.tables import write_csv, write_json

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"table": folder / TABLE_FILE, "angles": folder / ANGLES_FILE, "meta": folder / META_FILE}
    write_csv(paths["table"], table)
    truth_path = Path(truth_path)
    with atomic_path(paths["angles"]) as tmp:
        tmp.write_bytes(truth_path.read_bytes())
    inputs = {"truth": truth_path, **({"trial": trial} if trial is not None else {}),
              **({"palpated_truth": palpated_path} if palpated_path is not None else {})}
    record = provenance(inputs)
    write_json(paths["meta"], {
        "kind": "probskin-truth", "trial": truth_path.name.removeprefix("truth_").removesuffix(".csv"), "ci": ci,
        "provenance": {"versions": record["versions"], "inputs": record["inputs"]},
    })
    return paths


__all__ = ["describe_pick", "errors_against_truth", "format_truth_table", "save_truth", "truth_at"]
