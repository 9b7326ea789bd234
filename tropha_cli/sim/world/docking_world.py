"""The simulated docking world: a receiver on the floor, the transmitter base, its camera, a charger.

It plays the robot for the docking procedure behind the same interfaces as the hardware
(``Base``, ``CameraSource``, the charger switch, a clock), so the runner cannot tell it from a
real robot. Seeded and deterministic; time is simulated (moves take the time a slow base needs).

- Receivers: renderer models (``RECEIVERS``): R1 and R2 are twins that look the same from their
  right side, R3 is left-right symmetric, R4 is distinct (four types, as the paper's bank); X1 is a robot that is in no
  bank (for the unknown-receiver test). Each carries its marker on its coil side, centred over
  its receiver coil.
- The transmitter: a round base (Create 2 sized) with the camera on a mast behind its centre
  (``MOUNT``), its coil ``TX_COIL_X_M`` ahead of its centre facing forward. Motion errors are
  the simulated base's (``SimBase``: distance, turn and heading drift).
- The charger: its receiver current follows the rig simulator's coil physics
  (``tropha_cli.sim.rig.coils``) at the true coil misalignment (lateral, yaw, gap), so the
  charge phase succeeds or fails for the physical reason.

Pure computation apart from the renderer's caches: no files, no wall clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from tropha_cli.errors import CameraError
from tropha_cli.geometry.docking import CameraMount
from tropha_cli.geometry.transforms import Pose2D, compose, wrap_angle
from tropha_cli.sim.rig.battery import ReceiverBattery
from tropha_cli.sim.rig.coils import ChargerModel, CoilGeometry, CoilPair
from tropha_cli.sim.world.base import SimBase
from tropha_cli.sim.world.demo import twin_robot
from tropha_cli.sim.world.render import Marker, RobotModel, Scene, render
from tropha_cli.vision.camera import CameraModel
from tropha_cli.vision.frames import Frame

# The transmitter's camera: 640 x 480, f 600 px, a little distortion (as the docking scene's).
CAMERA = CameraModel.from_fov(640, 480, 600.0, dist_coeffs=(-0.12, 0.05, 0.0005, -0.0003, 0.0))
# On a mast 0.10 m behind the base centre, 0.25 m up, looking 15 deg down: the receiver is in
# view from 0.5 to 1.5 m, and at the dock the marker is seen about 25 deg from above, an oblique
# view that pins its yaw down (README, docking: a face-on board hardly shows a small yaw).
MOUNT = CameraMount(x_m=-0.10, y_m=0.0, z_m=0.25, pitch_rad=math.radians(15.0))
TX_COIL_X_M = 0.18  # the transmitter coil's face, ahead of the base centre (a Create 2 is 0.17 m)
COIL_GAP_M = 0.005  # coils face to face when docked (the rig's gap)
BASE_RADIUS_M = 0.17
# The marker: 5 x 4 inner corners (odd x even: no 180-degree flip), 20 mm squares, 120 x 100 mm.
MARKER_SPEC = "chessboard:5x4:20"
MARKER = Marker.chessboard(5, 4, 0.020)
# Bank views: a small camera 1.2 m from the robot (the renderer's bank viewpoint convention).
BANK_CAMERA = CameraModel.from_fov(320, 240, focal_px=330.0)
BANK_ANGLES_DEG = tuple(range(0, 360, 45))
BANK_DISTANCE_M = 1.2
# Camera image noise and blur (the docking scene's: corners move about 0.1 px).
BLUR_PX = 0.8
NOISE_SIGMA = 2.0
# Base speeds (slow near a receiver; README, docking): they set how long moves take.
TURN_RATE_RAD_S = math.radians(45.0)
DRIVE_SPEED_M_S = 0.15
# The coil pair and charger of the rig simulator (rigs/sim.toml): two 10-turn flat coils,
# 10..20 mm radius; no power below k = 0.05, the 0.5 A limit from k = 0.35.
COILS = CoilPair(CoilGeometry(10, 0.010, 0.020), CoilGeometry(10, 0.010, 0.020), pivot_m=0.0)
CHARGER = ChargerModel(
    threshold_k=0.05, full_k=0.35, current_limit_a=0.5, voltage_v=4.2, noise_a=0.002
)
SIDES = {0: "right", 90: "front", 180: "left", 270: "back"}
# Each receiver's battery, as its charger reports the state of charge: a small robot's 2 Ah,
# at 30 % when the transmitter arrives (--charge-until 35% is 0.1 Ah: 12 minutes at 0.5 A).
RECEIVER_BATTERY_AH = 2.0
RECEIVER_BATTERY_START = 0.30


# The coupling is evaluated on a 0.05 mm / 0.05 deg grid and cached (a charger node asks for
# it every status period; the physics takes about a millisecond).
COUPLING_QUANTUM = 5e-5


@lru_cache(maxsize=65536)
def _coupling_cached(lateral_q: int, gap_q: int, yaw_q: int) -> float:
    q = COUPLING_QUANTUM
    return COILS.coupling(lateral_q * q, gap_q * q, math.radians(yaw_q * q * 1000))


def coupling_at(lateral_m: float, gap_m: float, yaw_rad: float) -> float:
    """The coil pair's coupling factor (cached on a fine grid)."""
    q = COUPLING_QUANTUM
    return _coupling_cached(
        round(lateral_m / q), round(gap_m / q), round(math.degrees(yaw_rad) / (q * 1000))
    )


