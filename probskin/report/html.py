"""One self-contained HTML report of finished result folders (figures embedded as PNG).

:func:`render_report` turns loaded results (:func:`probskin.results.read.load_result`) into a single
HTML page — no scripts, images as base64 ``data:`` URIs, links only to the documentation
site (:data:`DOCS_URL`), so it reads offline and prints — and :func:`write_report` reads
the folders and writes the page atomically.
Each kind of folder has one section writer in :data:`SECTIONS`.
"""

from __future__ import annotations

import base64
import contextlib
import html
import io
import json
import re
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextvars import ContextVar
from pathlib import Path

import numpy as np

from probskin import conventions as cv
from probskin.errors import InputError
from probskin.report import figures, mcmc
from probskin.report.text import (amplitude_row, cycles_caption, describe_comparison, gap_reasons, key_value_rows,
                                  landmark_row, monte_carlo_sentence, pareto_warnings)
from probskin.results.layout import trial_key
from probskin.results.read import load_result

#: Estimation methods overlaid as baselines on a posterior of the same trial.
BASELINE_METHODS = ("local", "lu")
#: Resolution of the embedded figures, dots per inch.
DPI = 90
#: The documentation site (built from the repository's docs/ folder), which the page links to.
DOCS_URL = "https://probskin.readthedocs.io/en/latest/"

#: The page's style sheet (``report.css`` beside this module).
_CSS = Path(__file__).with_name("report.css").read_text(encoding="utf-8")


def _e(x) -> str:
    """Any value as HTML text: the one escaping helper for everything this page inserts.

    Every value from a result folder (names, notes, options, paths, frame numbers, numbers)
    reaches the page through here, in element text and in attribute values alike, so no
    ``<``, ``>``, ``&`` or quote from a folder's files can open a tag or leave an attribute.
    """
    return html.escape(str(x), quote=True)


def _num(x, fmt: str = ".3g") -> str:
    if x is None:
        return "–"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    x = float(x)
    return "–" if not np.isfinite(x) else format(x, fmt)


def _table(rows: Sequence[Sequence], header: Sequence[str] | None = None, fmt: str = ".3g",
           css: str | None = None) -> str:
    out = [f'<table class="{_e(css)}">' if css else "<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>")
    for row in rows:
        cells = []
        for i, cell in enumerate(row):
            numeric = isinstance(cell, (int, float, np.number)) and not isinstance(cell, bool)
            text = _e(_num(cell, fmt) if numeric else cell)
            tag = "th" if i == 0 and not header else "td"
            cells.append(f'<{tag}{" class=num" if numeric else ""}>{text}</{tag}>')
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


#: Called after each figure is drawn (the report's progress bar; nothing by default).
_FIGURE_DRAWN: ContextVar[Callable[[], None]] = ContextVar("figure_drawn", default=lambda: None)


@contextlib.contextmanager
def _progress_bar(enabled: bool) -> Iterator[None]:
    """A progress bar on stderr that advances as each figure of the report is drawn."""
    from tqdm import tqdm

    with tqdm(desc="report", unit="figure", disable=not enabled, file=sys.stderr, mininterval=0.5) as bar:
        token = _FIGURE_DRAWN.set(lambda: bar.update(1))
        try:
            yield
        finally:
            _FIGURE_DRAWN.reset(token)


