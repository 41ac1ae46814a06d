"""The compliant-tab clip model (thesis Sec. 1.5.3-1.5.4): beam and snap-fit relations, the
force-depth curve, the seeded Monte Carlo, and the predicted trends of Tables 1.4-1.5."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ura.systems.cells.clips import (
    CLIP_ANGLES_DEG,
    AbsMaterial,
    ClipGeometry,
    PlacementError,
    clip_table,
    force_limit,
    insertion_force,
    lead_factor,
    peak_force,
    simulate_insertions,
    snap_depth,
    strain_energy,
    tab_stiffness,
    tab_strain,
)


def test_beam_and_lead_relations():
    geom = ClipGeometry(angle_deg=90.0)
    k, kx = tab_stiffness(geom, 2.0e9)
    inertia = geom.tab_width * geom.tab_thickness ** 3 / 12
    assert k == pytest.approx(3 * 2.0e9 * inertia / geom.tab_length ** 3, rel=1e-12)
    assert kx == pytest.approx(k, rel=1e-12)  # a vertical tab pushed sideways
    _, kx48 = tab_stiffness(replace(geom, angle_deg=48.0), 2.0e9)
    assert kx48 == pytest.approx(k / math.sin(math.radians(48.0)) ** 2, rel=1e-12)
    # no friction: the push / deflection ratio is tan(alpha); self-locking ramps: inf
    assert lead_factor(65.0, 0.0) == pytest.approx(math.tan(math.radians(25.0)), rel=1e-12)
    assert math.isinf(lead_factor(10.0, 0.5))


def test_force_depth_curve_rises_snaps_and_bottoms():
    geom = ClipGeometry(angle_deg=65.0)
    d = 2e-3
    s_snap = snap_depth(geom, d)
    depth = np.linspace(0.0, s_snap + geom.seat_depth + 1e-3, 2001)
    force = insertion_force(depth, geom, d)
    before = depth < s_snap
    assert np.all(np.diff(force[before]) >= -1e-12)  # rising while the tips open
    assert force[before].max() == pytest.approx(peak_force(geom, d), rel=2e-3)  # grid step
    after = (depth > s_snap) & (depth < s_snap + geom.seat_depth)
    assert np.all(force[after] == 0.0)  # snapped through: no contact until the limit tab
    assert force[-1] > 100.0  # bottomed on the limit tab (2e5 N/m over 1 mm)
    # an offset envelope: same peak (the tabs are in parallel), higher strain on one side
    off = insertion_force(depth, geom, d, offset=0.4e-3)
    assert off[before].max() == pytest.approx(force[before].max(), rel=2e-3)
    assert off[1] > force[1]  # the near tab is touched earlier


def test_monte_carlo_is_seeded_and_consistent():
    geom = ClipGeometry(angle_deg=65.0)
    a = simulate_insertions(geom, 2e-3, 500, seed=3)
    b = simulate_insertions(geom, 2e-3, 500, seed=3)
    assert a == b
    for rate in (a.success_rate, a.misalignment_rate, a.missed_rate, a.overload_rate):
        assert 0.0 <= rate <= 1.0
    assert a.success_rate + a.missed_rate + a.overload_rate == pytest.approx(1.0, abs=1e-12)
    assert a.misalignment_rate <= a.success_rate
    # the mean force converges to the nominal peak (E and mu scatter are zero-mean, mu enters
    # non-linearly: 3 % band)
    assert a.mean_force_N == pytest.approx(peak_force(geom, 2e-3), rel=0.03)
    # a coarse placement (4 mm sigma) misses the guides' 3 mm capture often
    coarse = simulate_insertions(geom, 2e-3, 500, 3, error=PlacementError(lateral_std=4e-3))
    assert coarse.missed_rate > 0.4


def test_limit_is_where_the_tab_yields():
    geom = ClipGeometry(angle_deg=48.0)
    material = AbsMaterial()
    limit = force_limit(geom, 2e-3, material)
    nominal = peak_force(geom, 2e-3, material)
    strain = tab_strain(geom, 0.5 * (PlacementError().finger_envelope - geom.tip_gap))
    assert limit / nominal == pytest.approx(material.yield_strain / strain, rel=1e-12)


def test_predicted_trends_of_tables_1_4_and_1_5():
    """What the model predicts (one parameter set, only the angle changes), checked against
    the thesis's orderings: the force falls with the angle; the 48 deg clip fails most
    (its tabs reach the ABS yield strain); misalignment grows with the angle."""
    rows = {r["angle_deg"]: r for r in clip_table(n=2000, seed=0) if r["cable_diameter_mm"] == 2}
    forces = [rows[a]["mean_force_N"] for a in CLIP_ANGLES_DEG]
    assert forces[0] > forces[1] > forces[2]
    success = [rows[a]["success_rate"] for a in CLIP_ANGLES_DEG]
    assert success[0] < 0.2 and success[0] < min(success[1:])
    misalign = [rows[a]["misalignment_rate"] for a in CLIP_ANGLES_DEG]
    assert misalign[0] < misalign[1] < misalign[2]
    # against Table 1.4 (36.5, 21.0, 6.3 N): the virtual-work force is ~0.4x at 48 deg,
    # ~0.5x at 65 deg, ~1.1x at 77.7 deg with the one assumed tab geometry (not fitted);
    # the spread across the angles is flatter than the thesis's
    assert forces[0] < 36.5 and forces[1] < 21.0 and forces[2] == pytest.approx(6.3, rel=0.3)


@pytest.mark.parametrize("angle", CLIP_ANGLES_DEG)
@pytest.mark.parametrize("offset", [0.0, 0.4e-3])
def test_force_is_the_derivative_of_the_strain_energy(angle, offset):
    """Energy balance of the force-depth curve up to the snap (from the first contact of
    either tab): without friction the push's
    work is the tabs' strain energy k (w_near^2 + w_far^2) / 2; with friction it is that
    times (1 + mu tan(theta)) (the friction work). Trapezoid rule on 20 001 points of a
    piecewise-linear integrand: 1e-6 relative."""
    geom = ClipGeometry(angle_deg=angle)
    d = 2e-3
    big = 0.5 * (PlacementError().finger_envelope - geom.tip_gap)
    s_snap = snap_depth(geom, d)
    th = math.radians(angle)
    # from the near tab's first contact: an offset envelope touches it before s = 0
    first = -offset / (math.sin(th) * math.cos(th))
    depth = np.linspace(first, s_snap * (1.0 - 1e-9), 20001)
    k, _ = tab_stiffness(geom, AbsMaterial().youngs_modulus)
    w = (big + offset) / math.sin(th), (big - offset) / math.sin(th)
    energy = 0.5 * k * (w[0] ** 2 + w[1] ** 2)
    if offset == 0.0:
        assert energy == pytest.approx(strain_energy(geom, d), rel=1e-12)
    for mu in (0.0, 0.35):
        f = insertion_force(depth, geom, d, AbsMaterial(friction=mu), offset=offset)
        work = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(depth)))
        assert work == pytest.approx(energy * (1.0 + mu * math.tan(th)), rel=1e-6)
    # the tips opened by Delta at the snap: s* sin cos
    assert s_snap * math.sin(th) * math.cos(th) == pytest.approx(big, rel=1e-12)