@dataclass(frozen=True)
class ReceiverSpec:
    """A receiver type of the world: its renderer model's seed and variant, and its coil side."""

    name: str
    seed: int
    coil_view_deg: int
    symmetric: bool = False
    twin_of: str | None = None  # repainted copy of that robot, the same seen from the right
    in_bank: bool = True


RECEIVERS = (
    ReceiverSpec("R1", 11, 90),
    ReceiverSpec("R2", 12, 270, twin_of="R1"),
    ReceiverSpec("R3", 13, 180, symmetric=True),
    ReceiverSpec("R4", 14, 0),
    ReceiverSpec("X1", 33, 90, in_bank=False),
)


def receiver_spec(name: str) -> ReceiverSpec:
    """The receiver type called ``name``; KeyError lists the known ones."""
    for spec in RECEIVERS:
        if spec.name == name:
            return spec
    raise KeyError(f"no receiver {name!r}; the world has {', '.join(s.name for s in RECEIVERS)}")


@dataclass(frozen=True)
class Receiver:
    """A receiver's model (with its marker) and where its coil is, in its own frame."""

    spec: ReceiverSpec
    model: RobotModel  # with the marker
    bare: RobotModel  # the same without the marker (a covered marker)
    robot_T_marker: np.ndarray
    coil_xy_m: tuple[float, float]

    @property
    def coil_normal(self) -> tuple[float, float]:
        a = math.radians(self.spec.coil_view_deg)
        return math.sin(a), -math.cos(a)


@lru_cache(maxsize=16)
def build_receiver(name: str) -> Receiver:
    """The receiver ``name`` with its marker centred on its coil side (cached: models are big)."""
    spec = receiver_spec(name)
    if spec.twin_of is not None:
        base = RobotModel.procedural(spec.twin_of, receiver_spec(spec.twin_of).seed)
        bare = twin_robot(base, spec.name, spec.seed)
    else:
        bare = RobotModel.procedural(spec.name, spec.seed, symmetric=spec.symmetric)
    side = SIDES[spec.coil_view_deg]
    robot_T_marker = bare.board_pose(MARKER, side)
    centre_marker = np.append(MARKER.object_points_m.mean(axis=0), 1.0)
    centre = robot_T_marker @ centre_marker
    model = bare.with_marker(MARKER, robot_T_marker)
    return Receiver(spec, model, bare, robot_T_marker, (float(centre[0]), float(centre[1])))


def dock_pose(receiver: Receiver, standoff_m: float = 0.0) -> Pose2D:
    """The transmitter's docking pose in the receiver frame: coils face to face, COIL_GAP_M apart."""
    nx, ny = receiver.coil_normal
    d = TX_COIL_X_M + COIL_GAP_M + standoff_m
    x, y = receiver.coil_xy_m
    return Pose2D(x + d * nx, y + d * ny, math.atan2(-ny, -nx))


@dataclass(frozen=True)
class CoilMisalignment:
    """The true offset of the transmitter coil from the receiver coil (m, rad)."""

    lateral_m: float
    yaw_rad: float
    gap_m: float

    def to_json(self) -> dict[str, float]:
        return {
            "lateral_mm": self.lateral_m * 1000,
            "yaw_deg": math.degrees(self.yaw_rad),
            "gap_mm": self.gap_m * 1000,
        }


@dataclass(frozen=True)
class Faults:
    """What can go wrong in the world (the fault tests)."""

    marker_covered: bool = False
    dead_charger: bool = False
    push_after_align_m: float = 0.0  # the receiver slides sideways when the charger first starts
    camera_dead: bool = False


