"""The numbers of the Grbl 1.1 protocol, in one place for the driver and the simulator.

Sources (Grbl v1.1h): ``doc/markdown/interface.md`` (RX buffer, streaming), ``commands.md``
(realtime bytes), ``settings.md`` and ``doc/csv/setting_codes_en_US.csv`` (``$`` numbers),
``doc/csv/error_codes_en_US.csv`` and ``alarm_codes_en_US.csv`` (``error:N``, ``ALARM:N``); the
names follow the firmware's ``STATUS_*`` and ``EXEC_ALARM_*`` constants (``grbl/report.h``).
How a target becomes whole motor steps and how positions are printed follows ``grbl/planner.c``
(``plan_buffer_line``), ``grbl/system.c`` (steps to machine position) and ``grbl/print.c``
(``printFloat``): the firmware computes in single-precision floats, so these helpers do too.
"""

from __future__ import annotations

import math
import struct
from enum import IntEnum

RX_BUFFER_BYTES = 128  # the serial RX buffer (interface.md, character-counting protocol)
RX_USABLE_BYTES = RX_BUFFER_BYTES - 1  # a ring buffer: it "stores up to 127 characters" (ibid.)
LINE_BUFFER_CHARS = 80  # LINE_BUFFER_SIZE (config.h); a longer line is error:11
PLANNER_BLOCKS = 16  # BLOCK_BUFFER_SIZE on an ATmega328p; "$I" reports one less as usable
RT_STATUS, RT_HOLD, RT_RESUME, RT_RESET = b"?", b"!", b"~", b"\x18"  # commands.md
AXES = "XYZ"  # Grbl 1.1 has three axes (interface.md)
COORD_DECIMALS_MM = 3  # N_DECIMAL_COORDVALUE_MM: positions in reports (config.h)
COORD_DECIMALS_INCH = 4  # N_DECIMAL_COORDVALUE_INCH, with $13=1
SETTING_DECIMALS = 3  # N_DECIMAL_SETTINGVALUE: "$100=250.000"


class Setting(IntEnum):
    """``$N`` setting numbers (settings.md); per-axis ones are the X number, Y and Z follow."""

    STATUS_REPORT_MASK = 10
    REPORT_INCHES = 13
    SOFT_LIMITS = 20
    HARD_LIMITS = 21
    HOMING = 22
    HOMING_SEEK_RATE = 25
    HOMING_PULLOFF = 27
    STEPS_PER_UNIT = 100  # $100..$102: steps per mm (per degree on a rotary mapped onto an axis)
    MAX_RATE = 110  # $110..$112, mm/min
    ACCELERATION = 120  # $120..$122, mm/s^2
    MAX_TRAVEL = 130  # $130..$132, mm

    def of_axis(self, axis: str) -> int:
        """The setting number of one axis: ``Setting.STEPS_PER_UNIT.of_axis("Y") == 101``."""
        return int(self) + AXES.index(axis)


class GrblError(IntEnum):
    """``error:N`` codes (error_codes_en_US.csv)."""

    EXPECTED_COMMAND_LETTER = 1
    BAD_NUMBER_FORMAT = 2
    INVALID_STATEMENT = 3
    NEGATIVE_VALUE = 4
    SETTING_DISABLED = 5
    SETTING_STEP_PULSE_MIN = 6
    SETTING_READ_FAIL = 7
    IDLE_ERROR = 8
    SYSTEM_GC_LOCK = 9
    SOFT_LIMIT_ERROR = 10
    OVERFLOW = 11
    MAX_STEP_RATE_EXCEEDED = 12
    CHECK_DOOR = 13
    LINE_LENGTH_EXCEEDED = 14
    TRAVEL_EXCEEDED = 15
    INVALID_JOG_COMMAND = 16
    SETTING_DISABLED_LASER = 17
    GCODE_UNSUPPORTED_COMMAND = 20
    GCODE_MODAL_GROUP_VIOLATION = 21
    GCODE_UNDEFINED_FEED_RATE = 22
    GCODE_COMMAND_VALUE_NOT_INTEGER = 23
    GCODE_AXIS_COMMAND_CONFLICT = 24
    GCODE_WORD_REPEATED = 25
    GCODE_NO_AXIS_WORDS = 26
    GCODE_INVALID_LINE_NUMBER = 27
    GCODE_VALUE_WORD_MISSING = 28
    GCODE_UNSUPPORTED_COORD_SYS = 29
    GCODE_G53_INVALID_MOTION_MODE = 30
    GCODE_AXIS_WORDS_EXIST = 31
    GCODE_NO_AXIS_WORDS_IN_PLANE = 32
    GCODE_INVALID_TARGET = 33
    GCODE_ARC_RADIUS_ERROR = 34
    GCODE_NO_OFFSETS_IN_PLANE = 35
    GCODE_UNUSED_WORDS = 36
    GCODE_G43_DYNAMIC_AXIS_ERROR = 37
    GCODE_MAX_VALUE_EXCEEDED = 38


