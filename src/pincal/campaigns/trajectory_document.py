"""What ``pincal plan --trajectory`` writes beside the trajectory: the plan's report (JSON) and its summary.

The report (``kind: pincal-trajectory-plan``):

| key | holds |
|---|---|
| ``robot`` | source, URDF, tool frame, chain joints |
| ``trajectory`` | duration, period, periods, harmonics, rate, samples, the formula and per joint its coefficients |
| ``criterion``, ``condition_number``, ``log_determinant`` | the planned trajectory's, on the written samples of one period |
| ``structural_base_parameters`` | how many the criterion is taken over |
| ``random`` | the random feasible trajectories compared with: count, drawn, rejected (per limit), amplitude, median, best and worst condition number, median log-determinant, the plan's share of the median |
| ``start`` | the condition number of the random trajectory the best optimisation started from |
| ``limits`` | per joint: position range (the margin left out), velocity, acceleration and effort limits and where they come from, and what the trajectory reaches (bounds that hold at every instant; torques at the dense samples) |
| ``workspace``, ``payload``, ``collision_check`` | the floor and box, the payload, and the path check (pairs, clearance, samples and why they are enough) |
| ``search`` | starts, evaluations, seconds, the time limit and why it stopped |
"""

from __future__ import annotations

import numpy as np

from pincal.campaigns.trajectory_design import TrajectoryPlan
from pincal.campaigns.trajectory_limits import TrajectoryLimits
from pincal.model.path_collision import REFINEMENTS, SAMPLING_MARGIN

FORMULA = ("q_j(t) = centre_j + sum_{l=1..H} sine_jl / (w l) sin(w l t) - cosine_jl / (w l) cos(w l t), "
           "w = 2 pi / period; qd_j(t) = sum_l sine_jl cos(w l t) + cosine_jl sin(w l t)")


def plan_document(plan: TrajectoryPlan, limits: TrajectoryLimits, sources: dict[str, str], inputs: dict) -> dict:
    """The plan's report (see the module's docstring); ``sources``: where each kind of limit comes from."""
    trajectory, robot = plan.trajectory, limits.robot
    baseline = plan.baseline
    conditions = [f.condition_number for f in baseline.figures]
    times, spacing, _ = limits.dense_times(trajectory)
    q, qd, qdd = trajectory.at(times)
    torques = np.abs(limits.torques(q, qd, qdd)).max(axis=0)
    low, high, speed, acceleration = trajectory.extremes()
    joints = []
    for k, joint in enumerate(robot.chain):
        joints.append({
            "joint": joint.name, "unit": joint.unit,
            "position_limits": [float(limits.joints.lower[k]), float(limits.joints.upper[k])],
            "position_reached": [float(low[k]), float(high[k])],
            "velocity_limit": float(limits.joints.velocity[k]), "velocity_reached": float(speed[k]),
            "acceleration_limit": float(limits.joints.acceleration[k]), "acceleration_reached": float(acceleration[k]),
            "effort_limit": float(limits.effort[k]) if np.isfinite(limits.effort[k]) else None,
            "torque_reached": float(torques[k]),
        })
    return {
        "kind": "pincal-trajectory-plan",
        "robot": {"source": robot.source, "urdf": str(robot.urdf_path), "tool_frame": robot.tool_frame,
                  "joints": list(robot.joint_names)},
        "trajectory": {
            "file": inputs.get("out"), "duration": trajectory.duration, "period": trajectory.period,
            "periods": int(round(trajectory.duration / trajectory.period)), "harmonics": trajectory.sine.shape[1],
            "rate": plan.rate, "samples": int(np.floor(trajectory.duration * plan.rate + 1e-9)) + 1,
            "formula": FORMULA,
            "coefficients": [{"joint": name, "centre": float(trajectory.centre[k]),
                              "sine": [float(v) for v in trajectory.sine[k]],
                              "cosine": [float(v) for v in trajectory.cosine[k]]}
                             for k, name in enumerate(robot.joint_names)],
        },
        "criterion": plan.criterion,
        "condition_number": plan.figures.condition_number,
        "log_determinant": plan.figures.log_determinant,
        "structural_base_parameters": plan.n_base,
        "random": {
            "count": len(baseline.figures), "drawn": baseline.drawn, "rejected": dict(baseline.rejected),
            "amplitude": baseline.amplitude, "median_condition_number": float(np.median(conditions)),
            "best_condition_number": float(np.min(conditions)), "worst_condition_number": float(np.max(conditions)),
            "median_log_determinant": baseline.median("logdet"),
            "planned_over_median": plan.figures.condition_number / float(np.median(conditions)),
        },
        "start": {"condition_number": plan.start.condition_number, "optimised": plan.optimised},
        "limits": {"sources": sources, "joints": joints},
        "workspace": {"floor": limits.workspace.floor,
                      "box": None if limits.workspace.box_min is None else
                      [*map(float, limits.workspace.box_min), *map(float, limits.workspace.box_max)],
                      "points": "the chain joints' origins and the tool frame's origin"},
        "payload": None if limits.payload is None else [float(v) for v in limits.payload.parameters],
        "collision_check": _collision(limits, len(times), spacing),
        "search": {"starts": plan.starts, "evaluations": plan.evaluations, "seconds": plan.elapsed,
                   "time_limit": inputs.get("time_limit"), "stopped": plan.stopped},
    }


