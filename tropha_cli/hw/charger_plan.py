"""What the charger driver will put on the bus, frame by frame: the dry run's plan.

Built from a profile's ``[charger]`` table resolved against its DBC (``prepare_dbc``), without
opening any bus: the command frame's identifier, its data in hex when enabling and disabling
with every signal decoded, the heartbeat period, the limits, and what ends the heartbeat.
``tropha rig charger --dry-run`` prints it; ``rig sweep -v`` and ``dock --live -v`` log the same
lines when they open the charger.
"""

from __future__ import annotations

from typing import Any

from tropha_cli.protocols.charger_config import ChargerConfig
from tropha_cli.protocols.charger_frames import ChargerFrames, cycle_s, is_limit, signal_range

HEARTBEAT_ENDS = (
    "disable (tropha sends the disable frame once)",
    "Ctrl-C, an error or the end of the run (the rig disables the charger as it closes)",
    "a heartbeat that cannot be sent (the charger's own command timeout then stops it)",
)


def _frame(frames: ChargerFrames, on: bool) -> dict[str, Any]:
    msg = frames.command_frame(on)
    decoded = frames.command.decode(bytes(msg.data), decode_choices=False)
    return {
        "data_hex": bytes(msg.data).hex(" "),
        "signals": {name: float(value) for name, value in decoded.items()},
    }


def frame_plan(frames: ChargerFrames, config: ChargerConfig) -> dict[str, Any]:
    """The frames the driver sends and listens for, as data (for --json and for the lines)."""
    command = frames.command
    period_s = cycle_s(config.command_period_ms, command, config.dbc, "command_period_ms")
    limits = []
    for sig in command.signals:
        if sig.name == frames.enable_signal or not is_limit(sig):
            continue
        lo, hi = signal_range(sig)
        limits.append(
            {
                "signal": sig.name,
                "value": frames.command_values[sig.name],
                "unit": sig.unit or "",
                "range": [lo, hi],
                "field": f"charger.command.{sig.name}",
            }
        )
    listens = [frames.current] + ([frames.status] if frames.status is not None else [])
    return {
        "dbc": str(config.dbc),
        "bus": {
            "interface": config.interface,
            "channel": config.channel,
            "bitrate": config.bitrate,
        },
        "command": {
            "message": command.name,
            "id_hex": f"0x{command.frame_id:0{8 if command.is_extended_frame else 3}X}",
            "extended_id": bool(command.is_extended_frame),
            "length": command.length,
            "period_ms": period_s * 1000,
            "enable": {
                "signal": frames.enable_signal,
                "on": frames.enable_on,
                "off": frames.enable_off,
            },
            "on": _frame(frames, True),
            "off": _frame(frames, False),
        },
        "limits": limits,
        "heartbeat_ends_on": list(HEARTBEAT_ENDS),
        "listens_to": sorted({f"{m.name} (0x{m.frame_id:X})" for m in listens}),
    }


def plan_lines(plan: dict[str, Any]) -> list[str]:
    """The plan for people, one fact a line."""
    c = plan["command"]
    e = c["enable"]
    bus = plan["bus"]

    def signals(frame: dict[str, Any]) -> str:
        return ", ".join(f"{k}={v:g}" for k, v in frame["signals"].items())

    lines = [
        f"bus        {bus['interface']}:{bus['channel']} at {bus['bitrate']} bit/s",
        f"command    {c['message']} id {c['id_hex']}{' (29-bit)' if c['extended_id'] else ''}, "
        f"{c['length']} bytes, every {c['period_ms']:g} ms while charging (heartbeat)",
        f"enable     {e['signal']}: on = {e['on']:g}, off = {e['off']:g}",
        f"on frame   [{c['on']['data_hex']}]  {signals(c['on'])}",
        f"off frame  [{c['off']['data_hex']}]  {signals(c['off'])}",
    ]
    for limit in plan["limits"]:
        lo, hi = limit["range"]
        unit = f" {limit['unit']}" if limit["unit"] else ""
        lines.append(
            f"limit      {limit['signal']} = {limit['value']:g}{unit} "
            f"(DBC {lo:g}..{hi:g}{unit}; {limit['field']})"
        )
    if not plan["limits"]:
        lines.append("limit      none: the command frame carries no voltage, current or power")
    lines.append("heartbeat  ends on " + "; ".join(plan["heartbeat_ends_on"]))
    lines.append("listens    " + ", ".join(plan["listens_to"]))
    return lines


def check_charger(config: ChargerConfig) -> None:
    """Refuse a charger profile whose frames cannot be sent (a limit unset or out of range, a
    signal the DBC lacks) before any device opens, and log the frame plan at INFO (-v)."""
    import logging

    from tropha_cli.protocols.charger_frames import prepare_dbc

    frames = prepare_dbc(config)
    log = logging.getLogger("tropha_cli.hw.charger")
    if log.isEnabledFor(logging.INFO):
        for line in plan_lines(frame_plan(frames, config)):
            log.info("charger %s", line)