class GrblAlarm(IntEnum):
    """``ALARM:N`` codes (alarm_codes_en_US.csv)."""

    HARD_LIMIT = 1
    SOFT_LIMIT = 2
    ABORT_CYCLE = 3
    PROBE_FAIL_INITIAL = 4
    PROBE_FAIL_CONTACT = 5
    HOMING_FAIL_RESET = 6
    HOMING_FAIL_DOOR = 7
    HOMING_FAIL_PULLOFF = 8
    HOMING_FAIL_APPROACH = 9
    HOMING_FAIL_DUAL_APPROACH = 10


ERROR_MEANINGS: dict[int, str] = {
    GrblError.EXPECTED_COMMAND_LETTER: "expected a command letter",
    GrblError.BAD_NUMBER_FORMAT: "bad number format",
    GrblError.INVALID_STATEMENT: "'$' command not recognised",
    GrblError.NEGATIVE_VALUE: "negative value where a positive one is expected",
    GrblError.SETTING_DISABLED: "homing is not enabled in the settings ($22)",
    GrblError.SETTING_STEP_PULSE_MIN: "step pulse below 3 us",
    GrblError.SETTING_READ_FAIL: "EEPROM read failed, defaults restored",
    GrblError.IDLE_ERROR: "'$' command needs the machine idle",
    GrblError.SYSTEM_GC_LOCK: "G-code locked out during alarm or jog",
    GrblError.SOFT_LIMIT_ERROR: "soft limits need homing enabled",
    GrblError.OVERFLOW: "line too long",
    GrblError.MAX_STEP_RATE_EXCEEDED: "step rate above 30 kHz",
    GrblError.CHECK_DOOR: "safety door open",
    GrblError.LINE_LENGTH_EXCEEDED: "build info or startup line too long",
    GrblError.TRAVEL_EXCEEDED: "jog target beyond machine travel",
    GrblError.INVALID_JOG_COMMAND: "invalid jog command",
    GrblError.SETTING_DISABLED_LASER: "laser mode needs PWM output",
    GrblError.GCODE_UNSUPPORTED_COMMAND: "unsupported or invalid G-code",
    GrblError.GCODE_MODAL_GROUP_VIOLATION: "two commands of one modal group in a block",
    GrblError.GCODE_UNDEFINED_FEED_RATE: "feed rate undefined",
    GrblError.GCODE_COMMAND_VALUE_NOT_INTEGER: "command needs an integer value",
    GrblError.GCODE_AXIS_COMMAND_CONFLICT: "two commands need the axis words",
    GrblError.GCODE_WORD_REPEATED: "repeated word in a block",
    GrblError.GCODE_NO_AXIS_WORDS: "no axis words for a command that needs them",
    GrblError.GCODE_INVALID_LINE_NUMBER: "line number out of range",
    GrblError.GCODE_VALUE_WORD_MISSING: "missing P or L value",
    GrblError.GCODE_UNSUPPORTED_COORD_SYS: "G59.x work systems not supported",
    GrblError.GCODE_G53_INVALID_MOTION_MODE: "G53 needs G0 or G1",
    GrblError.GCODE_AXIS_WORDS_EXIST: "axis words but no command uses them",
    GrblError.GCODE_NO_AXIS_WORDS_IN_PLANE: "arc without in-plane axis words",
    GrblError.GCODE_INVALID_TARGET: "invalid motion target",
    GrblError.GCODE_ARC_RADIUS_ERROR: "invalid arc radius",
    GrblError.GCODE_NO_OFFSETS_IN_PLANE: "arc without in-plane offset words",
    GrblError.GCODE_UNUSED_WORDS: "unused value words",
    GrblError.GCODE_G43_DYNAMIC_AXIS_ERROR: "G43.1 offset on the wrong axis",
    GrblError.GCODE_MAX_VALUE_EXCEEDED: "tool number too large",
}
ALARM_MEANINGS: dict[int, str] = {
    GrblAlarm.HARD_LIMIT: "hard limit triggered; position likely lost, re-home",
    GrblAlarm.SOFT_LIMIT: "soft limit: target beyond machine travel; position kept",
    GrblAlarm.ABORT_CYCLE: "reset while in motion; position likely lost, re-home",
    GrblAlarm.PROBE_FAIL_INITIAL: "probe not in the expected initial state",
    GrblAlarm.PROBE_FAIL_CONTACT: "probe did not contact within travel",
    GrblAlarm.HOMING_FAIL_RESET: "homing reset during the cycle",
    GrblAlarm.HOMING_FAIL_DOOR: "safety door opened while homing",
    GrblAlarm.HOMING_FAIL_PULLOFF: "homing pull-off failed to clear the limit switch",
    GrblAlarm.HOMING_FAIL_APPROACH: "homing could not find the limit switch",
    GrblAlarm.HOMING_FAIL_DUAL_APPROACH: "homing: second dual-axis switch not found",
}
CRITICAL_ALARMS = (
    GrblAlarm.HARD_LIMIT,
    GrblAlarm.SOFT_LIMIT,
)  # only a reset gets out (interface.md)


