"""A deterministic pinhole renderer of textured robots, with lens distortion, blur and noise.

Pure computation (no files, no clock). Textured convex faces, z-buffered: each face is clipped
against the near plane, projected with the undistorted pinhole model and filled with its texture
through the plane's homography (``cv2.warpPerspective`` into the face's bounding box, texture mip
level matched to the scale) where its inverse depth, linear in the pixel on a plane, beats what
is drawn. Lambert shading per face from its normal. The
undistorted canvas is then distorted with ``cv2.remap`` through a map built once per camera:
for each output pixel, the undistorted pixel it sees (``cv2.undistortPoints`` on the pixel
grid), so truth projected with ``cv2.projectPoints(..., camera_matrix, dist_coeffs)`` lands on
the rendered features. Then Gaussian blur and seeded Gaussian noise.

Frames: ``a_T_b`` maps coordinates in b to a; the camera frame is OpenCV's optical frame
(x right, y down, z forward), the world and robot frames are REP 103 (z up, floor at z = 0).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from tropha_cli.sim.world import textures
from tropha_cli.sim.world.robots import RobotModel
from tropha_cli.sim.world.scene import Face, Marker, Scene, check_pose, pose_matrix
from tropha_cli.sim.world.textures import Texture
from tropha_cli.vision.camera import CameraModel

__all__ = [
    "Marker",
    "MarkerTruth",
    "RenderTruth",
    "RobotModel",
    "Scene",
    "camera_pose_for_view",
    "pose_matrix",
    "render",
    "render_view",
]

# Near clipping plane: nothing closer than 1 cm to the optical centre is drawn.
NEAR_M = 0.01
# The floor is a square of this half side around the world origin (the horizon beyond it).
FLOOR_HALF_M = 15.0
# undistortPoints runs a fixed 5 iterations by default (see its docs); iterate to convergence
# so that the distortion map inverts projectPoints to far below the 0.1 px the tests demand.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)
# The undistorted canvas may extend at most this many image sizes beyond each image border
# (strong barrel distortion pulls far-out pixels into the corners).
MAX_CANVAS_MARGIN = 1.0
# Bank viewpoint convention (docs/design.md, "Frames and conventions"): camera height and aim point on the robot.
VIEW_HEIGHT_M = 0.25
VIEW_TARGET_HEIGHT_M = 0.15
VIEW_DISTANCE_M = 1.2
# Camera views kept with their distortion maps (one per distinct camera model).
_VIEW_CACHE_SIZE = 8
# A decal (a board printed on a face) passes the depth test against its own face although
# rounding may put it a hair behind: its 1/z is scaled up by this (0.01% of the distance).
DECAL_DEPTH_TIE = 1.0001
# Noise: frames take windows of one normal stream at offsets below this (see _noise).
NOISE_POOL_SPAN = 1 << 21
NOISE_POOL_SEED = 0x5EED


@dataclass(frozen=True)
class MarkerTruth:
    """Where one marker is in one rendered image.

    corners_px: (N, 2) float64, ``cv2.projectPoints`` of the marker's object points (with the
    camera's distortion), in the detector's order. corners_visible: (N,) bool, corner in front of
    the camera, inside the image, on the side of the board facing the camera and not hidden by
    another face. visible: all corners visible.
    """

    robot_index: int
    marker_index: int
    marker: Marker
    T_camera_marker: np.ndarray
    corners_px: np.ndarray
    corners_visible: np.ndarray
    visible: bool


@dataclass(frozen=True)
class RenderTruth:
    """The ground truth of one rendered image.

    T_camera_robot: one (4, 4) per robot of the scene. ``labels`` (computed on first use):
    (h, w) int16, the index of the robot seen at each pixel, -1 for floor and backdrop.
    """

    T_world_camera: np.ndarray
    T_camera_robot: list[np.ndarray]
    markers: list[MarkerTruth]
    _face_ids: np.ndarray = field(repr=False)
    _id_robot: np.ndarray = field(repr=False)
    _maps_nearest: tuple[np.ndarray, np.ndarray] | None = field(repr=False)

    @cached_property
    def labels(self) -> np.ndarray:
        """(h, w) int16 robot index per pixel, -1 where no robot is seen."""
        ids = self._face_ids
        if self._maps_nearest is not None:
            ids = cv2.remap(
                ids,
                *self._maps_nearest,
                cv2.INTER_NEAREST,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=-1,
            )
        return self._id_robot[ids.astype(np.intp) + 1]


@dataclass(frozen=True)
class _CameraView:
    """The undistorted canvas of one camera model and its distortion maps (None: no distortion)."""

    canvas_matrix: np.ndarray
    canvas_size: tuple[int, int]
    maps_linear: tuple[np.ndarray, np.ndarray] | None
    maps_nearest: tuple[np.ndarray, np.ndarray] | None


_view_cache: OrderedDict[tuple, _CameraView] = OrderedDict()
_backdrop_cache: OrderedDict[tuple, np.ndarray] = OrderedDict()
_floor_cache: dict[int, Texture] = {}
_noise_pool: np.ndarray | None = None


def camera_pose_for_view(
    angle_deg: float,
    distance_m: float,
    *,
    height_m: float = VIEW_HEIGHT_M,
    target_height_m: float = VIEW_TARGET_HEIGHT_M,
) -> np.ndarray:
    """robot_T_camera (4, 4) of the bank viewpoint ``angle_deg`` at ``distance_m``.

    Angle 0 looks at the robot's right (-y) side; angles grow counter-clockwise seen from above,
    so 90 looks at the front. The camera sits at (d sin a, -d cos a, height_m), its optical axis
    aimed at (0, 0, target_height_m), image rows upright (x right, y down, z forward).
    """
    if not distance_m > 0:
        raise ValueError(f"distance_m must be positive, got {distance_m}")
    a = math.radians(angle_deg)
    centre = np.array([distance_m * math.sin(a), -distance_m * math.cos(a), height_m])
    forward = np.array([0.0, 0.0, target_height_m]) - centre
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("camera_pose_for_view: the camera would look straight up or down")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return pose_matrix(np.stack([right, down, forward], axis=1), centre)


def render_view(
    robot: RobotModel,
    angle_deg: float,
    camera: CameraModel,
    *,
    distance_m: float = VIEW_DISTANCE_M,
    seed: int = 0,
    blur_px: float = 0.0,
    noise_sigma: float = 0.0,
    background_seed: int = 0,
) -> tuple[np.ndarray, RenderTruth]:
    """Render ``robot`` at the world origin from bank viewpoint ``angle_deg`` (see above)."""
    scene = Scene([(robot, np.eye(4))], background_seed=background_seed)
    pose = camera_pose_for_view(angle_deg, distance_m)
    return render(scene, camera, pose, blur_px=blur_px, noise_sigma=noise_sigma, seed=seed)


def render(
    scene: Scene,
    camera: CameraModel,
    T_world_camera: np.ndarray,
    *,
    blur_px: float = 0.0,
    noise_sigma: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, RenderTruth]:
    """Render the scene seen by ``camera`` at T_world_camera (4, 4), optical frame -> world.

    Returns the (h, w, 3) uint8 BGR image and its ground truth. blur_px: Gaussian sigma in
    pixels; noise_sigma: standard deviation of additive Gaussian noise in grey levels; seed
    seeds the noise (the image is otherwise deterministic).
    """
    world_T_camera = check_pose(T_world_camera, "T_world_camera")
    if blur_px < 0 or noise_sigma < 0:
        raise ValueError(f"blur_px and noise_sigma must be >= 0, got {blur_px} and {noise_sigma}")
    view = _camera_view(camera)
    camera_T_world = np.linalg.inv(world_T_camera)
    cw, ch = view.canvas_size
    if scene.backdrop_bgr is not None:
        canvas = np.empty((ch, cw, 3), np.uint8)
        canvas[:] = scene.backdrop_bgr
    else:
        canvas = _backdrop(scene.background_seed, cw, ch).copy()
    buffers = _Buffers(
        canvas,
        # Face id per canvas pixel: -1 backdrop, 0 floor, then robot 0's faces, robot 1's, ...
        np.full((ch, cw), -1, np.int16),
        # Inverse depth 1/z per pixel (0: nothing drawn, infinitely far).
        np.zeros((ch, cw), np.float32),
    )
    ids = buffers.ids
    light = np.asarray(scene.light_dir, np.float64)
    light = light / np.linalg.norm(light)
    k = view.canvas_matrix

    if scene.floor:
        _draw_floor(buffers, k, camera_T_world, scene, light)

    camera_T_robots: list[np.ndarray] = []
    base_ids: list[int] = []
    id_robot = [-1, -1]  # indexed by face id + 1: backdrop, floor, then one entry per face
    for ri, (model, world_T_robot) in enumerate(scene.robots):
        camera_T_robots.append(camera_T_world @ world_T_robot)
        base_ids.append(len(id_robot) - 1)
        id_robot.extend([ri] * len(model.faces))
    if len(id_robot) > np.iinfo(np.int16).max:
        raise ValueError(
            f"too many faces in the scene ({len(id_robot) - 2}); the id buffer is int16"
        )

    frames = [
        _RobotFrame.build(model, camera_T_robots[ri], world_T_robot, k, light, scene.ambient)
        if model.faces
        else None
        for ri, (model, world_T_robot) in enumerate(scene.robots)
    ]
    # Z-buffered; near to far by face centroid, so that hidden faces are mostly skipped before
    # their texture is warped. Decals follow their parent face and win depth ties with it.
    order: list[tuple[float, int, int]] = []
    decals: dict[tuple[int, int], list[int]] = {}
    for ri, (model, _) in enumerate(scene.robots):
        frame = frames[ri]
        if frame is None:
            continue
        for fi in np.flatnonzero(frame.facing).tolist():
            parent = model.faces[fi].parent
            if parent is None:
                order.append((float(frame.depth[fi]), ri, fi))
            else:
                decals.setdefault((ri, parent), []).append(fi)
    order.sort()
    for _, ri, fi in order:
        model, frame = scene.robots[ri][0], frames[ri]
        assert frame is not None  # only robots with faces are in the order
        frame.draw(buffers, model, fi, base_ids[ri] + fi)
        for di in decals.get((ri, fi), ()):
            frame.draw(buffers, model, di, base_ids[ri] + di, decal=True)

    if view.maps_linear is not None:
        image = cv2.remap(
            canvas, *view.maps_linear, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
    else:
        image = canvas
    if blur_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), sigmaX=blur_px, sigmaY=blur_px)
    if noise_sigma > 0:
        noise = _noise(image.shape, seed)
        image = cv2.add(image, cv2.multiply(noise, noise_sigma), dtype=cv2.CV_8U)

    markers = _marker_truth(scene, camera, camera_T_robots, base_ids, ids, k)
    truth = RenderTruth(
        world_T_camera,
        camera_T_robots,
        markers,
        _face_ids=ids,
        _id_robot=np.asarray(id_robot, np.int16),
        _maps_nearest=view.maps_nearest,
    )
    return np.ascontiguousarray(image), truth


@dataclass(frozen=True)
class _RobotFrame:
    """One robot's faces transformed into the camera and projected, for one frame."""

    facing: np.ndarray  # (F,) bool, the face turns its outside to the camera
    depth: np.ndarray  # (F,) distance of the face centroid, m
    verts_cam: np.ndarray  # (V,) vertices in the camera frame
    pts: np.ndarray  # (V, 2) their canvas pixels (meaningless where z < NEAR_M)
    lo: np.ndarray  # (F, 2) per-face minimum pixel
    hi: np.ndarray  # (F, 2) per-face maximum pixel
    needs_clip: np.ndarray  # (F,) bool, some vertex is closer than the near plane
    homographies: np.ndarray  # (F, 3, 3) texture pixels -> canvas pixels
    inv_depth: np.ndarray  # (F, 3) 1/z = a x + b y + c over the face's canvas pixels (x, y)
    area_px: np.ndarray  # (F,) projected area
    shade: np.ndarray  # (F,) Lambert factor
    starts: np.ndarray  # (F + 1,)
    k: np.ndarray

    @classmethod
    def build(
        cls,
        model: RobotModel,
        camera_T_robot: np.ndarray,
        world_T_robot: np.ndarray,
        k: np.ndarray,
        light: np.ndarray,
        ambient: float,
    ) -> _RobotFrame:
        """Transform, cull, project and shade all faces of a robot at once."""
        g = model.geometry
        r, t = camera_T_robot[:3, :3], camera_T_robot[:3, 3]
        origins = g.origins @ r.T + t
        facing = np.einsum("ij,ij->i", g.normals @ r.T, origins) < 0
        depth = np.linalg.norm(g.centroids @ r.T + t, axis=1)
        verts = g.vertices @ r.T + t
        z = verts[:, 2]
        proj = verts @ k.T
        pts = proj[:, :2] / np.where(z > NEAR_M, z, 1.0)[:, None]
        starts = g.vertex_start[:-1]
        lo = np.minimum.reduceat(pts, starts, axis=0)
        hi = np.maximum.reduceat(pts, starts, axis=0)
        needs_clip = np.minimum.reduceat(z, starts) < NEAR_M
        # Plane homographies (s, t, 1) -> canvas, K [R u, R v, R o + t], then texture -> canvas.
        planes = np.stack([g.u @ r.T, g.v @ r.T, origins], axis=2)
        homographies = k @ planes @ g.tex_from_st_inv
        inv_depth = _inverse_depth(g.normals @ r.T, origins, k)
        nxt = pts[g.next_vertex]
        cross = pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1]
        area_px = 0.5 * np.abs(np.add.reduceat(cross, starts))
        normals_world = g.normals @ world_T_robot[:3, :3].T
        shade = ambient + (1 - ambient) * np.clip(normals_world @ light, 0.0, None)
        return cls(
            facing,
            depth,
            verts,
            pts,
            lo,
            hi,
            needs_clip,
            homographies,
            inv_depth,
            area_px,
            shade,
            g.vertex_start,
            k,
        )

    def draw(
        self, buffers: _Buffers, model: RobotModel, fi: int, face_id: int, *, decal: bool = False
    ) -> None:
        """Draw face fi where it is nearer than what is drawn (decals: or as near)."""
        face = model.faces[fi]
        g = model.geometry
        a, b = self.starts[fi], self.starts[fi + 1]
        if self.needs_clip[fi]:
            clipped = _clip_near(self.verts_cam[a:b], NEAR_M)
            if len(clipped) < 3:
                return
            proj = clipped @ self.k.T
            pts = proj[:, :2] / proj[:, 2:3]
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            level = 0
        else:
            pts, lo, hi = self.pts[a:b], self.lo[fi], self.hi[fi]
            level = _mip_level(g.texel_area[fi], float(self.area_px[fi]))
        _fill(
            buffers,
            face_id,
            pts,
            lo,
            hi,
            self.homographies[fi],
            self.inv_depth[fi],
            face.texture,
            level,
            float(self.shade[fi]),
            decal=decal,
        )


