"""What the renderer draws: textured planar faces, marker boards, and a scene of posed robots.

Pure computation. A :class:`Face` is a convex planar polygon with a texture; every solid of the
simulator (boxes, cylinders approximated by quads, marker boards, the floor) is a list of faces.
Frames: ``a_T_b`` maps coordinates in frame b to frame a (docs/design.md, "Frames and conventions").
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import cv2
import numpy as np

from tropha_cli.sim.world import textures
from tropha_cli.sim.world.textures import Texture

if TYPE_CHECKING:
    from tropha_cli.sim.world.robots import RobotModel


def pose_matrix(rotation: np.ndarray, translation_m: np.ndarray) -> np.ndarray:
    """The (4, 4) homogeneous transform with rotation (3, 3) and translation (3,) in metres."""
    r = np.asarray(rotation, dtype=np.float64)
    t = np.asarray(translation_m, dtype=np.float64).reshape(-1)
    if r.shape != (3, 3) or t.shape != (3,):
        raise ValueError(
            f"pose_matrix needs a (3, 3) rotation and (3,) translation, got {r.shape} and {t.shape}"
        )
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = t
    return out


def check_pose(matrix: np.ndarray, name: str) -> np.ndarray:
    """``matrix`` as a (4, 4) float64 array, or ValueError naming the argument."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"{name} must be a (4, 4) homogeneous transform, got shape {m.shape}")
    return m


@dataclass(frozen=True, eq=False)
class Face:
    """A convex planar polygon carrying a texture.

    A point of the face is ``origin_m + s * u + t * v`` for plane coordinates (s, t) in metres;
    ``polygon_st_m`` (K, 2) lists the corners in plane coordinates. ``u`` and ``v`` are orthonormal
    and run along the texture's columns and rows as seen from outside, so the outward normal is
    ``v x u``. ``st_to_tex`` (3, 3) maps (s, t, 1) to texture pixels (OpenCV pixel-centre
    convention). ``parent``: index of the face this one is printed on (a decal: drawn right after
    its parent, never hidden by it); None for solid faces.
    """

    origin_m: np.ndarray
    u: np.ndarray
    v: np.ndarray
    polygon_st_m: np.ndarray
    texture: Texture
    st_to_tex: np.ndarray
    parent: int | None = None

    @property
    def normal(self) -> np.ndarray:
        """The outward unit normal, (3,)."""
        return np.cross(self.v, self.u)

    @property
    def vertices_m(self) -> np.ndarray:
        """The polygon corners in 3-D, (K, 3) metres."""
        st = self.polygon_st_m
        return self.origin_m + st[:, :1] * self.u + st[:, 1:2] * self.v

    def transformed(self, a_T_b: np.ndarray, parent: int | None = None) -> Face:
        """This face (given in frame b) expressed in frame a."""
        r, t = a_T_b[:3, :3], a_T_b[:3, 3]
        return replace(
            self, origin_m=r @ self.origin_m + t, u=r @ self.u, v=r @ self.v, parent=parent
        )


def rect_face(
    origin_m: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    width_m: float,
    height_m: float,
    image: np.ndarray,
) -> Face:
    """A rectangle of width_m along u and height_m along v, the image stretched over it."""
    h_px, w_px = image.shape[:2]
    st_to_tex = np.array(
        [[w_px / width_m, 0.0, -0.5], [0.0, h_px / height_m, -0.5], [0.0, 0.0, 1.0]]
    )
    polygon = np.array([[0.0, 0.0], [width_m, 0.0], [width_m, height_m], [0.0, height_m]])
    return Face(
        np.asarray(origin_m, np.float64),
        np.asarray(u, np.float64),
        np.asarray(v, np.float64),
        polygon,
        Texture(image),
        st_to_tex,
    )


