"""The HTML report: one self-contained, deterministic page with the figures and tables."""

from __future__ import annotations

import base64
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from pincal.fit.calibration import calibrate
from pincal.report.html_page import html_report, save_figures
from pincal.report.document import report_dict
from pincal.fit.robust import RobustLoss
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign, simulate_pose_campaign
from pincal.fit.solver import SolverOptions
from pincal.fit.validation import cross_validate

PNG = b"\x89PNG\r\n\x1a\n"
INPUTS = {"robot": "panda", "data": "tracker.csv", "tool": "panda_link8", "offsets": "folded"}
OUTLIER_ROWS = [5, 17, 40]


@pytest.fixture(scope="module")
def panda(robots):
    return robots("panda", "panda_link8")


@pytest.fixture(scope="module")
def campaign(panda):
    """60 rows of one marker, 20 µm noise."""
    rng = np.random.default_rng(0)
    return simulate_campaign(perturbed_truth(panda, rng), 60, 20e-6, rng)


@pytest.fixture(scope="module")
def positions(panda, campaign):
    """A position calibration with 3-fold cross-validation: (result, report, validation, page)."""
    data = campaign
    result = calibrate(panda, data)
    validation = cross_validate(panda, data, 3)
    report = report_dict(result, INPUTS, validation)
    return result, report, validation, html_report(result, report, validation)


def _images(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)]


def _assert_self_contained(page: str) -> None:
    links = re.findall(r'\b(?:src|href)\s*=\s*["\']?([^"\'\s>]*)', page, flags=re.IGNORECASE)
    assert links, "no src/href attribute at all: the pattern is wrong"
    for link in links:
        assert not re.match(r"(?i)(https?:|//|ftp:|file:)", link), link
    assert not re.search(r"(?i)<script[^>]*\bsrc", page)
    assert not re.search(r"(?i)<link[^>]*\bhref", page)
    assert not re.search(r"(?i)@import|url\(\s*['\"]?(https?:|//)", page)


def test_page_is_self_contained_and_complete(positions):
    result, report, _, page = positions
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    _assert_self_contained(page)
    images = _images(page)
    assert len(images) >= 6 and all(image.startswith(PNG) for image in images)
    for name in result.param.names:
        assert name in page
    for merged in report["not_identifiable"]:
        assert f"merges with {', '.join(merged['merges_with'])}" in page
    assert "held-out RMS (3-fold, 60 points)" in page and "predicted accuracy" in page
    assert "O1" in page and "O5" in page
    assert len(page.encode()) < 5_000_000
    assert "did not converge" not in page


def test_page_is_deterministic(positions):
    result, report, validation, page = positions
    assert html_report(result, report, validation) == page


def test_title_is_escaped(positions):
    result, report, validation, _ = positions
    page = html_report(result, report, validation, title="a <b> & c")
    assert "<title>a &lt;b&gt; &amp; c</title>" in page and "<b>" not in page


def test_pose_calibration(panda):
    rng = np.random.default_rng(1)
    truth = perturbed_truth(panda, rng)
    poses = simulate_pose_campaign(truth, 60, 20e-6, 0.2e-3, rng)
    result = calibrate(panda, poses)
    page = html_report(result, report_dict(result, INPUTS))
    _assert_self_contained(page)
    assert len(_images(page)) >= 6
    assert "orientation RMS" in page and "mrad" in page
    assert "tool.rx" in page


def test_robust_calibration_names_outliers(panda, campaign):
    data = campaign
    points = data.points.copy()
    points[OUTLIER_ROWS, 0] += 3e-3
    result = calibrate(panda, replace(data, points=points), robust=RobustLoss())
    assert result.outliers[0].tolist() == OUTLIER_ROWS
    lines = np.arange(result.n_rows) + 2  # header line, then one line a row
    page = html_report(result, report_dict(result, INPUTS, row_lines=lines))
    _assert_self_contained(page)
    assert "3 outlier rows." in page
    assert "rows 5, 17, 40 (file lines 7, 19, 42)" in page
    assert "training RMS without outliers" in page


