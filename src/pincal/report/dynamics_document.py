"""The report of a dynamic identification (DYN.json): everything found, and enough to predict again.

Top-level keys:

| key | meaning |
|---|---|
| ``kind`` | ``"pincal-dynamics"`` (``pincal validate`` dispatches on it) |
| ``robot`` | source, URDF path and SHA-256, tool frame, chain joints |
| ``formula`` | how a joint torque is predicted from q, qd, qdd and the parameters |
| ``model`` | drive terms, Coulomb velocity, transmission, payload and gain columns |
| ``parameters`` | every parameter: name, unit, kind, value, nominal, least_squares, std |
| ``nominal_offsets`` | the torque offsets fitted to the nominal URDF (the reference model) |
| ``base_parameters`` | name, combination, value, least_squares, std, identified |
| ``identifiable_parameters`` | how many base parameters the data identifies |
| ``not_identifiable`` | folded into combinations, without effect, or too weakly seen |
| ``condition_number`` | of the identified base regressor, columns scaled to unit norm |
| ``noise`` | each joint's noise [N m, N], from the residuals |
| ``signals`` | cut-off, filter, and per recording: rate, pieces, decimation, checks |
| ``estimation`` | method, solver, status, prior weight and the weights tried |
| ``validation`` | what was held out; per joint: samples, signal RMS, RMS and % per model |
| ``rms_before``, ``rms_after`` | held-out torque RMS over the scored joints, nominal and identified [N m] |
| ``warnings`` | what the user should know (a worse joint, an unusable channel, ...) |
"""

from __future__ import annotations

import hashlib

import numpy as np

from pincal.dynamics.regressor import FORMULA
from pincal.dynamics.result import DynamicsResult

KIND = "pincal-dynamics"
VERSION = 1


def report_document(result: DynamicsResult, inputs: dict, outputs: dict) -> dict:
    """The report's content (plain types; write it with :func:`pincal.io.strict_json.strict_json`)."""
    robot, regressor = result.robot, result.regressor
    ls, base = result.least_squares, result.least_squares.base
    validation = result.validation
    scored = [s.joint for s in validation.joints]
    document = {
        "kind": KIND,
        "version": VERSION,
        "robot": {
            "source": robot.source,
            "urdf": str(robot.urdf_path),
            "urdf_sha256": hashlib.sha256(robot.urdf.data).hexdigest(),
            "tool_frame": robot.tool_frame,
            "joints": [{"name": j.name, "unit": j.unit} for j in robot.chain],
        },
        "inputs": inputs,
        "outputs": outputs,
        "formula": FORMULA,
        "model": {
            "drive_terms": list(regressor.drives.terms),
            "coulomb_velocity": regressor.drives.coulomb_velocity,
            "transmission": regressor.transmission.as_document(),
            "payload_identified": regressor.payload_identified,
            "gains_identified": regressor.gains_identified,
            "bodies": [{"joint": b.joint, "name": b.name, "links": [link.name for link in b.links],
                        "carrier": b.carrier} for b in regressor.bodies],
        },
        "parameters": result.parameter_table(),
        "nominal_offsets": {regressor.names[k]: float(result.nominal_with_offsets[k])
                            for k in regressor.indices("offset")},
        "base_parameters": result.base_parameter_table(),
        "identifiable_parameters": base.n_identified,
        "structural_base_parameters": base.n_base,
        "not_identifiable": result.not_identifiable(),
        "condition_number": base.condition_number,
        "noise": {j.name: _number(s) for j, s in zip(robot.chain, ls.noise)},
        "noise_correlation_factor": ls.correlation_factor,
        "signals": _signals(result),
        "estimation": _estimation(result),
        "validation": {
            "held_out": validation.description,
            "scored_on": "the raw recorded torque at the recorded instants (rms); the torque low-pass filtered as "
                         "the fit's (rms_filtered)",
            "models": list(validation.models),
            "joints": [{"joint": s.joint, "unit": s.unit, "samples": s.samples, "signal_rms": s.signal_rms,
                        "rms": s.rms, "rms_filtered": s.rms_filtered,
                        "percent": {m: s.percent(m) for m in s.rms}} for s in validation.joints],
            "not_scored": [{"joint": j, "reason": _why_not_scored(result, j)} for j in robot.joint_names
                           if j not in scored],
        },
        "rms_before": _pooled(validation, "nominal"),
        "rms_after": _pooled(validation, "identified"),
        "warnings": warnings(result),
    }
    return document