@dataclass
class DockingWorld:
    """One receiver, the transmitter and a charger on a floor; everything seeded.

    receiver_pose: the receiver in the world. start: the transmitter's start pose (its odometry
    starts at zero there: the odom frame is the start pose).
    """

    receiver: Receiver
    receiver_pose: Pose2D
    start: Pose2D
    seed: int = 0
    faults: Faults = Faults()
    camera_model: CameraModel = CAMERA
    mount: CameraMount = MOUNT
    # The base's systematic odometry error (true / commanded), for the calibration tests.
    turn_scale: float = 1.0
    distance_scale: float = 1.0
    bend_rad_per_m: float = 0.0  # unequal wheels: the heading a straight metre adds
    # The image as a real camera gives it: sensor noise (grey levels), light (gain, offset),
    # and the share of the marker's corner columns something covers (sim.world.errors).
    noise_sigma: float = NOISE_SIGMA
    gain: float = 1.0
    offset: float = 0.0
    marker_hidden: float = 0.0
    # Hardware in the loop: the base is another simulator (the Create 2's on a pty), whose
    # pose this gives (in the odom frame), and time is the host's (ns); None: the world's own.
    pose_source: Callable[[], Pose2D] | None = None
    clock: Callable[[], int] | None = None
    t_ns: int = 0
    charging: bool = False
    stops: int = 0
    battery: ReceiverBattery = field(
        default_factory=lambda: ReceiverBattery(RECEIVER_BATTERY_AH, RECEIVER_BATTERY_START)
    )
    _base: SimBase = field(init=False, repr=False)
    _frames: int = field(default=0, init=False)
    _rng: np.random.Generator = field(init=False, repr=False)
    _pushed: bool = field(default=False, init=False)
    # The true path for pictures: (t_ns, "start" | "move" | "look", transmitter pose).
    history: list[tuple[int, str, Pose2D]] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        self._base = SimBase(
            pose=Pose2D(),
            seed=self.seed,
            turn_scale=self.turn_scale,
            distance_scale=self.distance_scale,
            bend_rad_per_m=self.bend_rad_per_m,
        )
        self._rng = np.random.default_rng([self.seed, 1])
        self.history.append((0, "start", self.start))

    # -- truth -------------------------------------------------------------------------------
    @property
    def transmitter_pose(self) -> Pose2D:
        """The transmitter's true pose in the world."""
        local = self.pose_source() if self.pose_source is not None else self._base.pose
        return self.start.compose(local)

    def coil_misalignment(self) -> CoilMisalignment:
        """The true transmitter-coil offset in the receiver coil's frame."""
        tx = self.transmitter_pose.compose(Pose2D(TX_COIL_X_M, 0.0, 0.0))
        nx, ny = self.receiver.coil_normal
        cx, cy = self.receiver.coil_xy_m
        rx = self.receiver_pose.compose(Pose2D(cx, cy, math.atan2(ny, nx)))
        rel = tx.relative_to(rx)  # x along the coil's outward normal, y along its face
        return CoilMisalignment(rel.y_m, wrap_angle(rel.theta_rad - math.pi), rel.x_m)

    def charging_current_a(self) -> float:
        """The receiver current the charger delivers now (0 when off)."""
        if not self.charging or self.faults.dead_charger:
            return 0.0
        current, _, _ = CHARGER.current_a(self.coupling(), True, float(self._rng.standard_normal()))
        return current

    def coupling(self) -> float:
        """The coils' coupling factor at their true misalignment (0 when far apart)."""
        m = self.coil_misalignment()
        if m.gap_m <= 0.0 or m.gap_m > 0.1 or abs(m.lateral_m) > 0.1:
            return 0.0  # coils touching through each other, or far apart: no coupling
        return coupling_at(m.lateral_m, m.gap_m, m.yaw_rad)

    def truth_text(self) -> str:
        """The truth for a trace: where the camera really stands, and the coils' offset."""
        camera = self.transmitter_pose.compose(Pose2D(self.mount.x_m, self.mount.y_m, 0.0))
        from tropha_cli.geometry.orbit import view_angle_of

        view = math.degrees(view_angle_of(self.receiver_pose, (camera.x_m, camera.y_m)))
        m = self.coil_misalignment()
        return (
            f"seen from {view:.0f} deg; coils {m.lateral_m * 1000:+.1f} mm, "
            f"{math.degrees(m.yaw_rad):+.2f} deg, gap {m.gap_m * 1000:.0f} mm"
        )

    def scene(self) -> Scene:
        """The receiver on the floor, as the camera sees it."""
        model = self.receiver.bare if self.faults.marker_covered else self.receiver.model
        return Scene([(model, self.receiver_pose.to_transform())], background_seed=self.seed % 7)

    # -- the Base protocol -------------------------------------------------------------------
    def turn(self, angle_rad: float) -> None:
        self._base.turn(angle_rad)
        self.t_ns += int(abs(angle_rad) / TURN_RATE_RAD_S * 1e9)
        self.history.append((self.t_ns, "move", self.transmitter_pose))

    def drive(self, distance_m: float) -> None:
        self._base.drive(distance_m)
        self.t_ns += int(abs(distance_m) / DRIVE_SPEED_M_S * 1e9)
        self.history.append((self.t_ns, "move", self.transmitter_pose))

    def stop(self) -> None:
        """Wheels stop (a simulated move is complete when it returns); counted for the tests."""
        self.stops += 1

    def odometry(self) -> Pose2D:
        return self._base.odometry

    # -- the CameraSource protocol -------------------------------------------------------------
    def read(self) -> Frame:
        """Render what the camera sees now."""
        if self.faults.camera_dead:
            raise CameraError("the simulated camera gives no frames (fault: camera_dead)")
        world_T_camera = compose(self.transmitter_pose.to_transform(), self.mount.robot_T_camera())
        self._frames += 1
        image, truth = render(
            self.scene(),
            self.camera_model,
            world_T_camera,
            blur_px=BLUR_PX,
            noise_sigma=self.noise_sigma,
            seed=self.seed * 1000 + self._frames,
        )
        if self.gain != 1.0 or self.offset != 0.0:
            image = np.clip(image * self.gain + self.offset, 0, 255).astype(np.uint8)
        if self.marker_hidden > 0 and truth.markers:
            image = _cover(image, truth.markers[0], self.marker_hidden)
        self.t_ns += 100_000_000  # exposure and transfer: 0.1 s
        t_ns = self.clock() if self.clock is not None else self.t_ns
        self.history.append((t_ns, "look", self.transmitter_pose))
        return Frame(image, t_ns)

    # -- the charger switch --------------------------------------------------------------------
    def enable(self) -> None:
        if self.faults.push_after_align_m and not self._pushed:
            # Someone bumps the receiver as the charger starts: it slides along its coil face.
            self._pushed = True
            nx, ny = self.receiver.coil_normal
            shift = Pose2D(
                -ny * self.faults.push_after_align_m, nx * self.faults.push_after_align_m
            )
            self.receiver_pose = self.receiver_pose.compose(shift)
        self.charging = True

    def disable(self) -> None:
        self.charging = False

    def charger_reading(self) -> tuple[float, float | None]:
        return self.charging_current_a(), self.battery.share

    # -- the clock -----------------------------------------------------------------------------
    def now_ns(self) -> int:
        return self.t_ns

    def sleep(self, seconds: float) -> None:
        self.t_ns += int(seconds * 1e9)
        if self.charging and not self.faults.dead_charger:
            # The battery takes the current without its noise: the noise is the reading's, and
            # drawing it here would shift every later reading of the seeded stream.
            current, _, _ = CHARGER.current_a(self.coupling(), True, 0.0)
            self.battery.charge(current, seconds)


