"""Lines that arrive damaged (a byte dropped, doubled or flipped, as a real UART does) never
escape the parsers as anything but a skipped line or the driver's own error."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tropha_cli.hw.grbl import classify, parse_status, split_reports
from tropha_cli.sim.rig.slcan import decode_frame

# Lines as Grbl 1.1h prints them (interface.md), and the two seen damaged on real firmware.
GRBL_LINES = [
    "ok",
    "error:9",
    "ALARM:1",
    "Grbl 1.1h ['$' for help]",
    "[MSG:'$H'|'$X' to unlock]",
    "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]",
    "$100=400.000",
    "<Idle|MPos:0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000>",
    "<Run|MPos:-2.836,-3.100,5.124|FS:571,0|Pn:PXYZRHS>",
    "<Hold:0|WPos:-10.000,-50.000,-5.000|Bf:15,128|FS:0,0|Ov:100,100,100>",
    "<Jog|MPos:-14.720,-26.620,-1.000|FS:1200,0|Ln:99999>",
]
KINDS = {"ok", "error", "alarm", "status", "banner", "msg", "push", "garbled"}


def test_the_lines_seen_damaged_on_real_firmware_are_garbled_not_errors() -> None:
    for line in (
        "<Run|MPos:-2.836,,5.124,0.000|FS:571,0|Pn:PXYZRHS>",  # a digit and a comma lost
        "<Run|MPos:-14.7206-26.620,-1.000|FS:571,0>",  # a comma lost: two numbers run together
        "<Idle|MPos:0.000,0.000,0.00|FS:0,0>",  # a decimal lost
        "<Idle|MPos:0.000,0.000,0.000|FS:0,0",  # the end lost
        "<Idel|MPos:0.000,0.000,0.000|FS:0,0>",  # a state Grbl does not have
        "error:",
        "ALARM:1x",
    ):
        assert classify(line)[0] == "garbled", line


def test_a_report_whose_line_end_was_lost_is_read_apart_from_the_next_line() -> None:
    joined = "<Idle|MPos:0.000,0.000,0.000|FS:0,0>ok"
    assert split_reports(joined) == ["<Idle|MPos:0.000,0.000,0.000|FS:0,0>", "ok"]
    assert split_reports("ok<Run|MPos:1.000,2.000,3.000|FS:5,0>") == [
        "ok",
        "<Run|MPos:1.000,2.000,3.000|FS:5,0>",
    ]
    assert split_reports("") == []


@st.composite
def damaged(draw: st.DrawFn, lines: list[str]) -> str:
    """One of ``lines`` with 1 to 3 bytes dropped, doubled or bit-flipped."""
    data = bytearray(draw(st.sampled_from(lines)).encode("ascii"))
    for _ in range(draw(st.integers(1, 3))):
        if not data:
            break
        at = draw(st.integers(0, len(data) - 1))
        how = draw(st.sampled_from(["drop", "double", "flip"]))
        if how == "drop":
            del data[at]
        elif how == "double":
            data.insert(at, data[at])
        else:
            data[at] ^= 1 << draw(st.integers(0, 7))
    return data.decode("ascii", "replace")  # as the driver decodes what it reads


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damaged(GRBL_LINES))
def test_a_damaged_grbl_line_is_classified_never_raised(line: str) -> None:
    for part in split_reports(line):
        kind, payload = classify(part)
        assert kind in KINDS
        if kind == "status":  # what reads as a report is a whole one
            assert payload.state and (payload.mpos is None or 3 <= len(payload.mpos) <= 6)
            assert parse_status(part) == payload
        if kind in ("error", "alarm"):
            assert isinstance(payload, int) and 0 <= payload < 1000


@settings(max_examples=2000, deadline=None)
@given(st.text(max_size=80))
def test_any_text_is_classified_never_raised(line: str) -> None:
    for part in split_reports(line):
        assert classify(part)[0] in KINDS


SLCAN_COMMANDS = [
    "t3104010000F4",
    "T1806E5F48002A00140000000000",
    "t31180000",
    "r3100",
    "R1806E5F40",
]


@settings(max_examples=3000, deadline=None)
@given(damaged(SLCAN_COMMANDS))
def test_a_damaged_slcan_transmit_is_a_frame_or_refused(command: str) -> None:
    frame = decode_frame(command) if command else None
    if frame is not None:
        limit = 1 << (29 if frame.is_extended_id else 11)
        assert 0 <= frame.arbitration_id < limit and len(frame.data) <= 8


@pytest.fixture(scope="module")
def adapter():
    """The SLCAN adapter of the built-in simulated rig, with its charger node behind it."""
    from tropha_cli.rig.profile import load_profile
    from tropha_cli.sim.rig.rig import SimulatedRig
    from tropha_cli.sim.rig.slcan import SlcanAdapter

    rig = SimulatedRig(load_profile("sim"), stage=False, charger=True)  # nothing opened yet
    assert rig.node is not None
    return SlcanAdapter(rig.node)


@settings(
    max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=64))
def test_the_slcan_adapter_answers_any_bytes(adapter, data: bytes) -> None:
    reply = adapter.feed(data + b"\r")
    assert isinstance(reply, bytes) and reply  # every command gets CR, BEL or a frame ack
