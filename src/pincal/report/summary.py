"""The terminal summary of a calibration, and the warnings it raises."""

from __future__ import annotations

import numpy as np

from pincal.report.observations import noise_unit, observation_lines
from pincal.fit.result import CalibrationResult

#: A condition number of the scaled identification Jacobian above this is worth a warning.
CONDITION_WARNING = 100.0
#: Residuals this many times the stated noise are worth a warning.
NOISE_WARNING = 3.0


def warnings_for(result: CalibrationResult) -> list[str]:
    """One line per thing a user should look at, with its evidence."""
    out = []
    if not result.converged:
        stuck = [s.name for s in result.stages if not s.solver.converged]
        out.append(f"the fit did not converge ({', '.join(stuck)}): raise --max-iterations or check the data")
    condition = result.identifiability.condition_number
    if condition > CONDITION_WARNING:
        out.append(f"badly conditioned problem (condition number {condition:.0f}): some parameters are weakly "
                   "identified; more varied configurations would help")
    if result.noise_mode != "estimate" and result.noise > NOISE_WARNING:
        stated = result.problem.measurements[0].sigma
        out.append(f"residuals are {result.noise:.1f}x the stated noise ({stated:g} m): the noise is larger than "
                   "stated, or the model misses effects (compliance, instrument errors)")
    if not result.scale_observable:
        out.append("these measurements cannot tell the overall scale: lengths keep the nominal model's scale")
    return out


def summary_text(result: CalibrationResult, report: dict, validation=None, verbose: bool = False, selection=None) -> str:
    """A screenful: errors before/after (fitted and held-out rows), the model chosen, the fit, and warnings."""
    ident = result.identifiability
    kind = {"pose": "pose rows", "points": f"{result.param.n_markers} marker(s)",
            "mixed": f"{result.param.n_markers} marker(s) and pose rows"}[result.param.tool_kind]
    planes = f", {len(result.param.planes)} planes" if result.param.planes else ""
    planes += f", {len(result.param.points)} fixed points" if result.param.points else ""
    planes += f", {len(result.param.sessions)} sessions" if result.param.sessions else ""
    lines = [
        f"{result.param.robot.source} to {result.param.robot.tool_frame}: {result.n_rows} rows, {kind}{planes}; "
        f"identifiable parameters {ident.n_identifiable} of {result.param.size}",
        f"{'position error [mm]':28s}{'RMS':>10s}{'mean':>10s}{'max':>10s}",
        _error_line("nominal, fitted rows", result.errors_before),
        _error_line("calibrated, fitted rows", result.errors_after),
    ]
    if validation is not None:
        how = f"{validation.folds}-fold" if validation.folds > 1 else f"{validation.held_out_rows.size} held out"
        lines += [_error_line(f"nominal, {how}", validation.errors_nominal),
                  _error_line(f"calibrated, {how}", validation.errors_calibrated)]
        if validation.errors_alone is not None:
            lines.append(_error_line(f"URDF alone, {how}", validation.errors_alone))
    if result.param.has_frame and result.orientation_rms() is not None:
        lines.append(f"orientation RMS: nominal {result.orientation_rms(result.stages[0].solver.phi) * 1e3:.3f} mrad "
                     f"-> calibrated {result.orientation_rms() * 1e3:.3f} mrad")
    for session in report.get("sessions", []):
        lines.append(f"  session {session['name']:18s} {session['rows']:5d} rows, RMS {session['rms_before'] * 1e3:.4f} "
                     f"-> {session['rms_after'] * 1e3:.4f} mm")
    lines += observation_lines(report)
    if report.get("gauge"):
        lines.append(f"gauge (directions no measurement sees, held; not a failure): {len(report['gauge'])} parameters, "
                     + ", ".join(report["gauge"][:6]) + (" ..." if len(report["gauge"]) > 6 else ""))
    lines.append(f"iterations {result.iterations} ({'converged' if result.converged else 'NOT converged'}), "
                 f"condition number {ident.condition_number:.4g}, {_noise_text(result, report)}")
    lines += _accuracy_lines(report, validation)
    lines += _model_lines(result, selection)
    lines += weighting_lines(report.get("pose_weighting"))
    lines += _weak_lines(result)
    if result.robust_threshold is not None:
        outliers = report["outliers"]
        shown = ", ".join(str(o.get("line", o["row"])) for o in outliers[:10]) + (" ..." if len(outliers) > 10 else "")
        lines.append(f"outliers: {len(outliers)} rows" + (f" (file lines {shown})" if outliers else "")
                     + f"; calibrated RMS without them {result.rms_after_inliers * 1e3:.4f} mm")
    if verbose:
        lines += _details(result)
    lines += [f"warning: {w}" for w in warnings_for(result)]
    return "\n".join(lines)


def _error_line(label: str, errors: np.ndarray) -> str:
    norms = np.linalg.norm(errors, axis=-1) * 1e3
    return f"  {label:26s}" + "".join(f" {_number(v):>9s}" for v in (np.sqrt(np.mean(norms**2)), norms.mean(), norms.max()))


def _number(value: float) -> str:
    """A table cell that stays readable at any magnitude: 4 decimals where they fit, else 4 significant digits."""
    return f"{value:.4f}" if abs(value) < 1e4 else f"{value:.4g}"


