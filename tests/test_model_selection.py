"""Choosing the joint error model by held-out error: simulated truths are recovered, and auto picks their model."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import rms
from pincal.model.joint_errors import Harmonic, Payload
from pincal.fit.model_selection import Candidate, CandidateScore, candidates, choose, named_candidate, select_model
from pincal.errors import PincalError
from pincal.fit.fold_refit import held_out_rms, one_step_cross_validation
from pincal.measurements import PositionMeasurements
from pincal.campaigns.simulate import Perturbation, perturbed_truth, simulate_campaign
from pincal.fit.validation import cross_validate

NOISE = 20e-6
#: 2 kg, off the flange axis (on it, the last joint carries no gravity torque and its compliance cannot be seen).
TWO_KG = Payload(2.0, (0.0, 0.05, 0.1))
CASES = [
    ("ur10", "tool0", Perturbation(harmonic=1e-3), Payload(), "harmonic"),
    ("panda", "panda_link8", Perturbation(harmonic=1e-3), Payload(), "harmonic"),
    ("panda", "panda_link8", Perturbation(compliance=5e-5), TWO_KG, "compliance"),
    ("tiago", "arm_tool_link", Perturbation(compliance=5e-5), TWO_KG, "compliance"),
    ("ur10", "tool0", Perturbation(), Payload(), "geometric"),
]


@pytest.mark.parametrize("name, tool, perturbation, payload, expected", CASES,
                         ids=[f"{c[0]}-{c[4]}" for c in CASES])
def test_auto_picks_the_true_model_and_recovers_it(robots, name, tool, perturbation, payload, expected):
    robot = robots(name, tool)
    # One seed: over seeds 0-7 the weights' errors over their std have an RMS of 0.8-1.07 (benchmarks would show
    # it; a single fixed seed keeps the test lean), so 3 sigma fails one weight in about 400.
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng, perturbation, payload=payload)
    tried, skipped = candidates(robot, payload)
    assert not skipped and [c.name for c in tried] == ["geometric", "harmonic", "compliance", "all"]
    selection = select_model(robot, simulate_campaign(truth, 80, NOISE, rng), tried)
    assert selection.chosen == expected, selection.scores
    result = selection.result
    assert result.converged and [m.name for m in result.param.error_models] == ([] if expected == "geometric" else [expected])
    if truth.joint_errors is not None:  # the true weights, within 3 sigma (those the data identifies: all but one at most)
        identified = 0
        for term, weight in zip(truth.joint_errors.terms, truth.joint_errors.weights):
            i = result.param.index(f"{robot.chain[term.joint].name}.{term.kind}")
            if result.identifiability.identified[i]:
                identified += 1
                assert abs(result.phi[i] - weight) < 3 * result.std[i], (term, weight, result.phi[i], result.std[i])
        assert identified >= len(truth.joint_errors.terms) - 1
    # Held out at the noise level: new configurations, measured with the same noise.
    q = robot.random_joint_positions(200, rng, 0.05)
    measured = truth.measure(q, NOISE, rng)
    held_out = rms(PositionMeasurements(q, measured).position_errors(result.param, result.phi))
    assert held_out < 1.15 * np.sqrt(3) * NOISE, held_out
    scores = {s.name: s.rms_held_out for s in selection.scores}  # fitted to 4/5 of the rows: a little above
    assert scores[expected] < 1.5 * np.sqrt(3) * NOISE
    if expected != "geometric":
        assert scores["geometric"] > 3 * scores[expected]


def test_one_step_cross_validation_is_the_cross_validation(robots):
    """The one-step K-fold held-out errors are those of K real calibrations (same folds), to a few percent."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(12)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3))
    data = simulate_campaign(truth, 60, NOISE, rng)
    for models in ((), (Harmonic(),)):
        from pincal.fit.calibration import calibrate

        exact = cross_validate(robot, data, 5, seed=3, joint_errors=models)
        fitted = calibrate(robot, data, joint_errors=models)
        quick = one_step_cross_validation(fitted, 5, seed=3)
        np.testing.assert_array_equal(quick.held_out_rows, exact.held_out_rows)
        assert held_out_rms(fitted, 5, seed=3) == quick.rms_calibrated  # what model choices take: the same number
        assert abs(quick.rms_calibrated / exact.rms_calibrated - 1.0) < 0.05, (quick.rms_calibrated, exact.rms_calibrated)


