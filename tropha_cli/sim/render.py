"""A deterministic pinhole renderer of textured robots, with lens distortion, blur and noise.

Pure computation (no files, no clock). Painter's algorithm over textured convex faces: each face
is clipped against the near plane, projected with the undistorted pinhole model and filled with
its texture through the plane's homography (``cv2.warpPerspective`` into the face's bounding
box, texture mip level matched to the scale). Lambert shading per face from its normal. The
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
from dataclasses import dataclass

import cv2
import numpy as np

from tropha_cli.sim import textures
from tropha_cli.sim.robots import RobotModel
from tropha_cli.sim.scene import Face, Marker, Scene, check_pose, pose_matrix
from tropha_cli.sim.textures import Texture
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
MIP_BIAS = 0.5
# The floor is a square of this half side around the world origin (the horizon beyond it).
FLOOR_HALF_M = 15.0
# undistortPoints runs a fixed 5 iterations by default (see its docs); iterate to convergence
# so that the distortion map inverts projectPoints to far below the 0.1 px the tests demand.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)
# The undistorted canvas may extend at most this many image sizes beyond each image border
# (strong barrel distortion pulls far-out pixels into the corners).
MAX_CANVAS_MARGIN = 1.0
# Bank viewpoint convention (DESIGN.md): camera height and aim point on the robot.
VIEW_HEIGHT_M = 0.25
VIEW_TARGET_HEIGHT_M = 0.15
VIEW_DISTANCE_M = 1.2
# Camera views kept with their distortion maps (one per distinct camera model).
_VIEW_CACHE_SIZE = 8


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

    T_camera_robot: one (4, 4) per robot of the scene. labels: (h, w) int16, the index of the
    robot seen at each pixel, -1 for floor and backdrop.
    """

    T_world_camera: np.ndarray
    T_camera_robot: list[np.ndarray]
    markers: list[MarkerTruth]
    labels: np.ndarray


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
    canvas = _backdrop(scene.background_seed, cw, ch).copy()
    ids = np.full((ch, cw), -1, np.int32)
    light = np.asarray(scene.light_dir, np.float64)
    light = light / np.linalg.norm(light)
    k_canvas = view.canvas_matrix

    # Face ids: 0 = floor, then the faces of robot 0, robot 1, ...; id_robot maps id -> robot.
    id_robot = [-1]
    if scene.floor:
        r, t = camera_T_world[:3, :3], camera_T_world[:3, 3]
        floor = _floor_face(scene.background_seed)
        shade = scene.ambient + (1 - scene.ambient) * max(0.0, float(light[2]))
        if float(np.dot(r @ floor.normal, r @ floor.origin_m + t)) < 0:
            verts = floor.vertices_m @ r.T + t
            _draw_face(
                canvas,
                ids,
                0,
                k_canvas,
                r,
                t,
                floor,
                verts,
                np.linalg.inv(floor.st_to_tex),
                0.0,
                shade,
            )

    camera_T_robots: list[np.ndarray] = []
    draw_list: list[tuple[float, int, int]] = []  # (depth, robot, face)
    decals: dict[tuple[int, int], list[int]] = {}
    base_ids: list[int] = []
    for ri, (model, world_T_robot) in enumerate(scene.robots):
        camera_T_robot = camera_T_world @ world_T_robot
        camera_T_robots.append(camera_T_robot)
        base = len(id_robot)
        base_ids.append(base)
        id_robot.extend([ri] * len(model.faces))
        g = model.geometry
        r, t = camera_T_robot[:3, :3], camera_T_robot[:3, 3]
        origins = g.origins @ r.T + t
        facing = np.einsum("ij,ij->i", g.normals @ r.T, origins) < 0
        depth = np.linalg.norm(g.centroids @ r.T + t, axis=1)
        for index in np.flatnonzero(facing).tolist():
            parent = model.faces[index].parent
            if parent is None:
                draw_list.append((float(depth[index]), ri, index))
            else:
                decals.setdefault((ri, parent), []).append(index)

    # Far to near; decals right after the face they are printed on.
    draw_list.sort(key=lambda item: -item[0])
    for _, ri, fi in draw_list:
        _draw_robot_face(
            canvas, ids, scene, ri, fi, base_ids[ri], camera_T_robots[ri], k_canvas, light
        )
        for di in decals.get((ri, fi), ()):
            _draw_robot_face(
                canvas, ids, scene, ri, di, base_ids[ri], camera_T_robots[ri], k_canvas, light
            )
    lut = np.asarray([-1, *id_robot], np.int16)  # index with id + 1 (background is -1)
    labels_canvas = lut[ids + 1]
    if view.maps_linear is not None and view.maps_nearest is not None:
        image = cv2.remap(
            canvas, *view.maps_linear, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        labels = cv2.remap(
            labels_canvas,
            *view.maps_nearest,
            cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=-1,
        )
    else:
        image, labels = canvas, labels_canvas

    if blur_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), sigmaX=blur_px, sigmaY=blur_px)
    if noise_sigma > 0:
        rng = np.random.default_rng(seed)
        noisy = image.astype(np.float32)
        noisy += rng.standard_normal(image.shape, dtype=np.float32) * np.float32(noise_sigma)
        image = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)

    markers = _marker_truth(scene, camera, camera_T_robots, base_ids, ids, k_canvas)
    truth = RenderTruth(world_T_camera, camera_T_robots, markers, labels)
    return np.ascontiguousarray(image), truth


