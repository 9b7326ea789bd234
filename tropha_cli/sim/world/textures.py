"""Seeded procedural textures for the renderer: robot panels, floor, backdrop and marker boards.

Pure computation: every generator takes a ``numpy.random.Generator`` (or a seed) and returns a BGR
uint8 image; nothing is read from disk. Pixel coordinates follow OpenCV: the centre of pixel
(col, row) is at (col, row), so pixel ``i`` covers ``[i - 0.5, i + 0.5)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

# Panel texture resolution: at the bank's 1.2 m with a 500 px focal length 1 m spans ~420 px, and
# at the closest docking distance (~0.3 m) ~1700 px; 1000 px/m keeps both sharp without huge images.
PANEL_PX_PER_M = 1000.0
# Marker squares are drawn with this many texels per square (mip levels cover smaller images).
MARKER_PX_PER_SQUARE = 48
# The floor texture tile: this many pixels per side, covering FLOOR_TILE_M metres, repeated.
FLOOR_TILE_PX = 256
FLOOR_TILE_M = 2.0
# Mip levels stop when the shorter side of a level would fall below this many pixels.
MIN_LEVEL_SIDE_PX = 4

_FONTS = (
    cv2.FONT_HERSHEY_SIMPLEX,
    cv2.FONT_HERSHEY_DUPLEX,
    cv2.FONT_HERSHEY_COMPLEX,
    cv2.FONT_HERSHEY_TRIPLEX,
)
_GLYPHS = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789#%&+="


@dataclass(eq=False)
class Texture:
    """A texture image with its mip pyramid, built on first use.

    image: (H, W, 3) uint8 BGR. ``wrap``: the texture tiles (floor) instead of clamping at its edge.
    Level k of the pyramid is ``cv2.pyrDown`` applied k times; pyrDown centres output pixel i on
    input pixel 2i, so a level-0 coordinate c is c / 2**k on level k.
    """

    image: np.ndarray
    wrap: bool = False
    _levels: list[np.ndarray] = field(default_factory=list, init=False, repr=False)

    @property
    def size_px(self) -> tuple[int, int]:
        """(width, height) of level 0 in pixels."""
        return int(self.image.shape[1]), int(self.image.shape[0])

    def level(self, k: int) -> tuple[np.ndarray, int]:
        """The pyramid level closest to k that exists, and its index."""
        if not self._levels:
            self._levels.append(np.ascontiguousarray(self.image))
        while len(self._levels) <= k:
            last = self._levels[-1]
            if min(last.shape[:2]) // 2 < MIN_LEVEL_SIDE_PX:
                break
            border = cv2.BORDER_WRAP if self.wrap else cv2.BORDER_REPLICATE
            # pyrDown does not accept BORDER_WRAP; pad by hand so tiles stay seamless.
            if self.wrap:
                pad = 4
                padded = cv2.copyMakeBorder(last, pad, pad, pad, pad, border)
                down = cv2.pyrDown(padded)[pad // 2 : -pad // 2, pad // 2 : -pad // 2]
            else:
                down = cv2.pyrDown(last, borderType=border)
            self._levels.append(np.ascontiguousarray(down))
        k = min(k, len(self._levels) - 1)
        return self._levels[k], k


def random_colour(rng: np.random.Generator, *, muted: bool = False) -> tuple[int, int, int]:
    """A BGR colour from a random hue; ``muted`` gives low saturation (plain robots, floors)."""
    hue = int(rng.integers(0, 180))
    sat = int(rng.integers(20, 70)) if muted else int(rng.integers(90, 256))
    val = int(rng.integers(110, 230)) if muted else int(rng.integers(60, 256))
    hsv = np.array([[[hue, sat, val]]], dtype=np.uint8)
    b, g, r = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


def _contrast_colour(rng: np.random.Generator, base: tuple[int, int, int]) -> tuple[int, int, int]:
    """A random colour clearly different in brightness from ``base`` (so shapes have edges)."""
    for _ in range(16):
        colour = random_colour(rng)
        if abs(sum(colour) - sum(base)) > 150:
            return colour
    return (20, 20, 20) if sum(base) > 382 else (235, 235, 235)


def _draw_shapes(rng: np.random.Generator, img: np.ndarray, count: int) -> None:
    """Draw ``count`` random corner-rich shapes (boxes, polygons, discs, stripes, glyph rows)."""
    h, w = img.shape[:2]
    b, g, r = (int(c) for c in img[0, 0])
    base = (b, g, r)
    scale = min(h, w)
    for _ in range(count):
        kind = int(rng.integers(0, 6))
        colour = _contrast_colour(rng, base)
        cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
        size = int(rng.integers(max(4, scale // 12), max(6, scale // 3)))
        if kind == 0:
            x1, y1 = cx + int(rng.integers(4, size + 5)), cy + int(rng.integers(4, size + 5))
            cv2.rectangle(img, (cx, cy), (x1, y1), colour, -1)
        elif kind == 1:
            n = int(rng.integers(3, 8))
            angles = np.sort(rng.uniform(0, 2 * np.pi, n))
            radii = rng.uniform(0.4, 1.0, n) * size
            pts = np.stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)], 1)
            cv2.fillPoly(img, [pts.astype(np.int32)], colour)
        elif kind == 2:
            cv2.circle(img, (cx, cy), max(3, size // 2), colour, -1)
            cv2.circle(img, (cx, cy), max(1, size // 5), base, -1)
        elif kind == 3:
            period = int(rng.integers(6, 20))
            width = int(rng.integers(2, max(3, period - 2)))
            x0, length = cx, int(rng.integers(size, 3 * size + 1))
            for k in range(int(rng.integers(3, 9))):
                y = cy + k * period
                cv2.rectangle(img, (x0, y), (x0 + length, y + width), colour, -1)
        elif kind == 4:
            text = "".join(rng.choice(list(_GLYPHS), int(rng.integers(2, 7))))
            font = _FONTS[int(rng.integers(0, len(_FONTS)))]
            font_scale = max(0.4, size / 30.0)
            thickness = int(rng.integers(1, 4)) + int(font_scale)
            cv2.putText(img, text, (cx - size, cy), font, font_scale, colour, thickness, cv2.LINE_8)
        else:
            # A "label": a box with rows of glyph-like bars, the corner texture of printed text.
            bw, bh = size * 2, size
            cv2.rectangle(img, (cx, cy), (cx + bw, cy + bh), colour, -1)
            ink = base
            y = cy + 4
            while y + 6 < cy + bh:
                x = cx + 4
                while x + 6 < cx + bw:
                    glyph_w = int(rng.integers(2, 9))
                    cv2.rectangle(img, (x, y), (x + glyph_w, y + 5), ink, -1)
                    x += glyph_w + int(rng.integers(2, 6))
                y += 10


def panel(
    rng: np.random.Generator,
    width_px: int,
    height_px: int,
    *,
    plain: bool = False,
    base: tuple[int, int, int] | None = None,
    mirror: bool = False,
    density: float = 1.0,
) -> np.ndarray:
    """A robot panel: a base colour with random shapes, or nearly featureless when ``plain``.

    ``mirror``: the right half is the mirror image of the left half (for left/right symmetric
    robots), exactly, pixel for pixel. Returns (height_px, width_px, 3) uint8 BGR.
    """
    width_px, height_px = max(2, int(width_px)), max(2, int(height_px))
    colour = base if base is not None else random_colour(rng, muted=plain)
    draw_w = (width_px + 1) // 2 if mirror else width_px
    img = np.empty((height_px, draw_w, 3), np.uint8)
    img[:] = colour
    if plain:
        # The paper's hard case: plain colour and almost nothing to match; one seam line only.
        seam = _contrast_colour(rng, colour)
        y = int(rng.integers(height_px // 4, max(height_px // 4 + 1, 3 * height_px // 4)))
        shade = tuple(int(0.7 * c + 0.3 * s) for c, s in zip(colour, seam, strict=True))
        cv2.line(img, (0, y), (draw_w, y), shade, max(1, height_px // 60))
    else:
        # About ten shapes per 150 x 150 px (15 x 15 cm): SIFT then finds a few hundred
        # keypoints on a robot at the bank's 1.2 m, like on the objects of the COIL-100 set.
        area_units = (draw_w * height_px) / (150.0 * 150.0)
        _draw_shapes(rng, img, max(4, int(round(density * 10 * area_units**0.8))))
    if mirror:
        right = img[:, : width_px - draw_w][:, ::-1]
        return np.ascontiguousarray(np.concatenate([img, right], axis=1))
    return np.ascontiguousarray(img)


def wheel_strip(width_px: int, height_px: int, tread_px: int) -> np.ndarray:
    """The rolling surface of a tyre: dark rubber with tread bars every ``tread_px`` columns."""
    img = np.full((max(2, height_px), max(2, width_px), 3), 40, np.uint8)
    for x in range(0, width_px, max(2, tread_px)):
        cv2.rectangle(img, (x, 0), (x + max(1, tread_px // 3), height_px), (70, 70, 70), -1)
    return img


def wheel_cap(size_px: int, hub: tuple[int, int, int]) -> np.ndarray:
    """A tyre side seen along the axle: dark ring, coloured hub, bolt circle; rotationally even."""
    size_px = max(8, int(size_px))
    img = np.full((size_px, size_px, 3), 35, np.uint8)
    c = (size_px - 1) / 2.0
    shift = 4
    centre = (int(round(c * 16)), int(round(c * 16)))
    cv2.circle(img, centre, int(size_px * 0.33 * 16), hub, -1, cv2.LINE_AA, shift)
    cv2.circle(img, centre, int(size_px * 0.08 * 16), (30, 30, 30), -1, cv2.LINE_AA, shift)
    return img


def floor_tile(seed: int) -> np.ndarray:
    """A seamless, mild floor tile: grey-beige base with soft low-frequency mottling."""
    rng = np.random.default_rng([seed, 0xF1])
    n = FLOOR_TILE_PX
    # Random low-frequency spectrum -> inverse FFT: periodic by construction, so tiles seamlessly.
    spectrum = np.zeros((n, n), np.complex128)
    k = 6
    spectrum[:k, :k] = rng.normal(size=(k, k)) + 1j * rng.normal(size=(k, k))
    spectrum[0, 0] = 0
    field_ = np.fft.ifft2(spectrum).real
    field_ /= np.abs(field_).max() + 1e-12
    base = np.array(random_colour(rng, muted=True), np.float64) * 0.8 + 30
    img = base[None, None, :] * (1.0 + 0.12 * field_[..., None])
    return np.clip(img, 0, 255).astype(np.uint8)


def backdrop(seed: int, width_px: int, height_px: int) -> np.ndarray:
    """A soft wall behind the scene: a vertical gradient with faint large blotches, few features."""
    rng = np.random.default_rng([seed, 0xBA])
    top = np.array(random_colour(rng, muted=True), np.float64)
    bottom = top * 0.75
    ramp = np.linspace(0.0, 1.0, height_px)[:, None, None]
    img = top * (1 - ramp) + bottom * ramp
    blotches = cv2.resize(
        rng.normal(size=(4, 6)).astype(np.float32),
        (width_px, height_px),
        interpolation=cv2.INTER_CUBIC,
    )
    img = img * (1.0 + 0.06 * blotches[..., None])
    return np.clip(np.broadcast_to(img, (height_px, width_px, 3)), 0, 255).astype(np.uint8)


def chessboard(cols_inner: int, rows_inner: int, square_px: int, margin_px: int) -> np.ndarray:
    """A chessboard of (cols+1) x (rows+1) squares, the top-left square black, white margin.

    Returns ((rows+1)*square_px + 2*margin_px, (cols+1)*square_px + 2*margin_px, 3) uint8.
    """
    nx, ny = cols_inner + 1, rows_inner + 1
    yy, xx = np.mgrid[0:ny, 0:nx]
    cells = np.where((xx + yy) % 2 == 0, 0, 255).astype(np.uint8)
    board = np.kron(cells, np.ones((square_px, square_px), np.uint8))
    m = margin_px
    board = cv2.copyMakeBorder(board, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(board, cv2.COLOR_GRAY2BGR)
