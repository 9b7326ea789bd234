"""Prepare a simulated world folder the way a user prepares a real robot: calibrate, train, bank.

``tropha sim prepare OUT/`` renders what a user would photograph and runs the user's commands
on it, so the world rehearses the real workflow:

1. chessboard views with the transmitter's camera -> ``tropha calibrate`` -> ``camera.yaml``;
2. the camera mount as built -> ``mount.toml``;
3. each receiver type seen from its docking pose -> ``tropha dock train`` -> ``refs/NAME.dock.toml``;
4. each receiver from the bank viewpoints -> ``tropha bank build`` -> ``receivers.bank``
   (``bank-src/robots.toml`` says where each coil is and how the views were taken);
5. ``world.toml``: what the folder holds, for ``tropha dock --sim OUT/``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

from tropha_cli import __version__
from tropha_cli.errors import DataError
from tropha_cli.geometry.mount_file import mount_to_table
from tropha_cli.geometry.transforms import Pose2D
from tropha_cli.sim.world import docking_world as world
from tropha_cli.sim.world.render import (
    Marker,
    RenderTruth,
    RobotModel,
    Scene,
    pose_matrix,
    render,
    render_view,
)
from tropha_cli.vision.camera import CameraModel

WORLD_FORMAT = "tropha-sim-world"
WORLD_VERSION = 1
CALIB_BOARD = (9, 6, 0.025)  # inner corners, square (m): the calibration target
CALIB_VIEWS = 20


# Written first into a world folder: a folder with it (or a world.toml) is one this made, and
# may be prepared again in place, also after a run that was cut short.
WORLD_MARK = ".tropha-world"


def is_world_folder(folder: Path) -> bool:
    """Whether ``folder`` is a world that :func:`prepare` made (or began to make)."""
    return (folder / WORLD_MARK).is_file() or (folder / "world.toml").is_file()


def prepare(
    out: Path,
    run: Callable[[list[str]], None],
    say: Callable[[str], None],
    errors: tuple[str, ...] = (),
    spread: tuple[str, ...] = (),
) -> Path:
    """Write the world folder ``out``; ``run`` runs one tropha command line, ``say`` narrates.

    errors, spread: FIELD=VALUE items of how the simulated robot differs from its files
    (``sim.world.errors``), fixed and drawn per trial; world.toml keeps them, and every
    ``tropha dock --sim`` in the world runs with them (its own --error/--spread on top).

    DataError, before anything is written, when ``out`` holds files and is no world made here.
    """
    if out.is_dir() and any(out.iterdir()) and not is_world_folder(out):
        raise DataError(
            f"{out} holds files and is not a world 'tropha sim prepare' made: it writes "
            "camera.yaml, mount.toml, refs/ and more there, over what is there",
            hint="give a new or empty folder (a world made before is prepared again in place)",
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / WORLD_MARK).write_text("a world folder made by 'tropha sim prepare'\n", encoding="utf-8")
    names = [s.name for s in world.RECEIVERS if s.in_bank]

    say(f"1/4 calibrate: {CALIB_VIEWS} chessboard views with the transmitter's camera")
    calib = _write_calibration_views(out / "calib")
    cols, rows, square = CALIB_BOARD
    camera_file = out / "camera.yaml"
    run(
        ["calibrate", *map(str, calib), "--cols", str(cols), "--rows", str(rows),
         "--square-mm", f"{square * 1000:g}", "-o", str(camera_file)]
    )  # fmt: skip

    mount_file = out / "mount.toml"
    table = mount_to_table(world.MOUNT)
    lines = ["# The camera mount of the simulated transmitter, as built.", "[mount]"]
    lines += [f"{k} = {v!r}" for k, v in table.items()]
    mount_file.write_text("\n".join(lines) + "\n", encoding="utf-8")

    say(f"2/4 train the dock reference of {len(names)} receiver types at their docking poses")
    refs = {}
    for name in names:
        receiver = world.build_receiver(name)
        image = world.DockingWorld(receiver, Pose2D(), world.dock_pose(receiver)).read().image
        shot = out / "refs-src" / f"{name}_dock.png"
        shot.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(shot), image)
        ref = out / "refs" / f"{name}.dock.toml"
        ref.parent.mkdir(parents=True, exist_ok=True)
        run(
            ["dock", "train", str(shot), "--camera-file", str(camera_file), "--marker",
             world.MARKER_SPEC, "--mount", str(mount_file), "-o", str(ref)]
        )  # fmt: skip
        refs[name] = ref.relative_to(out).as_posix()

    say(f"3/4 render the bank: {len(names)} types x {len(world.BANK_ANGLES_DEG)} viewpoints")
    src = _write_bank_sources(out / "bank-src", names)
    bank = out / "receivers.bank"
    run(["bank", "build", str(src), "-o", str(bank)])

    say("4/4 write world.toml")
    lines = [
        "# A simulated docking world made by 'tropha sim prepare'; run it with 'tropha dock --sim'.",
        f'format = "{WORLD_FORMAT}"',
        f"version = {WORLD_VERSION}",
        f'tropha_version = "{__version__}"',
        f'bank = "{bank.name}"',
        f'camera_file = "{camera_file.name}"',
        f'mount = "{mount_file.name}"',
        "",
        "# How the robot differs from these files in every trial (FIELD=VALUE, as --error and",
        "# --spread take them): tropha dock --sim runs with them.",
        f"errors = {list(errors)!r}".replace("'", '"'),
        f"spread = {list(spread)!r}".replace("'", '"'),
        "",
        "[transmitter]",
        f"coil_x_mm = {world.TX_COIL_X_M * 1000:g}",
        f"gap_mm = {world.COIL_GAP_M * 1000:g}",
        "",
        "[refs]",
        *(f'{name} = "{path}"' for name, path in refs.items()),
    ]
    path = out / "world.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def board_views(
    camera: CameraModel,
    count: int,
    seed: int,
    *,
    board: tuple[int, int, float] = CALIB_BOARD,
    blur_px: float = 0.7,
    noise_sigma: float = 4.0,
) -> Iterator[tuple[np.ndarray, RenderTruth]]:
    """Rendered views of a free-standing chessboard 0.3-0.5 m away, as a user waves one at a camera.

    board: (inner cols, inner rows, square m). Yields (BGR image, truth) for seeded poses.
    """
    cols, rows, square = board
    marker = Marker.chessboard(cols, rows, square)
    # A free-standing board: a "robot" whose only face is the marker plate.
    target = RobotModel("target", (), (0.3, 0.2, 0.01)).with_marker(marker, np.eye(4))
    scene = Scene([(target, np.eye(4))], floor=False)
    centre = marker.object_points_m.mean(axis=0)
    rng = np.random.default_rng(seed)
    for i in range(count):
        rot = cv2.Rodrigues(rng.uniform(-1, 1, 3) * np.array([0.5, 0.5, 0.3]))[0]
        aim = centre + np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05), 0.0])
        position = aim - rot @ np.array([0.0, 0.0, rng.uniform(0.3, 0.5)])
        yield render(
            scene, camera, pose_matrix(rot, position), blur_px=blur_px, noise_sigma=noise_sigma,
            seed=seed * 1000 + i,
        )  # fmt: skip


def _write_calibration_views(folder: Path) -> list[Path]:
    """The calibration views of the transmitter's camera, as PNG files."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, (image, _) in enumerate(board_views(world.CAMERA, CALIB_VIEWS, seed=0)):
        path = folder / f"board{i:02d}.png"
        cv2.imwrite(str(path), image)
        paths.append(path)
    return paths


