"""Images on the command line: ``pincal import-images``, and the rendered campaigns of ``pincal simulate --images``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from pincal.cli.arguments import EXIT_OK


def add_parser(commands) -> None:
    """Add the ``import-images`` sub-command."""
    imp = commands.add_parser(
        "import-images", help="detect a calibration board in a folder of images and write the pixel table",
        epilog="examples:\n  pincal import-images shots/ --joints joints.csv --board 9x6x0.03 --out wrist.csv\n"
        "  pincal import-images shots/ --joints joints.csv --board charuco:8x6x0.04x0.03:4X4_50 --out cell.csv\n\n"
        "JOINTS.csv: one row per image, the joint readings and an 'image' column naming the image (relative\n"
        "to DIR); without one, the rows go with DIR's images in the order of their names. Every column but\n"
        "'image' is copied as it is; the corners' pixels u1,v1,...,uJ,vJ are added (empty where not found).\n"
        "Images where the board is not found are named and left out.\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    imp.add_argument("images", metavar="DIR", help="folder of images (PNG, JPEG, TIFF, BMP, PGM, ...)")
    imp.add_argument("--joints", required=True, metavar="JOINTS.csv", help="joint readings, one row per image")
    imp.add_argument("--board", required=True, metavar="SPEC",
                     help="COLUMNSxROWSxSQUARE (checkerboard inner corners, square [m]) or "
                     "charuco:COLUMNSxROWSxSQUARExMARKER:DICT (squares, sides [m], ArUco dictionary)")
    imp.add_argument("--out", required=True, metavar="DATA.csv", help="the pixel table to write")
    imp.set_defaults(run=_run_import_images)


def _run_import_images(args) -> int:
    from pincal.campaigns.image_import import import_images
    from pincal.errors import PincalError
    from pincal.io.boards import parse_board
    from pincal.io.outputs import Outputs

    board = parse_board(args.board)
    with Outputs(inputs=[args.joints]) as outputs:
        out = outputs.file(args.out, "--out")
        result = import_images(args.images, args.joints, board)
        if Path(out).resolve() in {p.resolve() for p in result.files}:
            raise PincalError(f"--out {args.out}: one of the images read (an input): never overwritten")
        outputs.write(out, result.table)
        outputs.commit()
    for line in result.summary(args.out):
        print(line, file=sys.stderr if line.startswith(("warning:", "note:")) else sys.stdout)
    return EXIT_OK


def write_rendered_campaign(outputs, out: Path, args, robot, truth, board, sessions: int, rng, collision) -> list:
    """``simulate --images``: render the campaign into the --images folder, write the data file naming the images."""
    from pincal.campaigns.image_campaign import image_names, image_table_bytes, png_bytes, rendered_campaign
    from pincal.campaigns.rendering import RenderSettings

    from pincal.errors import PincalError

    if not (args.image_noise >= 0 and args.blur >= 0):
        raise PincalError("--image-noise and --blur must be zero or positive")
    settings = RenderSettings(noise=args.image_noise, blur=args.blur)
    prefixes = [f"cam{k + 1}" for k in range(sessions)] if sessions > 1 and args.instrument == "tool-board" \
        else ["image"]
    names = [name for prefix in prefixes for name in image_names(args.n, prefix)]
    folder = outputs.folder(args.images, names, "--images")
    rendered = rendered_campaign(truth, args.instrument, args.n, rng, sessions, board, settings, args.occluded,
                                 collision)
    written = iter(names)
    paths = []
    for _, campaign in rendered:
        for image in campaign.images:
            name = next(written)
            outputs.write(folder / name, png_bytes(image))
            paths.append(os.path.relpath(os.path.abspath(os.path.join(args.images, name)),
                                         os.path.dirname(os.path.abspath(args.out))))
    models = [model for model, _ in rendered]
    outputs.write(out, image_table_bytes(robot.joint_names, models, paths))
    return models


def check_not_images(detections, outputs) -> None:
    """Refuse an output that is one of the images read (inputs are never overwritten)."""
    from pincal.errors import PincalError

    read = {Path(f).resolve(): found.source for found in detections for f in found.files}
    for path in outputs:
        if path is not None and Path(path).resolve() in read:
            raise PincalError(f"{path}: an image {read[Path(path).resolve()]} names (an input): never overwritten")


def camera_sessions(models, paths: dict) -> dict:
    """``calibrate --camera-out``, checked before the fit: each path's camera session (a session name).

    ``paths`` maps a session name (None: the only camera) to its output path.
    """
    from pincal.errors import PincalError
    from pincal.measurements.image import ImagePoints

    sessions = list(dict.fromkeys(m.session for m in models if isinstance(m, ImagePoints)))
    if not sessions:
        raise PincalError("--camera-out: the data holds no image rows, so there is no camera to write")
    out = {}
    for session, path in paths.items():
        if session is None:
            if len(sessions) > 1:
                raise PincalError(f"--camera-out: {len(sessions)} cameras (sessions {', '.join(sessions)}); give "
                                  "each as SESSION=CAMERA.yaml")
            session = sessions[0]
        if session not in sessions:
            raise PincalError(f"--camera-out {session}=...: no camera of that session (cameras: "
                              f"{', '.join(sessions)})")
        out[session] = path
    return out


def calibrated_camera_files(result, paths: dict) -> list[tuple[Path, bytes]]:
    """(path, ROS camera_info bytes) of each camera of ``paths`` (session -> path, from :func:`camera_sessions`)."""
    from pincal.measurements.camera_file import camera_info_bytes
    from pincal.report.cameras import calibrated_cameras

    cameras = calibrated_cameras(result)
    return [(path, camera_info_bytes(cameras[session])) for session, path in paths.items()]


def import_bag_images(args, settings) -> int:
    """``import-bag --images TOPIC --board SPEC``: the pixel table of the still phases' images."""
    from pincal.campaigns.image_import import import_bag_images as rows_of_images
    from pincal.errors import PincalError
    from pincal.io.boards import parse_board
    from pincal.io.outputs import Outputs

    if args.measure or not (args.images and args.board):
        raise PincalError("import-bag: --images TOPIC goes with --board SPEC, and instead of --measure")
    board = parse_board(args.board)
    with Outputs(inputs=[args.bag]) as outputs:
        out = outputs.file(args.out, "--out")
        result, rows = rows_of_images(args.bag, args.joints, args.images, board, settings)
        outputs.write(out, result.table)
        outputs.commit()
    for line in result.summary(args.out):
        print(line, file=sys.stderr if line.startswith(("warning:", "note:")) else sys.stdout)
    if rows.dropped:
        print(f"dropped {len(rows.dropped)} still phases:")
        for dropped in rows.dropped[:20]:
            print(f"  {dropped.start:.2f}-{dropped.end:.2f} s: {dropped.reason}")
    return EXIT_OK