def error_line(code: int) -> str:
    """The response line of an error: ``error:9``."""
    return f"error:{int(code)}"


def alarm_line(code: int) -> str:
    """The push message of an alarm: ``ALARM:1``."""
    return f"ALARM:{int(code)}"


def describe_error(code: int) -> str:
    """``error:9 (G-code locked out during alarm or jog)``."""
    return f"{error_line(code)} ({ERROR_MEANINGS.get(code, 'unknown error code')})"


def describe_alarm(code: int) -> str:
    """``ALARM:1 (hard limit triggered; ...)``."""
    return f"{alarm_line(code)} ({ALARM_MEANINGS.get(code, 'unknown alarm code')})"


def float32(value: float) -> float:
    """``value`` rounded to the nearest single-precision float, as the firmware stores it."""
    return float(struct.unpack("f", struct.pack("f", value))[0])


def lround(value: float) -> int:
    """C's ``lround``: to the nearest integer, halves away from zero (Python's round() is even)."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


MAX_INT_DIGITS = 8  # nuts_bolts.h: digits read_float keeps; later ones only scale the value


def read_float(text: str) -> float | None:
    """A G-code number as Grbl 1.1's ``read_float`` (nuts_bolts.c) parses it; None if no digits.

    Not the correctly rounded value Python's float() gives: the digits become an integer, then
    that integer, converted to single precision, is scaled by 0.01 (twice at most for the usual
    E0 to E-4) and 0.1, each product rounded to single precision (AVR's double is a float). For
    about a quarter of the 3-decimal words from -300 to 300 this is one unit in the last place
    away from float32(float()), and near a half step that moves the planned step by one
    (``-179.154`` at 8.889 steps per unit: step -1592 on Grbl, -1593 from the correctly rounded
    value).
    """
    sign, digits = 1.0, text.strip()
    if digits[:1] in "+-" and digits:
        sign, digits = (-1.0 if digits[0] == "-" else 1.0), digits[1:]
    intval, exp, ndigit, decimal = 0, 0, 0, False
    for c in digits:
        if c.isdigit():
            ndigit += 1
            if ndigit <= MAX_INT_DIGITS:
                exp -= decimal
                intval = intval * 10 + int(c)
            elif not decimal:
                exp += 1  # overflow digits dropped, their place kept
        elif c == "." and not decimal:
            decimal = True
        else:
            break
    if not ndigit:
        return None
    value = float32(float(intval))
    if value != 0:
        while exp <= -2:
            value = float32(value * float32(0.01))
            exp += 2
        if exp < 0:
            value = float32(value * float32(0.1))
        while exp > 0:
            value = float32(value * 10.0)
            exp -= 1
    return sign * value


def target_steps(target: float, steps_per_unit: float) -> int:
    """The whole motor step Grbl plans a target to.

    ``planner.c``: ``target_steps[idx] = lround(target[idx]*settings.steps_per_mm[idx])``, in
    single precision (a product of two floats is exact in double, so one rounding gives it).
    """
    return lround(float32(float32(target) * float32(steps_per_unit)))


def steps_to_position(steps: int, steps_per_unit: float) -> float:
    """The machine position of a step count (``system_convert_axis_steps_to_mpos``, single precision)."""
    return float32(steps / float32(steps_per_unit))


def step_rounded(target: float, steps_per_unit: float) -> float:
    """Where an axis stops when told to go to ``target``: the nearest whole step's position."""
    return steps_to_position(target_steps(target, steps_per_unit), steps_per_unit)


def format_float(value: float, decimals: int) -> str:
    """A number as Grbl prints it (``printFloat``): scaled, plus 0.5, truncated, in single precision."""
    n = float32(value)
    sign = "-" if n < 0 else ""
    n = abs(n)
    for _ in range(decimals // 2):
        n = float32(n * 100)
    if decimals % 2:
        n = float32(n * 10)
    digits = str(int(float32(n + 0.5))).rjust(decimals + 1, "0")
    if decimals == 0:
        return f"{sign}{digits}."  # printFloat places the point even with no decimals
    return f"{sign}{digits[:-decimals]}.{digits[-decimals:]}"
