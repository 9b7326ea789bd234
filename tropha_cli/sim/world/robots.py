"""Receiver robots built from boxes and cylinders with seeded procedural panels.

Pure computation. Robot frame REP 103: x forward, y left, z up, origin on the floor under the
centre of the body. Every face texture reads unmirrored from outside the robot (see ``Face``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from tropha_cli.sim.world import textures
from tropha_cli.sim.world.scene import Face, Marker, check_pose, pose_matrix, rect_face
from tropha_cli.sim.world.textures import PANEL_PX_PER_M, Texture

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])

# Side quads per cylinder: 16 keeps the silhouette within ~2% of a circle at few faces.
CYLINDER_SEGMENTS = 16
# A decal must lie within this distance of its parent face's plane to be printed on it.
COPLANAR_TOL_M = 1e-4


@dataclass(frozen=True)
class Geometry:
    """A robot's faces stacked into arrays for fast transformation (see ``RobotModel.geometry``)."""

    origins: np.ndarray  # (F, 3)
    u: np.ndarray  # (F, 3)
    v: np.ndarray  # (F, 3)
    normals: np.ndarray  # (F, 3)
    centroids: np.ndarray  # (F, 3)
    vertices: np.ndarray  # (V, 3), the faces' corners one after another
    vertex_start: np.ndarray  # (F + 1,), face f owns vertices[start[f]:start[f + 1]]
    next_vertex: np.ndarray  # (V,), index of the next corner of the same face
    tex_from_st_inv: np.ndarray  # (F, 3, 3), inverse of each face's st_to_tex
    texel_area: np.ndarray  # (F,), the face's area in level-0 texture pixels


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A receiver robot: named faces in the robot frame, and the markers it carries.

    size_m: (length, width, height) of the bounding box. markers: (marker, robot_T_marker) pairs;
    each marker's board is also one of ``faces`` (index in ``marker_faces``).
    """

    name: str
    faces: tuple[Face, ...]
    size_m: tuple[float, float, float]
    symmetric: bool = False
    plain: bool = False
    markers: tuple[tuple[Marker, np.ndarray], ...] = ()
    marker_faces: tuple[int, ...] = ()
    seed: int = 0
    parts: tuple[str, ...] = field(default=(), compare=False)
    # Clear area of each body side for a board: side -> (face index, clear height from the top, m).
    sides: dict[str, tuple[int, float]] = field(default_factory=dict, compare=False)

    @classmethod
    def procedural(
        cls, name: str, seed: int, *, symmetric: bool = False, plain: bool = False
    ) -> RobotModel:
        """A seeded robot of boxes and cylinders, 0.3-0.55 m long, with textured panels.

        symmetric: the body, its parts and textures are mirror images across the x-z plane (the
        left side is the mirror image of the right side; front and back may differ).
        plain: flat colours with hardly any features (the ambiguity the paper describes).
        """
        return _build(name, seed, symmetric=symmetric, plain=plain)

    def with_marker(self, marker: Marker, robot_T_marker: np.ndarray) -> RobotModel:
        """This robot with ``marker`` mounted at robot_T_marker (4, 4).

        A board lying on one of the robot's faces (coplanar, facing the same way, centre inside)
        is printed on it; otherwise it stands as a free plate.
        """
        pose = check_pose(robot_T_marker, "robot_T_marker")
        board = marker.face.transformed(pose)
        parent = _find_parent(self.faces, board)
        faces = (*self.faces, replace(board, parent=parent))
        return replace(
            self,
            faces=faces,
            markers=(*self.markers, (marker, pose)),
            marker_faces=(*self.marker_faces, len(faces) - 1),
        )

    def board_pose(self, marker: Marker, side: str = "right") -> np.ndarray:
        """robot_T_marker (4, 4) that centres the board on the clear area of a body side.

        side: right (-y), left (+y), front (+x) or back (-x). The board (with its white margin)
        is printed on the side's face, above the wheels; ValueError if it does not fit.
        """
        if side not in self.sides:
            raise ValueError(
                f"robot {self.name!r} has no side {side!r}; choose from {sorted(self.sides)}"
            )
        index, clear_h = self.sides[side]
        face = self.faces[index]
        width_m = float(face.polygon_st_m[:, 0].max())
        board = marker.face.polygon_st_m
        board_w, board_h = np.ptp(board[:, 0]), np.ptp(board[:, 1])
        if board_w > width_m or board_h > clear_h:
            raise ValueError(
                f"a {board_w * 1e3:.0f} x {board_h * 1e3:.0f} mm board does not fit the clear "
                f"{width_m * 1e3:.0f} x {clear_h * 1e3:.0f} mm of the {side} side of robot {self.name!r}"
            )
        # Marker x, y run along the face's u, v (texture columns, rows); z = u x v points inward.
        origin_st = (
            np.array([width_m / 2, clear_h / 2]) - (board.min(axis=0) + board.max(axis=0)) / 2
        )
        rot = np.column_stack([face.u, face.v, np.cross(face.u, face.v)])
        return pose_matrix(rot, face.origin_m + origin_st[0] * face.u + origin_st[1] * face.v)

    @cached_property
    def geometry(self) -> Geometry:
        """The faces as stacked arrays, built once per model."""
        verts = [f.vertices_m for f in self.faces]
        start = np.cumsum([0] + [len(v) for v in verts])
        nxt = np.concatenate(
            [np.roll(np.arange(a, b), -1) for a, b in zip(start[:-1], start[1:], strict=True)]
        )
        inv = np.stack([np.linalg.inv(f.st_to_tex) for f in self.faces])
        texel_area = np.array(
            [
                _polygon_area(f.polygon_st_m) * abs(np.linalg.det(f.st_to_tex[:2, :2]))
                for f in self.faces
            ]
        )
        return Geometry(
            origins=np.stack([f.origin_m for f in self.faces]),
            u=np.stack([f.u for f in self.faces]),
            v=np.stack([f.v for f in self.faces]),
            normals=np.stack([f.normal for f in self.faces]),
            centroids=np.stack([v.mean(axis=0) for v in verts]),
            vertices=np.concatenate(verts),
            vertex_start=start,
            next_vertex=nxt,
            tex_from_st_inv=inv,
            texel_area=texel_area,
        )


def _find_parent(faces: tuple[Face, ...], board: Face) -> int | None:
    """The index of the solid face the board lies on, if any."""
    centre = board.vertices_m.mean(axis=0)
    for i, face in enumerate(faces):
        if face.parent is not None or np.dot(face.normal, board.normal) < 1 - 1e-6:
            continue
        if abs(np.dot(face.normal, centre - face.origin_m)) > COPLANAR_TOL_M:
            continue
        rel = centre - face.origin_m
        st = np.array([np.dot(rel, face.u), np.dot(rel, face.v)])
        if _inside_convex(face.polygon_st_m, st):
            return i
    return None


def _polygon_area(pts: np.ndarray) -> float:
    """Area of a simple polygon (K, 2) (shoelace formula)."""
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _inside_convex(polygon: np.ndarray, point: np.ndarray) -> bool:
    """Whether a point lies inside (or on) a convex polygon given in either winding."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    rel = point - polygon
    cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
    return bool(np.all(cross >= -1e-12) or np.all(cross <= 1e-12))


