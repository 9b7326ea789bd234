"""A replayed decision agrees when its discrete fields are equal and its numbers within tolerance."""

from __future__ import annotations

import math

from tropha_cli.dock.run.agreement import Tolerance, compare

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
    decision = {**MOVE, "wait_s": 0.5, "degree_of_belief": 160.76}
    for key in ("rotate1_deg", "straight_mm", "wait_s", "degree_of_belief"):  # every unit
        nudged = {**decision, key: math.nextafter(decision[key], 0.0)}
        assert compare(decision, nudged, Tolerance()).agrees
        assert compare(decision, nudged, Tolerance.exact()).disagree == (key,)
    assert compare(decision, dict(decision), Tolerance.exact()).agrees
    assert Tolerance.exact().is_exact and not Tolerance().is_exact
    assert Tolerance.exact().to_json() == {
        "mode": "exact",
        "mm": 0.0,
        "deg": 0.0,
        "s": 0.0,
        "relative": 0.0,
    }
    assert Tolerance().to_json() == {
        "mode": "tolerance",
        "mm": 1e-6,
        "deg": 1e-6,
        "s": 1e-9,
        "relative": 1e-6,
    }


def test_seconds_have_their_own_tolerance() -> None:
    wait = {"wait_s": 0.5}
    assert compare(wait, {"wait_s": 0.5 + 5e-10}, Tolerance()).agrees
    assert not compare(wait, {"wait_s": 0.5 + 5e-9}, Tolerance()).agrees  # 1e-6 relative would pass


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
    nan = {"viewpoint_deg": float("nan"), "z_mm": 1.0}  # NaN first: the later field still counts
    both = compare(nan, {"viewpoint_deg": float("nan"), "z_mm": 1.0}, Tolerance())
    assert both.agrees and both.differences == {"viewpoint_deg": 0.0, "z_mm": 0.0}
    assert not compare(nan, {"viewpoint_deg": 1.0, "z_mm": 1.0}, Tolerance()).agrees
    assert compare(nan, {"viewpoint_deg": float("nan"), "z_mm": 2.0}, Tolerance()).disagree == (
        "z_mm",
    )
    # a number against text is a difference, never a crash
    assert compare({"code": 1.0}, {"code": "docked"}, Tolerance()).disagree == ("code",)


def test_unitless_numbers_are_compared_relative_to_their_size() -> None:
    dob = {"degree_of_belief": 160.76}
    assert compare(dob, {"degree_of_belief": 160.76 * (1 + 5e-7)}, Tolerance()).agrees
    assert not compare(dob, {"degree_of_belief": 160.76 * (1 + 5e-6)}, Tolerance()).agrees
