"""Coil physics: against Maxwell's closed form, an independent Neumann integral, and symmetries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tropha_cli.sim.rig.coils import (
    MU0,
    ChargerModel,
    CoilGeometry,
    CoilPair,
    Loop,
    _basis,
    ellipke,
    maxwell_coaxial,
    mutual_inductance,
)


def neumann(l1: Loop, l2: Loop, n: int = 1500) -> float:
    """Brute-force Neumann double integral mu0/4pi sum dl1.dl2/|r1-r2| (independent check)."""
    phi = np.arange(n) * 2 * math.pi / n

    def sample(loop: Loop) -> tuple[np.ndarray, np.ndarray]:
        u, v, _ = _basis(np.asarray(loop.normal, dtype=float))
        c = np.asarray(loop.center)
        pts = c + loop.radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        tan = loop.radius * (-np.sin(phi)[:, None] * u + np.cos(phi)[:, None] * v)
        return pts, tan

    p1, t1 = sample(l1)
    p2, t2 = sample(l2)
    total = 0.0
    for i in range(0, n, 250):  # blocks keep memory small
        d = np.linalg.norm(p1[i : i + 250, None, :] - p2[None, :, :], axis=2)
        total += float(np.sum((t1[i : i + 250] @ t2.T) / d))
    return MU0 / (4 * math.pi) * total * (2 * math.pi / n) ** 2


def test_elliptic_integrals_match_scipy() -> None:
    special = pytest.importorskip("scipy.special")
    m = np.array([0.0, 1e-8, 1e-3, 0.3, 0.7, 0.99, 1 - 1e-9])
    k, e = ellipke(m)
    np.testing.assert_allclose(k, special.ellipk(m), rtol=1e-13)
    np.testing.assert_allclose(e, special.ellipe(m), rtol=1e-13)


@pytest.mark.parametrize(
    ("a", "b", "d"),
    [(0.02, 0.02, 0.005), (0.02, 0.01, 0.002), (0.01, 0.03, 0.05), (0.02, 0.019, 0.0005)],
)
def test_maxwell_closed_form_against_neumann_and_ours(a: float, b: float, d: float) -> None:
    closed = maxwell_coaxial(a, b, d)
    ours = mutual_inductance([Loop((0, 0, 0), (0, 0, 1), a)], [Loop((0, 0, d), (0, 0, 1), b)])
    assert ours == pytest.approx(closed, rel=1e-6)
    if d / min(a, b) > 0.05:  # the brute-force integral needs the loops apart to converge
        assert neumann(
            Loop((0, 0, 0), (0, 0, 1), a), Loop((0, 0, d), (0, 0, 1), b)
        ) == pytest.approx(closed, rel=1e-6)


def test_off_axis_and_tilted_against_neumann() -> None:
    a = Loop((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.02)
    b = Loop((0.007, 0.002, 0.008), (math.sin(0.4), 0.0, -math.cos(0.4)), 0.015)
    assert mutual_inductance([a], [b]) == pytest.approx(neumann(a, b), rel=1e-6)


def test_reciprocity_and_convergence() -> None:
    a = Loop((0.001, 0.0, 0.0), (0.1, 0.0, 1.0), 0.02)
    b = Loop((0.012, -0.003, 0.006), (math.sin(0.7), 0.2, -math.cos(0.7)), 0.012)
    m_ab = mutual_inductance([a], [b], samples=256)
    assert mutual_inductance([b], [a], samples=256) == pytest.approx(m_ab, rel=1e-9)
    assert mutual_inductance([a], [b]) == pytest.approx(m_ab, rel=1e-9)  # default samples converged


def test_far_field_dipole_limit() -> None:
    a, b, d = 0.01, 0.01, 1.0
    dipole = MU0 * math.pi * a**2 * b**2 / (2 * d**3)
    assert maxwell_coaxial(a, b, d) == pytest.approx(dipole, rel=1e-3)


PAIR = CoilPair(CoilGeometry(6, 0.01, 0.02), CoilGeometry(6, 0.01, 0.02), pivot_m=0.012)


def test_rig_symmetries() -> None:
    gap = 0.006
    for x in (0.003, 0.011):
        assert PAIR.mutual(x, gap, 0.0) == pytest.approx(PAIR.mutual(-x, gap, 0.0), rel=1e-9)
        # mirror image through the y-z plane: (x, theta) -> (-x, -theta)
        assert PAIR.mutual(x, gap, 0.3) == pytest.approx(PAIR.mutual(-x, gap, -0.3), rel=1e-9)
    assert PAIR.mutual(0.0, gap, 0.25) == pytest.approx(PAIR.mutual(0.0, gap, -0.25), rel=1e-9)
    assert PAIR.mutual(0.004, gap, 0.25) != pytest.approx(PAIR.mutual(0.004, gap, -0.25), rel=1e-3)


def test_coupling_falls_with_gap_and_offset_and_stays_below_one() -> None:
    ks = [PAIR.coupling(0.0, g, 0.0) for g in (0.002, 0.005, 0.01, 0.02, 0.05)]
    assert all(a > b for a, b in zip(ks, ks[1:], strict=False))
    assert 0 < ks[-1] < ks[0] < 1
    lateral = [PAIR.coupling(x, 0.005, 0.0) for x in (0.0, 0.005, 0.01, 0.015)]
    assert all(a > b for a, b in zip(lateral, lateral[1:], strict=False))


def test_coil_self_inductance_is_turn_sum_plus_mutuals() -> None:
    one = CoilGeometry(1, 0.02, 0.02)
    two = CoilGeometry(2, 0.015, 0.02)
    l_two = two.self_inductance()
    parts = CoilGeometry(1, 0.015, 0.015).self_inductance() + one.self_inductance()
    assert l_two == pytest.approx(parts + 2 * maxwell_coaxial(0.015, 0.02, 0.0), rel=1e-12)


def test_charger_model_threshold_and_plateau() -> None:
    model = ChargerModel(
        threshold_k=0.1, full_k=0.3, current_limit_a=0.5, voltage_v=4.2, noise_a=0.01
    )
    assert model.current_a(0.09, True) == (0.0, 0.0, 2)
    assert model.current_a(0.5, False) == (0.0, 0.0, 0)
    assert model.current_a(0.3, True)[0] == pytest.approx(0.5)
    assert model.current_a(0.9, True)[0] == pytest.approx(0.5)  # plateau
    mid = model.current_a(0.2, True)[0]
    assert 0 < mid < 0.5 and mid == pytest.approx(0.5 * (0.04 - 0.01) / (0.09 - 0.01))
    assert model.current_a(0.9, True, noise=1.0)[0] == pytest.approx(0.51)
