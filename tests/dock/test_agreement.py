"""A replayed decision agrees when its discrete fields are equal and its numbers within tolerance."""

from __future__ import annotations

import math

from tropha_cli.dock.agreement import Tolerance, compare

MOVE = {
    "command": "move",
    "phase": "coil_side",
    "rotate1_deg": -83.81138286825424,
    "straight_mm": 69.03674842961104,
    "rotate2_deg": 89.08565646394108,
    "reason": "to the staging pose",
}


def test_float_noise_of_another_build_agrees_and_is_measured() -> None:
    # The difference seen between numpy 2.2 / OpenCV 4.12 and numpy 2.4 / OpenCV 5.1 builds.
    replayed = {**MOVE, "rotate1_deg": -83.81138286825431, "straight_mm": 69.0367484296108}
    comparison = compare(MOVE, replayed, Tolerance())
    assert comparison.agrees
    assert math.isclose(comparison.differences["rotate1_deg"], 7.1e-14, rel_tol=0.05)
    assert math.isclose(comparison.differences["straight_mm"], 2.4e-13, rel_tol=0.05)
    assert comparison.differences["rotate2_deg"] == 0.0


def test_a_number_past_its_unit_tolerance_disagrees() -> None:
    assert compare(
        MOVE, {**MOVE, "straight_mm": MOVE["straight_mm"] + 2e-6}, Tolerance()
    ).disagree == ("straight_mm",)
    assert compare(
        MOVE, {**MOVE, "rotate2_deg": MOVE["rotate2_deg"] - 2e-6}, Tolerance()
    ).disagree == ("rotate2_deg",)
    # Just inside: 0.9e-6 mm
    assert compare(MOVE, {**MOVE, "straight_mm": MOVE["straight_mm"] + 0.9e-6}, Tolerance()).agrees


def test_exact_mode_refuses_one_unit_in_the_last_place() -> None:
    nudged = {**MOVE, "rotate1_deg": math.nextafter(MOVE["rotate1_deg"], 0.0)}
    assert compare(MOVE, nudged, Tolerance()).agrees
    assert compare(MOVE, nudged, Tolerance.exact()).disagree == ("rotate1_deg",)
    assert compare(MOVE, dict(MOVE), Tolerance.exact()).agrees


def test_discrete_fields_must_be_equal() -> None:
    for key, other in (("command", "look"), ("phase", "align"), ("robot_type", "R2")):
        logged = {**MOVE, "robot_type": "R1"}
        assert key in compare(logged, {**logged, key: other}, Tolerance()).disagree
    flag = {"command": "charge", "enable": True, "wait_s": 0.5}
    assert compare(flag, {**flag, "enable": False}, Tolerance()).disagree == ("enable",)
    # a field present on one side only is a difference too
    assert compare(MOVE, {**MOVE, "code": "docked"}, Tolerance()).disagree == ("code",)


def test_the_reason_is_not_a_decision_and_nan_equals_nan() -> None:
    assert compare(MOVE, {**MOVE, "reason": "other words"}, Tolerance()).agrees
    nan = {"viewpoint_deg": float("nan")}
    assert compare(nan, {"viewpoint_deg": float("nan")}, Tolerance()).agrees
    assert not compare(nan, {"viewpoint_deg": 1.0}, Tolerance()).agrees


def test_unitless_numbers_are_compared_relative_to_their_size() -> None:
    dob = {"degree_of_belief": 160.76}
    assert compare(dob, {"degree_of_belief": 160.76 * (1 + 5e-7)}, Tolerance()).agrees
    assert not compare(dob, {"degree_of_belief": 160.76 * (1 + 5e-6)}, Tolerance()).agrees
