"""Mutual inductance of circular multi-turn coils with lateral offset, gap and yaw about a pivot.

Pure numpy. Each turn is a circular filament. The mutual inductance of two filaments is the line
integral, around the second loop, of the first loop's vector potential, which has a closed form
in complete elliptic integrals (Maxwell; Jackson, Classical Electrodynamics, 5.37):

    A_phi(rho, z) = mu0 / (pi k) * sqrt(a / rho) * ((1 - k^2/2) K(k) - E(k)),
    k^2 = 4 a rho / ((a + rho)^2 + z^2)

so M is a single smooth periodic integral (Babic et al., IEEE Trans. Magn. 46(9), 2010, take the
same route), evaluated with the trapezoidal rule, which converges exponentially for periodic
integrands. For coaxial loops it reduces exactly to Maxwell's formula
M = mu0 sqrt(a b) ((2/k - k) K - (2/k) E).

Geometry of the rig (SI units, metres and radians): the transmitter coil lies in the z = 0 plane,
its axis is +z. The receiver faces it across the gap: centre (lateral, 0, gap), yawed by theta
about the vertical (y) axis through a pivot ``pivot`` behind its centre, at (lateral, 0, gap + pivot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MU0 = (
    4e-7 * math.pi
)  # vacuum permeability, H/m (the pre-2019 exact value; 2019 SI differs by 1e-10)
SAMPLES = 64  # points around each receiver turn; tests/sim/test_coils.py shows it converged to 1e-9

FloatArray = NDArray[np.float64]


def ellipke(m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Complete elliptic integrals K(m), E(m) of parameter m = k^2 in [0, 1), by the AGM."""
    m = np.asarray(m, dtype=np.float64)
    a = np.ones_like(m)
    b = np.sqrt(1.0 - m)
    c2 = m.copy()
    total = 0.5 * c2  # sum of 2^(n-1) c_n^2, n = 0
    power = 0.5
    for _ in range(40):
        if np.all(np.abs(a - b) <= 1e-16 * a):
            break
        a, b, c = 0.5 * (a + b), np.sqrt(a * b), 0.5 * (a - b)
        power *= 2.0
        total = total + power * c * c
    k = math.pi / (2.0 * a)
    return k, k * (1.0 - total)


def _f(m: FloatArray) -> FloatArray:
    """(1 - m/2) K(m) - E(m), with its series near m = 0 where the difference cancels."""
    k, e = ellipke(m)
    direct = (1.0 - 0.5 * m) * k - e
    # pi/2 (m^2/16 + 3 m^3/64 + 75 m^4/2048): from the power series of K and E (DLMF 19.5.1-2)
    series = 0.5 * math.pi * m * m * (1.0 / 16.0 + m * (3.0 / 64.0 + m * 75.0 / 2048.0))
    return np.where(m < 1e-3, series, direct)


@dataclass(frozen=True)
class Loop:
    """A circular filament: centre (3,) m, unit normal (3,), radius m."""

    center: tuple[float, float, float]
    normal: tuple[float, float, float]
    radius: float


def _basis(normal: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """An orthonormal frame (u, v, n) with n along ``normal``."""
    n = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u), n


def mutual_inductance(source: list[Loop], target: list[Loop], samples: int = SAMPLES) -> float:
    """Mutual inductance in henry between two sets of series-connected filaments."""
    if not source or not target:
        return 0.0
    phi = np.arange(samples) * (2.0 * math.pi / samples)
    cos, sin = np.cos(phi), np.sin(phi)
    pts_list, tan_list = [], []
    for tgt in target:  # all target turns at once: (turns * samples, 3)
        tu, tv, _ = _basis(np.asarray(tgt.normal, dtype=np.float64))
        c = np.asarray(tgt.center, dtype=np.float64)
        pts_list.append(c[None, :] + tgt.radius * (cos[:, None] * tu + sin[:, None] * tv))
        tan_list.append(tgt.radius * (-sin[:, None] * tu + cos[:, None] * tv))
    pts, tan = np.concatenate(pts_list), np.concatenate(tan_list)
    total = 0.0
    for src in source:
        u, v, n = _basis(np.asarray(src.normal, dtype=np.float64))
        frame = np.stack([u, v, n])  # rows: world -> source frame
        p = (pts - np.asarray(src.center, dtype=np.float64)) @ frame.T
        t = tan @ frame.T
        total += _loop_integral(src.radius, p, t) * (2.0 * math.pi / samples)
    return MU0 * total


def _loop_integral(a: float, p: FloatArray, t: FloatArray) -> float:
    """Sum over samples of (A_phi / (mu0 rho)) * (x t_y - y t_x); p, t: (N, 3) in the loop frame."""
    rho = np.maximum(np.hypot(p[:, 0], p[:, 1]), 1e-30)
    d = (a + rho) ** 2 + p[:, 2] ** 2
    m = 4.0 * a * rho / d
    # A_phi / mu0 = sqrt(D) / (2 pi rho) * f(m); divided once more by rho for the cross product
    a_over_rho = np.sqrt(d) / (2.0 * math.pi * rho * rho) * _f(m)
    return float(np.sum(a_over_rho * (p[:, 0] * t[:, 1] - p[:, 1] * t[:, 0])))