@dataclass(frozen=True)
class _Buffers:
    """The undistorted canvas of one frame: colour, face id and inverse depth per pixel."""

    canvas: np.ndarray  # (h, w, 3) uint8
    ids: np.ndarray  # (h, w) int16
    inv_depth: np.ndarray  # (h, w) float32, 1/z in 1/m


def _inverse_depth(normals: np.ndarray, points: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Per plane (n . X = n . p, camera frame), the (a, b, c) with 1/z = a x + b y + c on it.

    normals, points: (F, 3). A pixel (x, y) sees the ray X = z K^-1 (x, y, 1); on the plane,
    1/z = n^T K^-1 (x, y, 1) / (n . p): linear in the pixel, so a face's depth test costs one
    broadcast add per pixel.
    """
    d = np.einsum("ij,ij->i", normals, points)
    d = np.where(np.abs(d) > 1e-12, d, 1e-12)
    return (normals @ np.linalg.inv(k)) / d[:, None]


def _mip_level(texel_area: float, area_px: float) -> int:
    """The pyramid level whose texels are closest to one pixel (log scale)."""
    if area_px <= 1e-9 or texel_area <= area_px:
        return 0
    # 0.5 * log2(area ratio) = log2(texels per pixel); rounding keeps 0.71..1.41 texels per pixel.
    return max(0, int(math.floor(0.5 * math.log2(texel_area / area_px) + 0.5)))


def _fill(
    buffers: _Buffers,
    face_id: int,
    pts: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    tex_to_canvas: np.ndarray,
    inv_depth: np.ndarray,
    texture: Texture,
    level: int,
    shade: float,
    *,
    decal: bool = False,
    subsample: int = 1,
    exact_edges: bool = True,
) -> None:
    """Warp a texture into the polygon ``pts`` (canvas pixels) where it passes the depth test.

    inv_depth: (a, b, c) of the face's 1/z = a x + b y + c. decal: also wins ties (a board
    printed on a face). subsample: warp at 1/subsample resolution and enlarge (smooth textures).
    exact_edges: a pixel belongs to the face if its centre is inside (two faces sharing an edge
    then neither overlap nor leave gaps); otherwise cv2.fillConvexPoly's coverage, which also
    takes pixels the edge only touches (cheaper on huge faces whose edges nothing abuts).
    """
    ids = buffers.ids
    ch, cw = ids.shape
    x0, y0 = max(int(math.floor(lo[0])) - 1, 0), max(int(math.floor(lo[1])) - 1, 0)
    x1, y1 = min(int(math.ceil(hi[0])) + 2, cw), min(int(math.ceil(hi[1])) + 2, ch)
    if x1 <= x0 or y1 <= y0:
        return
    w, h = x1 - x0, y1 - y0
    if exact_edges:
        inside = _inside_polygon(pts - (x0, y0), w, h)
        if inside is None:
            return
    else:
        mask = np.zeros((h, w), np.uint8)
        poly = np.rint((pts - (x0, y0)) * 16).astype(np.int32)
        cv2.fillConvexPoly(mask, poly, 1, lineType=cv2.LINE_8, shift=4)
        inside = mask.view(bool)
    a, b, c = (float(v) for v in inv_depth)
    depth = (a * np.arange(x0, x1, dtype=np.float32))[None, :] + (
        b * np.arange(y0, y1, dtype=np.float32) + np.float32(c)
    )[:, None]
    drawn = buffers.inv_depth[y0:y1, x0:x1]
    nearer = depth * np.float32(DECAL_DEPTH_TIE) >= drawn if decal else depth > drawn
    visible = inside & nearer
    if not visible.any():
        return
    image, level = texture.level(level)
    # Level-k texel c is level-0 texel c * 2**k (pyrDown centres output i on input 2i).
    m = tex_to_canvas.copy()
    m[:, :2] *= float(2**level)
    m[0] -= x0 * m[2]
    m[1] -= y0 * m[2]
    border = cv2.BORDER_WRAP if texture.wrap else cv2.BORDER_REPLICATE
    if subsample > 1:
        # Small pixel j stands for big pixel (j + 0.5) * n - 0.5, as cv2.resize assumes.
        n = subsample
        small = np.array([[1 / n, 0, 0.5 / n - 0.5], [0, 1 / n, 0.5 / n - 0.5], [0, 0, 1]]) @ m
        sw, sh = -(-w // n), -(-h // n)
        warped = cv2.warpPerspective(
            image, small, (sw, sh), flags=cv2.INTER_LINEAR, borderMode=border
        )
        warped = cv2.resize(warped, (sw * n, sh * n), interpolation=cv2.INTER_LINEAR)[:h, :w]
    else:
        warped = cv2.warpPerspective(image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=border)
    if shade != 1.0:
        warped = cv2.convertScaleAbs(warped, alpha=shade)
    np.copyto(drawn, depth, where=visible)
    np.copyto(ids[y0:y1, x0:x1], np.int16(face_id), where=visible)
    cv2.copyTo(warped, visible.view(np.uint8), buffers.canvas[y0:y1, x0:x1])


def _inside_polygon(pts: np.ndarray, w: int, h: int) -> np.ndarray | None:
    """(h, w) bool, pixel centre inside the convex polygon pts (K, 2); None if it has no area."""
    p = pts.astype(np.float32)
    q = p[np.r_[1 : len(p), 0]]
    signed = float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))
    if abs(signed) < 1e-9:
        return None
    # Inside = on the interior side of every edge p -> q: sign * cross(q - p, X - p) >= 0.
    e = (q - p) * np.float32(1.0 if signed > 0 else -1.0)
    rows = e[:, 0, None] * (np.arange(h, dtype=np.float32)[None, :] - p[:, 1, None])  # (K, h)
    cols = e[:, 1, None] * (np.arange(w, dtype=np.float32)[None, :] - p[:, 0, None])  # (K, w)
    return np.all(rows[:, :, None] >= cols[:, None, :], axis=0)


def _draw_floor(
    buffers: _Buffers,
    k: np.ndarray,
    camera_T_world: np.ndarray,
    scene: Scene,
    light: np.ndarray,
) -> None:
    """The floor square, if the camera is above it."""
    r, t = camera_T_world[:3, :3], camera_T_world[:3, 3]
    floor = _floor_face(scene.background_seed)
    if float(np.dot(r @ floor.normal, r @ floor.origin_m + t)) >= 0:
        return
    clipped = _clip_near(floor.vertices_m @ r.T + t, NEAR_M)
    if len(clipped) < 3:
        return
    proj = clipped @ k.T
    pts = proj[:, :2] / proj[:, 2:3]
    plane = np.column_stack([r @ floor.u, r @ floor.v, r @ floor.origin_m + t])
    h = k @ plane @ np.linalg.inv(floor.st_to_tex)
    shade = scene.ambient + (1 - scene.ambient) * max(0.0, float(light[2]))
    # The floor tile is smooth (low frequencies only): half resolution looks the same, 4x cheaper.
    inv_depth = _inverse_depth((r @ floor.normal)[None], (r @ floor.origin_m + t)[None], k)[0]
    _fill(
        buffers,
        0,
        pts,
        pts.min(axis=0),
        pts.max(axis=0),
        h,
        inv_depth,
        floor.texture,
        0,
        shade,
        subsample=2,
        exact_edges=False,
    )


def _noise(shape: tuple[int, ...], seed: int) -> np.ndarray:
    """Standard normal noise of ``shape`` (float32), deterministic for a seed.

    Drawing ~1 M normals costs ~10 ms, a third of the frame budget, so a frame takes a window
    of one fixed normal stream at a seeded offset below NOISE_POOL_SPAN. Pixels within a frame
    are independent; two frames see the stream shifted against each other. The stream is
    prefix-stable, so growing the pool for a larger image leaves earlier windows unchanged.
    """
    global _noise_pool
    size = int(np.prod(shape))
    needed = NOISE_POOL_SPAN + size
    if _noise_pool is None or _noise_pool.size < needed:
        _noise_pool = np.random.default_rng(NOISE_POOL_SEED).standard_normal(
            needed, dtype=np.float32
        )
    offset = int(np.random.default_rng(seed).integers(0, NOISE_POOL_SPAN))
    return _noise_pool[offset : offset + size].reshape(shape)


def _clip_near(verts: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon (K, 3) against the plane z = near."""
    out: list[np.ndarray] = []
    n = len(verts)
    for i in range(n):
        a, b = verts[i], verts[(i + 1) % n]
        a_in, b_in = a[2] >= near, b[2] >= near
        if a_in:
            out.append(a)
        if a_in != b_in:
            out.append(a + (near - a[2]) / (b[2] - a[2]) * (b - a))
    return np.array(out) if out else np.zeros((0, 3))