def _px(length_m: float) -> int:
    """Texture pixels for a length at the panel resolution (even, so mirrored halves are exact)."""
    return max(2, 2 * int(round(length_m * PANEL_PX_PER_M / 2)))


class _Painter:
    """Makes the panel images of one robot from one random stream."""

    def __init__(self, rng: np.random.Generator, *, plain: bool, symmetric: bool) -> None:
        self.rng = rng
        self.plain = plain
        self.symmetric = symmetric
        self.base = textures.random_colour(rng, muted=plain)

    def panel(self, width_m: float, height_m: float, *, self_mirror: bool = False) -> np.ndarray:
        """A panel; mirror-symmetric left/right when the robot is symmetric and ``self_mirror``."""
        return textures.panel(
            self.rng,
            _px(width_m),
            _px(height_m),
            plain=self.plain,
            base=self.base,
            mirror=self.symmetric and self_mirror,
        )


def _box(
    painter: _Painter, x: tuple[float, float], y: tuple[float, float], z: tuple[float, float]
) -> list[Face]:
    """The five faces of a box (no bottom: it rests on something or is never seen from below)."""
    (x0, x1), (y0, y1), (z0, z1) = x, y, z
    length, width, height = x1 - x0, y1 - y0, z1 - z0
    right = painter.panel(length, height)
    # Mirror symmetry across y = 0 maps the right face onto the left one, reversed left to right.
    left = (
        np.ascontiguousarray(right[:, ::-1]) if painter.symmetric else painter.panel(length, height)
    )
    front = painter.panel(width, height, self_mirror=True)
    back = painter.panel(width, height, self_mirror=True)
    top = painter.panel(width, length, self_mirror=True)
    return [
        # Seen from outside, u runs to the viewer's right and v downwards (normal = v x u).
        rect_face(np.array([x0, y0, z1]), X, -Z, length, height, right),
        rect_face(np.array([x1, y1, z1]), -X, -Z, length, height, left),
        rect_face(np.array([x1, y0, z1]), Y, -Z, width, height, front),
        rect_face(np.array([x0, y1, z1]), -Y, -Z, width, height, back),
        # Top seen from above with the front at the bottom: u = +y, v = +x.
        rect_face(np.array([x0, y0, z1]), Y, X, width, length, top),
    ]


