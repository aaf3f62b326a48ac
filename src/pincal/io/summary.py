"""The terminal summary of a calibration, and the warnings it raises."""

from __future__ import annotations

import numpy as np

from pincal.result import CalibrationResult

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
    if result.noise > NOISE_WARNING:
        stated = result.problem.measurements[0].sigma
        out.append(f"residuals are {result.noise:.1f}x the stated noise ({stated:g} m): the noise is larger than "
                   "stated, or the model misses effects (compliance, instrument errors)")
    if not result.scale_observable:
        out.append("these measurements cannot tell the overall scale: lengths keep the nominal model's scale")
    return out


def summary_text(result: CalibrationResult, report: dict, validation=None, verbose: bool = False) -> str:
    """A screenful: errors before/after (fitted and held-out rows), the fit, and warnings."""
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
    if result.param.has_frame:
        lines.append(f"orientation RMS: nominal {result.orientation_rms(result.stages[0].solver.phi) * 1e3:.3f} mrad "
                     f"-> calibrated {result.orientation_rms() * 1e3:.3f} mrad")
    for session in report.get("sessions", []):
        lines.append(f"  session {session['name']:18s} {session['rows']:5d} rows, RMS {session['rms_before'] * 1e3:.4f} "
                     f"-> {session['rms_after'] * 1e3:.4f} mm")
    if report.get("gauge"):
        lines.append(f"gauge (directions no measurement sees, held; not a failure): {len(report['gauge'])} parameters, "
                     + ", ".join(report["gauge"][:6]) + (" ..." if len(report["gauge"]) > 6 else ""))
    accuracy = report["uncertainty"]["predicted_accuracy"]["rms"]
    lines.append(f"iterations {result.iterations} ({'converged' if result.converged else 'NOT converged'}), "
                 f"condition number {ident.condition_number:.1f}, predicted accuracy {accuracy * 1e3:.4f} mm RMS")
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
    return f"  {label:26s}{np.sqrt(np.mean(norms**2)):10.4f}{norms.mean():10.4f}{norms.max():10.4f}"


def _details(result: CalibrationResult) -> list[str]:
    lines = [f"stage '{s.name}': {int(s.free.sum())} free, {s.solver.iterations} iterations, "
             f"cost {s.solver.cost:.6g}, {s.solver.message}" for s in result.stages]
    lines += [f"not identifiable: {u.name}" + (f" (merges with {', '.join(u.merges_with)})" if u.merges_with else "")
              for u in result.identifiability.unidentifiable]
    return lines
