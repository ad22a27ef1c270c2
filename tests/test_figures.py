"""What the figures draw: each plot function's lines hold the data given, its bands lie between
the bounds given, its labels name the angles and units, and ``ax=`` draws where it is told.

The inputs are small results made here (anything with the accessors the figures read:
``columns()``, ``residual_columns()``, ``diagnostics``, ``table``, ``angle_columns()``,
``key_values``, ``curves``), so every drawn value has a known answer; the figures of real
results and folders are exercised in test_report.py.
"""

from dataclasses import dataclass, field

import matplotlib.pyplot as plt
import numpy as np
import pytest
from _paths import STATICS
from matplotlib.collections import PolyCollection

from probskin import conventions as cv
from probskin.normalised import mean_sd, normalise_curve
from probskin.quantities.curves import CycleCurves
from probskin.report import figures as fg
from probskin.report.static import plot_static

N = 25
TIME = np.linspace(0.0, 1.2, N)
FRAMES = np.arange(1, N + 1)
PARTS = ("markers", "landmarks", "shape")


def angles(offset: float = 0.0) -> dict[str, np.ndarray]:
    """Three knee angles over TIME, deg: a distinct curve each."""
    return {a: 10.0 * (j + 1) * np.sin(2 * np.pi * TIME + j) + 20.0 * (a == "flexion") + offset
            for j, a in enumerate(cv.ANGLE_NAMES)}


@dataclass(frozen=True)
class Estimate:
    """What the figures read of an estimate (or its folder)."""

    cols: dict
    residuals: dict

    def columns(self):
        return self.cols

    def residual_columns(self):
        return self.residuals


@dataclass(frozen=True)
class Posterior:
    """What the figures read of a posterior (or its folder)."""

    cols: dict
    diagnostics: dict
    ci: float = 0.9

    def columns(self):
        return self.cols


@dataclass(frozen=True)
class Comparison:
    table: list
    cols: dict
    posteriors: dict = field(default_factory=dict)

    def angle_columns(self):
        return self.cols


@dataclass(frozen=True)
class Study:
    """What the study figures read of a batch folder."""

    key_values: dict
    curves: dict
    curves_subjects: dict
    study: dict = field(default_factory=lambda: {"ci": 0.8})
    path: str = "study"


def estimate(offset: float = 0.0, lam: bool = True) -> Estimate:
    cols = {"frame": FRAMES, "time": TIME, **angles(offset)}
    status = np.array(["converged"] * N, dtype=object)
    status[[4, 9]] = "max_iter"
    residuals = {"frame": FRAMES, "time": TIME, "thigh_rms_mm": 1.0 + 0.1 * FRAMES, "shank_rms_mm": 2.0 - 0.05 * FRAMES,
                 "knee_mismatch_mm": 0.5 + 0.01 * FRAMES ** 2, "status": status}
    if lam:
        residuals["lambda_flexion"] = np.linspace(-0.1, 1.1, N)
    return Estimate(cols, residuals)


def diagnostics() -> dict:
    per_frame = {"frame": list(FRAMES), "tau_steps": list(30.0 + FRAMES), "acceptance": list(0.3 + 0.004 * FRAMES)}
    for j, a in enumerate(cv.ANGLE_NAMES):
        per_frame[f"rhat_{a}"] = list(1.0 + 0.002 * (j + 1) * FRAMES)
        per_frame[f"ess_bulk_{a}"] = list(400.0 - 5 * (j + 1) * FRAMES)
        per_frame[f"ess_tail_{a}"] = list(300.0 - 3 * (j + 1) * FRAMES)
        for k, part in enumerate(PARTS):
            per_frame[f"band_sd_{part}_{a}"] = list(0.5 * (k + 1) + 0.01 * (j + 1) * FRAMES)
    return {"per_frame": per_frame, "n_ok": N - 1, "n_frames": N,
            "thresholds": {"max_rhat": 1.05, "min_ess_bulk": 100, "min_ess_tail": 100, "min_acceptance": 0.1},
            "failed_frames": [{"frame": 7, "reasons": ["R-hat"]}],
            "band_parts_sd_deg": {p: [0.5 * (k + 1)] * 3 for k, p in enumerate(PARTS)}}


def posterior(offset: float = 0.0) -> Posterior:
    cols = {"frame": FRAMES, "time": TIME}
    for a, y in angles(offset).items():
        cols |= {a: y, f"{a}_lower": y - 2.0, f"{a}_upper": y + 3.0, f"{a}_map": y + 0.5}
    return Posterior(cols, diagnostics())


