"""Each command imports what it runs: nothing that writes or draws before the fit starts.

Checked on what a fresh process has imported (``sys.modules``), not on
time: a module that comes back into the chain before the fit fails here
whatever the machine's speed.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"

#: What only reporting, writing and drawing need.
WRITERS = ("matplotlib", "cv2", "yaml", "rosbags", "pincal.report", "pincal.io.urdf_export", "pincal.io.csv_write",
           "pincal.io.strict_json", "pincal.ur.files", "pincal.campaigns", "pincal.fit.verdict",
           "pincal.use.calibration_file")


def _imported(code: str) -> set[str]:
    """The modules a fresh interpreter holds after running ``code``, which prints nothing else."""
    script = textwrap.dedent(code) + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))\n"
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    return set(json.loads(run.stdout.strip().splitlines()[-1]))


#: Known before the fit without drawing anything: the names of the figures a --figures folder will hold.
ALLOWED = ("pincal.report", "pincal.report.figure_names")


def _writers(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if any(m == w or m.startswith(w + ".") for w in WRITERS) and m not in ALLOWED)


def test_calibrate_imports_no_writer_before_the_fit(tmp_path):
    """Up to the fit (options checked, files read, the campaign built), no writer or figure module is imported."""
    args = ["calibrate", "ur10", "--data", str(DATA / "ur10.csv"), "--tool", "tool0", "--out",
            str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"), "--quiet",
            "--parameters", str(tmp_path / "p.yaml"), "--offsets-file", str(tmp_path / "o.json"),
            "--html", str(tmp_path / "r.html"), "--figures", str(tmp_path / "figures")]
    modules = _imported(f"""
        import sys
        import pincal.cli.models as models

        def stop(*args, **kwargs):
            sys.modules["reached.the.fit"] = None
            raise KeyboardInterrupt  # the fit starts here: stop and look
        models.fit = stop
        from pincal.cli.main import main
        assert main({args!r}) == 130
    """)
    assert "reached.the.fit" in modules
    assert _writers(modules) == []
    assert "pincal.io.xacro_file" not in modules  # a URDF robot: the xacro module only for xacro files
    assert not list(tmp_path.iterdir())  # and nothing was written


def test_calibrate_option_checks_import_no_writer(tmp_path):
    """The option checks (document file names among them) import neither writers nor the fit."""
    args = ["calibrate", "ur10", "--data", "x.csv", "--out", "c.urdf", "--report", "r.json",
            "--parameters", "p.yaml", "--joint-corrections", "j.json", "--offsets", "separate",
            "--offsets-file", "o.yml"]
    modules = _imported(f"""
        from pincal.cli.main import _parser
        from pincal.cli.options import check_options

        args = _parser().parse_args({args!r})
        check_options("calibrate", args)
    """)
    assert _writers(modules) == []
    assert not any(m.startswith("pincal.fit.") and m not in ("pincal.fit.prior",) for m in modules), sorted(
        m for m in modules if m.startswith("pincal.fit."))


def test_a_bad_option_is_still_refused_by_name(tmp_path):
    """The lighter chain still checks: an unknown document format is named before any work."""
    run = subprocess.run([sys.executable, "-m", "pincal", "calibrate", "ur10", "--data", str(DATA / "ur10.csv"),
                          "--tool", "tool0", "--out", str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"),
                          "--parameters", str(tmp_path / "p.txt")], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr.strip() == f"error: --parameters {tmp_path / 'p.txt'}: unknown format '.txt': use .json, .yaml or .yml"
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("command", ["--help", "calibrate --help", "compensate --help", "simulate --help"])
def test_help_imports_neither_numpy_nor_pinocchio(command):
    modules = _imported(f"""
        import contextlib, io
        from pincal.cli.main import main
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                main({command.split()!r})
            except SystemExit:
                pass
    """)
    assert "numpy" not in modules and "pinocchio" not in modules


@pytest.fixture(scope="module")
def calibration_report(tmp_path_factory):
    """A report of ``pincal calibrate`` (UR10, simulated tracker rows)."""
    from pincal.campaigns.simulate import perturbed_truth, simulate_campaign
    from pincal.fit.calibration import calibrate
    from pincal.model.robot import load_robot
    from pincal.report.document import report_dict
    from pincal.io.strict_json import strict_json
    import numpy as np

    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(0)
    result = calibrate(robot, simulate_campaign(perturbed_truth(robot, rng), 40, 1e-5, rng))
    report = tmp_path_factory.mktemp("report") / "r.json"
    report.write_text(strict_json(report_dict(result)))
    return report


def _fitting(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if m.startswith(("pincal.fit", "pincal.campaigns", "matplotlib", "cv2")))


def test_dh_imports_no_fit(tmp_path, calibration_report):
    """``pincal dh`` reads a report and writes a table: the document format comes without the fit's modules."""
    args = ["dh", str(calibration_report), "--out", str(tmp_path / "dh.yaml"), "--quiet"]
    modules = _imported(f"""
        from pincal.cli.main import main
        assert main({args!r}) == 0
    """)
    assert (tmp_path / "dh.yaml").is_file()
    assert _fitting(modules) == []


