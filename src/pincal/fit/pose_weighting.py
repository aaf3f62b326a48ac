"""How much a pose row's orientation weighs against its position: stated, or estimated from the residuals.

A pose row's residual is its position error and its orientation error times
a lever [m] (:class:`~pincal.measurements.PoseMeasurements`), both over the
position noise: the lever is the stated ratio of position noise to
orientation noise. Instruments differ in it by an order of magnitude (a
tracker's 6-DOF probe, a camera's board pose), so a lever stated by default
can weigh the orientations too much or too little. Estimated, the lever is
the ratio of the calibrated position and orientation scatter (a variance
component estimate: iterated with the fit until it settles).

Which of the two predicts positions better is for held-out rows to say
(:func:`choose_weighting`): on the shared sets the estimate predicts the UR10
poses better and the FR3 camera poses worse, whose orientation errors are
not independent of their position errors.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import field, replace

import numpy as np

from pincal.records import dataclass
from pincal.measurements import is_kind
from pincal.fit.sessions import bind_one

#: Names of the two weightings.
WEIGHTINGS = ("stated", "estimated")
#: The estimate is iterated until the lever changes by less than this fraction.
SETTLED = 0.05
#: At most this many fits for the estimate.
MAX_FITS = 6


@dataclass(frozen=True)
class WeightingScore:
    """One weighting of the pose rows and how it predicted held-out rows.

    Attributes:
        name: ``"stated"`` or ``"estimated"``.
        lever_factor: The factor on every stated lever (1 as stated).
        position_noise: RMS calibrated position error per coordinate of the pose rows [m].
        orientation_noise: RMS calibrated orientation error per axis of the pose rows [rad].
        rms_held_out: K-fold held-out RMS position error [m].
    """

    name: str
    lever_factor: float
    position_noise: float
    orientation_noise: float
    rms_held_out: float


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class WeightingChoice:
    """The weightings tried and the one chosen.

    Attributes:
        scores: Stated first, then estimated.
        chosen: The chosen weighting's name.
        margin: The estimate must predict held-out rows this fraction better to be chosen.
        results: The geometric model's calibration with each weighting, in the order of ``scores``.
        geometries: The same as :class:`~pincal.fit.calibration.GeometricFit` (what joint error models continue).
    """

    scores: tuple[WeightingScore, ...]
    chosen: str
    margin: float
    results: tuple = field(default=(), compare=False, repr=False)
    geometries: tuple = field(default=(), compare=False, repr=False)

    @property
    def result(self):
        """The geometric model's calibration with the chosen weighting."""
        return self.results[self._chosen_index]

    @property
    def geometry(self):
        """The chosen weighting's geometric fit, for the model choice to continue (None if not kept)."""
        return self.geometries[self._chosen_index] if self.geometries else None

    @property
    def _chosen_index(self) -> int:
        return [s.name for s in self.scores].index(self.chosen)

    @property
    def lever_factor(self) -> float:
        return next(s.lever_factor for s in self.scores if s.name == self.chosen)

    def as_dict(self) -> dict:
        return {
            "chosen": self.chosen,
            "rule": f"estimated only if its held-out RMS is {self.margin:.0%} below the stated lever's",
            "candidates": [{"weighting": s.name, "lever_factor": s.lever_factor, "position_noise": s.position_noise,
                            "orientation_noise": s.orientation_noise, "rms_held_out": s.rms_held_out}
                           for s in self.scores],
        }


def effective_weighting(weighting: str, noise: str) -> str:
    """``auto`` is ``stated`` when the noise is not estimated: a stated noise states the orientations' too."""
    return "stated" if weighting == "auto" and noise != "estimate" else weighting


def has_poses(measurements) -> bool:
    """True if any measurement model holds pose rows."""
    return any(is_kind(m, "PoseMeasurements") for m in _models(measurements))


def reweighted(measurements, factor: float):
    """The measurements with every pose model's lever times ``factor`` (the others as they are)."""
    models = [replace(m, lever=m.lever * factor) if is_kind(m, "PoseMeasurements") else m
              for m in _models(measurements)]
    return models if isinstance(measurements, (list, tuple)) else models[0]