def _marker_truth(
    scene: Scene,
    camera: CameraModel,
    camera_T_robots: list[np.ndarray],
    base_ids: list[int],
    ids: np.ndarray,
    k_canvas: np.ndarray,
) -> list[MarkerTruth]:
    """Pose, projected corners and visibility of every marker in the scene."""
    w, h = camera.image_size
    ch, cw = ids.shape
    out: list[MarkerTruth] = []
    for ri, (model, _) in enumerate(scene.robots):
        for mi, ((marker, robot_T_marker), fi) in enumerate(
            zip(model.markers, model.marker_faces, strict=True)
        ):
            camera_T_marker = camera_T_robots[ri] @ robot_T_marker
            pts_cam = marker.object_points_m @ camera_T_marker[:3, :3].T + camera_T_marker[:3, 3]
            rvec, _ = cv2.Rodrigues(camera_T_marker[:3, :3])
            corners, _ = cv2.projectPoints(
                marker.object_points_m,
                rvec,
                camera_T_marker[:3, 3],
                camera.camera_matrix,
                camera.dist_coeffs,
            )
            corners = corners.reshape(-1, 2).astype(np.float64)
            in_front = pts_cam[:, 2] > NEAR_M
            inside = (corners[:, 0] > -0.5) & (corners[:, 0] < w - 0.5)
            inside &= (corners[:, 1] > -0.5) & (corners[:, 1] < h - 0.5)
            # Unhidden: the id buffer at the corner's undistorted canvas pixel is the board's.
            z = np.where(in_front, pts_cam[:, 2], 1.0)
            canvas_px = (pts_cam @ k_canvas.T)[:, :2] / z[:, None]
            col = np.clip(np.rint(canvas_px[:, 0]), 0, cw - 1).astype(int)
            row = np.clip(np.rint(canvas_px[:, 1]), 0, ch - 1).astype(int)
            unhidden = ids[row, col] == base_ids[ri] + fi
            visible = in_front & inside & unhidden
            out.append(
                MarkerTruth(ri, mi, marker, camera_T_marker, corners, visible, bool(visible.all()))
            )
    return out


