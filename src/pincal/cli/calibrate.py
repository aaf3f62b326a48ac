"""``pincal calibrate``: measured rows in, the corrected URDF, the report and the optional files out.

Kept apart from :mod:`pincal.cli.main`, which adds the parser with
:func:`add_parser`; the same exit statuses and ``error:`` lines apply.
"""

from __future__ import annotations

import argparse
import sys

from pincal.cli.arguments import EXIT_NOT_CONVERGED, EXIT_OK, load_robot_of, robot_arguments

_EPILOG_CALIBRATE = """examples:
  pincal calibrate ur10 --data tracker.csv --tool tool0 --out ur10_cal.urdf --report report.json
  pincal calibrate robot.urdf --data mocap.csv --tool flange --out cal.urdf --report r.json --noise 1e-4
  pincal calibrate ur10 --data day1.csv --data day2.csv:noise=2e-5 --remounted --out cal.urdf --report r.json
  pincal calibrate panda --data fixture.csv --point-distance A,B,0.05 --out cal.urdf --report r.json

  pincal calibrate panda --data wrist.csv:board=9x6x0.03,mount=wrist --camera-out wrist.yaml --out cal.urdf \
      --report r.json

--data FILE[:KEY=VALUE,...], keys noise=SIGMA, lever=L, session=NAME, units=m|mm,
angles=rad|deg, pose-direction=frame-in-instrument|instrument-in-frame: each file is a session
(named after the file, or session=NAME; a 'session' column splits a file). Image rows (u, v
columns, or an image column naming image files): board=COLUMNSxROWSxSQUARE or
board=charuco:COLUMNSxROWSxSQUARExMARKER:DICT (or target=POINTS.csv), mount=fixed|wrist, px=S,
camera=CAMERA.yaml, intrinsics=fixed|prior|free, size=WIDTHxHEIGHT, distortion=plumb_bob|rational,
prior-px=S.
"""