def maxwell_coaxial(a: float, b: float, d: float) -> float:
    """Maxwell's closed form for two coaxial loops of radii a, b at axial distance d, in henry."""
    m = 4.0 * a * b / ((a + b) ** 2 + d * d)
    k = math.sqrt(m)
    kk, ee = ellipke(np.array([m]))
    return MU0 * math.sqrt(a * b) * ((2.0 / k - k) * float(kk[0]) - 2.0 / k * float(ee[0]))


def self_inductance_loop(radius: float, wire_radius: float) -> float:
    """Self-inductance of a thin circular loop, high-frequency limit (Rosa / Grover): mu0 R (ln(8R/a) - 2)."""
    return MU0 * radius * (math.log(8.0 * radius / wire_radius) - 2.0)


@dataclass(frozen=True)
class CoilGeometry:
    """A flat spiral (or stacked layers) of circular turns; lengths in metres."""

    turns: int
    inner_radius: float
    outer_radius: float
    layers: int = 1
    layer_pitch: float = 0.0
    wire_radius: float = 0.4e-3

    def radii(self) -> list[float]:
        """Radius of each turn within one layer."""
        if self.turns == 1:
            return [0.5 * (self.inner_radius + self.outer_radius)]
        step = (self.outer_radius - self.inner_radius) / (self.turns - 1)
        return [self.inner_radius + i * step for i in range(self.turns)]

    def loops(self, center: FloatArray, normal: FloatArray, offset_sign: float = 1.0) -> list[Loop]:
        """The turns placed at ``center`` facing ``normal``; layers stack away from the face."""
        n = normal / np.linalg.norm(normal)
        out = []
        for layer in range(self.layers):
            c = center - offset_sign * layer * self.layer_pitch * n
            for r in self.radii():
                out.append(Loop(tuple(c.tolist()), tuple(n.tolist()), r))  # type: ignore[arg-type]
        return out

    def self_inductance(self) -> float:
        """Self-inductance in henry: each turn's own plus the mutual of every pair of turns."""
        loops = self.loops(np.zeros(3), np.array([0.0, 0.0, 1.0]))
        total = sum(self_inductance_loop(lp.radius, self.wire_radius) for lp in loops)
        for i, li in enumerate(loops):
            for lj in loops[i + 1 :]:
                d = math.dist(li.center, lj.center)
                total += (
                    2.0 * maxwell_coaxial(li.radius, lj.radius, d)
                    if d > 0 or li.radius != lj.radius
                    else 0.0
                )
        return total


def receiver_pose(
    lateral_m: float, gap_m: float, yaw_rad: float, pivot_m: float
) -> tuple[FloatArray, FloatArray]:
    """Centre and normal of the receiver coil for the rig's degrees of freedom (module docstring)."""
    pivot = np.array([lateral_m, 0.0, gap_m + pivot_m])
    arm = np.array([0.0, 0.0, -pivot_m])  # from the pivot to the coil centre, before yaw
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    rot_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    center = pivot + rot_y @ arm
    normal = rot_y @ np.array([0.0, 0.0, -1.0])  # faces the transmitter
    return center, normal


@dataclass(frozen=True)
class CoilPair:
    """Transmitter and receiver coils on the rig, with the receiver's yaw pivot."""

    tx: CoilGeometry
    rx: CoilGeometry
    pivot_m: float = 0.0
    samples: int = SAMPLES

    def mutual(self, lateral_m: float, gap_m: float, yaw_rad: float) -> float:
        """Mutual inductance in henry at a rig pose (sign dropped: the receiver rectifies)."""
        tx_loops = self.tx.loops(np.zeros(3), np.array([0.0, 0.0, 1.0]))
        center, normal = receiver_pose(lateral_m, gap_m, yaw_rad, self.pivot_m)
        rx_loops = self.rx.loops(center, normal)
        return abs(mutual_inductance(tx_loops, rx_loops, self.samples))

    def coupling(self, lateral_m: float, gap_m: float, yaw_rad: float) -> float:
        """Coupling factor k = M / sqrt(L_tx L_rx), in 0..1."""
        return self.mutual(lateral_m, gap_m, yaw_rad) / math.sqrt(self._l_tx() * self._l_rx())

    def _l_tx(self) -> float:
        return _cached_self_inductance(self.tx)

    def _l_rx(self) -> float:
        return _cached_self_inductance(self.rx)


_SELF_L: dict[CoilGeometry, float] = {}


def _cached_self_inductance(coil: CoilGeometry) -> float:
    if coil not in _SELF_L:
        _SELF_L[coil] = coil.self_inductance()
    return _SELF_L[coil]


@dataclass(frozen=True)
class ChargerModel:
    """Receiver current against coupling: nothing below a threshold, a plateau at the limit.

    Power transferred at fixed coil quality grows with k^2, so the current rises with k^2 from
    the threshold to ``full_k`` and is then held at the charger's current limit (the plateau).
    """

    threshold_k: float
    full_k: float
    current_limit_a: float
    voltage_v: float
    noise_a: float

    def current_a(self, k: float, enabled: bool, noise: float = 0.0) -> tuple[float, float, int]:
        """(current A, voltage V, state) for coupling k; ``noise`` is a standard-normal draw.

        States as in the DBC: 0 off, 1 charging, 2 no coupling.
        """
        if not enabled:
            return 0.0, 0.0, 0
        if k < self.threshold_k:
            return 0.0, 0.0, 2
        span = self.full_k**2 - self.threshold_k**2
        share = min(1.0, (k * k - self.threshold_k**2) / span) if span > 0 else 1.0
        current = max(0.0, share * self.current_limit_a + self.noise_a * noise)
        return current, self.voltage_v, 1
