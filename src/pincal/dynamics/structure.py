"""The base parameters of a chain without data: what any exciting motion can identify, and nothing more.

For ``pincal identify ROBOT --dynamics`` (and a trajectory optimiser's condition number): the regressor
at random, well-spread positions, velocities and accelerations inside the joint limits has the rank
only the structure leaves (a structural zero or dependency holds at every sample; everything else is
seen by some sample), so a pivoted QR of it (columns scaled by the parameters' sizes) gives the
structural base parameters and their combinations.
"""

from __future__ import annotations

import numpy as np

from pincal.dynamics.base_parameters import BaseParameters, base_parameters
from pincal.dynamics.equations import Equations
from pincal.dynamics.regressor import TorqueRegressor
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