def _cover(image: np.ndarray, marker: Any, share: float) -> np.ndarray:
    """``image`` with the first ``share`` of the chessboard's corner columns painted over, a grey
    patch reaching half a square beyond them (a cable or a sticker across the board)."""
    import cv2

    cols, rows = marker.marker.pattern_size
    grid = np.asarray(marker.corners_px, dtype=np.float64).reshape(rows, cols, 2)
    last = max(1, round(share * cols)) - 1  # the last covered column
    along = grid[0, 1] - grid[0, 0]  # one square along a row, in pixels
    down = grid[1, 0] - grid[0, 0]  # one square down a column
    reach = 0.6  # past the covered corners by most of a square: no half-seen corner is left
    patch = np.array([
        grid[0, 0] - reach * (along + down),
        grid[0, last] + reach * (along - down),
        grid[-1, last] + reach * (along + down),
        grid[-1, 0] - reach * (along - down),
    ])  # fmt: skip
    out = image.copy()
    cv2.fillConvexPoly(out, np.round(patch).astype(np.int32), (90, 90, 90))
    return out


def random_trial(
    rng: np.random.Generator,
    names: tuple[str, ...],
    start_distance_m: tuple[float, float] = (0.5, 1.5),
    start_view_deg: float | None = None,
) -> tuple[str, Pose2D, Pose2D]:
    """A random receiver type and pose, and a start facing it from 0.5-1.5 m at any bearing.

    start_view_deg: start from this viewpoint of the receiver instead of a random bearing.
    Returns (receiver name, receiver pose, transmitter start pose), world frame.
    """
    name = names[int(rng.integers(0, len(names)))]
    receiver_pose = Pose2D(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
    distance = float(rng.uniform(*start_distance_m))
    bearing = float(rng.uniform(-math.pi, math.pi))
    if start_view_deg is not None:
        # Viewpoint a stands at (sin a, -cos a) in the receiver's frame (the bank's convention).
        bearing = receiver_pose.theta_rad + math.radians(start_view_deg) - math.pi / 2
    x, y = distance * math.cos(bearing), distance * math.sin(bearing)
    return name, receiver_pose, Pose2D(x, y, math.atan2(-y, -x))