def test_the_rule_needs_the_margin_over_every_contained_model():
    tried = (Candidate("geometric", (), ()), Candidate("harmonic", (), ("geometric",)),
             Candidate("compliance", (), ("geometric",)),
             Candidate("all", (), ("geometric", "harmonic", "compliance")))

    def pick(**held):
        return choose([CandidateScore(n, 0, 0.0, v) for n, v in held.items()], tried, 0.05)

    assert pick(geometric=1.0, harmonic=0.96, compliance=0.97, all=0.955) == "geometric"  # 4 %: not enough
    assert pick(geometric=1.0, harmonic=0.94, compliance=0.97, all=0.93) == "harmonic"  # all not 5 % below harmonic
    assert pick(geometric=1.0, harmonic=0.94, compliance=0.92, all=0.80) == "all"
    assert pick(geometric=1.0, harmonic=1.2, compliance=0.9, all=0.89) == "compliance"
    assert pick(geometric=1.0, harmonic=0.5) == "harmonic"  # candidates that could not be fitted are left out


def test_without_inertias_compliance_is_not_tried_and_cannot_be_asked_for(robots):
    robot = robots("fanuc_r2000ic_165f", "tool0")
    tried, skipped = candidates(robot)
    assert [c.name for c in tried] == ["geometric", "harmonic"]
    assert [name for name, _ in skipped] == ["compliance", "all"] and "no inertias" in skipped[0][1]
    with pytest.raises(PincalError, match="--model compliance cannot be used: .*no inertias"):
        named_candidate("compliance", robot)


@pytest.mark.parametrize("amplitude", [0.2e-3, 3e-3], ids=["0.2mrad", "3mrad"])
def test_the_prior_width_is_chosen_by_the_data(robots, amplitude):
    """Small and large harmonics: harmonic chosen, each with a width that lets it fit, held out at the noise."""
    from pincal.fit.model_selection import WIDER_GAIN, WIDTHS

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=amplitude))
    selection = select_model(robot, simulate_campaign(truth, 80, NOISE, rng), candidates(robot)[0][:2])
    assert selection.chosen == "harmonic"
    width = selection.chosen_widths["harmonic"]
    tried = [s for s in selection.ladder if s.name == "harmonic"]
    held = {s.widths[0]: s.rms_held_out for s in tried}
    # Widened from the narrowest while a doubling helped by more than WIDER_GAIN, and no further.
    assert [s.widths[0] for s in tried] == list(WIDTHS["harmonic"][:len(tried)]) and width in held
    steps, at = list(held.values()), list(held).index(width)
    assert all(b < (1 - WIDER_GAIN) * a for a, b in zip(steps[:at], steps[1:at + 1]))
    assert at == len(steps) - 1 or steps[at + 1] >= (1 - WIDER_GAIN) * steps[at]
    assert held[width] < 1.5 * np.sqrt(3) * NOISE
    if amplitude > 1e-3:  # the former fixed 0.5 mrad is too narrow for 3 mrad: a wider one was needed
        assert width > 0.5e-3 or held[0.5e-3] > 1.5 * np.sqrt(3) * NOISE
        assert held[WIDTHS["harmonic"][0]] > 10 * held[width]
    q = robot.random_joint_positions(200, rng, 0.05)
    result = selection.result
    assert [m.width for m in result.param.error_models] == [width]
    held_out = rms(PositionMeasurements(q, truth.measure(q, NOISE, rng)).position_errors(result.param, result.phi))
    assert held_out < 1.15 * np.sqrt(3) * NOISE, held_out
    table = selection.as_dict()
    assert table["chosen_prior_widths"] == {"harmonic": width}
    assert [(c["model"], c["prior_width"]) for c in table["prior_widths"]] == [("harmonic", w) for w in held]


def test_fanuc_nested_held_out_error_stays(robots):
    """fanuc.csv: model and width chosen again on each fold's training rows: no worse than with the fixed prior."""
    from conftest import SHARED_DATA
    from pincal.fit.model_selection import calibrate_auto
    from pincal.io.measurements_csv import read_measurements
    from pincal.measurements.from_table import model_from_table

    path = SHARED_DATA / "fanuc.csv"
    if not path.is_file():
        pytest.skip(f"fanuc.csv is not shipped (no licence) and not present in {SHARED_DATA}")
    robot = robots("fanuc_r2000ic_165f", "tool0")
    measurements = model_from_table(read_measurements(path, robot.joint_names), 1e-5)
    tried = candidates(robot)[0]
    nested = cross_validate(robot, measurements, 5, 0, fit=lambda r, m, **kw: calibrate_auto(r, m, tried, **kw))
    assert nested.rms_calibrated <= 0.8825e-3, nested.rms_calibrated  # 0.8824 mm with the former fixed 0.5 mrad