def test_not_converged_shows_the_warning(panda, campaign):
    data = campaign
    result = calibrate(panda, data, options=SolverOptions(max_iterations=1))
    assert not result.converged
    page = html_report(result, report_dict(result, INPUTS))
    assert '<div class="box error"><strong>The fit did not converge.</strong>' in page
    assert "did not converge in 1 iterations" in page


def test_save_figures_writes_the_embedded_pngs(positions, tmp_path):
    result, report, validation, page = positions
    paths = save_figures(result, report, validation, tmp_path / "figures")
    assert len(paths) >= 6
    assert all(p.parent == tmp_path / "figures" and p.suffix == ".png" for p in paths)
    assert [p.read_bytes() for p in paths] == _images(page)


def test_import_does_not_load_matplotlib():
    code = "import sys, pincal.report.html_page; assert 'matplotlib' not in sys.modules, 'matplotlib imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_verdict_and_every_warning(panda, campaign, positions):
    from pincal.report.html_page import _warnings, verdict_text

    result, report, validation, page = positions
    assert '<p class="verdict good" id="verdict"><strong>Verdict.</strong> RMS position error on held-out (3-fold)' in page
    assert "at the instrument noise" in page and "the noise estimated from the residuals gives" in page
    stated = calibrate(panda, campaign, noise="stated")  # 20 um as the campaign states it
    assert "the stated noise gives 34.64 µm (√3 × 20 µm per coordinate)" in verdict_text(stated, report_dict(stated),
                                                                                         None)[1]
    warned = _warnings(dict(report, warnings=["badly conditioned problem (condition number 44439): x < y", "second"]))
    assert '<div class="box warning" id="warnings"><strong>2 warnings</strong><ul>' in warned
    assert "<li>badly conditioned problem (condition number 44439): x &lt; y</li><li>second</li>" in warned
    kind, sentence = verdict_text(result, report, None)
    assert kind == "warning" and "none held out: add --cv 5 to judge" in sentence


def test_single_held_out_split_is_not_called_one_fold(panda, campaign, positions):
    from pincal.report.html_page import _summary_tables
    from pincal.fit.validation import held_out

    result, report, _, _ = positions
    validation = held_out(panda, campaign, np.arange(0, 60, 5))
    tables = _summary_tables(result, report, validation)
    assert "held-out RMS (12 rows held out, 12 points)" in tables and "1-fold" not in tables


def test_robust_verdict_judges_without_the_outliers(panda, campaign):
    from pincal.report.html_page import verdict_text
    from pincal.fit.validation import held_out

    points = campaign.points.copy()
    points[OUTLIER_ROWS, 0] += 3e-3
    data = replace(campaign, points=points)
    result = calibrate(panda, data, robust=RobustLoss())
    validation = held_out(panda, data, np.array([3, 5, 17, 30, 40, 50]), robust=RobustLoss())
    kind, sentence = verdict_text(result, report_dict(result, INPUTS, validation), validation)
    assert kind == "good" and "without the 3 outlier rows among them" in sentence, sentence


def test_robust_limits_ignore_one_outlier():
    from pincal.report.figure_style import robust_limits

    values = np.random.default_rng(0).normal(0.0, 1.0, 300)
    low, high = robust_limits(np.append(values, 1000.0))
    assert -8.0 < low < -2.0 and 2.0 < high < 8.0
    assert robust_limits(values) == pytest.approx((values.min() - 0.08 * np.ptp(values),
                                                   values.max() + 0.08 * np.ptp(values)))


def test_strongest_correlations_are_the_largest(positions):
    from pincal.report.figures_fit import correlation_matrix, strongest_correlations

    result, _, _, page = positions
    names, correlation = correlation_matrix(result)
    pairs = strongest_correlations(result, count=5)
    off = np.abs(correlation - np.diag(np.diag(correlation)))
    assert abs(pairs[0][2]) == pytest.approx(off.max())
    assert [abs(r) for _, _, r in pairs] == sorted((abs(r) for _, _, r in pairs), reverse=True)
    assert "<h3>Strongest correlations</h3>" in page and f"<code>{pairs[0][0]}</code>" in page