def comparison() -> Comparison:
    table = [{"candidate": "two", "elpd": -120.0, "se": 6.0, "elpd_diff": 0.0, "dse": 0.0,
              "postures": ("extended", "flexed")},
             {"candidate": "rigid", "elpd": -150.0, "se": 7.0, "elpd_diff": -30.0, "dse": 5.0,
              "postures": ("extended",), "n_high_khat": 2}]
    cols = {"frame": FRAMES, "time": TIME}
    for name, offset in (("two", 0.0), ("rigid", 4.0)):
        cols |= {f"{name}_{a}": y for a, y in angles(offset).items()}
    return Comparison(table, cols, {"two": posterior(0.0), "rigid": posterior(4.0)})


def cycle_curves(gait: bool = True) -> CycleCurves:
    labels = ("1", "2", "mean") if gait else ("trial", "mean")
    percent = np.linspace(0.0, 100.0, 11)
    n = len(labels)
    base = np.stack([np.sin(percent / 100 * 2 * np.pi + j) * 10 * (j + 1) for j in range(3)], axis=-1)
    median = np.stack([base + c for c in range(n)])  # (cycle, point, angle)
    q = np.stack([np.stack([median, median - 4.0, median + 5.0]), np.stack([median, median - 1.0, median + 2.0])])
    off = np.array([60.0, 62.0, 61.0]) if gait else np.full(n, np.nan)
    return CycleCurves(labels, percent, q, off, 0.9)


def study() -> Study:
    units = ("s1/walk", "s2/walk", "s3/run")
    rows = []
    for k, unit in enumerate(units):
        for quantity, value, unit_of in (("peak_flexion_swing", 60.0, "deg"), ("rom_flexion", 55.0, "deg")):
            rows.append((unit, unit[:2], unit[3:], "bilinear", quantity, value + k, value + k - 3, value + k + 4,
                         unit_of))
    names = ("unit", "subject", "trial", "model", "quantity", "median", "lower", "upper", "quantity_unit")
    key_values = {n: np.array([r[i] for r in rows], dtype=object if i < 5 or i == 8 else float)
                  for i, n in enumerate(names)}
    u = np.linspace(0.0, 1.0, 11)
    curves, subjects = {n: [] for n in ("curve", "trial", "model", "method", "angle", "time", "mean", "sd", "n")}, {
        n: [] for n in ("curve", "trial", "model", "method", "angle", "subject", "time", "value")}
    for method, shift in (("proposed", 0.0), ("lu", 0.1)):
        for i, t in enumerate(u):
            for k, v in zip(curves, ("flexion", "walk", "linear", method, "flexion", t, np.sin(np.pi * t) + shift,
                                     0.1 + 0.01 * i, 2)):
                curves[k].append(v)
            for s in ("s1", "s2"):
                for k, v in zip(subjects, ("flexion", "walk", "linear", method, "flexion", s, t,
                                           np.sin(np.pi * t) + shift + (0.05 if s == "s1" else -0.05))):
                    subjects[k].append(v)
    return Study(key_values, {k: np.array(v) for k, v in curves.items()},
                 {k: np.array(v) for k, v in subjects.items()})


@pytest.fixture(autouse=True)
def no_figure_left_in_pyplot():
    """Every test closes what it made with pyplot; the figure functions make nothing there."""
    yield
    plt.close("all")


def band_bounds(collection, x):
    """The lower and upper edge of a ``fill_between`` band at each of ``x``."""
    vertices = collection.get_paths()[0].vertices
    at = [vertices[np.isclose(vertices[:, 0], xi, rtol=0, atol=1e-12), 1] for xi in x]
    return np.array([v.min() for v in at]), np.array([v.max() for v in at])


def by_label(ax):
    """The lines of ``ax`` by legend label (the first of each)."""
    out = {}
    for line in ax.lines:
        out.setdefault(line.get_label(), line)
    return out