def _cylinder(
    centre: np.ndarray,
    axis: np.ndarray,
    ref: np.ndarray,
    radius_m: float,
    length_m: float,
    strip: np.ndarray,
    cap_pos: np.ndarray | None,
    cap_neg: np.ndarray | None,
    segments: int = CYLINDER_SEGMENTS,
) -> list[Face]:
    """A cylinder of ``segments`` side quads plus polygon caps (None: no cap at that end).

    The angle phi runs from ``ref`` towards ``axis x ref``; the strip image wraps once around,
    column 0 at phi = 0, its rows running from the +axis end to the -axis end.
    """
    e0 = ref / np.linalg.norm(ref)
    e1 = np.cross(axis, e0)
    phis = np.linspace(0.0, 2 * math.pi, segments + 1)
    ring = np.cos(phis)[:, None] * e0 + np.sin(phis)[:, None] * e1
    half = length_m / 2
    h_px, w_px = strip.shape[:2]
    seg_px = w_px / segments
    chord = 2 * radius_m * math.sin(math.pi / segments)
    tex = Texture(np.ascontiguousarray(strip))
    faces: list[Face] = []
    for k in range(segments):
        p0 = centre + radius_m * ring[k] + half * axis
        p1 = centre + radius_m * ring[k + 1] + half * axis
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        st_to_tex = np.array(
            [[seg_px / chord, 0.0, k * seg_px - 0.5], [0.0, h_px / length_m, -0.5], [0.0, 0.0, 1.0]]
        )
        polygon = np.array([[0.0, 0.0], [chord, 0.0], [chord, length_m], [0.0, length_m]])
        faces.append(Face(p0, u, -axis, polygon, tex, st_to_tex))
    for sign, image in ((1.0, cap_pos), (-1.0, cap_neg)):
        if image is None:
            continue
        # Outward normal sign*axis = v x u: (v, u) = (e0, e1) at the + end, (e1, e0) at the - end.
        u, v = (e1, e0) if sign > 0 else (e0, e1)
        origin = centre + sign * half * axis
        pts = radius_m * ring[:-1]
        polygon = np.stack([pts @ u, pts @ v], axis=1)
        n_px = image.shape[0]
        scale = n_px / (2 * radius_m)
        c_px = (n_px - 1) / 2
        st_to_tex = np.array([[scale, 0.0, c_px], [0.0, scale, c_px], [0.0, 0.0, 1.0]])
        faces.append(Face(origin, u, v, polygon, Texture(np.ascontiguousarray(image)), st_to_tex))
    return faces


