"""The HTML report: one self-contained, deterministic page with the figures and tables."""

from __future__ import annotations

import base64
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from pincal.calibration import calibrate
from pincal.io.html_report import html_report, save_figures
from pincal.io.report import report_dict
from pincal.robust import RobustLoss
from pincal.simulate import perturbed_truth, simulate_campaign, simulate_pose_campaign
from pincal.solver import SolverOptions
from pincal.validation import cross_validate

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
    code = "import sys, pincal.io.html_report; assert 'matplotlib' not in sys.modules, 'matplotlib imported'"
    subprocess.run([sys.executable, "-c", code], check=True)