def test_compensate_imports_neither_the_fit_nor_figures(tmp_path, calibration_report):
    """``pincal compensate`` reads a report and solves: it needs no fitting, campaign or figure module."""
    import numpy as np

    from pincal.model.robot import load_robot

    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(0)
    report = calibration_report
    targets = tmp_path / "t.csv"
    rows = robot.random_joint_positions(5, rng, 0.1)
    targets.write_text(",".join(robot.joint_names) + "\n" + "\n".join(",".join(map(repr, r)) for r in rows.tolist()))
    args = ["compensate", str(report), "--targets", str(targets), "--out", str(tmp_path / "o.csv"), "--quiet"]
    modules = _imported(f"""
        from pincal.cli.main import main
        assert main({args!r}) in (0, 1)
    """)
    assert (tmp_path / "o.csv").is_file()
    assert _fitting(modules) == [] and "yaml" not in modules


#: Modules a calibration of marker positions has no use for: the other kinds' models, the camera's,
#: and the standard library's package metadata and resource readers (the version is a constant).
OTHER_KINDS = ("pincal.measurements.ball_bar", "pincal.measurements.bearing", "pincal.measurements.distance",
               "pincal.measurements.fixed_point", "pincal.measurements.plane", "pincal.measurements.pose",
               "pincal.measurements.image", "pincal.measurements.camera", "pincal.measurements.intrinsics",
               "pincal.measurements.image_files", "importlib.metadata", "importlib.resources")


def test_a_calibration_of_markers_imports_only_its_own_kind(tmp_path):
    """A whole run on marker rows (report written) loads the marker model and none of the other kinds."""
    args = ["calibrate", "talos", "--data", str(DATA / "talos.csv"), "--tool", "gripper_left_base_link",
            "--out", str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"), "--quiet", "--model", "geometric"]
    modules = _imported(f"""
        from pincal.cli.main import main
        assert main({args!r}) == 0
    """)
    assert json.loads((tmp_path / "r.json").read_text())["pincal_version"]
    assert "pincal.measurements.position" in modules
    assert sorted(m for m in modules if m in OTHER_KINDS) == []


def test_a_calibration_of_poses_loads_the_pose_kind(tmp_path):
    """The lazy kinds still load where they are used: pose rows bring the pose model (and no camera)."""
    args = ["calibrate", "ur10", "--data", str(DATA / "ur10.csv"), "--tool", "tool0", "--out",
            str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"), "--quiet", "--model", "geometric"]
    modules = _imported(f"""
        from pincal.cli.main import main
        assert main({args!r}) == 0
    """)
    assert "pincal.measurements.pose" in modules
    assert not {"pincal.measurements.image", "pincal.measurements.camera"} & modules