def _build(name: str, seed: int, *, symmetric: bool, plain: bool) -> RobotModel:
    """Draw the robot's dimensions, parts and textures from one seeded stream."""
    # Separate streams for shape and paint: the plain or symmetric variant of a seed keeps the
    # dimensions of the textured one (symmetric only drops the sideways offsets of its parts).
    rng = np.random.default_rng([seed, 0])
    painter = _Painter(np.random.default_rng([seed, 1]), plain=plain, symmetric=symmetric)
    length = float(rng.uniform(0.30, 0.55))
    width = float(rng.uniform(0.22, 0.36))
    wheel_r = float(rng.uniform(0.03, 0.05))
    wheel_w = float(rng.uniform(0.025, 0.04))
    clearance = wheel_r * float(rng.uniform(0.5, 0.9))
    body_h = float(rng.uniform(0.12, 0.22))
    top_z = clearance + body_h
    faces = _box(painter, (-length / 2, length / 2), (-width / 2, width / 2), (clearance, top_z))
    parts = ["body"]

    # Wheels: two (differential drive, centred) or four; same images on both sides, so a
    # symmetric robot stays symmetric (tread and hub are mirror-invariant).
    # Four wheels stand outside the body near its ends; two (differential drive) sit under the
    # body at mid-length, mostly hidden, like a vacuum-cleaning robot's.
    four = bool(rng.integers(0, 2))
    xs = [-(length / 2 - wheel_r - 0.02), length / 2 - wheel_r - 0.02] if four else [0.0]
    strip = textures.wheel_strip(_px(2 * math.pi * wheel_r), _px(wheel_w), max(4, _px(0.012)))
    cap = textures.wheel_cap(_px(2 * wheel_r), textures.random_colour(painter.rng))
    wheel_y = width / 2 + wheel_w / 2 + 0.004 if four else width / 2 - wheel_w / 2 - 0.01
    outer_w = wheel_w + 0.004 if four else 0.0
    for x in xs:
        for y in (-wheel_y, wheel_y):
            caps = (cap, None) if y > 0 else (None, cap)  # outer side only; inner side is hidden
            faces += _cylinder(np.array([x, y, wheel_r]), Y, X, wheel_r, wheel_w, strip, *caps)
            parts.append("wheel")

    # Body faces come first (right, left, front, back, top); outside wheels cover the lower
    # part of the sides they stand on.
    wheel_top = 2 * wheel_r + 0.005 if four else clearance
    side_clear = top_z - max(clearance, wheel_top)
    sides = {
        "right": (0, side_clear),
        "left": (1, side_clear),
        "front": (2, body_h),
        "back": (3, body_h),
    }

    # Superstructure: a deck box, a mast, both, or a flat dome.
    kind = ("deck", "mast", "deck+mast", "dome")[int(rng.integers(0, 4))]
    height = top_z
    if "deck" in kind:
        d_len = length * float(rng.uniform(0.35, 0.7))
        d_wid = width * float(rng.uniform(0.5, 0.9))
        d_h = float(rng.uniform(0.04, 0.10))
        dx = length * float(rng.uniform(-0.15, 0.15))
        dy = 0.0 if symmetric else 1.0  # drawn either way: same stream
        dy *= width * float(rng.uniform(-0.12, 0.12))
        faces += _box(
            painter,
            (dx - d_len / 2, dx + d_len / 2),
            (dy - d_wid / 2, dy + d_wid / 2),
            (top_z, top_z + d_h),
        )
        height = top_z + d_h
        parts.append("deck")
    if "mast" in kind:
        m_r = float(rng.uniform(0.02, 0.045))
        m_h = float(rng.uniform(0.08, 0.2))
        mx = length * float(rng.uniform(-0.3, 0.3))
        my = 0.0 if symmetric else 1.0
        my *= width * float(rng.uniform(-0.25, 0.25))
        m_strip = painter.panel(2 * math.pi * m_r, m_h, self_mirror=True)
        m_cap = painter.panel(2 * m_r, 2 * m_r, self_mirror=True)
        faces += _cylinder(
            np.array([mx, my, top_z + m_h / 2]), Z, X, m_r, m_h, m_strip, m_cap, None
        )
        height = max(height, top_z + m_h)
        parts.append("mast")
    if kind == "dome":
        d_r = min(length, width) * float(rng.uniform(0.3, 0.45))
        d_h = float(rng.uniform(0.03, 0.06))
        d_strip = painter.panel(2 * math.pi * d_r, d_h, self_mirror=True)
        d_cap = painter.panel(2 * d_r, 2 * d_r, self_mirror=True)
        faces += _cylinder(
            np.array([0.0, 0.0, top_z + d_h / 2]), Z, X, d_r, d_h, d_strip, d_cap, None
        )
        height = top_z + d_h
        parts.append("dome")
    return RobotModel(
        name=name,
        faces=tuple(faces),
        size_m=(length, width + 2 * outer_w, height),
        symmetric=symmetric,
        plain=plain,
        seed=seed,
        parts=tuple(parts),
        sides=sides,
    )
