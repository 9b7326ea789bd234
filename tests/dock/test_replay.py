"""Replaying docking logs: tropha's own logs agree decision by decision; changes are caught."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import pytest
from cli_runner import run_main

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.dock_log import read_dock_log
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.logs.mcap_log import LogReader

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def logged_run(sim_world: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    inputs = DockInputs.from_world(sim_world)
    log = tmp_path_factory.mktemp("logs") / "run.mcap"
    spec = sim_trials.draw_trials(1, 11, ("R2",), (1.0, 1.2))[0]
    result = sim_trials.logged_trial(spec, inputs, inputs.context(proc.ProcedureConfig()), log)
    assert result.docked
    return log


def _main(args: list[str], capsys) -> tuple[int, str]:
    """Run the real entry point (its error handling and exit codes); (code, stdout + stderr)."""
    code, out, err = run_main(args, capsys)
    return code, out + err


def _replay(capsys, *args: str) -> dict:
    code, out = _main(["dock", "--replay", *args, "--json"], capsys)
    assert code == 0, out
    return json.loads(out)


def test_a_tropha_log_replays_to_the_same_decisions(logged_run: Path, capsys) -> None:
    report = _replay(capsys, str(logged_run))["results"][0]
    assert report["agrees"] and report["decisions"] == report["agreed"] > 8
    assert report["result"]["code"] == "docked"
    assert report["changed_inputs"] == []


def test_the_log_has_standard_ros2_topics_and_the_runs_inputs(logged_run: Path) -> None:
    with LogReader(logged_run) as reader:
        types = {t.name: t.type for t in reader.topics()}
        names = {a.name.split(":")[0] for a in reader.attachments()}
    assert types["/camera/image/compressed"] == "sensor_msgs/msg/CompressedImage"
    assert types["/camera/camera_info"] == "sensor_msgs/msg/CameraInfo"
    assert types["/odom"] == "nav_msgs/msg/Odometry"
    assert types["/tf_static"] == "tf2_msgs/msg/TFMessage"
    assert types["/charger/state"] == "sensor_msgs/msg/BatteryState"
    assert types["/tropha/dock/event"] == "tropha_msgs/msg/DockEvent"
    assert {"bank", "camera_file", "mount", "ref"} <= names


def test_a_changed_setting_is_reported_where_it_first_changes_a_decision(
    logged_run: Path, capsys
) -> None:
    args = ["dock", "--replay", str(logged_run), "--threshold", "1000", "--check"]
    code, out = _main(args, capsys)
    assert code == 5
    assert "first divergence" in out and "threshold 1000" in out


def test_min_views_is_a_replay_override_too(logged_run: Path, capsys) -> None:
    # The logged run accepted before its eighth view: asking for eight must change that decision.
    args = ["dock", "--replay", str(logged_run), "--min-views", "8", "--check"]
    code, out = _main(args, capsys)
    assert code == 5
    assert "first divergence" in out and "min views 8" in out


def test_a_log_replays_with_the_ransac_it_ran_with(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    """A log without the setting was verified by classic RANSAC and replays so: this run (USAC)
    then diverges; a damaged value is named."""
    older = _with_procedure_settings(logged_run, tmp_path / "older.mcap", lambda p: p.pop("ransac"))
    code, out = _main(["dock", "--replay", str(older), "--check"], capsys)
    assert code == 5 and "first divergence" in out
    damaged = _with_procedure_settings(
        logged_run, tmp_path / "damaged.mcap", lambda p: p.update(ransac="magsac")
    )
    code, out = _main(["dock", "--replay", str(damaged)], capsys)
    assert code == 3 and "damaged.mcap" in out and "ransac" in out and "Traceback" not in out


def test_the_side_odds_are_a_replay_override_too(logged_run: Path, capsys) -> None:
    # Odds of a million are not reached: where the run accepted, the replay orbits on.
    args = ["dock", "--replay", str(logged_run), "--side-odds", "1000000", "--check"]
    code, out = _main(args, capsys)
    assert code == 5
    assert "first divergence" in out and "side odds 1e+06" in out


def test_a_truncated_log_replays_up_to_its_damage(
    logged_run: Path, sim_world: Path, tmp_path: Path, capsys
) -> None:
    cut = tmp_path / "cut.mcap"
    data = logged_run.read_bytes()
    cut.write_bytes(data[: len(data) // 3])  # the bank is attached at the end: cut off
    log = read_dock_log(cut)
    assert 0 < len(log.steps) < len(read_dock_log(logged_run).steps)
    code, out = _main(["dock", "--replay", str(cut)], capsys)
    assert code == 3 and "--bank" in out and "SHA-256" in out  # names what is missing
    bank = sim_world / "receivers.bank"
    report = _replay(capsys, str(cut), "--bank", str(bank))["results"][0]
    assert not report["agrees"] and report["incomplete"]
    assert report["agreed"] == report["decisions"]  # what is there agrees


def test_a_reason_that_only_reads_differently_is_not_a_divergence(capsys) -> None:
    """A threshold a hair above the logged one is quoted in the demo's first orbit reason; the
    decisions (the moves, the acceptance) stay the same, so the replay agrees and says what
    was reworded."""
    demo = str(ROOT / "logs" / "demo.mcap")
    report = _replay(capsys, demo, "--threshold", "1.801", "--check")["results"][0]
    assert report["agrees"] and report["divergence"] is None
    assert report["reworded"] >= 1 and "< 1.801" in report["first_rewording"]["text"]
    assert "< 1.8'" in report["first_rewording"]["text"]  # the logged wording, quoted


def test_one_bad_log_of_several_keeps_the_others_results(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(logged_run.read_bytes()[: logged_run.stat().st_size // 3])  # no bank left
    code, out, _ = run_main(
        ["dock", "--replay", str(logged_run), "--replay", str(cut), "--json"], capsys
    )
    assert code == 3
    good, bad = json.loads(out)["results"]
    assert good["agrees"] and good["decisions"] > 8
    assert not bad["agrees"] and "does not hold the run's bank" in bad["error"]


def test_the_shipped_demo_log_replays_with_check(capsys) -> None:
    report = _replay(capsys, str(ROOT / "logs" / "demo.mcap"), "--check")["results"][0]
    assert report["agrees"] and report["result"]["code"] == "docked"


def test_a_file_that_is_not_a_docking_log_is_named(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_text("not mcap")
    code, out = _main(["dock", "--replay", str(bad)], capsys)
    assert code == 3 and str(bad) in out


@pytest.fixture(scope="module")
def foreign_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A bag as another recorder writes it: raw images on its own topics, sim-time stamps."""
    import math

    from tropha_cli.geometry.transforms import Pose2D
    from tropha_cli.logs import messages
    from tropha_cli.logs.mcap_log import LogWriter
    from tropha_cli.sim.world import docking_world as world

    path = tmp_path_factory.mktemp("bags") / "foreign.mcap"
    receiver = world.build_receiver("R3")
    with LogWriter(path, compression="none") as writer:
        for i, angle in enumerate((0, 45, 90)):
            a = math.radians(angle)
            x, y = math.sin(a), -math.cos(a)
            frame = world.DockingWorld(receiver, Pose2D(), Pose2D(x, y, math.atan2(-y, -x))).read()
            t_log, t_sim = 1_700_000_000 * 10**9 + i * 10**9, 5 * 10**9 + i * 10**8
            image = messages.raw_image(frame.image, t_sim, "front_camera")
            writer.write("/front/image_raw", "sensor_msgs/msg/Image", image, t_log)
            info = messages.camera_info(world.CAMERA, t_sim, "front_camera")
            writer.write("/front/camera_info", "sensor_msgs/msg/CameraInfo", info, t_log)
    return path