def _figure(axes, caption: str) -> str:
    """A figure function's drawing (its returned Axes) as an embedded PNG with its caption."""
    buf = io.BytesIO()
    axes.figure.savefig(buf, format="png", dpi=DPI)
    _FIGURE_DRAWN.get()()
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    alt = re.split(r"(?<=[.!?])\s+", caption.strip(), maxsplit=1)[0]  # the first sentence, decimals kept
    return (f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def _provenance(prov: Mapping) -> str:
    versions = " · ".join(f"{k} {v}" for k, v in dict(prov.get("versions", {})).items())
    rows = [("versions", versions or "not recorded")]
    for role, item in dict(prov.get("inputs", {})).items():
        sha = (item or {}).get("sha256")
        rows.append((role, f"{(item or {}).get('path', '')}" + (f"  (sha256 {sha[:16]}…)" if sha else "")))
    if not prov.get("inputs"):
        rows.append(("inputs", "not recorded"))
    rows.append(("seed", "none" if prov.get("seed") is None else str(prov["seed"])))
    options = prov.get("options")
    if options:
        rows.append(("options", json.dumps(dict(options))))
    return "<h4>Provenance</h4>\n" + _table(rows)


def _median(values) -> float:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else float("nan")


def _truth_of(result, context, frames=None) -> tuple[Mapping | None, str]:
    """The true angles of ``result``'s trial, from a truth folder among the report's of the same
    trial file (same SHA-256), and a sentence for the figure's caption ("" without one).

    ``frames`` are the frames to be drawn (default ``result``'s ``columns()``'); a truth that
    does not cover them is left out, with a sentence saying so, rather than failing the report.
    """
    from probskin.report.truth import truth_at

    key = trial_key(result)[0]
    match = next((t for t in context["truths"] if key is not None and trial_key(t)[0] == key), None)
    if match is None:
        return None, ""
    try:
        truth_at(match.truth, result.columns()["frame"] if frames is None else frames)
    except ValueError as err:
        return None, f"The truth of this trial ({match.path}) is not drawn: {err}"
    return match.truth, f"Thin solid black: the true angles ({match.path})."


def _static_part(result) -> list[str]:
    """The static's picture, where the folder keeps one (``static.json``)."""
    from probskin.report.static import plot_static
    from probskin.static_picture import StaticPicture

    picture = StaticPicture.load(result.path) if result.path is not None else None
    if picture is None:
        return []
    return ["<h4>The static</h4>", _figure(plot_static(picture), (
        f"The markers of posture {picture.posture!r} ({picture.source}) from the front and the lateral side, in the "
        "thigh's frame: landmarks red (hollow diamonds: virtual, computed rather than placed), the thigh's cluster "
        "blue, the shank's green, other markers grey, and each segment's axes (x anterior red, y proximal green, "
        "z right blue; the shank's drawn at the ankle centre). The lateral markers should stand lateral, the hip "
        "centre above the knee, each cluster on its segment."))]


# --------------------------------------------------------------------------- estimate
def _estimate_section(result, context) -> str:
    s = result.summary()
    rms = s.get("median_rms_mm", {})
    rows = [
        ("method", s["method"]), ("shape", s["shape"]), ("calibrations", ", ".join(s["calibrations"])),
        ("driving angles δ", ", ".join(s.get("delta", [])) or "none (rigid)"), ("side", s["side"]),
        ("frames estimated", f"{s['n_frames_estimated']} of {s['n_frames']}"),
        ("frame status", ", ".join(f"{k}: {v}" for k, v in s.get("status_counts", {}).items())),
        *((f"median {seg} RMS residual (mm)", rms.get(seg)) for seg in cv.SEGMENTS),
        ("max knee-centre mismatch (mm)", s.get("max_knee_mismatch_mm")),
    ]
    truth, truth_note = _truth_of(result, context)
    return "\n".join([
        "<h3>Summary</h3>", _table(rows), _provenance(result.provenance), *_static_part(result),
        "<h3>Knee angles</h3>",
        _figure(figures.plot_angles(result, label=result.label, truth=truth),
                ("Knee angles over time (Grood & Suntay, degrees). Gaps are frames that could not be estimated. "
                 + truth_note).strip()),
        "<h3>Residuals</h3>",
        _figure(figures.plot_residuals(result),
                "Per-segment marker RMS residual, the distance between the knee centre seen from the thigh and "
                "from the shank (about 0 for lu and proposed, which constrain it), and the interpolation weights "
                "λ (0 and 1 are the calibrated postures). Red ticks: frames that did not converge."),
    ])


# --------------------------------------------------------------------------- sample
def _sample_rows(result) -> list:
    d = result.diagnostics
    cols = result.columns()
    settings = d.get("settings", {})
    per = d.get("per_frame") or {}
    rows = [
        ("shape", f"{result.shape}: {', '.join(result.calibrations)}" if result.shape else "not recorded"),
        ("frames", (f"{d.get('n_frames')} in the trial, {d.get('n_sampled')} sampled, {d.get('n_ok', 0)} with "
                    f"bands, {d.get('n_failed')} without")),
        ("credible mass of the bands", d.get("ci")),
        ("what the bands include", d.get("band_includes", "not recorded: marker noise only (an older result)")),
        ("band SD by part, median over frames (deg)",
         "; ".join(f"{part} {' / '.join(_num(v, '.2f') for v in sd)}" for part, sd in d["band_parts_sd_deg"].items())
         + " (flexion / adduction / internal rotation)" if d.get("band_parts_sd_deg") else "not recorded"),
        ("artefact amplitude per segment", amplitude_row(d.get("artefact_amplitude"))),
        ("landmark offsets given the trial", landmark_row(d.get("landmark_posterior"))),
        ("prior width τ of λ", settings.get("tau")),
        ("likelihood", settings.get("likelihood")),
        ("noise σ thigh, shank (mm)", ", ".join(_num(x) for x in d.get("sigma_mm", []))),
        ("Monte Carlo error of the band edges", monte_carlo_sentence(d.get("monte_carlo")) or "not recorded"),
    ]
    for angle in cv.ANGLE_NAMES:
        width = np.asarray(cols[f"{angle}_upper"], float) - np.asarray(cols[f"{angle}_lower"], float)
        rows.append((f"median band width, {angle} (deg)", _median(width)))
    if per:
        rhat = np.stack([np.asarray(per[f"rhat_{a}"], float) for a in cv.ANGLE_NAMES])
        bulk = np.stack([np.asarray(per[f"ess_bulk_{a}"], float) for a in cv.ANGLE_NAMES])
        rows += [("largest R-hat", float(np.nanmax(rhat))), ("smallest bulk ESS", float(np.nanmin(bulk))),
                 ("median τ (steps)", _median(per["tau_steps"])),
                 ("median acceptance", _median(per["acceptance"]))]
    return rows


def _failed_list(d: Mapping, limit: int = 12) -> str:
    failed = list(d.get("failed_frames", []))
    if not failed:
        return "<p>Every sampled frame passed the convergence checks.</p>"
    items = "".join(f"<li>frame {_e(f.get('frame'))}: {_e('; '.join(map(str, f.get('reasons', []))))}</li>"
                    for f in failed[:limit])
    more = f"<li>… and {len(failed) - limit} more (diagnostics.json)</li>" if len(failed) > limit else ""
    return f"<p>{len(failed)} frames without bands:</p><ul>{items}{more}</ul>"


def _named(estimates) -> dict:
    """Legend names of estimates: method and shape where those are unique, else the full labels."""
    short = [f"{e.method} ({e.shape_kind})" for e in estimates]
    return dict(zip(short if len(set(short)) == len(short) else [e.label for e in estimates], estimates))


def _baselines(result, estimates) -> tuple[dict, str]:
    key = trial_key(result)
    if key[0] is None:
        return {}, "This posterior's provenance does not name its trial, so no estimate could be matched to it."
    chosen = _named([e for e in estimates if e.method in BASELINE_METHODS and trial_key(e) == key])
    note = (f"Baselines of the same trial: {', '.join(chosen)}." if chosen else
            "No local or lu estimate of this trial is among the report's folders.")
    return chosen, note


def _cycles_part(result, ci: float) -> list[str]:
    """The cycle figure and the key-value table of a sample folder with ``quantities.csv`` and
    ``cycles_long.csv``, or one line saying the folder has none."""
    if not getattr(result, "has_cycles", False):
        return ['<p class="note">No gait cycles or key values: this folder has no quantities.csv and '
                "cycles_long.csv (probskin sample writes them; PosteriorResult.save and folders written before them "
                "do not).</p>"]
    curves = result.cycle_curves
    drawn = bool(np.isfinite(curves.band("absolute")[0][curves.mean]).any())
    return ["<h4>Gait cycles</h4>" if curves.labels[0] != "trial" else "<h4>The trial normalised</h4>",
            _figure(figures.plot_cycles(curves), cycles_caption(curves, result.quantities, ci)) if drawn else
            '<p class="note">Nothing to draw: no cycle has bands at every frame.</p>',
            *(f'<p class="note">{html.escape(line)}</p>' for line in gap_reasons(result.quantities)),
            "<h4>Key values</h4>",
            _table(key_value_rows(result.quantities), ("quantity", "cycle", f"median [{ci:.0%} interval]",
                                                       "within-session interval", "between-cycle SD")),
            ("<p>The interval is the estimation uncertainty (probskin's), over draws of the mean over cycles; the "
             "within-session interval leaves out what trials calibrated on the same statics share (compare two "
             "such trials with probskin contrast); the between-cycle SD is the subject's stride-to-stride "
             "variability, the SD of the cycles' medians. Every cycle's row is in quantities.csv, the curves in "
             "cycles_long.csv.</p>")]


def _sample_body(result, context, frame: int | None, arviz: bool) -> str:
    d = result.diagnostics
    ci = d.get("ci", 0.9)
    baselines, note = _baselines(result, context["estimates"])
    truth, truth_note = _truth_of(result, context)
    parts = [_table(_sample_rows(result)), _provenance(result.provenance), *_static_part(result), "<h4>Knee angles</h4>",
             _figure(figures.plot_angles(result, baselines, truth=truth),
                     f"Posterior median (solid) and {ci:.0%} equal-tailed credible band (shaded) of each knee angle; "
                     f"dashed: the MAP, the deterministic estimate that seeds the sampler. {note} "
                     f"Frames that failed a convergence check have no band. {truth_note}".strip())]
    if arviz or getattr(result, "has_cycles", False):  # compare's candidates have none: no line for each
        parts += _cycles_part(result, ci)
    if not d.get("per_frame"):
        parts.append('<p class="note">No frame was sampled: there are no diagnostics or MCMC plots.</p>')
        return "\n".join(parts)
    t = d.get("thresholds", {})
    if figures.band_parts(d):
        parts += ["<h4>What the band is made of</h4>",
                  _figure(figures.plot_band_parts(d),
                          "Per frame, the SD of each part of the band: the marker model (grey), landmark palpation "
                          "error (purple) and the shape model's rigid discrepancy (green), and all three together "
                          "(black). The shape part is zero at the calibrated postures and grows away from them; the "
                          "landmark part is one offset shared by the whole trial. A large landmark part narrows with "
                          "a more careful palpation, a large shape part with postures closer to the motion.")]
    parts += ["<h4>Convergence per frame</h4>",
              _figure(figures.plot_diagnostics(d),
                      f"Per frame: R-hat over walkers (band reported below {_num(t.get('max_rhat'))}), bulk and "
                      f"tail effective sample size (at least {_num(t.get('min_ess_bulk'))} and "
                      f"{_num(t.get('min_ess_tail'))}), "
                      "integrated autocorrelation time in steps, and acceptance fraction. Dashed: thresholds; red "
                      "ticks: failed frames."),
              _failed_list(d)]
    if arviz:
        f = mcmc.worst_frame(d) if frame is None else frame
        why = "the frame with the largest R-hat" if frame is None else "the frame asked for"
        dt = result.datatree
        parts += [f"<h4>MCMC plots of frame {_e(f)} ({why})</h4>",
                  _figure(mcmc.plot_trace(dt, f), "Trace: each walker's draws (right) and their densities "
                          "(left); overlapping densities and stationary traces mean the walkers agree."),
                  _figure(mcmc.plot_rank(dt, f), "Rank plot: per walker, the difference between the ECDF of its "
                          "fractional ranks and the uniform one; flat curves around zero mean well-mixed "
                          "walkers, and p is ArviZ's uniformity test (p below α flags disagreeing walkers). "
                          "emcee walkers are correlated, so this looks worse than independent chains would."),
                  _figure(mcmc.plot_pair(dt, f), "Pairwise draws of the knee angles (and λ): correlations show "
                          "which angles the markers cannot tell apart at this frame.")]
    return "\n".join(parts)


def _sample_section(result, context) -> str:
    return _sample_body(result, context, context["frame"], arviz=True)


# --------------------------------------------------------------------------- compare
def _compare_section(result, context) -> str:
    from probskin.report.truth import describe_pick, errors_against_truth

    truth, truth_note = _truth_of(result, context, result.angle_columns()["frame"])
    header = ["candidate", "postures", "elpd", "se", "elpd_diff", "dse", "dse over blocks of frames", "p_loo",
              "refitted exactly", "Pareto k > 0.7 left"]
    rows = [[r["candidate"], ", ".join(r.get("postures", [])), r["elpd"], r["se"], r["elpd_diff"], r["dse"],
             r.get("dse_blocks"), r["p_loo"], r.get("n_refit", ""), r.get("n_high_khat", "")] for r in result.table]
    pick = ""
    if truth is not None:
        errors = errors_against_truth({r["candidate"]: result.posteriors[r["candidate"]] for r in result.table}, truth)
        header += [f"RMSE against the truth, {a.replace('_', ' ')} (deg)" for a in cv.ANGLE_NAMES]
        for i, row in enumerate(rows):
            row += [_num(errors[f"rmse_{a}"][i], ".2f") for a in cv.ANGLE_NAMES]
        pick = " " + describe_pick(result.best, errors)
    warnings = pareto_warnings(result.table)
    parts = [
        f'<p class="verdict">{_e(describe_comparison(result.table) + pick)}</p>',
        _table(rows, header, fmt=".1f"),
        (f"<p>{_e(result.n_observations)} marker observations scored (frames sampled by every candidate × visible "
         "markers). Observations where PSIS is unreliable (Pareto k̂ > 0.7) are refitted exactly: their frame is "
         "sampled again without that marker. Judge a difference by its own standard error dse: a few dse or less "
         f'is no difference the data resolve (<a href="{_e(DOCS_URL)}compare.html">the documentation</a>, '
         "Reading ELPD differences).</p>"),
    ]
    if warnings:
        parts.append('<div class="note"><p>Pareto k̂ warnings:</p><ul>'
                     + "".join(f"<li>{_e(w)}</li>" for w in warnings) + "</ul></div>")
    parts += [_provenance(result.provenance),
              _figure(figures.plot_compare(result, truth=truth),
                      "Left: ELPD ± SE per candidate (black) and each one's difference to the best ± dse (grey, "
                      "placed at the best's ELPD plus the difference). Right: each candidate's posterior median "
                      f"angles over time with their credible bands, coloured by shape model as in every figure. "
                      "Below: each candidate's band SD of internal rotation by part, which says why the best-scoring "
                      f"model need not have the narrowest band. {truth_note}".strip())]
    for row in result.table:
        name = row["candidate"]
        parts += [f"<h3>Candidate {_e(name)}</h3>", f'<p class="path">{_e(result.posteriors[name].path)}</p>',
                  _sample_body(result.posteriors[name], context, None, arviz=False)]
    return "\n".join(parts)


# --------------------------------------------------------------------------- batch
#: summary.csv columns shown in the report (all of them are in the file) and their short headers;
#: ``model`` tells apart the rows of one compare unit (one per candidate).
BATCH_COLUMNS = {
    "unit": "unit", "model": "candidate", "status": "status", "n_frames_estimated": "frames",
    "thigh_rms_mm": "thigh RMS (mm)", "shank_rms_mm": "shank RMS (mm)", "flexion_band": "flexion band (deg)",
    "adduction_band": "adduction band (deg)", "internal_rotation_band": "int. rotation band (deg)",
    "n_frames_failed_diagnostics": "frames without band", "elpd_diff": "elpd_diff", "dse": "dse",
}
#: Rows of the study table shown before pointing to summary.csv.
MAX_BATCH_ROWS = 150


def _batch_section(result, context) -> str:
    s, summary = result.study, result.summary
    n = len(summary.get("unit", ()))
    filled = lambda c: any(str(v) not in ("", "nan") for v in summary[c])  # noqa: E731
    cols = [c for c in BATCH_COLUMNS if c in summary and filled(c)]
    rows = [[summary[c][i] for c in cols] for i in range(min(n, MAX_BATCH_ROWS))]
    header = [BATCH_COLUMNS[c] for c in cols]
    parts = [
        _table([("units", s.get("n_units")), ("finished", s.get("n_ok")), ("failed", s.get("n_failed")),
                ("subjects", len(s.get("subjects", ()))), ("methods", ", ".join(s.get("methods", ()))),
                ("models", ", ".join(s.get("models", {}) or ()))]),
        "<h3>Units</h3>",
        _table(rows, header, fmt=".3g", css="units"),
    ]
    if n > MAX_BATCH_ROWS:
        parts.append(f"<p>First {MAX_BATCH_ROWS} of {n} rows; every row and column is in summary.csv.</p>")
    failed = [u for u in s.get("units", ()) if u.get("status") == "failed"]
    if failed:
        parts.append('<div class="note"><p>Failed units:</p><ul>'
                     + "".join(f"<li>{_e(u['id'])}: {_e(u.get('error', ''))}</li>" for u in failed[:50])
                     + "</ul></div>")
    for note in s.get("notes", ())[:20]:
        parts.append(f'<p class="path">note: {_e(note)}</p>')
    parts.append(_provenance(result.provenance))
    kv = result.key_values
    panels = [q for q in figures.FOREST_QUANTITIES if q in set(np.asarray(kv.get("quantity", ()), dtype=str))]
    if panels:
        units = len(set(np.asarray(kv["unit"], dtype=str)))
        parts += ["<h3>Key values across subjects</h3>",
                  _figure(figures.plot_key_values_forest(result, panels),
                          f"Per sample unit ({units}), the posterior median (dot) and credible interval (line) of "
                          f"each key value's mean over the unit's cycles ({', '.join(p.replace('_', ' ') for p in panels)}"
                          "): the spread between rows is the subjects', a line's length probskin's uncertainty. Every "
                          "key value of every unit is in key_values.csv.")]
    curves = result.curves
    if curves.get("curve") is not None and len(curves["curve"]):
        parts.append("<h3>Normalised curves across subjects</h3>")
        for curve, trial in dict.fromkeys(zip(np.asarray(curves["curve"]), np.asarray(curves["trial"]))):
            parts.append(_figure(
                figures.plot_study_curves(result, curve, trial),
                f"The seed's Fig. 2/3 view of {trial}: time 0 at the start, 0.5 at the turning point, 1 at the end; "
                "angle 0 and 1 at each subject's calibrated extreme postures. Dotted: each subject; solid: mean ± SD. "
                "An estimator free of the artefact's offset reaches 0 and 1 at the turns."))
    return "\n".join(parts)


# --------------------------------------------------------------------------- truth
def _truth_section(result, context) -> str:
    t = result.table
    ci = result.meta.get("ci")
    palpated = all(f"rmse_palpated_{a}" in t for a in cv.ANGLE_NAMES)
    header = ("method", "frames", *(f"RMSE {a.replace('_', ' ')} (deg)" for a in cv.ANGLE_NAMES),
              *(f"RMSE against the palpated landmarks, {a.replace('_', ' ')} (deg)" for a in cv.ANGLE_NAMES
                if palpated),
              *(f"truth in band, {a.replace('_', ' ')}" for a in cv.ANGLE_NAMES),
              *(f"median band width, {a.replace('_', ' ')} (deg)" for a in cv.ANGLE_NAMES))
    rows = []
    for i, method in enumerate(t["method"]):
        cover = [t[f"coverage_{a}"][i] for a in cv.ANGLE_NAMES]
        rows.append((method, int(t["n_frames"][i]), *(float(t[f"rmse_{a}"][i]) for a in cv.ANGLE_NAMES),
                     *(float(t[f"rmse_palpated_{a}"][i]) for a in cv.ANGLE_NAMES if palpated),
                     *(f"{c:.0%}" if np.isfinite(c) else "–" for c in cover),
                     *(float(t[f"band_width_{a}"][i]) for a in cv.ANGLE_NAMES)))
    nominal = f"; a {ci:.0%} band should hold it in about {ci:.0%} of frames" if isinstance(ci, (int, float)) else ""
    drawn = (" The true angles are drawn as a thin solid black line in the figures of this trial's results among "
             "the report's folders." if result.truth and trial_key(result)[0] is not None else "")
    beside = (" Beside it, the error against the truth as the subject's palpated landmarks define it (the true bone "
              "motion in the anatomical frames those landmarks build): what compensating the artefact alone can "
              "reach, since no method sees a landmark's palpation offset; the first error is what a user gets."
              if palpated else "")
    return "\n".join([
        (f"<p>The simulator knows the bones' true knee angles. Each method's root-mean-square error against them, "
         f"per angle, and how often the posterior's bands hold the truth{_e(nominal)}. Lower errors mean the "
         f"method compensates more of the soft-tissue artefact.{beside}{drawn}</p>"),
        _table(rows, header, fmt=".2f", css="units"),
        _provenance(result.provenance),
    ])


# --------------------------------------------------------------------------- overview
def _trial_name(result) -> str:
    trial = dict(result.provenance.get("inputs", {})).get("trial")
    if not trial:
        return "not recorded"
    path, bracket, window = str(trial["path"]).partition("[")
    return Path(path).name + (f" [{window}" if bracket else "")


def _overview(results, context) -> str:
    rows = [(f"{i}", SECTIONS[r.kind][0], r.label, _trial_name(r), str(r.path)) for i, r in enumerate(results, 1)]
    parts = ["<h2>Overview</h2>", _table(rows, ("#", "kind", "what", "trial", "folder"))]
    groups = {}
    for r in results:
        if r.kind == "estimate" and trial_key(r)[0] is not None:
            groups.setdefault(trial_key(r), []).append(r)
    for group in groups.values():
        if len(group) > 1:
            (name, first), *others = _named(group).items()
            truth, truth_note = _truth_of(first, context)
            parts.append(_figure(
                figures.plot_angles(first, dict(others), label=name, title=f"estimates of {_trial_name(first)}",
                                    truth=truth),
                f"Every estimate of {_trial_name(first)} among the folders, overlaid: where the methods differ, the "
                "soft-tissue artefact is handled differently (local ignores the joint, lu keeps one rigid shape, "
                f"proposed interpolates the calibrated shapes). {truth_note}".strip()))
    return "\n".join(parts)


#: Folder kind -> (section title, writer of the section's body).
def _contrast_section(result, context) -> str:
    t = result.table
    rows = [[t["quantity"][i], t["unit"][i], t["difference"][i], t["lower"][i], t["upper"][i], t["p_positive"][i]]
            for i in range(len(t["quantity"]))]
    return _table(rows, ("quantity", "unit", "difference (second − first)", "lower", "upper", "P(> 0)"))


SECTIONS = {
    "estimate": ("Estimate", _estimate_section),
    "contrast": ("Contrast", _contrast_section),
    "sample": ("Posterior", _sample_section),
    "compare": ("Comparison", _compare_section),
    "batch": ("Study", _batch_section),
    "truth": ("Truth", _truth_section),
}


def render_report(results: Sequence, frame: int | None = None) -> str:
    """The HTML page of loaded result folders.

    Parameters
    ----------
    results : sequence of EstimateFolder, SampleFolder, CompareFolder, BatchFolder or TruthFolder
        In the order of the sections.
    frame : int, optional
        Frame of the MCMC trace/rank/pair plots of every posterior; default each posterior's
        frame with the largest R-hat.

    Returns
    -------
    str
    """
    from probskin import __version__

    context = {"estimates": [r for r in results if r.kind == "estimate"], "frame": frame,
               "truths": [r for r in results if r.kind == "truth" and r.truth]}
    toc, body = [], []
    for i, result in enumerate(results, start=1):
        title, writer = SECTIONS[result.kind]
        heading = f"{title}: {result.label}"
        toc.append(f'<li><a href="#r{i}">{_e(heading)}</a></li>')
        heading = f"{i}. {heading}"
        body.append(f'<section id="r{i}"><h2>{_e(heading)}</h2><p class="path">{_e(result.path)}</p>\n'
                    f"{writer(result, context)}</section>")
    return "\n".join([
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>probskin report: {len(results)} result folder{'s' if len(results) != 1 else ''}</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>probskin report</h1>",
        (f"<p>Knee angles corrected for the soft-tissue artefact, from {len(results)} finished result folder"
         f"{'s' if len(results) != 1 else ''}; drawn by probskin {__version__} without re-running anything. "
         "Angles follow Grood &amp; Suntay (degrees; flexion, adduction and internal rotation positive). "
         f'How to read each figure: <a href="{_e(DOCS_URL)}report.html">{_e(DOCS_URL)}report.html</a>.</p>'),
        "<nav><h2>Contents</h2><ol>", *toc, "</ol></nav>",
        _overview(results, context),
        *body, "</body></html>", "",
    ])


def write_report(folders: Sequence, out, frame: int | None = None, progress: bool = False) -> Path:
    """Read result folders and write their report as one HTML file, atomically.

    Parameters
    ----------
    folders : sequence of path
        Folders written by ``estimate``, ``sample`` or ``compare``.
    out : path
        The HTML file; its folder is created if needed.
    frame : int, optional
        See :func:`render_report`.
    progress : bool
        Show a progress bar (tqdm, on stderr) of the figures drawn, once every folder has been
        read and checked.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    InputError
        If there are no folders, one is not a result folder, or ``frame`` was not sampled.
    """
    from probskin.storage.atomic import write_text

    if not folders:
        raise InputError("Expected at least one result folder to report on, got none.")
    results = [load_result(f) for f in folders]
    if frame is not None:  # every input checked before the progress bar starts: errors come alone
        for result in results:
            if result.kind == "sample" and result.diagnostics.get("per_frame"):
                mcmc.check_frame(result.datatree, frame)
    with _progress_bar(progress):
        page = render_report(results, frame)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out, page)
    return out


__all__ = ["BASELINE_METHODS", "SECTIONS", "render_report", "write_report"]
