"""The demo's robots and the synthetic bank data they give (``make demo`` runs
``tropha_cli.cli.demo``, which docks among them).

Robots R1 and R2 are twins: the same body, and the same right side, but different panels elsewhere - from the
right (viewpoint 0) one cannot tell them apart, which is the ambiguity the grid filter resolves
by moving around the receiver. ``demo_robots`` and the bank writers serve the bank's tests.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from tropha_cli.sim.world import textures
from tropha_cli.sim.world.render import render_view
from tropha_cli.sim.world.robots import RobotModel
from tropha_cli.sim.world.scene import Face
from tropha_cli.vision.camera import CameraModel

BANK_ANGLES_DEG = tuple(range(0, 360, 45))
# Bank camera: a small VGA-like sensor; 320 x 240 keeps the demo fast and the features plenty.
DEMO_CAMERA = CameraModel.from_fov(320, 240, focal_px=330.0)
RIGHT_SIDE = np.array([0.0, -1.0, 0.0])


def twin_robot(robot: RobotModel, name: str, seed: int) -> RobotModel:
    """``robot`` repainted on every face except those facing its right side (-y)."""
    rng = np.random.default_rng(seed)
    faces: list[Face] = []
    for face in robot.faces:
        facing_right = float(np.dot(face.normal, RIGHT_SIDE)) > 0.7
        if facing_right or face.parent is not None:
            faces.append(face)
            continue
        width, height = face.texture.size_px
        image = textures.panel(rng, width, height)
        faces.append(replace(face, texture=textures.Texture(image, wrap=face.texture.wrap)))
    return replace(robot, name=name, faces=tuple(faces))


def demo_robots() -> list[RobotModel]:
    """Four receiver types: R1 and R2 twins seen from the right, R3 symmetric, R4 distinct."""
    r1 = RobotModel.procedural("R1", seed=11)
    return [
        r1,
        twin_robot(r1, "R2", seed=12),
        RobotModel.procedural("R3", seed=13, symmetric=True),
        RobotModel.procedural("R4", seed=14),
    ]


def write_bank_sources(out: Path, robots: list[RobotModel]) -> Path:
    """Render every robot from every bank viewpoint as ``out/{robot}/{angle}.png`` + robots.toml."""
    out.mkdir(parents=True, exist_ok=True)
    for robot in robots:
        (out / robot.name).mkdir(exist_ok=True)
        for angle in BANK_ANGLES_DEG:
            image, _ = render_view(robot, angle, DEMO_CAMERA, seed=angle)
            cv2.imwrite(str(out / robot.name / f"{angle}.png"), image)
    lines = [
        "# Receiver robots of the demo bank; coil_view_deg: the viewpoint that faces the coil side."
    ]
    for robot in robots:
        lines += [
            "",
            f"[robot.{robot.name}]",
            f'label = "synthetic {robot.name}"',
            "coil_view_deg = 90",
        ]
    (out / "robots.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out


def write_sequence(
    out: Path, robot: RobotModel, start_deg: float, step_deg: float, count: int
) -> list[Path]:
    """Camera images taken while moving around ``robot``: closer, noisier, another background."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(count):
        angle = (start_deg + k * step_deg) % 360.0
        image, _ = render_view(
            robot,
            angle,
            DEMO_CAMERA,
            distance_m=1.1,
            seed=100 + k,
            blur_px=0.6,
            noise_sigma=2.0,
            background_seed=7,
        )
        path = out / f"step{k + 1}_{robot.name}_{angle:g}deg.png"
        cv2.imwrite(str(path), image)
        paths.append(path)
    return paths
