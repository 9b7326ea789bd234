"""Docking runs as ROS 2 MCAP logs: what the procedure saw, did and decided, and its inputs.

Written by ``DockLogRecorder`` (a ``Recorder`` of ``tropha_cli.dock.run.runner``) through the one
``LogWriter``; read back by ``read_dock_log`` for ``tropha dock --replay``. Topics:

| topic | type | what |
| --- | --- | --- |
| /camera/image/compressed | sensor_msgs/msg/CompressedImage | every image the procedure used, grey PNG (lossless: exactly what perception saw) |
| /camera/camera_info | sensor_msgs/msg/CameraInfo | the camera file's model, with each image |
| /odom | nav_msgs/msg/Odometry | the base's odometry at each observation |
| /tf | tf2_msgs/msg/TFMessage | odom -> base_link at each observation; base_link -> dock, world -> *_true at decisions |
| /tf_static | tf2_msgs/msg/TFMessage | base_link -> camera_link -> camera_optical_frame (latched) |
| /charger/state | sensor_msgs/msg/BatteryState | each charger reading of the charge phase |
| /tropha/dock/event | tropha_msgs/msg/DockEvent | every command (with its reason), observation and estimate |
| /rosout | rcl_interfaces/msg/Log | every decision as a log line (for Foxglove's Log panel) |
| /tropha/plan | visualization_msgs/msg/MarkerArray | each planned move: path and end pose |
| /sim/truth/transmitter, /sim/truth/receiver | geometry_msgs/msg/PoseStamped | simulated runs: true poses |

Attachments hold the run's inputs (bank, dock references, camera file, mount file), and the
metadata record ``tropha.inputs`` their SHA-256; ``tropha.settings`` holds the procedure's
settings as JSON, ``tropha.run`` what was run (mode, seed, receiver), ``tropha.versions`` what
ran it (tropha, Python, numpy, OpenCV, mcap, the platform; ``logs.provenance``), and
``tropha.end``, written as the log closes, whether the run ended with a result (``complete``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.procedure.nav2 import FeedbackTracker
from tropha_cli.errors import DataError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.interrupts import deferred_interrupt
from tropha_cli.logs import messages
from tropha_cli.logs.mcap_log import LogReader, LogWriter
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.frames import Frame

IMAGE_TOPIC = "/camera/image/compressed"
CAMERA_INFO_TOPIC = "/camera/camera_info"
ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
CHARGER_TOPIC = "/charger/state"
EVENT_TOPIC = "/tropha/dock/event"
TRUTH_TX_TOPIC = "/sim/truth/transmitter"
TRUTH_RX_TOPIC = "/sim/truth/receiver"
REPLAY_EVENT_TOPIC = "/tropha/replay/event"
ROSOUT_TOPIC = "/rosout"
PLAN_TOPIC = "/tropha/plan"
LOGGER_NAME = "tropha.dock"
CAMERA_FRAME = "camera_optical_frame"


class DockLogRecorder:
    """Writes a run to an open ``LogWriter`` as it happens (a runner ``Recorder``)."""

    def __init__(
        self,
        writer: LogWriter,
        camera: CameraModel,
        mount: CameraMount,
        truth: Any = None,
        *,
        event_topic: str = EVENT_TOPIC,
        streams: bool = True,
    ) -> None:
        self.writer = writer
        self.camera = camera
        self.truth = truth  # callable() -> (transmitter pose, receiver pose) in the world, or None
        self.event_topic = event_topic
        # streams=False: the procedure's events only (a replay beside a log's own streams).
        self.streams = streams
        self._step = 0
        self._feedback = FeedbackTracker()  # Nav2 DockRobot feedback state of each command
        self.result_code: str | None = None  # the code of the run's Finish, once recorded
        self._static_written = not streams
        self._mount = mount
        if not streams:
            writer.declare(event_topic, "tropha_msgs/msg/DockEvent")
            return
        for topic, schema in (
            (IMAGE_TOPIC, "sensor_msgs/msg/CompressedImage"),
            (CAMERA_INFO_TOPIC, "sensor_msgs/msg/CameraInfo"),
            (ODOM_TOPIC, "nav_msgs/msg/Odometry"),
            (TF_TOPIC, "tf2_msgs/msg/TFMessage"),
            (TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage"),
            (CHARGER_TOPIC, "sensor_msgs/msg/BatteryState"),
            (EVENT_TOPIC, "tropha_msgs/msg/DockEvent"),
            (ROSOUT_TOPIC, messages.LOG),
            (PLAN_TOPIC, messages.MARKER_ARRAY),
        ):
            writer.declare(topic, schema)

    def _static(self, t_ns: int) -> None:
        if self._static_written:
            return
        self._static_written = True
        body = self._mount.robot_T_body()
        optical = np.linalg.inv(body) @ self._mount.robot_T_camera()
        transforms = [
            messages.transform_stamped(body, t_ns, "base_link", "camera_link"),
            messages.transform_stamped(optical, t_ns, "camera_link", CAMERA_FRAME),
        ]
        self.writer.write(
            TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", messages.tf_message(transforms), t_ns
        )

    def _event(
        self, t_ns: int, phase: str, kind: str, detail: Mapping[str, Any], **fields: Any
    ) -> None:
        self._step += 1
        msg = messages.dock_event(t_ns, phase, kind, step=self._step, detail=detail, **fields)
        self.writer.write(self.event_topic, "tropha_msgs/msg/DockEvent", msg, t_ns)

    def command(self, t_ns: int, cmd: proc.Command, state: proc.State) -> None:
        self._static(t_ns)
        est = state.estimate
        payload = cmd.to_json()
        fields: dict[str, Any] = {
            "command": payload["command"],
            "reason": payload.get("reason", ""),
        }
        if isinstance(cmd, proc.Move):
            fields.update(
                rotate1_deg=payload["rotate1_deg"],
                straight_mm=payload["straight_mm"],
                rotate2_deg=payload["rotate2_deg"],
            )
        if isinstance(cmd, proc.Finish) and not cmd.docked:
            fields["failure_code"] = cmd.code
        if est is not None:
            fields.update(
                robot_type=est.robot,
                viewpoint_deg=est.view_deg,
                degree_of_belief=est.degree_of_belief,
                accepted=est.accepted,
            )
        if state.last_offset is not None:
            o = state.last_offset
            fields["offset_mm_deg"] = (o.x_m * 1000, o.y_m * 1000, math.degrees(o.theta_rad))
        fields["nav2_state"] = self._feedback.state(cmd, state)
        kind = "result" if isinstance(cmd, proc.Finish) else "command"
        if isinstance(cmd, proc.Finish):
            self.result_code = cmd.code
        self._event(t_ns, cmd.phase, kind, payload, **fields)
        if self.streams:
            self._for_viewers(t_ns, cmd, state)
        if self.truth is not None and self.streams:
            tx, rx = self.truth()
            self.writer.write(
                TRUTH_TX_TOPIC,
                "geometry_msgs/msg/PoseStamped",
                messages.pose_stamped(tx, t_ns),
                t_ns,
            )
            self.writer.write(
                TRUTH_RX_TOPIC,
                "geometry_msgs/msg/PoseStamped",
                messages.pose_stamped(rx, t_ns),
                t_ns,
            )

    def _for_viewers(self, t_ns: int, cmd: proc.Command, state: proc.State) -> None:
        """What Foxglove and Lichtblick show (docs/foxglove-layout.json): the decision as a log
        line on /rosout, a planned move as markers, the measured dock and (simulated runs) the
        true poses in TF."""
        failed = isinstance(cmd, proc.Finish) and not cmd.docked
        level = messages.LOG_WARN if failed else messages.LOG_INFO
        line = f"{cmd.phase}: {_decision_text(cmd)}"
        self.writer.write(
            ROSOUT_TOPIC, messages.LOG, messages.log_line(t_ns, level, LOGGER_NAME, line), t_ns
        )
        if isinstance(cmd, proc.Move):
            p = cmd.plan
            markers = messages.move_markers(
                p.rotate1_rad, p.straight_m, p.rotate2_rad, t_ns, "base_link"
            )
            self.writer.write(PLAN_TOPIC, messages.MARKER_ARRAY, markers, t_ns)
        transforms = []
        if state.last_offset is not None:  # the docking pose the marker gives, from the robot
            transforms.append(
                messages.planar_transform_stamped(state.last_offset, t_ns, "base_link", "dock")
            )
        if self.truth is not None:
            tx, rx = self.truth()
            transforms += [
                messages.planar_transform_stamped(tx, t_ns, "world", "transmitter_true"),
                messages.planar_transform_stamped(rx, t_ns, "world", "receiver_true"),
            ]
        if transforms:
            self.writer.write(TF_TOPIC, TF_MESSAGE, messages.tf_message(transforms), t_ns)

    def frame(self, frame: Frame, target: str) -> None:
        from tropha_cli.bank.features import to_gray8

        if not self.streams:
            return
        t = frame.t_ns
        self._static(t)
        image = messages.compressed_image(to_gray8(frame.image), t, CAMERA_FRAME)
        self.writer.write(IMAGE_TOPIC, "sensor_msgs/msg/CompressedImage", image, t)
        info = messages.camera_info(self.camera, t, CAMERA_FRAME)
        self.writer.write(CAMERA_INFO_TOPIC, "sensor_msgs/msg/CameraInfo", info, t)

    def observation(self, obs: proc.Observation, state: proc.State) -> None:
        t = obs.t_ns
        detail = observation_to_json(obs)
        if not self.streams:
            self._event(t, state.phase, "observation", detail)
            return
        if isinstance(obs, proc.ChargerRead):
            msg = messages.battery_state(
                t, obs.current_a, charging=obs.current_a > 0, share=obs.battery_share
            )
            self.writer.write(CHARGER_TOPIC, "sensor_msgs/msg/BatteryState", msg, t)
        else:
            odom = obs.odometry
            self.writer.write(ODOM_TOPIC, "nav_msgs/msg/Odometry", messages.odometry(odom, t), t)
            tf = messages.transform_stamped(odom.to_transform(), t, "odom", "base_link")
            self.writer.write(TF_TOPIC, "tf2_msgs/msg/TFMessage", messages.tf_message([tf]), t)
        self._event(t, state.phase, "observation", detail)


def observation_to_json(obs: proc.Observation) -> dict[str, Any]:
    """What replay needs to rebuild an observation (images are found by their stamp)."""
    out: dict[str, Any] = {"observation": type(obs).__name__, "t_ns": obs.t_ns}
    if isinstance(obs, proc.ChargerRead):
        out["current_a"] = obs.current_a
        if obs.battery_share is not None:
            out["battery_share"] = obs.battery_share
    else:
        p = obs.odometry
        out["odometry"] = [p.x_m, p.y_m, p.theta_rad]
    if isinstance(obs, proc.Sighting | proc.MarkerSeen):
        out["image_t_ns"] = obs.t_ns
    if isinstance(obs, proc.MarkerSeen) and obs.marker.timed_out:
        out["marker_cut_short"] = True  # by the detection's time budget: a replay honours it
    return out


# Inputs larger than this are attached when the run ends, not at its start: a run killed on the
# way leaves a log whose first chunks hold images and decisions, not megabytes of bank (replay
# then asks for the bank by the hash the log recorded).
LATE_ATTACHMENT_BYTES = 256 * 1024


def write_inputs(
    writer: LogWriter,
    inputs: Mapping[str, tuple[Path, str]],
    settings: Mapping[str, Any],
    run: Mapping[str, Any],
) -> list[tuple[str, Path]]:
    """Record the run's inputs (hashes), settings and run; attach the small input files now.

    Returns the large inputs, to attach with ``attach_late`` when the run ends.
    """
    from tropha_cli.logs.provenance import versions

    hashes = {role: f"{sha} {Path(path).name}" for role, (path, sha) in inputs.items()}
    writer.add_metadata("tropha.inputs", hashes)
    writer.add_metadata("tropha.versions", versions())
    writer.add_metadata("tropha.settings", {"json": json.dumps(settings, sort_keys=True)})
    writer.add_metadata("tropha.run", {k: str(v) for k, v in run.items()})
    late = []
    for role, (path, _) in inputs.items():
        if Path(path).stat().st_size > LATE_ATTACHMENT_BYTES:
            late.append((role, Path(path)))
        else:
            writer.attach(f"{role}:{Path(path).name}", Path(path).read_bytes())
    return late


def attach_late(writer: LogWriter, late: list[tuple[str, Path]]) -> None:
    """Attach the large inputs ``write_inputs`` left for the end of the run."""
    for role, path in late:
        writer.attach(f"{role}:{path.name}", path.read_bytes())


@contextmanager
def run_log(
    path: Path | None,
    context: proc.Context,
    inputs: Mapping[str, tuple[Path, str]],
    run: Mapping[str, Any],
    truth: Any = None,
) -> Iterator[DockLogRecorder | None]:
    """The log of one docking run (``--sim`` or ``--live``): its recorder, or None without a path.

    The inputs' hashes, the settings and the run are recorded at once, the small inputs
    attached; the large ones are attached when the run ends, however it ends.
    """
    if path is None:
        yield None
        return
    tx = context.transmitter
    settings = {
        "procedure": context.config.to_json(),
        "transmitter": {"coil_x_m": tx.coil_x_m, "gap_m": tx.gap_m},
    }
    writer = LogWriter(path)
    stopped = None  # Ctrl-C before the runner could record it (setting the world up)
    recorder = None
    late: list[tuple[str, Path]] = []
    try:
        late = write_inputs(writer, inputs, settings, run)
        recorder = DockLogRecorder(writer, tx.camera, tx.mount, truth)
        yield recorder
    except KeyboardInterrupt:
        stopped = proc.INTERRUPTED
        raise
    finally:
        # A second Ctrl-C must not cut the log's end in half: it comes once the log is closed.
        with deferred_interrupt():
            try:
                attach_late(writer, late)
                code = recorder.result_code if recorder is not None else None
                writer.add_metadata("tropha.end", end_record(code or stopped))
            finally:
                writer.close()


def end_record(result_code: str | None) -> dict[str, str]:
    """How a run's log ended (metadata ``tropha.end``): complete with a result, or not (Ctrl-C,
    a crash: the decisions before it are there, the run's end is not)."""
    complete = result_code is not None and result_code != proc.INTERRUPTED
    return {"complete": "true" if complete else "false", "result": result_code or ""}


