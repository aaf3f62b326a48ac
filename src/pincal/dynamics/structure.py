"""The base parameters of a chain without data: what any exciting motion can identify, and nothing more.

For ``pincal identify ROBOT --dynamics`` (:func:`structure_document`) and the trajectory optimiser: the regressor
at random, well-spread positions, velocities and accelerations inside the joint limits has the rank
only the structure leaves (a structural zero or dependency holds at every sample; everything else is
seen by some sample), so a pivoted QR of it (columns scaled by the parameters' sizes) gives the
structural base parameters and their combinations.
"""

from __future__ import annotations

import numpy as np

from pincal.dynamics.base_parameters import BaseParameters, base_parameters
from pincal.dynamics.equations import Equations
from pincal.dynamics.regressor import FORMULA, TorqueRegressor
from pincal.dynamics.scales import parameter_scales
from pincal.dynamics.signals import Motion


def structural_base_parameters(regressor: TorqueRegressor, samples: int = 500, seed: int = 0) -> BaseParameters:
    """The base parameters any exciting motion of the chain identifies, with what each combines."""
    robot = regressor.robot
    rng = np.random.default_rng(seed)
    q = robot.random_joint_positions(samples, rng)
    motion = Motion(np.zeros(samples), q, rng.normal(size=q.shape), rng.normal(size=q.shape),
                    np.zeros(q.shape))
    equations = Equations.build(regressor, motion, np.ones(robot.n_joints, bool))
    return base_parameters(equations.design(np.ones(robot.n_joints)), parameter_scales(regressor), regressor.names,
                           None)


def base_regressor_condition(regressor: TorqueRegressor, motion: Motion, base: BaseParameters) -> float:
    """The condition number of the base regressor of ``motion`` (columns scaled to unit norm): what a
    trajectory optimiser minimises."""
    equations = Equations.build(regressor, motion, np.ones(regressor.n_joints, bool))
    columns = equations.design(np.ones(regressor.n_joints))[:, base.base]
    norms = np.linalg.norm(columns, axis=0)
    singular = np.linalg.svd(columns / np.where(norms > 0, norms, 1.0), compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")


def structure_document(regressor: TorqueRegressor, base: BaseParameters) -> dict:
    """The answer of ``pincal identify --dynamics``: every base parameter with what it combines, and the
    parameters that are not identifiable on their own (folded into which, or without effect on the torques)."""
    robot = regressor.robot
    names, columns = regressor.names, regressor.columns
    rows = [{"name": names[c], "combination": base.text(i), "unit": columns[c].unit, "kind": columns[c].kind}
            for i, c in enumerate(base.base)]
    folded = []
    for column in base.dependent:
        into = [names[base.base[i]] for i in base.merged_into(int(column))]
        folded.append({"name": names[column], "reason": "combination" if into else "no effect", "merged_into": into})
    return {
        "kind": "pincal-dynamics-structure",
        "robot": robot.source,
        "tool_frame": robot.tool_frame,
        "joints": list(robot.joint_names),
        "formula": FORMULA,
        "drive_terms": list(regressor.drives.terms),
        "parameters": regressor.n_parameters,
        "structural_base_parameters": base.n_base,
        "base_parameters": rows,
        "not_identifiable": folded,
        "note": "from the chain's structure alone (random, well-spread samples inside the joint limits, no data): a "
                "recording identifies these at most; how well depends on its trajectory and noise (pincal plan "
                "--trajectory designs one, pincal dynamics reports what a recording identified)",
    }