def _noise_text(result: CalibrationResult, report: dict) -> str:
    unit, size = noise_unit(result.problem.measurements[0])
    noise = report["noise_estimate"] / size
    if result.noise_mode == "estimate":
        return f"noise {noise:.3g} {unit} (estimated from the residuals)"
    stated = result.problem.measurements[0].sigma / size
    return f"noise stated {stated:.3g} {unit} (the residuals say {noise:.3g})"


def _accuracy_lines(report: dict, validation) -> list[str]:
    """Predicted accuracy, and the held-out error beside it with why the two differ."""
    predicted = report["uncertainty"]["predicted_accuracy"]["rms"] * 1e3
    workspace = report["uncertainty"]["predicted_accuracy_workspace"]["rms"] * 1e3
    lines = [f"predicted accuracy {_number(predicted)} mm RMS within the data's joint ranges "
             f"({_number(workspace)} mm over the whole workspace): the calibrated model's own uncertainty"]
    if validation is not None:
        lines.append(f"held-out error {_number(validation.rms_calibrated * 1e3)} mm RMS: the model's uncertainty plus "
                     "the measurement scatter and what the model does not hold (compliance, gears, the instrument)")
    return lines


def selection_lines(selection) -> list[str]:
    """The candidates' held-out errors and the choice, for the terminal."""
    if selection is None:
        return []
    rule = ("the model given by --model" if selection.given
            else f"a richer model must be {selection.margin:.0%} better than each model it contains")
    lines = [f"model selection ({selection.folds}-fold held-out RMS [mm], {rule}; "
             "each prior widened while it helps):"]
    for score in selection.scores:
        mark = "  <- chosen" if score.name == selection.chosen else ""
        widths = [w for w in score.widths if w is not None]
        prior = f"; prior {'/'.join(f'{w * 1e3:g}' for w in widths)} mrad" if widths else ""
        lines.append(f"  {score.name:12s} {score.rms_held_out * 1e3:9.4f}   ({score.parameters} parameters, fitted "
                     f"{score.rms_fitted * 1e3:.4f}{prior}){mark}")
    for name in dict.fromkeys(s.name for s in selection.ladder):
        steps = [f"{s.widths[0] * 1e3:g}: {s.rms_held_out * 1e3:.4f}" for s in selection.ladder if s.name == name]
        lines.append(f"    {name} prior width [mrad]: held-out   " + "   ".join(steps))
    lines += [f"  {name:12s} not tried: {reason}" for name, reason in selection.skipped]
    return lines



def weighting_lines(weighting: dict | None) -> list[str]:
    """How pose rows' orientations were weighed, and the held-out errors that decided it."""
    return [f"orientation weight of pose rows: {weighting_text(weighting)}"] if weighting else []


def weighting_text(weighting: dict) -> str:
    """The report's ``pose_weighting`` in one sentence."""
    scores = {c["weighting"]: c for c in weighting["candidates"]}
    stated, estimated = scores["stated"], scores["estimated"]
    chosen = scores[weighting["chosen"]]
    how = (f"estimated: the levers x{chosen['lever_factor']:.3g}" if weighting["chosen"] == "estimated"
           else "the stated lever")
    return (f"{how} (calibrated scatter {chosen['position_noise'] * 1e3:.3g} mm per coordinate, "
            f"{chosen['orientation_noise'] * 1e3:.3g} mrad per axis); held-out RMS {stated['rms_held_out'] * 1e3:.4f} mm "
            f"stated, {estimated['rms_held_out'] * 1e3:.4f} mm estimated ({weighting['rule']})")


def _model_lines(result: CalibrationResult, selection) -> list[str]:
    """The model selection table, and the joint error model in use."""
    lines = selection_lines(selection)
    models = [m.name for m in result.param.error_models]
    lines.append(f"joint errors: {' and '.join(models)}; the URDF holds the geometric calibration, best used alone "
                 f"(fitted RMS {result.geometry_alone.rms_after * 1e3:.4f} mm), the joint-correction file the whole "
                 "model's own geometry with its corrections" if models else "joint errors: none (geometric model)")
    if result.identifiability.at_bound:
        lines.append(f"held at zero (a negative compliance is not physical): {', '.join(result.identifiability.at_bound)}")
    return lines


def _weak_lines(result: CalibrationResult) -> list[str]:
    """The parameters the data cannot pin down, grouped by reason."""
    weak = result.identifiability.weak
    if not weak:
        return []
    fate = "held at nominal" if result.problem.prior is None else "left to the prior"
    by_reason: dict[str, list[str]] = {}
    for w in weak:
        by_reason.setdefault(w.reason, []).append(w.name)
    return [f"not identified by the data ({fate}): {', '.join(names)}: {reason}" for reason, names in by_reason.items()]


def _details(result: CalibrationResult) -> list[str]:
    lines = [f"stage '{s.name}': {int(s.free.sum())} free, {s.solver.iterations} iterations, "
             f"cost {s.solver.cost:.6g}, {s.solver.message}" for s in result.stages]
    lines += [f"not identifiable: {u.name}" + (f" (merges with {', '.join(u.merges_with)})" if u.merges_with else "")
              for u in result.identifiability.unidentifiable]
    return lines
