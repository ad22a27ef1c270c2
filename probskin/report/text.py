"""Results in words: the comparison table as a sentence, its Pareto-k warnings as lines, and a
posterior's key values and cycle curves as table rows and a caption."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

#: A difference smaller than this many standard errors is not called a difference.
CLEAR_DIFFERENCE_SE = 2.0
#: Below this many standard errors a difference is called weak: dse is optimistic here (frames
#: share their artefact and the calibrations' errors; docs/compare.md, Reading ELPD differences).
WEAK_DIFFERENCE_SE = 5.0
#: The sentence adds the block standard error when it exceeds ``dse`` this many times.
BLOCK_WARNING_FACTOR = 2.0


def describe_comparison(table: Sequence[dict]) -> str:
    """The comparison table (best first) in words.

    Each other candidate's ELPD difference to the best is given with its standard error
    (both to two significant figures of the standard error) and their ratio; below
    :data:`CLEAR_DIFFERENCE_SE` standard errors the sentence says the data do not separate
    the two, and below :data:`WEAK_DIFFERENCE_SE` that the difference is weak. Where a row's
    ``dse_blocks`` (the SE over blocks of frames, :func:`probskin.comparison.block_dse`) exceeds
    ``dse`` by :data:`BLOCK_WARNING_FACTOR`, the sentence gives the ratio to it as well; where it
    is NaN (fewer frames than blocks), it says the standard error is optimistic.

    Examples
    --------
    >>> describe_comparison([{"candidate": "four", "elpd_diff": 0.0, "dse": 0.0},
    ...                      {"candidate": "two", "elpd_diff": -4632.0, "dse": 51.3}])
    'four is best; two is worse by 4632 ± 51 (90 SE).'
    """
    best, *others = table
    parts = [f"{best['candidate']} is best"]
    for row in others:
        diff, dse = -float(row["elpd_diff"]), float(row["dse"])
        if dse > 0:
            decimals = max(1 - math.floor(math.log10(dse)), 0)
            ratio = diff / dse
            ratio_text = f"{ratio:.0f}" if ratio >= 10 else f"{ratio:.1f}"
            text = f"{row['candidate']} is worse by {diff:.{decimals}f} ± {dse:.{decimals}f} ({ratio_text} SE)"
            if ratio < CLEAR_DIFFERENCE_SE:
                text += ", which the data do not separate from the best"
            elif ratio < WEAK_DIFFERENCE_SE:
                text += ", a weak difference"
            blocks = row.get("dse_blocks", 0.0)  # absent from older results; None: NaN read back from JSON
            blocks = float("nan") if blocks is None else float(blocks)
            if ratio >= CLEAR_DIFFERENCE_SE and math.isnan(blocks):
                text += (" — too few frames for the SE over blocks of frames, which allows for a misfit "
                         "correlated in time, so this SE is optimistic")
            elif ratio >= CLEAR_DIFFERENCE_SE and blocks > BLOCK_WARNING_FACTOR * dse:
                block_ratio = diff / blocks
                if block_ratio >= WEAK_DIFFERENCE_SE:
                    text += f", {block_ratio:.0f} SE over blocks of frames (± {blocks:.{decimals}f})"
                else:
                    text += (f" — but only {block_ratio:.1f} SE over blocks of frames (± {blocks:.{decimals}f}), "
                             "the misfit being correlated in time")
        elif diff == 0:
            text = f"{row['candidate']} scores the same (identical pointwise log-likelihoods)"
        else:
            text = f"{row['candidate']} is worse by {diff:.3g} in every observation alike (no standard error)"
        parts.append(text)
    return "; ".join(parts) + "."


def pareto_warnings(table: Sequence[dict]) -> list[str]:
    """One line per candidate whose PSIS-LOO has unreliable observations (Pareto k̂ high)."""
    return [f"{row['candidate']}: {row['warning']}" for row in table if row.get("warning")]


#: Key values of the report's table, in its order (those in quantities.csv); the rest are in the file.
KEY_VALUE_ORDER = ("flexion_initial_contact", "peak_flexion_stance", "peak_flexion_stance_timing", "min_flexion_stance",
                   "peak_flexion_swing", "peak_flexion_swing_timing", "rom_flexion", "rom_adduction",
                   "rom_internal_rotation", "max_flexion", "min_flexion", "max_adduction", "min_adduction",
                   "max_internal_rotation", "min_internal_rotation")


def _one(x: float) -> str:
    return f"{x:.1f}" if math.isfinite(x) else "–"


def key_value_rows(quantities: Mapping) -> list[tuple[str, str, str, str, str]]:
    """The ``mean`` rows of a ``quantities.csv`` (its columns) as text: quantity, ``"mean"``,
    ``"median [lower, upper] unit"``, the within-session ``"[lower, upper]"`` (``–`` in files
    written before it was kept) and the between-cycle SD, to one decimal, in :data:`KEY_VALUE_ORDER`."""
    q = quantities
    names, cycle = np.asarray(q["quantity"], dtype=str), np.asarray(q["cycle"], dtype=str)
    order = {n: i for i, n in enumerate(KEY_VALUE_ORDER)}
    rows = []
    for i in sorted(np.flatnonzero(cycle == "mean"), key=lambda i: (order.get(names[i], len(order)), names[i])):
        m, lo, hi, sd = (float(np.asarray(q[k], float)[i]) for k in ("median", "lower", "upper", "between_cycle_sd"))
        unit = str(q["unit"][i]).replace("% cycle", "%")
        s_lo, s_hi = (float(np.asarray(q[k], float)[i]) if k in q else math.nan
                      for k in ("session_lower", "session_upper"))
        rows.append((names[i].replace("_", " "), "mean", f"{_one(m)} [{_one(lo)}, {_one(hi)}] {unit}",
                     f"[{_one(s_lo)}, {_one(s_hi)}] {unit}" if math.isfinite(s_lo) else "–",
                     f"{_one(sd)} {unit}" if math.isfinite(sd) else "–"))
    return rows


def gap_reasons(quantities: Mapping) -> list[str]:
    """Why rows of a ``quantities.csv`` (its columns) are empty, each reason once, capitalised;
    empty for a file without the ``reason`` column (written before it was kept) or with none."""
    reasons = np.asarray(quantities.get("reason", ()), dtype=object).astype(str)
    cycles = np.asarray(quantities.get("cycle", ()), dtype=object).astype(str)
    empty = ("", "nan")
    found = list(dict.fromkeys(r for r, c in zip(reasons, cycles) if c != "mean" and r not in empty))
    # a mean row's reason that quotes a cycle's is said once
    found += [r for r in dict.fromkeys(r for r, c in zip(reasons, cycles) if c == "mean" and r not in empty)
              if not any(f in r for f in found)]
    return [r[0].upper() + r[1:] for r in found]


def monte_carlo_sentence(record) -> str:
    """A posterior's ``monte_carlo`` diagnostics (:func:`probskin.inference.settings.monte_carlo`) in
    one sentence; ``""`` without the error (no frame with bands, or a result written before it was kept)."""
    if not record or "band_edge_se_sd" not in record:
        return ""
    degrees = (" (" + " / ".join(f"{v:.2f}" for v in record["band_edge_se_deg"]) + " deg)"
               if record.get("band_edge_se_deg") else "")
    lowered = (f"; {record['kept_draws']} draws kept per frame lowered the ESS targets to "
               f"{record['target_ess_bulk']:.0f} bulk and {record['target_ess_tail']:.0f} tail, so raise --draws to "
               "shrink it" if record.get("lowered") else "")
    return (f"Monte Carlo error of each band edge about {record['band_edge_se_sd']:.2f} posterior SD{degrees}, from a "
            f"median tail ESS of {record['median_tail_ess']:.0f}{lowered}.")


def compare_band_note(diagnostics: Mapping[str, Mapping]) -> str:
    """Why the best-scoring candidate of a comparison need not have the narrowest band: each
    candidate's band SD of internal rotation by part, median over frames (and the largest),
    from its ``diagnostics`` (``band_parts_sd_deg``, ``per_frame``); ``""`` if any lacks them."""
    if not diagnostics or not all(d.get("band_parts_sd_deg") for d in diagnostics.values()):
        return ""

    def largest(d: Mapping, part: str) -> str:
        values = np.asarray((d.get("per_frame") or {}).get(f"band_sd_{part}_internal_rotation", ()), float)
        return f" (up to {np.nanmax(values):.0f})" if np.isfinite(values).any() else ""

    sds = "; ".join(f"{name}: " + ", ".join(f"{part} {sd[2]:.1f}{largest(d, part)}"
                                           for part, sd in d["band_parts_sd_deg"].items())
                    for name, d in diagnostics.items())
    return (f"Band SD of internal rotation by part, median over frames (largest), deg — {sds}. ELPD scores how well "
            "each shape model predicts the markers; the band adds what the markers cannot see (the artefact, which "
            "grows away from the calibrated postures, and landmark error), so the best-scoring model need not have "
            "the narrowest band.")


def cycles_caption(curves, quantities: Mapping, ci: float) -> str:
    """The caption of a posterior's cycle figure (:func:`probskin.report.figures.plot_cycles`):
    what is drawn, how the cycles were found, and whether the two bands coincide (a posterior
    sampled with ``--band markers`` carries no shared part to leave out)."""
    events = np.asarray(quantities.get("events", ()), dtype=str)
    found = str(events[0]) if events.size else "not recorded"
    _, lower, upper = curves.band("absolute")
    _, s_lower, s_upper = curves.band("session")
    same = np.allclose(s_lower, lower, equal_nan=True) and np.allclose(s_upper, upper, equal_nan=True)
    if curves.labels[0] != "trial":
        what = (f"Each of the {curves.mean} gait cycles normalised to 0–100 % (foot strike to foot strike; cycles: "
                f"{found}): thin grey, each cycle's posterior median; solid, the mean cycle's median (per draw the "
                f"mean over the complete cycles); light, its {ci:.0%} absolute band; darker, its within-session band, "
                "which leaves out the calibration's shared parts and is the one to compare trials of one session by. "
                "Dashed: the mean foot off.")
    else:
        what = (f"The whole trial as one cycle ({found}): its posterior median with the {ci:.0%} absolute band "
                "(light) and within-session band (darker).")
    return what + (" The two bands coincide here: this posterior carries no part shared by the session's trials "
                   "(sampled with --band markers)." if same else "")


def _record_row(summary, sentence, absent: str) -> str:
    """``sentence(summary)``, ``absent`` when there is no record, or that the record is not readable."""
    if summary is None:
        return absent
    try:
        return sentence(summary)
    except ValueError:
        return "not readable (the record is not probskin's)"


def landmark_row(summary) -> str:
    """The landmark posterior's sentence, or why there is none."""
    from probskin.inference.landmarks import landmark_sentence

    return _record_row(summary, landmark_sentence,
                       "their prior (no landmark posterior: none asked for, no landmarks, or an older result)")


def amplitude_row(summary) -> str:
    """The artefact amplitude's sentence, or why there is none."""
    from probskin.inference.amplitude import amplitude_sentence

    return _record_row(summary, amplitude_sentence,
                       "one size for every trial (no amplitude: no discrepancy prior, or an older result)")


__all__ = ["CLEAR_DIFFERENCE_SE", "KEY_VALUE_ORDER", "WEAK_DIFFERENCE_SE", "amplitude_row", "compare_band_note",
           "cycles_caption",
           "describe_comparison", "gap_reasons", "key_value_rows", "landmark_row", "monte_carlo_sentence",
           "pareto_warnings"]