@dataclass(frozen=True, eq=False)
class Marker:
    """A planar fiducial board with its corners in the detector's order.

    Marker frame, chessboard (OpenCV's calibration object-point convention): the board has
    (cols+1) x (rows+1) squares and its top-left square is black. The origin is the inner corner of
    that black corner square, x runs along the cols (the ``cols_inner`` corners of a row), y along
    the rows, z = x cross y points INTO the board (away from a viewer who sees it). With odd x even
    (or even x odd) inner corners, ``cv2.findChessboardCorners(gray, (cols_inner, rows_inner))``
    reports exactly this corner first and then goes row by row, whatever the view (checked in the
    tests), so PnP on ``object_points_m`` gives ``T_camera_marker`` as rendered.

    AprilTag: see :meth:`apriltag` (centre origin, cv2.aruco corner order).

    ChArUco: the frame of OpenCV's ``CharucoBoard`` (origin at the board's outer top-left corner,
    x along squares_x, y along squares_y, z into the board), so that PnP on
    ``board.getChessboardCorners()`` matches; ``object_points_m[i]`` is ChArUco corner id i and the
    first inner corner is at (square_m, square_m, 0).
    """

    kind: str
    pattern_size: tuple[int, int]
    square_m: float
    object_points_m: np.ndarray
    face: Face
    marker_m: float = 0.0
    dictionary: str = ""
    _board: cv2.aruco.CharucoBoard | None = field(default=None, repr=False)
    tag_id: int = -1

    @classmethod
    def chessboard(cls, cols_inner: int, rows_inner: int, square_m: float) -> Marker:
        """A chessboard with cols_inner x rows_inner inner corners, square_m squares, white margin."""
        if cols_inner < 2 or rows_inner < 2:
            raise ValueError(
                f"a chessboard needs >= 2 x 2 inner corners, got {cols_inner} x {rows_inner}"
            )
        if (cols_inner + rows_inner) % 2 == 0:
            # Even x even or odd x odd boards look the same rotated by 180 degrees: the detector
            # may then report either end first (docs/design.md, "Coil alignment").
            raise ValueError(
                f"a {cols_inner} x {rows_inner} board is ambiguous under 180-degree rotation; "
                "use odd x even inner corners (e.g. 7 x 6)"
            )
        if not square_m > 0:
            raise ValueError(f"square_m must be positive, got {square_m}")
        sq_px = textures.MARKER_PX_PER_SQUARE
        # One square of white margin: the detector needs a quiet zone around the outer squares.
        margin_px = sq_px
        image = textures.chessboard(cols_inner, rows_inner, sq_px, margin_px)
        # The first inner corner is the edge between texels margin+sq-1 and margin+sq.
        offset = margin_px + sq_px - 0.5
        face = _board_face(image, sq_px / square_m, offset)
        ys, xs = np.mgrid[0:rows_inner, 0:cols_inner]
        points = np.stack([xs.ravel() * square_m, ys.ravel() * square_m, np.zeros(xs.size)], axis=1)
        return cls(
            "chessboard", (cols_inner, rows_inner), float(square_m), points.astype(np.float64), face
        )

    @classmethod
    def charuco(
        cls,
        squares_x: int,
        squares_y: int,
        square_m: float,
        marker_m: float,
        dictionary: str = "DICT_4X4_50",
    ) -> Marker:
        """A ChArUco board of squares_x x squares_y squares from cv2.aruco, with a white margin."""
        if not 0 < marker_m < square_m:
            raise ValueError(
                f"marker_m {marker_m} must be positive and smaller than square_m {square_m}"
            )
        if not hasattr(cv2.aruco, dictionary):
            raise ValueError(f"unknown ArUco dictionary {dictionary!r}")
        board = cv2.aruco.CharucoBoard(
            (squares_x, squares_y),
            square_m,
            marker_m,
            cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)),
        )
        sq_px = textures.MARKER_PX_PER_SQUARE
        margin_px = sq_px // 2
        size = (squares_x * sq_px + 2 * margin_px, squares_y * sq_px + 2 * margin_px)
        grey = board.generateImage(size, marginSize=margin_px, borderBits=1)
        image = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
        # The board's outer corner is the edge before texel margin_px.
        face = _board_face(image, sq_px / square_m, margin_px - 0.5)
        points = np.asarray(board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        return cls(
            "charuco",
            (squares_x - 1, squares_y - 1),
            float(square_m),
            points,
            face,
            float(marker_m),
            dictionary,
            board,
        )

    @classmethod
    def apriltag(cls, tag_id: int, size_m: float, family: str = "36h11") -> Marker:
        """One AprilTag (cv2.aruco's ``DICT_APRILTAG_<family>``) with a black square of size_m.

        Frame: origin at the tag's centre, x to the right and y down as printed, z into the tag;
        object points are the black square's corners in cv2.aruco's order (top-left, top-right,
        bottom-right, bottom-left), so PnP on a detection gives ``T_camera_marker``.
        """
        name = f"DICT_APRILTAG_{family}"
        if not hasattr(cv2.aruco, name):
            raise ValueError(f"unknown AprilTag family {family!r} (e.g. 36h11, 25h9, 16h5)")
        if not size_m > 0:
            raise ValueError(f"size_m must be positive, got {size_m}")
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        if not 0 <= tag_id < dictionary.bytesList.shape[0]:
            raise ValueError(
                f"tag id {tag_id} is not in {name} (0..{dictionary.bytesList.shape[0] - 1})"
            )
        cells = dictionary.markerSize + 2  # data bits plus the one-bit black border
        cell_px = textures.MARKER_PX_PER_SQUARE // 4
        tag = cv2.aruco.generateImageMarker(dictionary, tag_id, cells * cell_px, borderBits=1)
        # Two cells of white quiet zone, as printed tags have, so the detector sees the border.
        margin = 2 * cell_px
        grey = cv2.copyMakeBorder(
            tag, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255
        )
        px_per_m = cells * cell_px / size_m
        # The tag's centre lies between texels: margin + cells * cell_px / 2 - 0.5.
        face = _board_face(
            cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), px_per_m, margin + cells * cell_px / 2 - 0.5
        )
        h = size_m / 2
        points = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        return cls(
            "apriltag", (2, 2), float(size_m), points, face, float(size_m), name, tag_id=int(tag_id)
        )

    @property
    def board(self) -> cv2.aruco.CharucoBoard | None:
        """The ``cv2.aruco.CharucoBoard`` of a ChArUco marker (None for a chessboard)."""
        return self._board