def _categorical(labels) -> bool:
    texts = [t.get_text() for t in labels if t.get_text()]
    return bool(texts) and not all(t.replace("−", "-").replace(".", "").replace("-", "").isdigit() for t in texts)


@pytest.mark.parametrize("kind", ["positions", "poses"])
def test_every_axis_has_a_unit_and_every_per_axis_plot_a_frame(panda, positions, kind):
    import matplotlib.style

    from pincal.report.figure_style import RC
    from pincal.report.figures import _drawings

    if kind == "positions":
        result, report, validation, _ = positions
    else:
        rng = np.random.default_rng(1)
        result = calibrate(panda, simulate_pose_campaign(perturbed_truth(panda, rng), 40, 20e-6, 0.2e-3, rng))
        report, validation = report_dict(result, INPUTS), None
    drawings = _drawings(result, report, validation)
    assert ("07_orientation_residuals" in [d.name for d in drawings]) == (kind == "poses")
    with matplotlib.style.context("default"), matplotlib.rc_context(RC):
        for drawing in drawings:
            figure = drawing.draw()
            for ax in figure.axes:
                if not ax.axison or not (ax.lines or ax.images or ax.collections or ax.patches):
                    continue
                for which in "xy":  # a shared axis may carry its label on a sibling
                    siblings = getattr(ax, f"get_shared_{which}_axes")().get_siblings(ax)
                    labels = [getattr(a, f"get_{which}label")() for a in siblings]
                    ticks = getattr(ax, f"get_{which}ticklabels")()
                    assert any("[" in label for label in labels) or _categorical(ticks), (drawing.name, which, labels)
            titles = " ".join([figure.get_suptitle()] + [ax.get_title() for ax in figure.axes])
            if "residual" in titles.lower() and "per row" not in titles:
                assert "frame" in titles, (drawing.name, titles)


@pytest.mark.parametrize("low, high, labelled", [(0.3, 400.0, {"0.5", "2", "5", "20", "50", "200"}),
                                                 (0.3, 0.9, {"0.3", "0.4", "0.5", "0.6", "0.7", "0.8", "0.9"}),
                                                 (1e-3, 1e3, set())])
def test_log_axes_label_minor_ticks_only_where_there_is_room(low, high, labelled):
    """A convergence plot over three decades labelled every minor tick: 0.4-0.9 stacked on each other."""
    from pincal.report.figure_style import new_figure, plain_log_ticks

    figure = new_figure(6.0, 4.0)
    ax = figure.add_subplot()
    ax.semilogy([0, 1], [low, high])
    ax.set_ylim(low, high)
    plain_log_ticks(ax.yaxis)
    figure.canvas.draw()
    shown = {t.get_text() for t in ax.yaxis.get_minorticklabels() if t.get_text() and low <= t.get_position()[1] <= high}
    assert shown == labelled


def test_the_model_selection_is_on_the_page(robots):
    """Each candidate's held-out error and each prior width tried, as the JSON holds them, the chosen one marked."""
    from pincal.campaigns.simulate import Perturbation
    from pincal.fit.model_selection import candidates, select_model
    from pincal.report.html_parts import length_text

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3))
    selection = select_model(robot, simulate_campaign(truth, 60, 20e-6, rng), candidates(robot)[0][:2])
    report = report_dict(selection.result, INPUTS, selection=selection)
    page = html_report(selection.result, report)
    section = page[page.index('<section id="model-selection">'):]
    section = section[:section.index("</section>")]
    assert f"{selection.chosen} <strong>(chosen)</strong>" in section
    for score in selection.scores:
        assert f"<td>{score.name}" in section and length_text(score.rms_held_out) in section
    assert len(selection.ladder) >= 2
    for step in selection.ladder:
        assert f"<td>{step.widths[0] * 1e3:g} mrad</td><td>{length_text(step.rms_held_out)}</td>" in section
    geometric_only = calibrate(robot, simulate_campaign(truth, 30, 20e-6, rng))
    assert 'id="model-selection"' not in html_report(geometric_only, report_dict(geometric_only, INPUTS))