def _write_bank_sources(folder: Path, names: list[str]) -> Path:
    """Every receiver from every bank viewpoint as ``NAME/ANGLE.png``, plus robots.toml."""
    folder.mkdir(parents=True, exist_ok=True)
    cam = world.BANK_CAMERA
    # The bank camera aims at 0.15 m above the floor from 0.25 m up (renderer convention).
    slant_m = math.hypot(world.BANK_DISTANCE_M, 0.25 - 0.15)
    lines = [
        "# Receiver robots of the simulated world.",
        "# coil_view_deg: the viewpoint that faces the coil; coil_xy_mm: the coil's centre in the",
        "# robot frame; view_distance_m / view_focal_px: how the bank views were taken.",
    ]
    for name in names:
        receiver = world.build_receiver(name)
        (folder / name).mkdir(exist_ok=True)
        for angle in world.BANK_ANGLES_DEG:
            image, _ = render_view(
                receiver.model, angle, cam, distance_m=world.BANK_DISTANCE_M, seed=angle
            )
            cv2.imwrite(str(folder / name / f"{angle}.png"), image)
        x, y = receiver.coil_xy_m
        lines += [
            "",
            f"[robot.{name}]",
            f'label = "simulated receiver {name}"',
            f"coil_view_deg = {receiver.spec.coil_view_deg}",
            f"coil_xy_mm = [{x * 1000:.3f}, {y * 1000:.3f}]",
            f"view_distance_m = {slant_m:.4f}",
            f"view_focal_px = {float(cam.camera_matrix[0, 0]):g}",
        ]
    (folder / "robots.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return folder
