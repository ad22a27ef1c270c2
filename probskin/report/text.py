"""Results in words: the comparison table as a sentence, its Pareto-k warnings as lines."""

from __future__ import annotations

import math
from collections.abc import Sequence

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
    ``dse_blocks`` (the SE over blocks of frames, :func:`probskin.compare.block_dse`) exceeds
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


__all__ = ["CLEAR_DIFFERENCE_SE", "WEAK_DIFFERENCE_SE", "describe_comparison", "pareto_warnings"]
