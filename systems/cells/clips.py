"""Compliant-tab (cantilever snap-fit) model of the warehouse clip (thesis Sec. 1.5.3-1.5.4).

The clip (Fig. 1.36c) holds a cable end between two flexible ABS tabs. Each tab is a
cantilever of length L, thickness t and width b, rooted on the clip walls and pointing
inwards and down at the angle theta to the clip base (the design variable of Sec. 1.5.4:
48, 65 or 77.7 deg); guide tabs above centre the cable, a grip hole below seats it. The
gripper's fingertips push the cable down into the clip; the envelope of fingertips and cable
(width w) must open the tab tips, gap g at rest, by Delta = (w - g) / 2 each.

Force, from virtual work (the contact assumed: the envelope's edge on the tab's face near its
tip, the tab deflecting normal to itself as a cantilever):

- tab tip stiffness normal to the tab ``k = 3 E I / L^3``, ``I = b t^3 / 12``; strain energy
  ``U = k w^2 / 2`` for a normal tip deflection w; a horizontal tip force W moves the tip by
  ``W sin^2(theta) / k`` horizontally, so ``k_x = k / sin^2(theta)`` (the tabs' lateral
  stiffness, used for the centring below);
- kinematics: the face (at theta to the base) keeps touching the edge descending by s, so
  it moves along its normal by ``w = s cos(theta)``; the tip opens horizontally by
  ``w sin(theta) = s sin(theta) cos(theta)`` (not ``s tan(90 deg - theta)``, which is a
  wedge sliding horizontally, not a tab bending about its root);
- frictionless push per tab ``dU/ds = k w cos(theta) = k s cos^2(theta)``; with the friction
  mu of the edge sliding down the face the normal load N = k w needs the push
  ``N (cos(theta) + mu sin(theta))``: ``F(s) = k s cos^2(theta) (1 + mu tan(theta))`` per tab
  (``integral F ds = U (1 + mu tan(theta))``: the strain energy plus the friction work);
- the snap comes when the tips have opened by Delta (the envelope's widest line at the
  tips): ``w* = Delta / sin(theta)``, ``s* = Delta / (sin(theta) cos(theta))``, the peak of
  the two tabs ``F = 2 k Delta (cot(theta) + mu)``, then zero; at the seat (the limit tab,
  ``seat_depth`` below the snap) the envelope bottoms out.

Retention (what a pull-up of the still-gripped cable after the snap reads): a seated cable
lifted back against the tips' underside (face at beta = ``retention_angle_deg`` to the pull)
opens them again; the resistance rises to the hold ``2 k_x Delta (mu + tan beta) /
(1 - mu tan beta)`` per clip (:func:`retention_force`, :func:`pull_force`); a yielded tab holds
nothing.

An off-centre envelope (offset e) opens the near tab by Delta + e and the far one by
Delta - e: the peak force is the same (linear in the openings), the near tab's root strain
``eps = 3 t delta / (2 L^2)``, ``delta = (Delta + |e|) / sin(theta)``, is higher.

Outcome of one insertion (a cable end into each of the two clips 55 mm apart), from the
gripper's placement error (lateral e ~ N(0, sigma_e), yaw psi ~ N(0, sigma_psi): clip i sees
``e +- (p/2) psi``) and the scatter of printed ABS (E, yield strain, friction):

- missed: |e_i| beyond the guide tabs' capture -> the cable lands on the guides (failure);
- overload: a tab's peak strain above its yield strain -> it yields and does not retain the
  cable (failure);
- misaligned (a success): the tabs centre the envelope against the lateral stiffness k_g of
  the fingertip-held cable, ``y_i = e_i k_g / (k_g + 2 k_x)``; |y_i| above the grip hole's
  tolerance -> the cable sits off its seat.

The parameters (:class:`AbsMaterial`, :class:`ClipGeometry`, :class:`PlacementError`) are one
set for all angles, stated assumptions (the thesis gives no dimensions of the tab): nothing
is fitted per angle. Tables 1.4-1.5 are :data:`THESIS_FORCE_N` and :data:`THESIS_OUTCOMES`,
for comparison only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

#: Clip angles of Sec. 1.5.4 [deg].
CLIP_ANGLES_DEG: tuple[float, ...] = (48.0, 65.0, 77.7)
#: Table 1.4: insertion force [N] by angle and cable diameter [mm]: (mean, min, max).
THESIS_FORCE_N: dict[float, dict[float, tuple[float, float, float]]] = {
    48.0: {2.0: (36.5, 34.6, 41.2), 4.0: (37.1, 33.8, 40.5)},
    65.0: {2.0: (21.0, 19.5, 22.0), 4.0: (21.2, 19.3, 22.5)},
    77.7: {2.0: (6.3, 5.3, 8.4), 4.0: (6.7, 5.7, 8.0)},
}
#: Table 1.5 (40 tests per clip): (success rate, misalignment rate).
THESIS_OUTCOMES: dict[float, tuple[float, float]] = {
    48.0: (0.20, 0.0), 65.0: (1.00, 0.075), 77.7: (0.80, 0.30)}
THESIS_TESTS = 40


@dataclass(frozen=True)
class AbsMaterial:
    """3D-printed ABS. Nominal values of ABS data sheets; the CoVs are the part-to-part
    scatter of printed parts (assumed)."""

    youngs_modulus: float = 2.0e9  # E [Pa]
    yield_strain: float = 0.025  # permissible short-term strain of ABS snap-fits [-]
    friction: float = 0.35  # mu, ABS fingertips / PVC insulation on ABS [-]
    youngs_cov: float = 0.05
    yield_cov: float = 0.08
    friction_cov: float = 0.10


@dataclass(frozen=True)
class ClipGeometry:
    """One clip. Lengths [m]. Only ``angle_deg`` differs between the three clips."""

    angle_deg: float = 65.0  # theta, tab to base
    tab_length: float = 0.012  # L
    tab_thickness: float = 0.0012  # t
    tab_width: float = 0.008  # b
    tip_gap: float = 0.002  # g, between the tab tips at rest
    guide_capture: float = 0.003  # half-width the guide tabs capture
    seat_depth: float = 0.003  # from the snap to the limit tab
    seat_stiffness: float = 2.0e5  # bottoming on the limit tab [N/m]
    # the tips' underside that a seated cable pulled back up meets (assumed: rounded tips
    # met at 45 deg to the pull); opening the tips over it is the clip's hold
    retention_angle_deg: float = 45.0


@dataclass(frozen=True)
class PlacementError:
    """The gripper's placement error at the clips and the fingertips' envelope."""

    lateral_std: float = 0.5e-3  # sigma_e [m]: arm repeatability + cable in the fingertips
    yaw_std_deg: float = 0.5  # sigma_psi [deg]
    clip_pitch: float = 0.055  # p [m], the two clips of one cable
    finger_envelope: float = 0.005  # w_f [m]: fingertips closed around the cable
    lateral_stiffness: float = 5.0e3  # k_g [N/m] of the fingertip-held cable end
    misalignment_tol: float = 0.25e-3  # off-seat tolerance of the grip hole [m]


def lead_factor(angle_deg: float, friction: float) -> float:
    """(mu + tan alpha) / (1 - mu tan alpha), alpha = 90 deg - ``angle_deg``: Bayer's
    push/deflection force ratio of a ramp at alpha to the push (used for the retention's
    underside face); inf when the ramp self-locks."""
    tan_a = math.tan(math.radians(90.0 - angle_deg))
    den = 1.0 - friction * tan_a
    return math.inf if den <= 0 else (friction + tan_a) / den


def tab_stiffness(geom: ClipGeometry, youngs: float) -> tuple[float, float]:
    """(k, k_x) [N/m]: tip stiffness normal to the tab and horizontal."""
    inertia = geom.tab_width * geom.tab_thickness ** 3 / 12.0
    k = 3.0 * youngs * inertia / geom.tab_length ** 3
    return k, k / math.sin(math.radians(geom.angle_deg)) ** 2


def opening(geom: ClipGeometry, cable_diameter: float, finger_envelope: float) -> float:
    """Delta [m]: how far each tip must open for the envelope max(d, w_f) to pass."""
    return max(0.0, 0.5 * (max(cable_diameter, finger_envelope) - geom.tip_gap))


def tab_strain(geom: ClipGeometry, tip_opening: float) -> float:
    """Root strain of a tab whose tip opened horizontally by ``tip_opening`` [m]."""
    delta = tip_opening / math.sin(math.radians(geom.angle_deg))
    return 3.0 * geom.tab_thickness * delta / (2.0 * geom.tab_length ** 2)


def insertion_force(depth: np.ndarray, geom: ClipGeometry, cable_diameter: float,
                    material: AbsMaterial | None = None, error: PlacementError | None = None,
                    offset: float = 0.0) -> np.ndarray:
    """Push force [N] vs insertion depth s [m] (from first contact), shape of ``depth``.

    Both tabs: ``k (w_near + w_far) (cos(theta) + mu sin(theta))`` with the normal
    deflections w = (horizontal opening) / sin(theta), the openings ``s sin cos +- e``
    clipped to [0, Delta +- e]; zero past the snap s* = Delta / (sin cos), the limit tab
    from s* + seat_depth. ``offset``: the envelope's lateral offset e [m].
    """
    material = material or AbsMaterial()
    error = error or PlacementError()
    s = np.asarray(depth, dtype=float)
    k, _ = tab_stiffness(geom, material.youngs_modulus)
    big = opening(geom, cable_diameter, error.finger_envelope)
    th = math.radians(geom.angle_deg)
    rate = math.sin(th) * math.cos(th)  # horizontal opening per metre of insertion
    snap = big / rate
    e = min(abs(offset), big)
    near = np.clip(s * rate + e, 0.0, big + e)
    far = np.clip(s * rate - e, 0.0, big - e)
    per_normal = math.cos(th) + material.friction * math.sin(th)  # push / normal load
    force = k * (near + far) / math.sin(th) * per_normal
    force = np.where(s < snap, force, 0.0)
    bottom = snap + geom.seat_depth
    return np.where(s >= bottom, geom.seat_stiffness * (s - bottom), force)


def strain_energy(geom: ClipGeometry, cable_diameter: float, youngs: float | None = None,
                  error: PlacementError | None = None) -> float:
    """U [J] of the two tabs of one clip at the snap (centred): ``2 k w*^2 / 2``,
    ``w* = Delta / sin(theta)``."""
    error = error or PlacementError()
    k, _ = tab_stiffness(geom, AbsMaterial().youngs_modulus if youngs is None else youngs)
    w = opening(geom, cable_diameter, error.finger_envelope) / math.sin(
        math.radians(geom.angle_deg))
    return k * w * w


def peak_force(geom: ClipGeometry, cable_diameter: float, material: AbsMaterial | None = None,
               error: PlacementError | None = None) -> float:
    """The insertion force (the peak before the snap) [N]: ``2 k Delta (cot(theta) + mu)``."""
    material = material or AbsMaterial()
    error = error or PlacementError()
    k, _ = tab_stiffness(geom, material.youngs_modulus)
    big = opening(geom, cable_diameter, error.finger_envelope)
    th = math.radians(geom.angle_deg)
    return 2.0 * k * big * (1.0 / math.tan(th) + material.friction)


def snap_depth(geom: ClipGeometry, cable_diameter: float,
               error: PlacementError | None = None) -> float:
    """Depth of the snap (peak force) from first contact [m]: Delta / (sin cos)."""
    error = error or PlacementError()
    big = opening(geom, cable_diameter, error.finger_envelope)
    th = math.radians(geom.angle_deg)
    return big / (math.sin(th) * math.cos(th))


def force_limit(geom: ClipGeometry, cable_diameter: float,
                material: AbsMaterial | None = None, error: PlacementError | None = None,
                ) -> float:
    """The clip's insertion-force limit [N]: the push at which a centred insertion strains
    the tabs to the nominal yield strain (F grows with the strain at fixed geometry)."""
    material = material or AbsMaterial()
    error = error or PlacementError()
    big = opening(geom, cable_diameter, error.finger_envelope)
    nominal = peak_force(geom, cable_diameter, material, error)
    strain = tab_strain(geom, big)
    return nominal * material.yield_strain / strain if strain > 0 else math.inf


def retention_force(geom: ClipGeometry, cable_diameter: float,
                    material: AbsMaterial | None = None, error: PlacementError | None = None,
                    ) -> float:
    """The hold of one intact clip [N]: the pull that opens its two tips back by Delta over
    their underside (face at ``retention_angle_deg`` to the pull; Bayer's ratio as for the
    insertion): ``2 k_x Delta (mu + tan beta) / (1 - mu tan beta)``. A tab that yielded
    (strained past its yield strain on the way in) took a permanent set and holds nothing
    (assumed: the set exceeds the envelope's margin)."""
    material = material or AbsMaterial()
    error = error or PlacementError()
    _, kx = tab_stiffness(geom, material.youngs_modulus)
    big = opening(geom, cable_diameter, error.finger_envelope)
    return 2.0 * kx * big * lead_factor(90.0 - geom.retention_angle_deg, material.friction)


def pull_force(lift: np.ndarray, geom: ClipGeometry, cable_diameter: float,
               material: AbsMaterial | None = None, error: PlacementError | None = None,
               ) -> np.ndarray:
    """Resistance [N] (>= 0) of one intact clip to a seated cable lifted by ``lift`` [m]
    above the snap line: rises linearly as the tips open by ``lift tan(beta)`` to the hold
    :func:`retention_force` at ``Delta / tan(beta)``, then the cable is out (0)."""
    material = material or AbsMaterial()
    error = error or PlacementError()
    z = np.asarray(lift, dtype=float)
    hold = retention_force(geom, cable_diameter, material, error)
    out_at = pull_out_lift(geom, cable_diameter, error)
    rising = hold * np.clip(z, 0.0, None) / out_at if out_at > 0 else np.zeros_like(z)
    return np.where(z < out_at, rising, 0.0)


def pull_out_lift(geom: ClipGeometry, cable_diameter: float,
                  error: PlacementError | None = None) -> float:
    """Lift above the snap line [m] at which a seated cable pops back out of intact tabs."""
    error = error or PlacementError()
    big = opening(geom, cable_diameter, error.finger_envelope)
    return big / math.tan(math.radians(geom.retention_angle_deg))


@dataclass(frozen=True)
class InsertionTrials:
    """Monte Carlo outcome of ``n`` insertions (both ends of a cable) into one clip type."""

    angle_deg: float
    cable_diameter: float
    n: int
    mean_force_N: float
    min_force_N: float
    max_force_N: float
    success_rate: float
    misalignment_rate: float  # successful but off-seat, over all trials (as Table 1.5)
    missed_rate: float
    overload_rate: float
    nominal_strain: float  # centred peak strain / yield strain

    def to_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _scatter(rng: np.random.Generator, mean: float, cov: float, size) -> np.ndarray:
    return mean * np.clip(1.0 + cov * rng.standard_normal(size), 0.2, None)


def simulate_insertions(geom: ClipGeometry, cable_diameter: float, n: int, seed: int,
                        material: AbsMaterial | None = None,
                        error: PlacementError | None = None) -> InsertionTrials:
    """n seeded insertions of one cable (two clips, two tabs each); see the module text."""
    material = material or AbsMaterial()
    error = error or PlacementError()
    rng = np.random.default_rng(seed)
    lateral = error.lateral_std * rng.standard_normal(n)
    yaw = math.radians(error.yaw_std_deg) * rng.standard_normal(n)
    e = lateral[:, None] + np.array([-0.5, 0.5]) * error.clip_pitch * yaw[:, None]  # (n, 2)
    youngs = _scatter(rng, material.youngs_modulus, material.youngs_cov, (n, 2))
    mu = _scatter(rng, material.friction, material.friction_cov, (n, 2))
    yield_strain = _scatter(rng, material.yield_strain, material.yield_cov, (n, 2, 2))
    big = opening(geom, cable_diameter, error.finger_envelope)
    # k, k_x scale with E: vectorised forms of tab_stiffness / peak_force
    k_unit, kx_unit = tab_stiffness(geom, 1.0)
    kx = kx_unit * youngs  # (n, 2) [N/m]
    cot = 1.0 / math.tan(math.radians(geom.angle_deg))
    forces = 2.0 * k_unit * youngs * big * (cot + mu)  # peak_force, vectorised
    residual = e * error.lateral_stiffness / (error.lateral_stiffness + 2.0 * kx)
    missed = np.any(np.abs(e) > geom.guide_capture, axis=1)
    # (n, clip, tab): the near tab opens by Delta + |y|, the far one by Delta - |y|
    y = np.minimum(np.abs(residual), big)
    strain_near = np.stack([tab_strain(geom, 1.0) * (big + y),
                            tab_strain(geom, 1.0) * (big - y)], axis=2)
    overload = np.any(strain_near > yield_strain, axis=(1, 2)) & ~missed
    success = ~missed & ~overload
    off_seat = np.any(np.abs(residual) > error.misalignment_tol, axis=1)
    per_trial = forces.mean(axis=1)
    return InsertionTrials(
        geom.angle_deg, cable_diameter, n, float(per_trial.mean()), float(per_trial.min()),
        float(per_trial.max()), float(success.mean()), float((success & off_seat).mean()),
        float(missed.mean()), float(overload.mean()),
        tab_strain(geom, big) / material.yield_strain)


def clip_table(n: int = 4000, seed: int = 0, material: AbsMaterial | None = None,
               error: PlacementError | None = None, base: ClipGeometry | None = None,
               ) -> list[dict[str, object]]:
    """Tables 1.4-1.5 predicted: per angle and cable diameter (2, 4 mm), our values beside
    the thesis's (the same geometry but the angle, the same seed per row)."""
    base = base or ClipGeometry()
    rows = []
    for angle in CLIP_ANGLES_DEG:
        geom = replace(base, angle_deg=angle)
        for d_mm in (2.0, 4.0):
            trials = simulate_insertions(geom, d_mm * 1e-3, n, seed, material, error)
            mean, lo, hi = THESIS_FORCE_N[angle][d_mm]
            success, misalign = THESIS_OUTCOMES[angle]
            rows.append({
                "angle_deg": angle, "cable_diameter_mm": d_mm, **trials.to_dict(),
                "thesis_mean_force_N": mean, "thesis_min_force_N": lo,
                "thesis_max_force_N": hi, "thesis_success_rate": success,
                "thesis_misalignment_rate": misalign,
                "force_limit_N": force_limit(geom, d_mm * 1e-3, material, error),
            })
    return rows


__all__ = ["CLIP_ANGLES_DEG", "THESIS_FORCE_N", "THESIS_OUTCOMES", "THESIS_TESTS",
           "AbsMaterial", "ClipGeometry", "InsertionTrials", "PlacementError", "clip_table",
           "force_limit", "insertion_force", "lead_factor", "opening", "peak_force",
           "pull_force", "pull_out_lift", "retention_force",
           "simulate_insertions", "snap_depth", "strain_energy", "tab_stiffness", "tab_strain"]
