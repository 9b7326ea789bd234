"""docs/foxglove-layout.json shows a tropha log: every topic, frame and field it names is in a
docking log tropha writes (a layout naming what is not there shows empty panels, silently)."""

from __future__ import annotations

import json
from pathlib import Path

from tropha_cli.dock.procedure import machine as proc
from tropha_cli.dock.run import trials as sim_trials
from tropha_cli.dock.run.inputs import DockInputs
from tropha_cli.logs.mcap_log import LogReader

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "docs" / "foxglove-layout.json"


def _named(layout: dict) -> tuple[set[str], set[str], list[str]]:
    """The topics, TF frames and plotted fields (topic.field) the layout names."""
    topics: set[str] = set()
    frames: set[str] = set()
    paths: list[str] = []
    for panel, config in layout["configById"].items():
        kind = panel.split("!")[0]
        if kind == "Image":
            topics |= {config["imageMode"]["imageTopic"], config["imageMode"]["calibrationTopic"]}
        elif kind == "3D":
            topics |= set(config["topics"])
            frames |= {name.removeprefix("frame:") for name in config["transforms"]}
            frames.add(config["followTf"])
        elif kind == "RosOut":
            topics.add(config["topicToRender"])
        elif kind == "Plot":
            paths += [p["value"] for p in config["paths"]]
    topics |= {p.split(".")[0] for p in paths}
    return topics, frames, paths


def test_the_layout_names_only_what_a_log_has(sim_world: Path, tmp_path: Path) -> None:
    layout = json.loads(LAYOUT.read_text())
    panels = set(layout["configById"])
    placed = json.dumps(layout["layout"])
    assert all(panel in placed for panel in panels)  # every panel is on the page
    inputs = DockInputs.from_world(sim_world)
    spec = sim_trials.draw_trials(1, 11, ("R2",), (1.0, 1.2))[0]
    log = tmp_path / "run.mcap"
    outcome = sim_trials.logged_trial(spec, inputs, inputs.context(proc.ProcedureConfig()), log)
    assert outcome.docked
    topics, frames, paths = _named(layout)
    with LogReader(log) as reader:
        have = {t.name: t for t in reader.topics() if t.count > 0}
        assert topics <= set(have), sorted(topics - set(have))
        seen_frames = set()
        for m in reader.messages(["/tf", "/tf_static"]):
            for t in m.message.transforms:
                seen_frames |= {t.header.frame_id, t.child_frame_id}
        assert frames <= seen_frames, sorted(frames - seen_frames)
        for path in paths:
            topic, field = path.split(".", 1)
            message = next(reader.messages([topic])).message
            assert hasattr(message, field), path
        lines = [m.message for m in reader.messages(["/rosout"])]
        assert lines[-1].msg.startswith("charge: DOCKED") and lines[-1].level == 20
        plans = [m.message for m in reader.messages(["/tropha/plan"])]
        assert plans and all(len(p.markers) == 2 for p in plans)
