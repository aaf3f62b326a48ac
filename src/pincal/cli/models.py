"""``pincal calibrate`` and ``pincal simulate`` options for joint errors beyond geometry, and model selection.

Kept apart from :mod:`pincal.cli.main`, which calls :func:`add_calibrate_arguments`,
:func:`add_simulate_arguments` and :func:`fit`.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from pincal.records import dataclass
from pincal.errors import PincalError

def add_calibrate_arguments(parser: argparse.ArgumentParser) -> None:
    """``--model``, ``--harmonic-order``, ``--payload``, ``--joint-corrections``."""
    parser.add_argument(
        "--model", choices=("geometric", "harmonic", "compliance", "all", "auto"), default="auto",
        help="joint errors beyond geometry: geometric (none), harmonic (harmonics of each joint's reading), "
        "compliance (gravity compliance; needs URDF inertias), all, or auto (default: the one with the lowest "
        "5-fold held-out error, a richer one only when 5%% better)",
    )
    parser.add_argument("--harmonic-order", type=int, choices=(1, 2), default=1,
                        help="harmonic model: 1 (sin q, cos q; default) or 2 (also sin 2q, cos 2q)")
    parser.add_argument("--payload", metavar="MASS[,X,Y,Z]",
                        help="compliance model: payload mass [kg] at X,Y,Z in the tool frame [m] (default 0); "
                        "'column[,X,Y,Z]' takes each row's mass from the data's payload column")
    parser.add_argument("--joint-corrections", metavar="CORRECTIONS.yaml",
                        help="write the configuration-dependent joint corrections (YAML or JSON)")
    parser.add_argument(
        "--orientation-weight", choices=("auto", "stated", "estimated"), default="auto",
        help="pose rows: weigh orientations by the stated lever, by one estimated from the residuals (the ratio "
        "of position to orientation scatter), or auto (default: estimated only when its 5-fold held-out error "
        "is 5%% lower; stated whenever --noise is given)",
    )


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """``--harmonic``, ``--compliance``, ``--payload``, ``--truth-joint-errors``."""
    parser.add_argument("--harmonic", type=float, default=0.0, metavar="RAD",
                        help="true joint errors: first harmonic coefficients of each revolute joint, std [rad]")
    parser.add_argument("--compliance", type=float, default=0.0, metavar="RAD_PER_NM",
                        help="true joint errors: mean gravity compliance of the loaded revolute joints [rad/(N m)]")
    parser.add_argument("--payload", metavar="MASS[,X,Y,Z]",
                        help="payload on the tool for the true compliance: mass [kg] at X,Y,Z in the tool frame [m]")
    parser.add_argument("--truth-joint-errors", metavar="ERRORS.yaml",
                        help="write the true joint errors (YAML or JSON, the format of --joint-corrections)")


def payload(text: str | None, allow_column: bool = True):
    """The :class:`~pincal.model.joint_errors.Payload` of a ``--payload`` value."""
    from pincal.model.joint_errors import Payload

    if text is None:
        return Payload()
    head, *rest = text.split(",")
    per_row = head.strip() == "column" and allow_column
    try:
        mass = 0.0 if per_row else float(head)
        point = tuple(float(v) for v in rest) if rest else (0.0, 0.0, 0.0)
    except ValueError:
        point = ()
    forms = "MASS or MASS,X,Y,Z" + (" (or column, column,X,Y,Z)" if allow_column else "")
    if len(point) != 3:
        raise PincalError(f"--payload takes {forms} [kg, m], not '{text}'")
    return Payload(mass, point, per_row)


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class ModelFit:
    """What ``--model`` gave: the calibration, the selection (auto), and how to refit on other rows.

    Attributes:
        result: The calibration on all rows.
        selection: The :class:`~pincal.fit.model_selection.ModelSelection` (auto), else None.
        refit: ``refit(robot, measurements, **options)``: the model that was written, fitted to other
            rows (for --cv and --holdout; with auto, the model auto chose on all rows; an estimated
            orientation weight estimated again on those rows).
        weighting: The :class:`~pincal.fit.pose_weighting.WeightingChoice` of pose rows, or None.
    """

    result: object
    selection: object
    refit: object
    weighting: object = None


def fit(robot, measurements, args, options: dict) -> ModelFit:
    """Calibrate with the model ``--model`` names (choosing it by held-out error for auto)."""
    from pincal.fit.model_selection import candidates, named_candidate, refit_chosen, select_model
    from pincal.fit.pose_weighting import effective_weighting, has_poses, select_weighting

    chosen = payload(args.payload)
    weighting = effective_weighting(args.orientation_weight, options.get("noise", "estimate"))
    if args.model == "geometric":
        choice = None
        if has_poses(measurements) and weighting != "stated":
            choice = select_weighting(robot, measurements, weighting=weighting, **options)
            return ModelFit(choice.result, None, refit_chosen((), choice), choice)  # the weighting's own fit
        return ModelFit(_fitted(measurements, robot, options), None, refit_chosen(()), None)
    tried, skipped = candidates(robot, chosen, args.harmonic_order)
    given = None
    if args.model != "auto":  # the model given, its prior width chosen: it and the models it contains are fitted
        named = named_candidate(args.model, robot, chosen, args.harmonic_order)
        tried, skipped, given = tuple(c for c in tried if c.name == named.name or c.name in named.contains), (), named.name
    selection = select_model(robot, measurements, tried, weighting=weighting, given=given, **options)
    selection = replace(selection, skipped=skipped + selection.skipped)
    models = selection.result.param.error_models  # with the prior widths chosen
    return ModelFit(selection.result, selection, refit_chosen(models, selection.weighting), selection.weighting)


def _fitted(measurements, robot, options):
    from pincal.fit.calibration import calibrate

    return calibrate(robot, measurements, **options)


def payload_per_row(args) -> bool:
    """True if ``--payload column`` asks for each row's mass from the data's ``payload`` column."""
    return args.payload is not None and payload(args.payload).per_row is not False


def urdf_note(result) -> str | None:
    """The corrected URDF's comment, when the calibration has joint errors (its URDF then holds the geometry alone)."""
    from pincal.report.geometry_alone import urdf_note as note

    return note(result)


