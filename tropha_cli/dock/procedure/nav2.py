"""tropha's results in the words of Nav2's docking server (opennav_docking's DockRobot action).

A behaviour tree that already calls Nav2's docking reads ``success``, ``error_code``,
``num_retries`` and ``error_msg``; tropha's results carry them beside its own code. The codes
are nav2_msgs/action/DockRobot's (Jazzy): NONE 0, DOCK_NOT_IN_DB 901, DOCK_NOT_VALID 902,
FAILED_TO_STAGE 903, FAILED_TO_DETECT_DOCK 904, FAILED_TO_CONTROL 905, FAILED_TO_CHARGE 906,
UNKNOWN 999. Its feedback ``state`` says what the server is doing, and tropha's trace and logs
mark it at each command (``feedback_state``). Pure.
"""

from __future__ import annotations

from typing import Any

from tropha_cli.dock.procedure import machine as proc

NONE = 0
DOCK_NOT_IN_DB = 901
FAILED_TO_STAGE = 903
FAILED_TO_DETECT_DOCK = 904
FAILED_TO_CONTROL = 905
FAILED_TO_CHARGE = 906
UNKNOWN = 999

# tropha's result code -> Nav2's. A receiver no bank image matches is a dock not in the database;
# a phase's timeout is the failure of what that phase does (below).
BY_CODE = {
    proc.DOCKED: NONE,
    proc.UNDOCKED: NONE,
    "recognition_failed": DOCK_NOT_IN_DB,
    "marker_not_found": FAILED_TO_DETECT_DOCK,
    "alignment_failed": FAILED_TO_CONTROL,
    "charge_not_started": FAILED_TO_CHARGE,
    "no_battery_reading": FAILED_TO_CHARGE,
    proc.INTERRUPTED: UNKNOWN,  # Nav2 reports a cancelled goal by its status, not a code
    "hardware_fault": UNKNOWN,
}
# A timeout, by the phase that ran out of time: recognising the receiver and finding its marker
# are detecting the dock, going round to the coil side is staging, aligning is control.
TIMEOUT_BY_PHASE = {
    proc.IDENTIFY: FAILED_TO_DETECT_DOCK,
    proc.COIL_SIDE: FAILED_TO_STAGE,
    proc.MARKER: FAILED_TO_DETECT_DOCK,
    proc.ALIGN: FAILED_TO_CONTROL,
    proc.CHARGE: FAILED_TO_CHARGE,
    proc.HOLD: FAILED_TO_CHARGE,
}
NAMES = {
    NONE: "NONE",
    DOCK_NOT_IN_DB: "DOCK_NOT_IN_DB",
    FAILED_TO_STAGE: "FAILED_TO_STAGE",
    FAILED_TO_DETECT_DOCK: "FAILED_TO_DETECT_DOCK",
    FAILED_TO_CONTROL: "FAILED_TO_CONTROL",
    FAILED_TO_CHARGE: "FAILED_TO_CHARGE",
    UNKNOWN: "UNKNOWN",
}


def error_code(code: str, phase: str) -> int:
    """Nav2's error code for a tropha result ``code`` reached in ``phase``."""
    if code == "timeout":
        return TIMEOUT_BY_PHASE.get(phase, UNKNOWN)
    return BY_CODE.get(code, UNKNOWN)


def dock_robot_result(code: str, phase: str, retries: int, message: str) -> dict[str, Any]:
    """DockRobot's result fields for a tropha result (``error_msg`` empty on success)."""
    number = error_code(code, phase)
    success = code in (proc.DOCKED, proc.UNDOCKED)
    return {
        "success": success,
        "error_code": number,
        "error_name": NAMES[number],
        "num_retries": int(retries),
        "error_msg": "" if success else message,
    }


# nav2_msgs/action/UndockRobot's result codes (Jazzy)
UNDOCK_NAMES = {0: "NONE", 902: "DOCK_NOT_VALID", 905: "FAILED_TO_CONTROL", 907: "TIMEOUT",
                999: "UNKNOWN"}  # fmt: skip


def undock_robot_result(code: str, message: str) -> dict[str, Any]:
    """UndockRobot's result fields for a run that undocked or failed undocking: the charger
    that would not switch off is a failure to control the dock; a device fault unknown."""
    number = {proc.UNDOCKED: 0, "charger_not_off": 905, "timeout": 907}.get(code, 999)
    return {
        "success": code == proc.UNDOCKED,
        "error_code": number,
        "error_name": UNDOCK_NAMES[number],
        "error_msg": "" if code == proc.UNDOCKED else message,
    }


# nav2_msgs/action/DockRobot feedback states, and the phase of tropha's that does each: finding
# the receiver and its marker is perceiving the dock, going round to the coil side is going to
# the staging pose, aligning is control, and a back-off-and-retry is a retry.
FEEDBACK_NONE, NAV_TO_STAGING_POSE, INITIAL_PERCEPTION, CONTROLLING = 0, 1, 2, 3
WAIT_FOR_CHARGE, RETRY = 4, 5
FEEDBACK_NAMES = {
    FEEDBACK_NONE: "NONE", NAV_TO_STAGING_POSE: "NAV_TO_STAGING_POSE",
    INITIAL_PERCEPTION: "INITIAL_PERCEPTION", CONTROLLING: "CONTROLLING",
    WAIT_FOR_CHARGE: "WAIT_FOR_CHARGE", RETRY: "RETRY",
}  # fmt: skip
FEEDBACK_BY_PHASE = {
    proc.HOLD: WAIT_FOR_CHARGE,
    proc.IDENTIFY: INITIAL_PERCEPTION,
    proc.COIL_SIDE: NAV_TO_STAGING_POSE,
    proc.MARKER: INITIAL_PERCEPTION,
    proc.ALIGN: CONTROLLING,
    proc.CHARGE: WAIT_FOR_CHARGE,
}


def feedback_state(command: proc.Command, retrying: bool) -> str:
    """The DockRobot feedback state a command is part of ('' for the result: the action has
    ended). retrying: the command starts a back-off-and-retry round."""
    if isinstance(command, proc.Finish) or command.phase == proc.UNDOCK:
        return ""  # the action has ended; UndockRobot has no feedback states
    if isinstance(command, (proc.Move, proc.Look)) and command.phase == proc.CHARGE:
        # a current-seeking move, or the centring's look at the marker: control, on the current
        return FEEDBACK_NAMES[CONTROLLING]
    number = RETRY if retrying else FEEDBACK_BY_PHASE.get(command.phase, FEEDBACK_NONE)
    return FEEDBACK_NAMES[number]


class FeedbackTracker:
    """Which feedback state each command of a run is in (a retry: the procedure's retry count
    went up with it)."""

    def __init__(self) -> None:
        self._retries = 0

    def state(self, command: proc.Command, state: proc.State) -> str:
        retrying = state.retries > self._retries
        self._retries = state.retries
        return feedback_state(command, retrying)