def _camera_view(camera: CameraModel) -> _CameraView:
    """The canvas and distortion maps of a camera model, built once and cached."""
    key = (camera.camera_matrix.tobytes(), camera.dist_coeffs.tobytes(), camera.image_size)
    cached = _view_cache.get(key)
    if cached is not None:
        _view_cache.move_to_end(key)
        return cached
    view = _build_view(camera)
    _view_cache[key] = view
    if len(_view_cache) > _VIEW_CACHE_SIZE:
        _view_cache.popitem(last=False)
    return view


def _build_view(camera: CameraModel) -> _CameraView:
    """Invert the lens distortion on the pixel grid and size the undistorted canvas to cover it."""
    w, h = camera.image_size
    k = camera.camera_matrix
    if not np.any(camera.dist_coeffs):
        return _CameraView(k.copy(), (w, h), None, None)
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    grid = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
    und = cv2.undistortPoints(
        grid, k, camera.dist_coeffs, P=k, criteria=UNDISTORT_CRITERIA
    ).reshape(h, w, 2)
    ux, uy = und[..., 0], und[..., 1]
    finite = np.isfinite(ux) & np.isfinite(uy)
    lim_x, lim_y = MAX_CANVAS_MARGIN * w, MAX_CANVAS_MARGIN * h
    left = max(-lim_x, math.floor(float(ux[finite].min())) - 2)
    top = max(-lim_y, math.floor(float(uy[finite].min())) - 2)
    right = min(w - 1 + lim_x, math.ceil(float(ux[finite].max())) + 2)
    bottom = min(h - 1 + lim_y, math.ceil(float(uy[finite].max())) + 2)
    left, top = min(left, 0), min(top, 0)
    right, bottom = max(right, w - 1), max(bottom, h - 1)
    off_x, off_y = -left, -top
    canvas_k = k.copy()
    canvas_k[0, 2] += off_x
    canvas_k[1, 2] += off_y
    size = (int(right - left + 1), int(bottom - top + 1))
    map_x = np.where(finite, ux + off_x, -1e4).astype(np.float32)
    map_y = np.where(finite, uy + off_y, -1e4).astype(np.float32)
    linear = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=False)
    nearest = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=True)
    return _CameraView(canvas_k, size, (linear[0], linear[1]), (nearest[0], nearest[1]))