def _draw_robot_face(
    canvas: np.ndarray,
    ids: np.ndarray,
    scene: Scene,
    ri: int,
    fi: int,
    base_id: int,
    camera_T_robot: np.ndarray,
    k_canvas: np.ndarray,
    light: np.ndarray,
) -> None:
    """Draw face fi of robot ri, shaded by the scene's light."""
    model, world_T_robot = scene.robots[ri]
    g = model.geometry
    face = model.faces[fi]
    r, t = camera_T_robot[:3, :3], camera_T_robot[:3, 3]
    normal_world = world_T_robot[:3, :3] @ g.normals[fi]
    shade = scene.ambient + (1 - scene.ambient) * max(0.0, float(normal_world @ light))
    verts = g.vertices[g.vertex_start[fi] : g.vertex_start[fi + 1]] @ r.T + t
    _draw_face(
        canvas,
        ids,
        base_id + fi,
        k_canvas,
        r,
        t,
        face,
        verts,
        g.tex_from_st_inv[fi],
        g.texel_area_ratio[fi],
        shade,
    )


def _draw_face(
    canvas: np.ndarray,
    ids: np.ndarray,
    face_id: int,
    k_canvas: np.ndarray,
    r: np.ndarray,
    t: np.ndarray,
    face: Face,
    verts_cam: np.ndarray,
    tex_to_st: np.ndarray,
    texels_per_m2: float,
    shade: float,
) -> None:
    """Fill one face into the canvas and the id buffer (painter's algorithm: overwrite)."""
    clipped = verts_cam
    if verts_cam[:, 2].min() < NEAR_M:
        clipped = _clip_near(verts_cam, NEAR_M)
        if len(clipped) < 3:
            return
    proj = clipped @ k_canvas.T
    pts = proj[:, :2] / proj[:, 2:3]
    ch, cw = ids.shape
    x0 = max(int(math.floor(pts[:, 0].min())) - 1, 0)
    y0 = max(int(math.floor(pts[:, 1].min())) - 1, 0)
    x1 = min(int(math.ceil(pts[:, 0].max())) + 2, cw)
    y1 = min(int(math.ceil(pts[:, 1].max())) + 2, ch)
    if x1 <= x0 or y1 <= y0:
        return
    # Homography of the face plane: (s, t, 1) -> canvas pixels, then texture -> canvas.
    plane = np.column_stack([r @ face.u, r @ face.v, r @ face.origin_m + t])
    h_tex = k_canvas @ plane @ tex_to_st
    level = 0
    if texels_per_m2 > 0 and len(clipped) == len(verts_cam):
        # Mip level: texels per pixel from the areas (the face is planar, so one ratio is fair).
        area_px = _polygon_area(pts)
        area_tex = _polygon_area(face.polygon_st_m) * texels_per_m2
        if area_px > 1e-9:
            level = max(
                0, int(math.floor(0.5 * math.log2(max(area_tex / area_px, 1.0)) + MIP_BIAS))
            )
    image, level = face.texture.level(level)
    scale = float(2**level)
    to_roi = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    m = to_roi @ h_tex @ np.diag([scale, scale, 1.0])
    border = cv2.BORDER_WRAP if face.texture.wrap else cv2.BORDER_REPLICATE
    warped = cv2.warpPerspective(
        image, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=border
    )
    if shade != 1.0:
        warped = cv2.convertScaleAbs(warped, alpha=shade)
    id_roi = ids[y0:y1, x0:x1]
    poly = np.rint((pts - (x0, y0)) * 16).astype(np.int32)
    cv2.fillConvexPoly(id_roi, poly, face_id, lineType=cv2.LINE_8, shift=4)
    mask = id_roi == face_id
    np.copyto(canvas[y0:y1, x0:x1], warped, where=mask[..., None])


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


def _polygon_area(pts: np.ndarray) -> float:
    """Area of a simple polygon (K, 2) (shoelace formula)."""
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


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