def _board_face(image: np.ndarray, px_per_m: float, origin_tex_px: float) -> Face:
    """The face of a board image whose marker-frame origin lies at texel ``origin_tex_px``."""
    h_px, w_px = image.shape[:2]
    st_to_tex = np.array(
        [[px_per_m, 0.0, origin_tex_px], [0.0, px_per_m, origin_tex_px], [0.0, 0.0, 1.0]]
    )
    # Texture edges at texel -0.5 and w_px - 0.5, in marker-frame metres.
    s0, s1 = (-0.5 - origin_tex_px) / px_per_m, (w_px - 0.5 - origin_tex_px) / px_per_m
    t0, t1 = (-0.5 - origin_tex_px) / px_per_m, (h_px - 0.5 - origin_tex_px) / px_per_m
    polygon = np.array([[s0, t0], [s1, t0], [s1, t1], [s0, t1]])
    return Face(
        np.zeros(3),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        polygon,
        Texture(image),
        st_to_tex,
    )


# Default light: from above, in front and to the right of the world x axis (towards the light).
DEFAULT_LIGHT_DIR = (0.35, -0.5, 1.0)
# Share of light that reaches faces turned away from the light (walls and floor bounce light).
DEFAULT_AMBIENT = 0.55


@dataclass
class Scene:
    """Robots posed in the world on an optional floor (z = 0), in front of a soft backdrop.

    robots: (model, world_T_robot (4, 4)) pairs. light_dir: direction TOWARDS the light, world
    frame (any length). ambient: 0..1, the brightness of a face that the light does not reach.
    background_seed: seeds the floor tile and the backdrop. backdrop_bgr: a uniform backdrop
    colour instead (e.g. (0, 0, 0) with floor=False for COIL-100-like object images).
    """

    robots: list[tuple[RobotModel, np.ndarray]]
    floor: bool = True
    background_seed: int = 0
    light_dir: tuple[float, float, float] = DEFAULT_LIGHT_DIR
    ambient: float = DEFAULT_AMBIENT
    backdrop_bgr: tuple[int, int, int] | None = None

    def __post_init__(self) -> None:
        self.robots = [
            (model, check_pose(pose, f"pose of robot {i}"))
            for i, (model, pose) in enumerate(self.robots)
        ]
        if not 0.0 <= self.ambient <= 1.0:
            raise ValueError(f"ambient must be within 0..1, got {self.ambient}")
        if not np.linalg.norm(self.light_dir) > 0:
            raise ValueError("light_dir must not be the zero vector")