# -- reading -------------------------------------------------------------------------------
@dataclass
class LoggedStep:
    """One command of a logged run and the observation that answered it (None for the last)."""

    command: dict[str, Any]
    observation: dict[str, Any] | None = None
    image: np.ndarray | None = None
    # What the estimate decided when the command was given (robot_type, accepted), as logged
    estimate: dict[str, Any] | None = None
    t_ns: int | None = None  # when the command was given (its event's log time)


@dataclass
class DockLog:
    """A tropha docking log, read back."""

    path: Path
    steps: list[LoggedStep]
    inputs: dict[str, tuple[str, bytes]]  # role -> (file name, bytes)
    input_hashes: dict[str, str]
    settings: dict[str, Any]
    run: dict[str, str]
    span_ns: tuple[int, int]
    damage: str | None = None
    versions: dict[str, str] | None = None  # what wrote it (None: a log from before tropha 0.1)
    end: dict[str, str] | None = None  # tropha.end: complete or not (None: an older log)

    @property
    def interrupted(self) -> bool:
        """Whether Ctrl-C ended the run (its last decision is the runner's, not the procedure's)."""
        last = self.steps[-1].command if self.steps else {}
        return last.get("command") == "finish" and last.get("code") == proc.INTERRUPTED


TF_MESSAGE = "tf2_msgs/msg/TFMessage"