def pose_scatter(result, measurements) -> tuple[float, float, float]:
    """The pose rows' calibrated scatter: position [m] and orientation [rad] RMS per coordinate, and the
    orientation's times each model's lever as given in ``measurements`` [m].

    Rows a robust loss named as outliers are left out.
    """
    positions, orientations, levered = [], [], []
    outliers = result.outliers or [()] * len(_models(measurements))
    for model, out in zip(_models(measurements), outliers):
        if not is_kind(model, "PoseMeasurements"):
            continue
        kept = np.ones(model.n_rows, bool)
        kept[np.asarray(out, dtype=int)] = False  # (a mask, not setdiff1d: np.unique's first call imports numpy.ma)
        judged = bind_one(result.param, model.subset(np.flatnonzero(kept)))
        positions.append(judged.position_errors(result.param, result.phi).reshape(-1))
        orientations.append(judged.orientation_errors(result.param, result.phi).reshape(-1))
        levered.append(model.lever * orientations[-1])
    return tuple(float(np.sqrt(np.mean(np.concatenate(e) ** 2))) for e in (positions, orientations, levered))


def estimate_lever(fit, robot, measurements, stated=None, **options):
    """Fit with the lever re-estimated from the pose rows' scatter until it settles.

    ``fit(robot, measurements, **options)`` is the calibration (a joint
    error model included). One factor multiplies every pose model's lever
    (files keep their stated ratios); ``stated``, if given, is the fit with
    the levers as stated (the first step, not repeated). Returns the last
    fit, the factor, and the position [m] and orientation [rad] scatter at it.
    """
    factor, fits = 1.0, 0
    while True:
        first = fits == 0 and stated is not None
        result = stated if first else fit(robot, reweighted(measurements, factor), **options)
        fits += 1
        position, orientation, levered = pose_scatter(result, measurements)
        if not (position > 0 and levered > 0):
            return result, factor, position, orientation
        new = position / levered  # the lever is the ratio of position noise to orientation noise
        if abs(new / factor - 1.0) < SETTLED or fits == MAX_FITS:
            return result, factor, position, orientation  # the factor this fit used
        factor = new


def select_weighting(robot, measurements, folds: int = 5, margin: float = 0.05, seed: int = 0,
                     weighting: str = "auto", **options) -> WeightingChoice:
    """Both weightings of the pose rows fitted (geometric model) and judged by their K-fold held-out error.

    The held-out errors are those model selection decides on (one
    Gauss-Newton step per fold, :mod:`pincal.fit.fold_refit`); ``weighting``
    ``auto`` chooses by them (:func:`choose_weighting`), ``stated`` or
    ``estimated`` takes that one (both are still judged, for the report);
    ``options`` as for :func:`pincal.calibrate` (prior, robust, noise...).
    """
    if weighting not in ("auto", *WEIGHTINGS):
        raise ValueError(f"weighting must be auto, stated or estimated, not {weighting!r}")
    from pincal.fit.calibration import calibrate_geometry
    from pincal.fit.fold_refit import held_out_rms

    geometries = {}  # each fit's GeometricFit, by its result's id (the fits are kept alive here)

    def calibrate(robot, data, **options):
        geometric = calibrate_geometry(robot, data, **options)
        geometries[id(geometric.result)] = geometric
        return geometric.result

    robust = options.get("robust")
    folds = min(folds, min(m.n_rows for m in _models(measurements)))
    stated = calibrate(robot, measurements, **options)
    estimated, factor, position, orientation = estimate_lever(calibrate, robot, measurements, stated, **options)
    scatter = {"stated": pose_scatter(stated, measurements)[:2], "estimated": (position, orientation)}
    scores = [WeightingScore(name, lever_factor, *scatter[name],
                             held_out_rms(result, folds, seed, robust))
              for name, result, lever_factor in (("stated", stated, 1.0), ("estimated", estimated, factor))]
    chosen = choose_weighting(scores, margin) if weighting == "auto" else weighting
    return WeightingChoice(tuple(scores), chosen, margin, (stated, estimated),
                           (geometries[id(stated)], geometries[id(estimated)]))


def choose_weighting(scores: Sequence[WeightingScore], margin: float) -> str:
    """``estimated`` only if it predicts held-out rows ``margin`` better than the stated lever."""
    held = {s.name: s.rms_held_out for s in scores}
    if "estimated" in held and held["estimated"] <= (1.0 - margin) * held["stated"]:
        return "estimated"
    return "stated"


def _models(measurements) -> list:
    return list(measurements) if isinstance(measurements, (list, tuple)) else [measurements]


__all__ = ["WEIGHTINGS", "WeightingChoice", "WeightingScore", "choose_weighting", "effective_weighting",
           "estimate_lever", "has_poses",
           "pose_scatter", "reweighted", "select_weighting"]