def add_parser(commands) -> None:
    """Add the ``calibrate`` sub-command."""
    cal = commands.add_parser(
        "calibrate", help="calibrate a robot from measured marker positions", epilog=_EPILOG_CALIBRATE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    robot_arguments(cal)
    cal.add_argument("--data", required=True, action="append", metavar="FILE[:KEY=VALUE,...]",
                     help="measurements CSV (joint columns; x,y,z or x1..zK; qx,qy,qz,qw; plane, point, pair, "
                     "distance, session); repeat for several files / sessions; per-file keys: noise, lever, "
                     "session, pose-direction, units, angles")
    cal.add_argument("--out", required=True, help="corrected URDF to write")
    cal.add_argument("--report", required=True, help="report JSON to write")
    cal.add_argument("--noise", type=float,
                     help="instrument noise per coordinate [m] (default: estimated from the residuals; per file "
                     "FILE:noise=SIGMA, relative weights when the noise is estimated)")
    cal.add_argument(
        "--lever", type=float, default=0.1, help="pose rows: metres that one radian of orientation error weighs (0.1)"
    )
    cal.add_argument("--units", choices=("m", "mm"), default="m",
                     help="lengths in the data files: m (default) or mm (converted; coordinates, distances and "
                     "prismatic joints)")
    cal.add_argument("--angles", choices=("rad", "deg"), default="rad",
                     help="angles in the data files: rad (default) or deg (converted; revolute joints and phix..phiz)")
    cal.add_argument("--force", action="store_true",
                     help="write the outputs even where the data look wrong (units) or the result is worse than nominal")
    cal.add_argument("--pose-direction", choices=("frame-in-instrument", "instrument-in-frame"),
                     default="frame-in-instrument",
                     help="pose rows give the measured frame in the instrument frame (default), or the instrument "
                     "in the measured frame (a wrist camera's view of a fixed board)")
    cal.add_argument("--remounted", action="store_true",
                     help="the markers were re-mounted between sessions: each session gets its own marker points "
                     "(and measured frames)")
    cal.add_argument("--point-distance", action="append", default=[], metavar="A,B,D[,SIGMA]",
                     help="known distance D [m] between fixed points A and B (it fixes the scale), with its "
                     "uncertainty SIGMA [m] (default 1e-6); repeatable")
    cal.add_argument("--scale-bar", action="append", default=[], metavar="J,K,D[,SIGMA]",
                     help="markers J and K (numbers, 1 = marker 1) are D [m] apart on the tool: a scale bar the "
                     "stations or cameras sight (it fixes the scale of bearings); SIGMA [m] default 1e-6; repeatable")
    cal.add_argument("--max-iterations", type=int, default=50, help="iteration cap per stage (default 50)")
    cal.add_argument("--allow-unconverged", action="store_true", help="exit 0 even if the fit did not converge")
    talk = cal.add_mutually_exclusive_group()
    talk.add_argument("--quiet", action="store_true", help="print nothing but errors")
    talk.add_argument("--verbose", action="store_true", help="also print progress, stages and unidentifiable parameters")
    cal.add_argument(
        "--prior", default="default", metavar="default|none|L,A,O",
        help="prior on the joint parameters around nominal: lengths [m], angles [rad], encoder offsets [rad] "
        "(default 0.005,0.01,0.05)",
    )
    cal.add_argument(
        "--robust", nargs="?", const="cauchy", choices=("cauchy", "huber"),
        help="robust loss (default cauchy when given): rows far off the model count less and are listed as outliers",
    )
    cal.add_argument("--robust-factor", type=float, default=3.0, metavar="K",
                     help="outlier threshold: K times the median residual norm (default 3)")
    cal.add_argument("--cv", type=int, default=0, metavar="K", help="also report K-fold cross-validated errors")
    cal.add_argument("--holdout", type=float, default=0.0, metavar="F",
                     help="also report the error on a random fraction F of the rows, fitted without them")
    cal.add_argument("--noise-known", action="store_true",
                     help="take --noise as the true noise for the uncertainty (default: estimate it from the residuals)")
    cal.add_argument(
        "--offsets", choices=("folded", "separate"), default="folded",
        help="folded (default): encoder offsets go into the joint origins; separate: the URDF keeps its "
        "joint zeros and the offsets go to --offsets-file",
    )
    cal.add_argument("--offsets-file", metavar="OFFSETS.yaml", help="write the encoder offsets (YAML or JSON)")
    cal.add_argument("--parameters", metavar="PARAMS.yaml", help="write all parameters with std (YAML or JSON)")
    from pincal.cli.models import add_calibrate_arguments

    add_calibrate_arguments(cal)
    cal.add_argument("--camera-out", action="append", default=[], metavar="[SESSION=]CAMERA.yaml",
                     help="image rows: write the calibrated camera as ROS camera_info YAML (with several cameras, "
                     "SESSION=CAMERA.yaml for each); repeatable")
    cal.add_argument("--html", metavar="REPORT.html", help="also write a self-contained HTML report with figures")
    cal.add_argument("--figures", metavar="DIR", help="also save the report's figures as PNG files in DIR")
    cal.add_argument(
        "--ur-yaml", metavar="KINEMATICS.yaml",
        help="UR arms in ur_description's layout: also write the calibration as ur_calibration's YAML, "
        "with angles as ur_description reads them",
    )
    cal.set_defaults(run=_run_calibrate)


def _run_calibrate(args) -> int:
    from dataclasses import replace

    # What reads and fits is imported here; what reports and writes (JSON, YAML, UR files, HTML,
    # matplotlib) only once the fit is done, and the optional outputs only when asked for.
    from pincal.cli import models as cli_models
    from pincal.errors import PincalError
    from pincal.measurements.data_files import load_campaign, parse_data_argument
    from pincal.io.units import Units
    from pincal.io.outputs import Outputs
    from pincal.cli.options import check_fit_size
    from pincal.fit.local_blocks import local_family
    from pincal.fit.sessions import campaign_parametrisation
    from pincal.fit.robust import RobustLoss
    from pincal.fit.solver import SolverOptions

    if args.ur_yaml:
        from pincal.ur.calibration import check_ur_layout

    robot = load_robot_of(args)
    noise = 1e-5 if args.noise is None else args.noise  # estimated: only the files' relative weights matter
    units = Units(args.units, args.angles)
    files = [parse_data_argument(d, noise, args.lever, args.pose_direction, units) for d in args.data]
    if cli_models.payload_per_row(args):  # --payload column: each row's mass from the files' payload column
        files = [replace(f, options=replace(f.options, payload=True)) for f in files]
    with Outputs(inputs=[*robot.input_files, *(p for f in files for p in (f.path, *f.inputs))]) as outputs:
        out, report_path = outputs.file(args.out, "--out"), outputs.file(args.report, "--report")
        optional = {
            flag: outputs.file(path, flag)
            for flag, path in (("--offsets-file", args.offsets_file), ("--parameters", args.parameters),
                               ("--ur-yaml", args.ur_yaml), ("--html", args.html),
                               ("--joint-corrections", args.joint_corrections))
            if path
        }
        cameras_out = {session: outputs.file(path, "--camera-out") for session, path in _camera_outs(args.camera_out)}
        figures = outputs.folder(args.figures, [f"{n}.png" for n in _figure_names()], "--figures") if args.figures else None
        if args.ur_yaml:
            check_ur_layout(robot)
        known = [_point_distance(text) for text in args.point_distance]
        bars = [_scale_bar(text) for text in args.scale_bar]
        lengths = {f"--point-distance {k.a},{k.b}": k.length for k in known}
        lengths.update({f"--scale-bar {k.a + 1},{k.b + 1}": k.length for k in bars})
        campaign = load_campaign(robot, files, lengths, args.force)
        if campaign.images:
            from pincal.cli.images import check_not_images

            check_not_images(campaign.images, [out, report_path, *optional.values(), *cameras_out.values(), figures])
        known += bars
        for note in campaign.notes:
            print(f"note: {note}", file=sys.stderr)
        for warning in campaign.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        models = campaign.models
        if cameras_out:
            from pincal.cli.images import camera_sessions

            cameras_out = camera_sessions(models, cameras_out)
        param = campaign_parametrisation(robot, models, args.remounted)
        family = local_family(param)
        for table in campaign.tables:
            check_fit_size(table, param.size, 0 if family is None else family.blocks.size)
        measurements = models[0] if len(models) == 1 else models
        options = {
            "options": SolverOptions(max_iterations=args.max_iterations),
            "prior": _prior(args.prior),
            "robust": RobustLoss(args.robust, args.robust_factor) if args.robust else None,
            "noise": "estimate" if args.noise is None else "known" if args.noise_known else "stated",
            "remounted": args.remounted,
            "known_distances": tuple(known),
        }
        if args.verbose:
            rows = sum(t.n_rows for t in campaign.tables)
            print(f"calibrating {robot.source} from {rows} rows of {', '.join(f.path for f in files)}", file=sys.stderr,
                  flush=True)
        fitted = cli_models.fit(robot, measurements, args, options)
        result = fitted.result
        validation = _validation(robot, measurements, args, options, fitted.refit)
        from pincal.fit.verdict import refusals
        from pincal.io.strict_json import strict_json
        from pincal.report.document import report_dict

        if args.offsets_file or args.parameters or args.joint_corrections:
            from pincal.report.parameters import document_bytes, offsets_document, parameters_document
        if args.ur_yaml:
            from pincal.ur.calibration import ur_kinematics_of
            from pincal.ur.files import ur_yaml_bytes
        if args.html or args.figures:
            from pincal.report.figures import render_figures
            from pincal.report.html_page import html_report
        data = [f.path for f in files]
        inputs = {"robot": args.robot, "data": data[0] if len(data) == 1 else data, "tool": args.tool,
                  "offsets": args.offsets, "model": args.model}
        report = report_dict(result, inputs, validation, parts=campaign.parts, selection=fitted.selection,
                             weighting=fitted.weighting)
        reasons = refusals(result, report["uncertainty"]["predicted_accuracy"]["rms"], validation)
        if reasons and not args.force:
            if not args.robust:
                _refuse_gross_outliers(result, robot, measurements, options, campaign.parts)
            more = f" (and {len(reasons) - 1} more reason(s) in the report of a --force run)" if len(reasons) > 1 else ""
            raise PincalError(f"refusing to write the calibration: {reasons[0]}{more}; --force writes it anyway")
        for reason in reasons:
            print(f"warning: {reason} (written because of --force)", file=sys.stderr)
        report["warnings"] = list(campaign.warnings) + reasons + report["warnings"]
        if campaign.images:
            report["images"] = [found.as_dict() for found in campaign.images]
        # What a user loads alone (URDF, offsets, UR file) holds the geometry best used alone.
        origins = result.geometry_alone.joint_origins(fold_offsets=args.offsets == "folded")
        outputs.write(out, robot.urdf.patched(origins, cli_models.urdf_note(result)))
        outputs.write(report_path, strict_json(report).encode())
        if args.offsets_file:
            outputs.write(optional["--offsets-file"], document_bytes(offsets_document(result), args.offsets_file))
        if args.parameters:
            outputs.write(optional["--parameters"], document_bytes(parameters_document(result), args.parameters))
        if args.joint_corrections:
            outputs.write(optional["--joint-corrections"],
                          document_bytes(cli_models.joint_corrections_document(result), args.joint_corrections))
        if args.ur_yaml:
            outputs.write(optional["--ur-yaml"], ur_yaml_bytes(ur_kinematics_of(robot, origins), args.ur_yaml,
                                                               cli_models.file_note(result)))
        if args.html:
            outputs.write(optional["--html"], html_report(result, report, validation).encode("utf-8"))
        if figures is not None:
            for figure in render_figures(result, report, validation):
                outputs.write(figures / f"{figure.name}.png", figure.png)
        if cameras_out:
            from pincal.cli.images import calibrated_camera_files

            for path, data in calibrated_camera_files(result, cameras_out):
                outputs.write(path, data)
        outputs.commit()
    if not args.quiet:
        from pincal.report.summary import summary_text

        print(summary_text(result, report, validation, verbose=args.verbose, selection=fitted.selection))
    if not result.converged and not args.allow_unconverged:
        print("error: the fit did not converge (outputs written; see the report's stages)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _refuse_gross_outliers(result, robot, measurements, options, parts) -> None:
    """Name the rows that a robust fit finds far off the rest, when they are what spoils a refused result.

    A few gross outliers (a mis-sighted target, a wrong row) pull a plain
    least-squares fit until it looks like a wrong robot. Refit with a robust
    loss: if it finds outliers and the other rows then fit at least three
    times closer than the plain fit's, the rows are named, not the robot.
    """
    from pincal.errors import PincalError
    from pincal.fit.calibration import calibrate
    from pincal.fit.robust import RobustLoss
    from pincal.report.campaign_sections import outliers_section

    try:
        robust = calibrate(robot, measurements, **{**options, "robust": RobustLoss("cauchy")})
    except PincalError:
        return
    found = outliers_section(robust, parts)
    if not found or not robust.rms_after_inliers * 3.0 < result.rms_after:
        return
    places = "; ".join(f"{e['file']}, line {e['line']}" for e in found[:5]) + (" ..." if len(found) > 5 else "")
    raise PincalError(f"{len(found)} rows are far off the rest (gross outliers?): {places}; without them the data "
                      "fit the robot: give --robust to down-weight them, or correct or remove them")


def _figure_names() -> tuple[str, ...]:
    """The names of the report's figures (the folder is checked before the fit; matplotlib is imported after it)."""
    from pincal.report.figure_names import figure_names

    return figure_names()


def _validation(robot, measurements, args, options, fit=None):
    """Cross-validation (--cv K) or a held-out fraction (--holdout F), if asked for (of ``fit``: the --model procedure)."""
    import numpy as np

    from pincal.errors import PincalError
    from pincal.fit.validation import cross_validate, held_out

    if args.cv:
        def progress(done: int, total: int) -> None:
            print(f"cross-validation: fold {done} of {total} done", file=sys.stderr, flush=True)

        return cross_validate(robot, measurements, args.cv, progress=progress if args.verbose else None, fit=fit,
                              **options)
    if not args.holdout:
        return None
    if not 0.0 < args.holdout < 1.0:
        raise PincalError(f"--holdout takes a fraction between 0 and 1, not {args.holdout}")
    models = measurements if isinstance(measurements, list) else [measurements]
    rng = np.random.default_rng(0)
    rows = [np.sort(rng.choice(m.n_rows, max(1, int(round(args.holdout * m.n_rows))), replace=False)) for m in models]
    return held_out(robot, measurements, rows if isinstance(measurements, list) else rows[0], fit=fit, **options)


def _camera_outs(texts: list[str]) -> list[tuple[str | None, str]]:
    """``--camera-out [SESSION=]PATH``: (session or None, path) of each."""
    from pincal.errors import PincalError

    out = []
    for text in texts:
        session, equals, path = text.partition("=")
        out.append((session, path) if equals else (None, text))
    sessions = [s for s, _ in out]
    if len(out) > 1 and None in sessions or len(set(sessions)) != len(sessions):
        raise PincalError("--camera-out: with several cameras give each as SESSION=CAMERA.yaml, each session once")
    return out


def _point_distance(text: str):
    """``A,B,D[,SIGMA]``: a known distance between two fixed points."""
    from pincal.errors import PincalError
    from pincal.measurements import PointDistance

    parts = [p.strip() for p in text.split(",")]
    try:
        numbers = [float(v) for v in parts[2:]]
    except ValueError:
        numbers = []
    if len(parts) not in (3, 4) or not all(parts[:2]) or len(numbers) != len(parts) - 2:
        raise PincalError(f"--point-distance takes A,B,D or A,B,D,SIGMA (point names, metres), not '{text}'")
    from pincal.measurements.checks import check_known_length

    check_known_length(f"--point-distance {text}", numbers[0])
    try:
        return PointDistance(parts[0], parts[1], *numbers)
    except PincalError as exc:
        raise PincalError(f"--point-distance {text}: {exc}") from None


def _scale_bar(text: str):
    """``J,K,D[,SIGMA]``: markers J and K (1-based) are D metres apart on the tool."""
    from pincal.errors import PincalError
    from pincal.measurements import MarkerDistance

    parts = [p.strip() for p in text.split(",")]
    try:
        markers = [int(v) for v in parts[:2]]
        numbers = [float(v) for v in parts[2:]]
    except ValueError:
        markers, numbers = [], []
    if len(parts) not in (3, 4) or len(markers) != 2 or min(markers) < 1 or len(numbers) != len(parts) - 2:
        raise PincalError(f"--scale-bar takes J,K,D or J,K,D,SIGMA (marker numbers from 1, metres), not '{text}'")
    from pincal.measurements.checks import check_known_length

    check_known_length(f"--scale-bar {text}", numbers[0])
    try:
        return MarkerDistance(markers[0] - 1, markers[1] - 1, *numbers)
    except PincalError as exc:
        raise PincalError(f"--scale-bar {text}: {exc}") from None


def _prior(text: str):
    from pincal.cli.options import prior_values
    from pincal.fit.prior import DEFAULT_PRIOR, Prior

    values = prior_values(text)
    if text == "default":
        return DEFAULT_PRIOR
    return None if values is None else Prior(*values)