def legend_texts(fig):
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def assert_line(line, x, y):
    np.testing.assert_allclose(line.get_xdata(), x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(line.get_ydata(), y, rtol=0, atol=1e-9)


def test_angle_figure_draws_the_median_band_map_baselines_and_truth_as_given():
    post, local, lu, true = posterior(), estimate(3.0), estimate(-3.0), angles(1.0)
    axes = fg.plot_angles(post, {"local": local, "lu": lu}, title="flexion_2s", truth={"frame": FRAMES, **true})
    cols = post.columns()
    for ax, angle in zip(axes, cv.ANGLE_NAMES):
        lines = by_label(ax)
        assert_line(lines["posterior median"], TIME, cols[angle])
        assert_line(lines["MAP (deterministic fit)"], TIME, cols[f"{angle}_map"])
        assert_line(lines["local"], TIME, local.columns()[angle])
        assert_line(lines["lu"], TIME, lu.columns()[angle])
        assert_line(lines["truth"], TIME, true[angle])
        (band,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
        lower, upper = band_bounds(band, TIME)
        np.testing.assert_allclose(lower, cols[f"{angle}_lower"], atol=1e-9)
        np.testing.assert_allclose(upper, cols[f"{angle}_upper"], atol=1e-9)
        assert ax.get_ylabel() == fg.ANGLE_LABELS[angle] == f"{angle.replace('_', ' ')} (deg)"
    assert axes[-1].get_xlabel() == "time (s)"
    assert legend_texts(axes.figure)[:3] == ["90% credible band", "posterior median", "MAP (deterministic fit)"]
    assert axes.figure.legends[0].get_title().get_text() == "flexion_2s"
    assert isinstance(axes.figure, fg.Figure) and axes._repr_png_()[:4] == b"\x89PNG"  # shown inline in Jupyter
    assert by_label(fg.plot_angles(estimate())[0]).keys() == {"estimate"}  # an estimate: its curve alone, no band


def test_residual_figure_draws_each_residual_and_the_unconverged_frames():
    est = estimate()
    res = est.residual_columns()
    axes = fg.plot_residuals(est)
    assert_line(by_label(axes[0])["thigh"], TIME, res["thigh_rms_mm"])
    assert_line(by_label(axes[0])["shank"], TIME, res["shank_rms_mm"])
    assert_line(axes[1].lines[0], TIME, res["knee_mismatch_mm"])
    assert_line(by_label(axes[2])["λ (flexion)"], TIME, res["lambda_flexion"])
    assert [ax.get_ylabel() for ax in axes] == ["marker RMS residual (mm)", "knee-centre mismatch (mm)",
                                                "interpolation weight λ"]
    for ax in axes:  # the frames whose status is not converged, ticked on every panel
        np.testing.assert_allclose(by_label(ax)["not converged"].get_xdata(), TIME[[4, 9]])
    assert axes[-1].get_xlabel() == "time (s)"
    rigid = fg.plot_residuals(estimate(lam=False))
    assert [ax.get_ylabel() for ax in rigid] == ["marker RMS residual (mm)", "knee-centre mismatch (mm)"]


def test_diagnostics_figure_draws_each_frames_convergence_and_thresholds():
    d = diagnostics()
    per_frame = d["per_frame"]
    axes = fg.plot_diagnostics(d, title="frames 1-25")
    for angle, rhat in zip(cv.ANGLE_NAMES, axes[0].lines):
        assert rhat.get_label() == angle
        assert_line(rhat, FRAMES, per_frame[f"rhat_{angle}"])
    for j, angle in enumerate(cv.ANGLE_NAMES):
        assert_line(axes[1].lines[2 * j], FRAMES, per_frame[f"ess_bulk_{angle}"])
        assert_line(axes[1].lines[2 * j + 1], FRAMES, per_frame[f"ess_tail_{angle}"])
    assert_line(axes[2].lines[0], FRAMES, per_frame["tau_steps"])
    assert_line(axes[3].lines[0], FRAMES, per_frame["acceptance"])
    thresholds = {(k, float(ln.get_ydata()[0])) for k, ax in enumerate(axes) for ln in ax.lines
                  if ln.get_linestyle() == "--"}
    assert thresholds == {(0, 1.05), (1, 100.0), (3, 0.1)}
    for ax in axes:
        np.testing.assert_allclose(by_label(ax)["failed frame"].get_xdata(), [7])
    assert [ax.get_ylabel() for ax in axes] == ["R-hat", "effective sample size", "τ (steps)", "acceptance"]
    assert axes[-1].get_xlabel() == "frame" and "bulk ESS" in legend_texts(axes.figure)


def test_band_parts_figure_draws_each_part_and_their_root_sum_of_squares():
    per_frame = diagnostics()["per_frame"]
    axes = fg.plot_band_parts(posterior())
    for ax, angle in zip(axes, cv.ANGLE_NAMES):
        lines = by_label(ax)
        sds = [np.asarray(per_frame[f"band_sd_{p}_{angle}"]) for p in PARTS]
        for part, sd in zip(PARTS, sds):
            assert_line(lines[part], FRAMES, sd)
            assert lines[part].get_color() == fg.PART_COLOURS[part]
        assert_line(lines["all parts"], FRAMES, np.sqrt(sum(sd**2 for sd in sds)))
        assert ax.get_ylabel() == f"{angle.replace('_', ' ')}\nSD (deg)" and ax.get_ylim()[0] == 0
    assert fg.band_parts(diagnostics()) == list(PARTS) and axes[-1].get_xlabel() == "frame"


def test_compare_figure_draws_each_candidates_elpd_median_and_band():
    result = comparison()
    axes = fg.plot_compare(result, title="two against rigid", truth={"frame": FRAMES, **angles(1.0)})
    elpd = axes[0]
    assert [t.get_text() for t in elpd.get_yticklabels()] == ["two", "rigid"]
    points = [(float(c.lines[0].get_xdata()[0]), float(c.lines[0].get_ydata()[0])) for c in elpd.containers]
    assert points == [(-120.0, 0.0), (-150.0, -1.0), (-150.0, -1.25)]  # each ELPD, then the best's + Δ of rigid
    assert elpd.get_xlabel() == "ELPD (leave-one-out; higher is better)"
    colours = fg.candidate_colours(result.table)
    assert colours == {"two": fg.method_colour("proposed (linear)"), "rigid": fg.method_colour("lu")}
    for ax, angle in zip(axes[1:], cv.ANGLE_NAMES):
        lines = by_label(ax)
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        for name, band in zip(("two", "rigid"), bands):
            assert_line(lines[name], TIME, result.angle_columns()[f"{name}_{angle}"])
            assert lines[name].get_color() == colours[name]
            cols = result.posteriors[name].columns()
            np.testing.assert_allclose(band_bounds(band, TIME), [cols[f"{angle}_lower"], cols[f"{angle}_upper"]],
                                       atol=1e-9)
        assert_line(lines["truth"], TIME, angles(1.0)[angle])
        assert ax.get_ylabel() == fg.ANGLE_LABELS[angle]
    assert axes[1].get_legend().get_title().get_text() == "posterior median, 90% band"
    assert axes.figure.get_suptitle() == "two against rigid"
    assert axes.figure._supxlabel.get_text().startswith("Band SD of internal rotation by part")


def test_normalised_view_draws_each_subject_and_their_mean_as_normalised():
    results = [estimate(), estimate(2.0)]
    extremes = [(0.0, 40.0), (5.0, 45.0)]
    axes = fg.plot_normalised({"proposed": results, "lu": results[::-1]}, extremes, n_points=51)
    curves = [normalise_curve(r.columns()["time"], r.columns()["flexion"], *e, 51) for r, e in zip(results, extremes)]
    mean, sd = mean_sd(np.array([y for _, y in curves]))
    u = curves[0][0]
    proposed = axes[0]
    for line, (x, y) in zip(proposed.lines[:2], curves):  # each subject dotted
        assert line.get_linestyle() == ":"
        assert_line(line, x, y)
    lines = by_label(proposed)
    assert_line(lines["mean of 2"], u, mean)
    assert_line(lines["mean ± SD"], u, mean + sd)
    assert lines["mean of 2"].get_color() == fg.method_colour("proposed")
    assert [ax.get_title() for ax in axes] == ["proposed", "lu"]
    assert [ax.get_xlabel() for ax in axes] == ["normalised time"] * 2
    assert axes[0].get_ylabel() == "normalised flexion (0 = extended, 1 = flexed)"
    with pytest.raises(ValueError, match="Expected one result per subject"):
        fg.plot_normalised({"lu": results[:1]}, extremes)


@pytest.mark.parametrize("gait", [True, False])
def test_cycle_figure_draws_the_mean_cycle_both_bands_and_each_cycle(gait):
    curves = cycle_curves(gait)
    med, lo, hi = curves.band("absolute")
    _, s_lo, s_hi = curves.band("session")
    m = curves.mean
    axes = fg.plot_cycles(curves, title="walk")
    for j, (ax, angle) in enumerate(zip(axes, cv.ANGLE_NAMES)):
        absolute, session = [c for c in ax.collections if isinstance(c, PolyCollection)]
        np.testing.assert_allclose(band_bounds(absolute, curves.percent), [lo[m, :, j], hi[m, :, j]], atol=1e-9)
        np.testing.assert_allclose(band_bounds(session, curves.percent), [s_lo[m, :, j], s_hi[m, :, j]], atol=1e-9)
        median = by_label(ax)["mean cycle, posterior median" if gait else "posterior median"]
        assert_line(median, curves.percent, med[m, :, j])
        cycles = [ln for ln in ax.lines if ln.get_color() == "tab:gray"]
        assert len(cycles) == (m if gait else 0)
        for k, line in enumerate(cycles):
            assert_line(line, curves.percent, med[k, :, j])
        assert ax.get_title() == angle.replace("_", " ")
        assert ax.get_xlabel() == ("% gait cycle" if gait else "% of the trial")
    assert axes[0].get_ylabel() == "angle (deg)"
    texts = legend_texts(axes.figure)
    assert "90% absolute band" in texts and "90% within-session band" in texts
    assert ("foot off (61 %)" in texts) == gait


def test_forest_plot_draws_each_units_median_and_interval():
    s = study()
    kv = s.key_values
    axes = fg.plot_key_values_forest(s, ("peak_flexion_swing", "rom_flexion", "rom_adduction"))
    assert [ax.get_title() for ax in axes] == ["peak flexion swing", "rom flexion"]  # only those it has
    units = ["s1/walk", "s2/walk", "s3/run"]
    for ax, quantity in zip(axes, ("peak_flexion_swing", "rom_flexion")):
        for k, unit in enumerate(units):  # per unit from the top: its interval, then its median
            row = np.flatnonzero((kv["quantity"] == quantity) & (kv["unit"] == unit))[0]
            interval, median = ax.lines[2 * k], ax.lines[2 * k + 1]
            assert_line(interval, [kv["lower"][row], kv["upper"][row]], [2 - k, 2 - k])
            assert_line(median, [kv["median"][row]], [2 - k])
        assert ax.get_xlabel() == "deg"
    assert [t.get_text() for t in axes[0].get_yticklabels()] == units and list(axes[0].get_yticks()) == [2, 1, 0]
    legend = axes.figure.legends[0]
    assert [t.get_text() for t in legend.get_texts()] == ["walk", "run"]  # one colour per trial
    assert "80% credible interval" in legend.get_title().get_text()


def test_study_curves_draw_each_methods_mean_sd_and_subjects():
    s = study()
    axes = fg.plot_study_curves(s, "flexion", "walk")
    assert [ax.get_title() for ax in axes] == ["proposed (linear)", "lu (linear)"]
    for ax, method in zip(axes, ("proposed", "lu")):
        sel = s.curves["method"] == method
        u, mean, sd = s.curves["time"][sel], s.curves["mean"][sel], s.curves["sd"][sel]
        lines = by_label(ax)
        assert_line(lines["mean of 2"], u, mean)
        assert_line(lines["mean ± SD"], u, mean + sd)
        for line, subject in zip(ax.lines[:2], ("s1", "s2")):
            one = (s.curves_subjects["method"] == method) & (s.curves_subjects["subject"] == subject)
            assert_line(line, s.curves_subjects["time"][one], s.curves_subjects["value"][one])
        assert ax.get_xlabel() == "normalised time"
    assert axes[0].get_ylabel() == "normalised flexion" and axes.figure.get_suptitle() == "flexion: walk"


@pytest.fixture(scope="module")
def picture(tmp_path_factory):
    from probskin.calibration import calibrate
    from probskin.config.model import load_model
    from probskin.init_model import propose_model
    from probskin.init_text import write_proposal
    from probskin.static_picture import static_picture

    out = tmp_path_factory.mktemp("static") / "model.toml"
    write_proposal(propose_model(STATICS / "pycgm_pig_static.c3d"), out)
    model = load_model(out)
    return static_picture(model, calibrate(model)["standing"])


def test_static_figure_draws_both_frames_at_the_knee_and_names_the_landmarks(picture):
    axes = plot_static(picture)
    assert [ax.name for ax in axes] == ["3d", "3d"]
    assert [ax.get_title() for ax in axes] == ["front", "lateral side (right leg)"]
    for ax in axes:  # drawn in the thigh's frame, mm: its axes run 80 mm from the knee centre along x, y, z
        lines = by_label(ax)
        for label, end in (("x axis (anterior)", (0, 80, 0)), ("y axis (proximal)", (0, 0, 80)),
                           ("z axis (right)", (80, 0, 0))):
            np.testing.assert_allclose(np.array(lines[label].get_data_3d()).T, [(0, 0, 0), end], atol=1e-9)
        assert ax.get_zlabel() == "proximal (mm)"
    assert axes[0].get_xlabel() == "to the subject's right (mm)" and axes[1].get_ylabel() == "anterior (mm)"
    texts = [t.get_text() for t in axes[0].texts]
    assert any("R_medial_epicondyle" in t and "(virtual)" in t for t in texts)
    assert any(t.startswith(" RKNE") and "(virtual)" not in t for t in texts)
    assert not any("Angles" in t for t in texts)  # the lab's computed points are left out
    legend = legend_texts(axes.figure)
    assert "virtual landmark (computed)" in legend and "landmark (marker)" in legend


# --------------------------------------------------------------------------- ax=
#: Each figure function, what it draws, and how many Axes it draws on.
DRAWN = {
    "plot_angles": (lambda axes: fg.plot_angles(posterior(), {"lu": estimate(1.0)}, title="t", ax=axes), 3),
    "plot_residuals": (lambda axes: fg.plot_residuals(estimate(), ax=axes), 3),
    "plot_diagnostics": (lambda axes: fg.plot_diagnostics(diagnostics(), ax=axes), 4),
    "plot_band_parts": (lambda axes: fg.plot_band_parts(diagnostics(), ax=axes), 3),
    "plot_compare": (lambda axes: fg.plot_compare(comparison(), title="t", ax=axes), 4),
    "plot_normalised": (lambda axes: fg.plot_normalised({"lu": [estimate()]}, [(0.0, 40.0)], ax=axes), 1),
    "plot_cycles": (lambda axes: fg.plot_cycles(cycle_curves(), ax=axes), 3),
    "plot_key_values_forest": (lambda axes: fg.plot_key_values_forest(study(), ax=axes), 2),
    "plot_study_curves": (lambda axes: fg.plot_study_curves(study(), "flexion", "walk", ax=axes), 2),
}


@pytest.mark.parametrize("name", sorted(DRAWN))
def test_a_figure_draws_on_the_axes_it_is_given_and_makes_no_figure(name):
    draw, n = DRAWN[name]
    fig, given = plt.subplots(1, n, figsize=(4 * n, 3), squeeze=False)
    before = plt.get_fignums()
    drawn = draw(given[0])
    assert plt.get_fignums() == before
    assert list(drawn) == list(given[0]) and drawn.figure is fig
    assert all(ax.has_data() for ax in given[0])
    alone = draw(None)  # without axes: a new figure of its own, the same drawing, outside pyplot
    assert plt.get_fignums() == before and isinstance(alone.figure, fg.Figure)
    for ours, theirs in zip(drawn, alone):
        assert [ln.get_label() for ln in ours.lines] == [ln.get_label() for ln in theirs.lines]
        for a, b in zip(ours.lines, theirs.lines):
            np.testing.assert_array_equal(a.get_xydata(), b.get_xydata())
    with pytest.raises(ValueError, match=rf"^Expected `ax` to be {n} matplotlib Axes for {name} \(.*\), got {n + 1}"):
        draw(list(given[0]) + [given[0][0]])
    plt.close(fig)


def test_a_figure_draws_into_a_subfigure_of_a_larger_figure():
    fig = plt.figure(figsize=(14, 6), layout="constrained")
    left, right = fig.subfigures(1, 2)
    angles_axes = fg.plot_angles(estimate(), title="estimate", ax=left.subplots(3, 1))
    compare_axes = fg.plot_compare(comparison(), title="comparison", ax=right.subplots(2, 2).ravel())
    assert angles_axes.figure is left and compare_axes.figure is right  # each legend and title in its own part
    assert left.legends[0].get_title().get_text() == "estimate" and right.get_suptitle() == "comparison"
    assert angles_axes._repr_png_() is None  # a figure of the caller's own shows as the caller shows it
    plt.close(fig)


def test_the_static_figure_draws_on_two_3d_axes_it_is_given(picture):
    fig = plt.figure()
    given = [fig.add_subplot(1, 2, i + 1, projection="3d") for i in range(2)]
    before = plt.get_fignums()
    drawn = plot_static(picture, ax=given)
    assert plt.get_fignums() == before and list(drawn) == given and drawn.figure is fig
    with pytest.raises(ValueError, match=r"^Expected `ax` to be two 3D Axes for plot_static \(projection='3d'\), got "
                                         r"rectilinear, rectilinear Axes\.$"):
        plot_static(picture, ax=fig.subplots(1, 2))
    plt.close(fig)
