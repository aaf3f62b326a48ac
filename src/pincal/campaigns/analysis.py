"""What a robot's measurements can identify, before any data is taken."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.errors import PincalError
from pincal.fit.identifiability import RANK_TOLERANCE, Identifiability, identify
from pincal.measurements import unmeasured
from pincal.model.parametrisation import Parametrisation, parametrise
from pincal.model.robot import Robot


def generic_identifiability(
    robot: Robot, measure: str = "position", n_markers: int = 1, n_rows: int = 100, seed: int = 0
) -> Identifiability:
    """Identifiable parameters for well-spread random configurations.

    Marker points are generic (off every joint axis) and the base placement
    random, so only structural redundancies remain.

    Args:
        robot: The robot and its chain.
        measure: ``"position"`` (marker points) or ``"pose"`` (full poses).
        n_markers: Number of markers (position measurements).
        n_rows: Number of random configurations.
        seed: Seed of the random configurations.
    """
    if measure not in ("position", "pose"):
        raise PincalError(f"unknown measure '{measure}': use position or pose")
    if n_markers < 1:
        raise PincalError(f"--markers must be at least 1, not {n_markers}")
    if n_rows < 1:
        raise PincalError(f"--rows must be positive, not {n_rows}")
    rng = np.random.default_rng(seed)
    base = pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-2.0, 2.0, 3))
    joint_positions = robot.random_joint_positions(n_rows, rng, margin=0.05)
    if measure == "pose":
        param = parametrise(robot, tool="pose")
        tool = pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.1, 0.1, 3))
        phi = param.with_base_and_tool(param.nominal, base, tool)
    else:
        param = parametrise(robot, n_markers)
        phi = param.with_base_and_tool(param.nominal, base, rng.uniform(-0.1, 0.1, (n_markers, 3)))
    _, jacobian = unmeasured(measure, joint_positions, n_markers).linearize(param, phi)
    return identify(jacobian, param)


#: What ``pincal identify`` can analyse beyond one tracker session (see :func:`campaign_identifiability`).
CAMPAIGN_MEASURES = ("fixture", "ballbar", "gauge", "theodolite", "cameras", "wrist-camera")


def campaign_identifiability(
    robot: Robot, measure: str, n_markers: int = 1, n_rows: int = 100, seed: int = 0, sessions: int = 1,
    remounted: bool = False, frames: int = 1, spacing: float = 0.05, known_distance: bool = True,
) -> tuple[Identifiability, bool, Parametrisation]:
    """Identifiable parameters of a simulated campaign of any kind, whether it sees the scale, its parametrisation.

    The campaign is measured without noise on the nominal robot (so the
    start is exact and the Jacobian is the design's): ``measure`` is
    ``position`` or ``pose`` (``sessions`` instrument placements, re-mounted
    markers, ``frames`` measured frames), ``fixture`` (two sockets
    ``spacing`` apart at ``sessions`` placements, ``n_rows`` rows each;
    their distance known if ``known_distance``), ``ballbar`` (three pivots,
    ``n_rows`` lengths each and 8 seatings in each pivot's socket) or
    ``gauge`` (``n_rows`` distances between pairs of rows), ``theodolite``
    (``sessions`` stations sighting the markers and a 0.3 m scale bar, known
    if ``known_distance``), ``cameras`` (``sessions`` fixed cameras) or
    ``wrist-camera`` (a camera on the tool over a checkerboard). It is analysed
    as :func:`pincal.calibrate` analyses the last stage: with the arm's turn
    about its first axis made blind, and the scale held when nothing fixes it.
    """
    from pincal.fit.stage_identifiability import scale_gauge
    from pincal.fit.stages import FULL
    from pincal.campaigns.kinds import simulated_campaign
    from pincal.fit.gauge import first_axis_turn
    from pincal.measurements import MarkerDistance, PointDistance
    from pincal.fit.problem import CalibrationProblem
    from pincal.fit.sessions import bind, campaign_parametrisation, check_campaign
    from pincal.campaigns.simulate import Perturbation, perturbed_truth
    from pincal.fit.start import initial_campaign

    if measure not in ("position", "pose", *CAMPAIGN_MEASURES):
        raise PincalError(f"unknown measure '{measure}': use position, pose, {', '.join(CAMPAIGN_MEASURES)}")
    rng = np.random.default_rng(seed)
    truth = perturbed_truth(robot, rng, Perturbation(0.0, 0.0, 0.0), n_markers=n_markers)
    instrument = {"position": "tracker", "pose": "camera"}.get(measure, measure)
    models = simulated_campaign(truth, instrument, n_rows, 0.0, rng, sessions, remounted, frames, 0.0, spacing)
    known = (PointDistance("A", "B", spacing),) if measure == "fixture" and known_distance else ()
    if measure == "theodolite" and known_distance:
        known = (MarkerDistance(1, 2, 0.3),)  # the simulated scale bar: markers 2 and 3, 0.3 m apart
    check_campaign(models, known)
    param = campaign_parametrisation(robot, models, remounted)
    param, phi = initial_campaign(param, models)
    problem = CalibrationProblem(param, bind(param, models), None, known)
    residual, jacobian = problem.measurement_jacobian(phi)
    candidates = FULL.candidates(param)
    gauge = scale_gauge(param, residual, jacobian, candidates, phi, RANK_TOLERANCE)
    turn = first_axis_turn(param, candidates)
    result = identify(jacobian, param, candidates, RANK_TOLERANCE, gauge.direction(phi) if gauge else None,
                      symmetries=() if turn is None else (turn,))
    return result, gauge is None, param


def identify_report(
    robot: Robot, measure: str, n_markers: int, n_rows: int, seed: int, sessions: int = 1,
    remounted: bool = False, frames: int = 1, known_distance: bool = True,
) -> dict:
    """The JSON answer of ``pincal identify``."""
    campaign = measure not in ("position", "pose") or sessions > 1 or frames > 1
    if campaign:
        result, scale, param = campaign_identifiability(robot, measure, n_markers, n_rows, seed, sessions, remounted,
                                                        frames, known_distance=known_distance)
    else:
        result = generic_identifiability(robot, measure, n_markers, n_rows, seed)
    report = {
        "robot": robot.source,
        "tool_frame": robot.tool_frame,
        "measure": measure,
        "markers": n_markers,
        "identifiable_parameters": result.n_identifiable,
        "identifiable": list(result.identifiable_names),
        "not_identifiable": [
            {
                "name": u.name,
                "merges_with": list(u.merges_with),
                "why": f"merges with {', '.join(u.merges_with)}" if u.merges_with else "moves no measured point",
            }
            for u in result.unidentifiable
        ],
        "condition_number": result.condition_number,
    }
    if campaign:
        blocks = {p.name: p.block for p in param.parameters}
        gauge = [u.name for u in result.unidentifiable if blocks[u.name] in ("base", "plane", "point")]
        report.update(sessions=sessions, remounted=remounted, frames=frames, scale_identifiable=scale, gauge=gauge)
        report["identifiable_joint_parameters"] = int(sum(result.free[i] for i, p in enumerate(param.parameters)
                                                          if p.block == "joint"))
    return report