def test_a_foreign_bag_gets_the_procedures_perception(
    foreign_bag: Path, sim_world: Path, capsys
) -> None:
    bank = str(sim_world / "receivers.bank")
    report = _replay(capsys, str(foreign_bag), "--bank", bank)
    assert report["foreign"] and report["images"] == 3
    assert report["image_topic"] == "/front/image_raw"
    assert [e["robot"] for e in report["estimates"]] == ["R3", "R3", "R3"]
    assert [e["view_deg"] for e in report["estimates"]] == [0.0, 45.0, 90.0]
    assert "another clock" in report["clock"]  # sim-time stamps, wall-time log
    assert report["agrees"] is None  # no decisions to compare
    # Scored as the procedure scores a camera image: halved to at most 400 px wide.
    from tropha_cli.bank.scoring import BankMatcher
    from tropha_cli.bank.store import load_bank
    from tropha_cli.logs import foreign
    from tropha_cli.logs.mcap_log import LogReader

    with LogReader(foreign_bag) as reader:
        first = next(foreign.images(reader, foreign.choose_topics(reader, None, None, None)))
    gray = cv2.cvtColor(first.image, cv2.COLOR_BGR2GRAY) if first.image.ndim == 3 else first.image
    half = cv2.resize(gray, (gray.shape[1] // 2, gray.shape[0] // 2), interpolation=cv2.INTER_AREA)
    expected = BankMatcher(load_bank(Path(bank))).score_image(half).n_features
    assert gray.shape[1] == 640 and report["estimates"][0]["features"] == expected
    code, out = _main(["dock", "--replay", str(foreign_bag), "--bank", bank, "--check"], capsys)
    assert code == 2 and "holds none" in out


def test_a_foreign_bag_without_bank_or_topic_is_a_clear_error(
    foreign_bag: Path, sim_world: Path, capsys
) -> None:
    code, out = _main(["dock", "--replay", str(foreign_bag)], capsys)
    assert code == 2 and "needs --bank" in out  # an option missing, as the README's table says
    bank = str(sim_world / "receivers.bank")
    code, out = _main(
        ["dock", "--replay", str(foreign_bag), "--bank", bank, "--image-topic", "/cam"], capsys
    )
    assert code == 3 and "/front/image_raw" in out  # lists the topics that are there


def test_a_foreign_bag_in_which_no_receiver_is_seen_says_so(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    """Frames of an empty floor: no estimate is printed as if it were one ("R1 at 0 deg, 0
    inliers"); the run fails with the procedure's exit code."""
    import numpy as np

    from tropha_cli.logs import messages
    from tropha_cli.logs.mcap_log import LogWriter

    bag = tmp_path / "floor.mcap"
    rng = np.random.default_rng(3)
    with LogWriter(bag) as writer:
        for i in range(4):
            floor = (rng.random((480, 640)) * 40 + 100).astype(np.uint8)
            image = messages.raw_image(floor, i * 10**8, "cam")
            writer.write("/cam/image_raw", "sensor_msgs/msg/Image", image, i * 10**8)
            info = messages.camera_info(world_camera(), i * 10**8, "cam")
            writer.write("/cam/camera_info", "sensor_msgs/msg/CameraInfo", info, i * 10**8)
    bank = str(sim_world / "receivers.bank")
    code, out = _main(["dock", "--replay", str(bag), "--bank", bank], capsys)
    assert code == 5 and "no receiver was recognised in 4 frames of /cam/image_raw" in out
    assert out.count("no receiver recognised: the best match") == 4
    code, out = _main(["dock", "--replay", str(bag), "--bank", bank, "--json"], capsys)
    report = json.loads(out[: out.rindex("}") + 1])
    assert code == 5 and report["recognised"] == 0
    assert [e["recognised"] for e in report["estimates"]] == [False] * 4


def world_camera():
    from tropha_cli.sim.world import docking_world as world

    return world.CAMERA


def test_out_on_a_foreign_bag_is_refused_and_plot_draws_its_frames(
    foreign_bag: Path, sim_world: Path, tmp_path: Path, capsys
) -> None:
    bank = str(sim_world / "receivers.bank")
    target = tmp_path / "x.mcap"
    code, out = _main(
        ["dock", "--replay", str(foreign_bag), "--bank", bank, "--out", str(target)], capsys
    )
    assert code == 2 and "--out is for docking logs" in out
    assert not target.exists()
    picture = tmp_path / "frames.png"
    code, out = _main(
        ["dock", "--replay", str(foreign_bag), "--bank", bank, "--plot", str(picture)], capsys
    )
    assert code == 0, out
    assert f"picture      {picture}" in out and cv2.imread(str(picture)) is not None
    assert "fused:" in out or "not fused" in out


@pytest.mark.realdata
def test_a_real_rosbag2_bag_without_images_lists_its_topics(
    real_data: Path, sim_world: Path, capsys
) -> None:
    bag = next((real_data / "mcap" / "rosbag2").rglob("cdr_test_0.mcap"))
    code, out = _main(
        ["dock", "--replay", str(bag), "--bank", str(sim_world / "receivers.bank")], capsys
    )
    assert code == 3 and "has no image topic with messages (sensor_msgs/msg/CompressedImage" in out
    assert "/test_topic" in out


def test_a_replay_draws_the_logged_run(logged_run: Path, tmp_path: Path, capsys) -> None:
    png = tmp_path / "run.png"
    code, out = _main(["dock", "--replay", str(logged_run), "--plot", str(png)], capsys)
    assert code == 0 and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_out_writes_the_replayed_decisions_beside_the_original_streams(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "replayed.mcap"
    code, _ = _main(["dock", "--replay", str(logged_run), "--out", str(out)], capsys)
    assert code == 0
    with LogReader(logged_run) as original, LogReader(out) as copy:
        before = {t.name: t.count for t in original.topics()}
        after = {t.name: t.count for t in copy.topics()}
        assert len(copy.attachments()) == len(original.attachments())
    assert {k: after[k] for k in before} == before  # every original stream, whole
    assert after["/tropha/replay/event"] == before["/tropha/dock/event"]  # one event each
    with LogReader(out) as copy:  # each replayed event at its logged one's time, the first too
        stamps = {
            topic: [m.log_time_ns for m in copy.messages([topic])]
            for topic in ("/tropha/dock/event", "/tropha/replay/event")
        }
    assert stamps["/tropha/replay/event"] == stamps["/tropha/dock/event"]
    # The copy is itself a docking log that replays.
    report = _replay(capsys, str(out), "--check")["results"][0]
    assert report["agrees"]


def test_out_never_overwrites_the_log_being_replayed(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    copy = tmp_path / "run.mcap"
    copy.write_bytes(logged_run.read_bytes())
    link = tmp_path / "link.mcap"
    link.symlink_to(copy)
    for out in (copy, link):
        code, text = _main(["dock", "--replay", str(copy), "--out", str(out)], capsys)
        assert code == 2 and "is the log being replayed" in text, text
    assert copy.read_bytes() == logged_run.read_bytes()


def test_a_bad_override_is_an_error_not_a_traceback(logged_run: Path, capsys) -> None:
    code, out = _main(["dock", "--replay", str(logged_run), "--threshold", "0.5"], capsys)
    assert code == 2 and "--threshold 0.5" in out and "Traceback" not in out


def _with_procedure_settings(source: Path, out: Path, change) -> Path:
    """A copy of ``source`` whose tropha.settings procedure table went through ``change``."""
    from tropha_cli.dock.run.dock_log import copy_log
    from tropha_cli.logs.mcap_log import LogWriter

    with LogReader(source) as reader:
        settings = json.loads(reader.metadata()["tropha.settings"]["json"])
    change(settings["procedure"])
    writer = LogWriter(out)
    copy_log(source, writer, {"tropha.settings": {"json": json.dumps(settings, sort_keys=True)}})
    writer.close()
    return out


def test_a_log_from_before_the_fused_viewpoint_replays_with_the_images_own(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    """Without fuse_views in its settings a log replays unfused: this fused run then diverges at
    the first reason that gives the fused viewpoint; a damaged value is named."""
    older = _with_procedure_settings(
        logged_run, tmp_path / "older.mcap", lambda p: p.pop("fuse_views")
    )
    code, out = _main(["dock", "--replay", str(older), "--check"], capsys)
    assert code == 5 and "first divergence" in out
    # Its reasons quote the other viewpoint first (reworded, the same decisions); the move to
    # the coil side taken from it is the first decision that differs.
    assert "give their reason in other words" in out
    divergence = out[out.index("first divergence") :].splitlines()[0]
    assert "phase coil_side" in divergence
    assert re.search(r"(rotate\d_deg|straight_mm): logged", divergence), divergence
    damaged = _with_procedure_settings(
        logged_run, tmp_path / "damaged.mcap", lambda p: p.update(fuse_views="no")
    )
    code, out = _main(["dock", "--replay", str(damaged)], capsys)
    assert code == 3 and "damaged.mcap" in out and "fuse_views" in out
    assert "Traceback" not in out


def test_a_log_from_before_the_inlier_weighted_cues_replays_with_the_fixed_weight(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    """Without view_cues in its settings a log reads its images' viewpoints with the fixed
    homography weight: this run then places the camera elsewhere and diverges."""
    older = _with_procedure_settings(
        logged_run, tmp_path / "older.mcap", lambda p: p.pop("view_cues")
    )
    code, out = _main(["dock", "--replay", str(older), "--check"], capsys)
    assert code == 5 and "first divergence" in out
    damaged = _with_procedure_settings(
        logged_run, tmp_path / "damaged.mcap", lambda p: p["view_cues"].update(settled_deg=None)
    )
    code, out = _main(["dock", "--replay", str(damaged)], capsys)
    assert code == 3 and "damaged.mcap" in out and "view_cues.settled_deg" in out
    assert "Traceback" not in out


def _with_events(source: Path, out: Path, change) -> Path:
    """A copy of ``source`` whose DockEvents went through ``change(fields) -> fields``."""
    from tropha_cli.dock.run.dock_log import EVENT_TOPIC
    from tropha_cli.logs import messages
    from tropha_cli.logs.mcap_log import LogWriter

    writer = LogWriter(out)
    with LogReader(source) as reader:
        for name, values in reader.metadata().items():
            writer.add_metadata(name, values)
        for a in reader.attachments():
            writer.attach(a.name, a.data, a.media_type, log_time_ns=a.log_time_ns)
        raw = reader.messages(decode=False)
        for m in reader.messages():
            encoded = next(raw)
            if m.topic != EVENT_TOPIC:
                writer.write_encoded(
                    m.topic, m.schema_name, encoded.message, m.log_time_ns, m.publish_time_ns
                )
                continue
            e = m.message
            fields = {
                "kind": e.kind,
                "step": e.step,
                "robot_type": e.robot_type,
                "viewpoint_deg": e.viewpoint_deg,
                "degree_of_belief": e.degree_of_belief,
                "accepted": e.accepted,
                "command": e.command,
                "reason": e.reason,
                "failure_code": e.failure_code,
                "detail": json.loads(e.detail) if e.detail else {},
            }
            fields = change(fields)
            t_ns = messages.stamp_ns(e.header)
            msg = messages.dock_event(t_ns, e.phase, fields.pop("kind"), **fields)
            writer.write(m.topic, m.schema_name, msg, m.log_time_ns, m.publish_time_ns)
    writer.close()
    return out


def _nudged(delta_deg: float):
    """Every logged move's first turn ``delta_deg`` off."""

    def change(fields: dict) -> dict:
        if fields["detail"].get("command") == "move":
            fields["detail"]["rotate1_deg"] += delta_deg
        return fields

    return change


def test_numbers_within_the_tolerance_agree_and_the_largest_difference_is_reported(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    nudged = _with_events(logged_run, tmp_path / "nudged.mcap", _nudged(3e-7))
    report = _replay(capsys, str(nudged), "--check")["results"][0]
    assert report["agrees"] and report["tolerance"]["deg"] == 1e-6
    assert 2.9e-7 < report["largest_difference"]["rotate1_deg"] < 3.1e-7
    code, out = _main(["dock", "--replay", str(nudged), "--check", "--exact"], capsys)
    assert code == 5 and "first divergence" in out and "rotate1_deg" in out


def test_a_number_past_the_tolerance_is_a_divergence(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    nudged = _with_events(logged_run, tmp_path / "nudged.mcap", _nudged(1e-4))
    code, out = _main(["dock", "--replay", str(nudged), "--check"], capsys)
    assert code == 5 and "first divergence" in out and "rotate1_deg" in out


def test_a_logged_estimate_of_another_robot_is_a_divergence(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    """The robot the estimate named is a decision (its coil side follows), even where the
    command is the same."""

    def other_robot(fields: dict) -> dict:
        if fields["robot_type"] == "R2":
            fields["robot_type"] = "R3"
        return fields

    changed = _with_events(logged_run, tmp_path / "robot.mcap", other_robot)
    report = json.loads(_main(["dock", "--replay", str(changed), "--json"], capsys)[1])
    div = report["results"][0]["divergence"]
    assert div is not None and "robot_type: logged 'R3', replayed 'R2'" in div["text"]


def test_a_log_records_the_versions_that_made_it(logged_run: Path, tmp_path: Path, capsys) -> None:
    import numpy

    versions = read_dock_log(logged_run).versions
    assert versions is not None
    assert versions["numpy"] == numpy.__version__ and versions["opencv"] == cv2.__version__
    assert {"tropha", "python", "mcap", "platform"} <= set(versions)
    # replayed where numpy was another version: both are printed
    older = tmp_path / "older.mcap"
    from tropha_cli.dock.run.dock_log import copy_log
    from tropha_cli.logs.mcap_log import LogWriter

    writer = LogWriter(older)
    copy_log(logged_run, writer, {"tropha.versions": {**versions, "numpy": "1.26.4"}})
    writer.close()
    code, out = _main(["dock", "--replay", str(older)], capsys)
    assert code == 0 and f"made with numpy 1.26.4; replayed with numpy {numpy.__version__}" in out


def test_a_run_interrupted_before_its_first_decision_leaves_a_readable_log(
    sim_world: Path, tmp_path: Path, capsys
) -> None:
    """Ctrl-C between opening a trial's log and its first command (seen with --jobs 2): the log
    has no event topic at all, reads as an interrupted run of no steps, and replays as
    incomplete."""
    from tropha_cli.dock.run.dock_log import run_log

    inputs = DockInputs.from_world(sim_world)
    context = inputs.context(proc.ProcedureConfig())
    log = tmp_path / "early.mcap"
    with pytest.raises(KeyboardInterrupt), run_log(log, context, inputs.files, {"mode": "sim"}):
        raise KeyboardInterrupt
    logged = read_dock_log(log)
    assert logged.steps == [] and logged.end == {"complete": "false", "result": "interrupted"}
    report = _replay(capsys, str(log))["results"][0]
    assert not report["agrees"] and report["divergence"] is None and report["incomplete"]


@pytest.mark.parametrize("where", ["command", "perception"])
def test_an_interrupted_run_replays_as_incomplete_up_to_its_interruption(
    where: str, sim_world: Path, tmp_path: Path, capsys
) -> None:
    """Ctrl-C at the fourth command (before it ran) or in the perception of the second image:
    the log ends with the runner's stop, which no procedure step gives; the replay agrees on
    every decision before it and calls the log incomplete, naming the interruption."""
    from tropha_cli.dock.run import runner

    inputs = DockInputs.from_world(sim_world)
    context = inputs.context(proc.ProcedureConfig())
    log = tmp_path / f"{where}.mcap"
    spec = sim_trials.draw_trials(1, 11, ("R2",), (1.0, 1.2))[0]
    commands: list[proc.Command] = []

    def count(cmd: proc.Command) -> None:
        commands.append(cmd)
        if where == "command" and len(commands) == 4:
            raise KeyboardInterrupt

    observe = runner.Perception.observe
    looks = []

    def interrupted_observe(self, *args, **kwargs):
        looks.append(1)
        if where == "perception" and len(looks) == 2:
            raise KeyboardInterrupt
        return observe(self, *args, **kwargs)

    patch = pytest.MonkeyPatch()
    patch.setattr(runner.Perception, "observe", interrupted_observe)
    try:
        from tropha_cli.dock.run.dock_log import run_log

        with run_log(log, context, inputs.files, {"mode": "sim"}) as recorder:
            sim = sim_trials.world.DockingWorld(
                sim_trials.world.build_receiver(spec.receiver), spec.receiver_pose, spec.start
            )
            devices = runner.Robot(sim, sim, sim, sim)
            perception = inputs.perception(context.config)
            result = runner.run(context, devices, perception, recorder, on_command=count)
    finally:
        patch.undo()
    assert result.finish.code == "interrupted"
    logged = read_dock_log(log)
    assert logged.interrupted and logged.end == {"complete": "false", "result": "interrupted"}
    report = _replay(capsys, str(log))["results"][0]
    decisions = len(logged.steps) - 1  # the last is the runner's stop
    assert not report["agrees"] and report["divergence"] is None
    assert report["agreed"] == report["decisions"] == decisions
    assert report["incomplete"] == (
        f"the run was interrupted (Ctrl-C) after {decisions} decisions (phase identify)"
    )


def test_a_log_from_before_versions_and_end_records_replays(
    logged_run: Path, tmp_path: Path, capsys
) -> None:
    """Logs written before tropha.versions and tropha.end existed (the shipped demo log of
    earlier releases) replay, with nothing said about versions."""
    from tropha_cli.dock.run.dock_log import copy_log
    from tropha_cli.logs.mcap_log import LogWriter

    older = tmp_path / "older.mcap"
    writer = LogWriter(older)
    copy_log(logged_run, writer, leave_out=("tropha.versions", "tropha.end"))
    writer.close()
    log = read_dock_log(older)
    assert log.versions is None and log.end is None
    report = _replay(capsys, str(older), "--check")["results"][0]
    assert (
        report["agrees"] and report["versions"]["log"] is None and report["versions_differ"] == []
    )