def file_note(result) -> str | None:
    """What a file loaded alone (UR kinematics) holds, when the calibration has joint errors."""
    from pincal.report.geometry_alone import file_note as note

    return note(result)


def _std(value: float) -> float | None:
    """A standard deviation for a file: None where the data does not identify the weight (held, or on its bound)."""
    return float(value) if value == value else None


def joint_corrections_document(result) -> dict:
    """The joint-correction file: the calibrated joint errors, or a statement that there are none."""
    from pincal.model.joint_correction import JOINT_ERRORS_FORMULA

    errors = result.joint_errors
    if errors is None:
        return {"kind": "none", "formula": "model angle = reading (+ encoder offset where kept apart): "
                "the calibration has no configuration-dependent joint errors",
                "joints": {name: {} for name in result.param.robot.joint_names}}
    from pincal.report.geometry_alone import whole_model_geometry

    document = errors.as_document()
    std = dict(zip(result.param.names, result.std))
    document["std"] = {joint: {kind: _std(std[f"{joint}.{kind}"]) for kind in terms}
                       for joint, terms in document["joints"].items()}
    document["formula"] = JOINT_ERRORS_FORMULA
    document["geometry"] = whole_model_geometry(result)  # self-contained: the corrections with their own geometry
    return document


def simulated_perturbation(robot, args):
    """The simulated truth's :class:`~pincal.campaigns.simulate.Perturbation` and payload from ``pincal simulate``'s flags."""
    from pincal.model.joint_errors import check_inertias
    from pincal.campaigns.simulate import Perturbation

    if (args.harmonic > 0 or args.compliance > 0) and args.instrument in ("fixture", "ballbar"):
        # Their rows seat the ball by inverse kinematics on the geometry: a joint error would unseat it.
        raise PincalError(f"--harmonic and --compliance are simulated with the tracker, mocap, camera and gauge "
                          f"instruments, not --instrument {args.instrument}")
    if args.compliance > 0:
        check_inertias(robot)
    return Perturbation(harmonic=args.harmonic, compliance=args.compliance), payload(args.payload, allow_column=False)


def truth_joint_errors_bytes(truth, path) -> bytes:
    """The simulated truth's joint errors in the joint-correction file format (kind none without any)."""
    from pincal.io.documents import document_bytes

    if truth.joint_errors is None:
        document = {"kind": "none", "joints": {name: {} for name in truth.robot.joint_names}}
    else:
        document = truth.joint_errors.as_document()
    return document_bytes(document, path)