def _collision(limits: TrajectoryLimits, samples: int, spacing: float) -> dict | str:
    check = limits.collision
    if check is None:
        return "none"
    return {
        "pairs_from": check.collision.pairs_from, "pairs": len(check.pair_names), "clearance": check.clearance,
        "samples_per_period": samples, "spacing": spacing,
        "why": (f"every checked pair keeps, at every sample, the clearance plus half the spacing times the fastest "
                f"its distance can change (joint speed bounds times lever arms that hold in every configuration, at "
                f"most {SAMPLING_MARGIN * 1e3:.3g} mm more), so it keeps the clearance between samples too; where it "
                f"does not, the interval is halved (up to {REFINEMENTS} times) until it does, or the path is refused"),
    }


def summary_lines(document: dict) -> list[str]:
    """The terminal summary of a plan's report."""
    trajectory, random, search = document["trajectory"], document["random"], document["search"]
    check = document["collision_check"]
    lines = [
        f"planned a {trajectory['duration']:g} s trajectory ({trajectory['periods']} x {trajectory['period']:g} s, "
        f"{trajectory['harmonics']} harmonics, {len(document['robot']['joints'])} joints) -> {trajectory['file']} "
        f"({trajectory['samples']} samples at {trajectory['rate']:g} Hz)",
        f"base regressor condition number {document['condition_number']:.4g} ({document['structural_base_parameters']}"
        f" base parameters); {random['count']} random feasible Fourier trajectories of the same duration and "
        f"harmonics: median {random['median_condition_number']:.4g}, best {random['best_condition_number']:.4g} "
        f"(planned / median: {random['planned_over_median']:.2f})",
        "held at every instant: positions (the margin left out), velocities, accelerations, torques (URDF effort, "
        "nominal inverse dynamics)" + (", floor and box" if document["workspace"]["floor"] is not None
                                       or document["workspace"]["box"] is not None else "")
        + (", no self-collision check" if check == "none" else
           f", self-collision ({check['pairs']} pairs, {check['clearance'] * 1e3:g} mm clearance, "
           f"{check['samples_per_period']} samples per period and more where pairs pass close)"),
        f"search: {search['starts']} start(s), {search['evaluations']} evaluations, {search['seconds']:.1f} s ("
        + ("stopped by the time limit" if search["stopped"] == "time limit" else "every start ran to its end")
        + f"; --time-limit {search['time_limit']:g} s)",
    ]
    return lines