def _backdrop(seed: int, width: int, height: int) -> np.ndarray:
    """The backdrop image of a canvas size, cached (read-only; callers copy it)."""
    key = (seed, width, height)
    img = _backdrop_cache.get(key)
    if img is None:
        img = textures.backdrop(seed, width, height)
        img.setflags(write=False)
        _backdrop_cache[key] = img
        if len(_backdrop_cache) > _VIEW_CACHE_SIZE:
            _backdrop_cache.popitem(last=False)
    return img


def _floor_face(seed: int) -> Face:
    """The floor square (z = 0, normal +z) with the seeded tile repeating over it."""
    tex = _floor_cache.get(seed)
    if tex is None:
        tex = Texture(textures.floor_tile(seed), wrap=True)
        _floor_cache[seed] = tex
    scale = textures.FLOOR_TILE_PX / textures.FLOOR_TILE_M
    half = FLOOR_HALF_M
    # Seen from above: u = +x, v = -y, so v x u = +z.
    st_to_tex = np.array([[scale, 0.0, -0.5], [0.0, scale, -0.5], [0.0, 0.0, 1.0]])
    polygon = np.array([[0.0, 0.0], [2 * half, 0.0], [2 * half, 2 * half], [0.0, 2 * half]])
    return Face(
        np.array([-half, half, 0.0]),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, -1.0, 0.0]),
        polygon,
        tex,
        st_to_tex,
    )