def _decision_text(cmd: proc.Command) -> str:
    """A command for people, in a line: what it does and why."""
    if isinstance(cmd, proc.Finish):
        return f"{'DOCKED' if cmd.docked else 'FAILED ' + cmd.code}: {cmd.message}"
    if isinstance(cmd, proc.Move):
        return f"move: {cmd.plan.text()} ({cmd.reason})"
    if isinstance(cmd, proc.Charge):
        return f"charger {'on' if cmd.enable else 'off'} ({cmd.reason})"
    if isinstance(cmd, proc.Look):
        return f"look for the {cmd.target} ({cmd.reason})"
    return cmd.reason


def is_dock_log(path: Path) -> bool:
    """Whether ``path`` is a docking log tropha wrote (DataError when an .mcap file is not MCAP
    at all). Folders, ROS 1 bags and .db3 files are other people's bags."""
    if path.is_dir() or path.suffix.lower() in (".bag", ".db3"):
        return False
    with LogReader(path) as reader:
        return "tropha.settings" in reader.metadata()


def read_dock_log(path: Path) -> DockLog:
    """Read a docking log written by tropha; DataError naming the file when it is not one."""
    with LogReader(path) as reader:
        meta = reader.metadata()
        if "tropha.settings" not in meta:
            topics = ", ".join(t.name for t in reader.topics()) or "(none)"
            raise DataError(
                f"{path} is not a tropha docking log (no tropha.settings metadata; topics: {topics})",
                hint="replay a foreign ROS 2 bag's images with --bank and --image-topic",
            )
        inputs = {}
        for a in reader.attachments():
            role, _, name = a.name.rpartition(":")
            inputs[role] = (name, a.data)
        images: dict[int, np.ndarray] = {}
        steps: list[LoggedStep] = []
        # A run stopped before its first decision leaves a log without the topics (its end
        # marked incomplete): read what is there.
        present = {info.name for info in reader.topics()}
        wanted = [name for name in (EVENT_TOPIC, IMAGE_TOPIC) if name in present]
        for m in reader.messages(wanted) if wanted else ():
            if m.topic == IMAGE_TOPIC:
                images[messages.stamp_ns(m.message.header)] = messages.decode_compressed_image(
                    m.message
                )
                continue
            detail = json.loads(m.message.detail) if m.message.detail else {}
            if m.message.kind in ("command", "result"):
                estimate = {
                    "robot_type": str(m.message.robot_type),
                    "accepted": bool(m.message.accepted),
                }
                steps.append(LoggedStep(detail, estimate=estimate, t_ns=m.log_time_ns))
            elif m.message.kind == "observation" and steps:
                steps[-1].observation = detail
                if "image_t_ns" in detail:
                    steps[-1].image = images.pop(int(detail["image_t_ns"]), None)
        span = reader.time_range_ns() or (0, 0)
        damage = getattr(reader, "damage", None)
    return DockLog(
        Path(path),
        steps,
        inputs,
        {k: v for k, v in meta.get("tropha.inputs", {}).items()},
        json.loads(meta["tropha.settings"]["json"]),
        dict(meta.get("tropha.run", {})),
        span,
        damage,
        dict(meta["tropha.versions"]) if "tropha.versions" in meta else None,
        dict(meta["tropha.end"]) if "tropha.end" in meta else None,
    )


def odometry_of(detail: Mapping[str, Any]) -> Pose2D:
    """The odometry pose an observation's detail recorded."""
    x, y, theta = detail["odometry"]
    return Pose2D(float(x), float(y), float(theta))


def copy_log(
    source: Path,
    writer: LogWriter,
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    leave_out: tuple[str, ...] = (),
) -> None:
    """Copy every message, attachment and metadata record of ``source`` into ``writer``;
    ``metadata`` records replace the source's of the same name, those named in ``leave_out``
    are not copied."""
    with LogReader(source) as reader:
        for name, values in {**reader.metadata(), **(metadata or {})}.items():
            if name not in leave_out:
                writer.add_metadata(name, values)
        for a in reader.attachments():
            writer.attach(a.name, a.data, a.media_type, log_time_ns=a.log_time_ns)
        for m in reader.messages(decode=False):
            writer.write_encoded(
                m.topic, m.schema_name, m.message, m.log_time_ns, m.publish_time_ns
            )