def warnings(result: DynamicsResult) -> list[str]:
    """What the user should know before using the result."""
    out = []
    worse = result.validation.worse_joints("identified", "nominal")
    if worse:
        out.append(f"held out, the identified model predicts {', '.join(worse)} worse than the nominal URDF")
    if result.worse_than_nominal:
        out.append("held out, the identified model is worse than the nominal URDF overall")
    if result.settings.method == "least-squares" and not result.consistent_bodies.all():
        bad = [b.name for b, ok in zip(result.regressor.bodies, result.consistent_bodies) if not ok]
        out.append(f"least squares: bodies {', '.join(bad)} are not physically consistent; no URDF can hold them")
    if result.weight_choice is not None and result.weight_choice.failures:
        out += [f"prior weight choice: {f}" for f in result.weight_choice.failures]
    return out


def _signals(result: DynamicsResult) -> dict:
    settings = result.settings.filter
    recordings = []
    for summary in result.recordings:
        p = summary.processed
        recordings.append({
            "source": summary.source, "role": summary.role, "rate": p.rate, "bandwidth": p.bandwidth,
            "decimation": p.decimation, "resampled": p.resampled,
            "clock_steps": {"shortest": p.steps[0], "median": p.steps[1], "longest": p.steps[2]},
            "pieces": [list(piece) for piece in p.pieces], "fit_samples": p.fit.n_samples,
            "scored_samples": p.scored.n_samples,
            "checks": None if summary.checks is None else [
                {"kind": c.kind, "joint": c.joint, "text": c.text} for c in summary.checks.checks],
            "torque_used": [j for j, u in zip(result.robot.joint_names, summary.usable) if u],
        })
    return {"cutoff": result.cutoff, "cutoff_text": result.cutoff_text(), "bandwidth": result.bandwidth,
            "order": settings.order, "bandwidth_factor": settings.bandwidth_factor,
            "power_fraction": settings.power_fraction, "cutoff_stated": settings.cutoff is not None,
            "recordings": recordings}


def _estimation(result: DynamicsResult) -> dict:
    consistent, choice = result.consistent, result.weight_choice
    out = {"method": result.settings.method, "fit_rows": result.train_rows,
           "consistent_bodies": [bool(v) for v in result.consistent_bodies]}
    if consistent is not None:
        out.update({"solver": consistent.solver, "status": consistent.status, "prior_weight": consistent.weight,
                    "solve_seconds": consistent.seconds, "body_margins": consistent.margins.tolist()})
    if choice is not None:
        out["prior_weights_tried"] = [{"weight": w, "selection_chi2_per_row": s}
                                      for w, s in zip(choice.weights, choice.scores)]
        out["prior_weight_rule"] = ("strongest first; a weaker prior only where it scores 2% lower on the later "
                                    "block of the training rows")
    return out


def _why_not_scored(result: DynamicsResult, joint: str) -> str:
    for summary in result.recordings:
        if summary.checks is None:
            continue
        for check in summary.checks.checks:
            if check.joint == joint and check.kind in ("mostly-zero",):
                return check.text
    return f"{joint}: no torque recorded"


def _pooled(validation, model: str) -> float | None:
    values = [s.rms[model] ** 2 * s.samples for s in validation.joints if model in s.rms]
    samples = sum(s.samples for s in validation.joints if model in s.rms)
    return float(np.sqrt(sum(values) / samples)) if samples else None


def _number(value: float) -> float | None:
    return None if np.isnan(value) else float(value)
