"""What one stage of a calibration can identify: on the split Jacobians where markers are many, else dense.

The stage's free parameters, the overall scale held as a gauge where the
data cannot see it (plane contacts alone), and a refusal where there are
fewer residuals than free parameters.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.errors import DataError
from pincal.fit.gauge import ScaleGauge
from pincal.fit.identifiability import Identifiability, identify, scale_is_observable, scale_is_observable_image
from pincal.fit.local_blocks import ArrowNormal, NotLocal
from pincal.fit.local_identifiability import identify_split
from pincal.fit.problem import CalibrationProblem
from pincal.fit.stages import Stage
from pincal.model.parametrisation import Parametrisation
from pincal.model.scale import scale_direction


def stage_identifiability(problem: CalibrationProblem, phi, candidates, tolerance, test, symmetries):
    """The problem as it will be solved, its identifiability, and the scale gauge it needs (or None).

    With a local family (many markers) on the split Jacobians; where that
    cannot be (a residual on two blocks, a symmetry that turns residuals, an
    unseen scale: plane contacts alone), on the dense Jacobian, and the
    problem is solved dense.
    """
    param = problem.param
    if problem.local is not None:
        try:
            splits = problem.measurement_split(phi)
            normal = ArrowNormal.of(splits, problem.local)
            if _scale_seen(param, splits, normal, problem.local, candidates, phi, tolerance):
                identified = identify_split(splits, problem.local, param, candidates, tolerance, test, symmetries,
                                            normal)
                return problem, identified, None
        except NotLocal:
            pass
        problem = replace(problem, local=None)
    residual, jacobian = problem.measurement_jacobian(phi)
    gauge = scale_gauge(param, residual, jacobian, candidates, phi, tolerance)
    identified = identify(jacobian, param, candidates, tolerance, gauge.direction(phi) if gauge else None, test,
                          symmetries)
    return problem, identified, gauge


def _scale_seen(param: Parametrisation, splits, normal, family, candidates, phi, tolerance) -> bool:
    """:func:`~pincal.fit.identifiability.scale_is_observable` of split Jacobians (True: no gauge needed)."""
    lengths = param.length_mask() & candidates
    if not lengths.any():
        return True
    direction = scale_direction(param, phi) * candidates
    residual = np.concatenate([s.residual for s in splits])
    image = np.concatenate([s.apply(family, direction) for s in splits])
    norms = np.sqrt(np.maximum(normal.diagonal(family), 0.0))
    return scale_is_observable_image(image, residual, direction * norms, tolerance)


def scale_gauge(param: Parametrisation, residual, jacobian, candidates, phi, tolerance):
    """The overall-scale direction to hold fixed, if the data cannot see it (plane contacts alone)."""
    lengths = np.array([p.block == "joint" and p.unit == "m" for p in param.parameters]) & candidates
    if not lengths.any():
        return None
    direction = scale_direction(param, phi) * candidates
    if scale_is_observable(jacobian[:, candidates], residual, direction[candidates], tolerance):
        return None
    return ScaleGauge.at(param, candidates, phi)


def check_redundancy(problem: CalibrationProblem, identifiability: Identifiability, stage: Stage) -> None:
    n_free, n_residuals = int(identifiability.free.sum()), problem.n_residuals
    if n_residuals <= n_free:
        rows = sum(m.n_rows for m in problem.measurements)
        raise DataError(
            f"too few measurements: {rows} rows give {n_residuals} residuals for {n_free} "
            f"identifiable parameters ({stage.name}); measure more configurations"
        )
