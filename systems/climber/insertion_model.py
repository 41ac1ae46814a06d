"""The anchor insertion's current-proxy model and its search coordinates (Sec. 2.6-2.7).

Search coordinates of one leg: ``(y, z)`` [m] = the plug's offset from the leg's nominal target
pose Sigma_target, in the hole frame H of :mod:`structure` (``y`` radial = ``y_H``, ``z`` up);
the search space is +-30 mm radial and +-10 mm vertical ("depth (Z)" in Sec. 2.7.1) on a
0.5 mm grid (:class:`SearchSpace`). ``x`` is the axial insertion (the horizontal actuator).

Insertion model (:class:`InsertionModel`; the thesis gives only its numbers: ~140 mA during a
free insertion, a 150 mA stop threshold, 200 N per axis; the mechanics below are assumed):

* the plug is a cylinder of radius ``r_p`` (9.5 mm; the hole is 21 mm) with a conical tip of
  length ``L_c`` (8 mm) whose flat front has radius ``r_t`` (3 mm). Its axis is at the offset
  ``p = (y, z) - o`` from the true circle centre (``o``: the hole's offset from the nominal
  target). ``c(p)`` is the clearance, the signed distance from ``p`` to the hole boundary
  (:func:`structure.profile_clearance`), plus the leg's lateral compliance (0.5 mm).
* ``c >= r_p``: the plug passes; the current stays at the free-motion level, 140 mA plus a
  slight friction rise inside the hole (3 mA over 25 mm), plus noise (1 mA).
* ``r_t < c < r_p``: the tip enters and the cone touches the rim at
  ``L_c (c - r_t) / (r_p - r_t)`` past the face; from there the force grows with an axial
  stiffness that falls with the engagement (the cone slides on the rim): 300 N/mm at first
  contact down to 30 N/mm just before the plug would pass.
* ``c <= r_t``: the flat front hits the wall face: 300 N/mm at the face.
* the current proxy is ``I = I_free + F / k_F`` with ``k_F = 200 N / 60 mA`` (the 200 N axis
  limit at 200 mA, the critical current). The host samples it every 10 ms while the axis
  advances at 2 mm/s and stops the axis when a sample exceeds 150 mA; the axis still travels
  50 ms (the stop latency), so a stiff contact ends ~9 mA over the threshold (~160 mA) and a
  soft, well-engaged one ~1 mA over: the peak current and the depth reached carry the
  information the search uses. The worst case (300 N/mm) stays well below 200 mA.

The search over these coordinates is :mod:`.insertion` (:class:`~.insertion.AnchorSearch`).
Pure numpy, no Drake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .structure import LEG_FACE, Structure, profile_clearance


class HoleNotFound(RuntimeError):
    """The search used its attempts (or the whole grid) without a successful insertion."""


@dataclass(frozen=True)
class CurrentModel:
    """Horizontal-actuator current proxy during an insertion (see the module docstring).

    Attributes:
        free_current: [mA] nominal current in free motion (~140 mA, Sec. 2.7.1).
        noise: [mA] std of each current sample.
        threshold: [mA] stop threshold (150 mA).
        critical: [mA] critical limit (the 200 N axis force); an attempt past it is discarded.
        force_per_mA: [N/mA] force per mA above the free current.
        friction_slope: [mA/m] current rise per metre of plug inside the hole.
        feed: [m/s] insertion speed.
        sample_dt: [s] current sampling period of the host.
        stop_latency: [s] time from the threshold sample to the axis standing still.
        face_stiffness: [N/m] axial stiffness of a flat contact (leg + wall).
        cone_softening: fraction of the stiffness lost at full cone engagement.
        standoff: [m] plug tip to wall face at the start of the stroke (X = 0).
        depth: [m] target insertion depth past the face, x_d.
        compliance: [m] lateral compliance of the leg (self-centring on the cone).
        plug_radius, tip_radius, chamfer_length: [m] plug geometry.
    """

    free_current: float = 140.0
    noise: float = 1.0
    threshold: float = 150.0
    critical: float = 200.0
    force_per_mA: float = 200.0 / 60.0
    friction_slope: float = 120.0
    feed: float = 0.002
    sample_dt: float = 0.01
    stop_latency: float = 0.05
    face_stiffness: float = 3.0e5
    cone_softening: float = 0.9
    standoff: float = 0.005
    depth: float = 0.025
    compliance: float = 0.0005
    plug_radius: float = 0.0095
    tip_radius: float = 0.003
    chamfer_length: float = 0.008

    def worst_peak(self) -> float:
        """[mA] largest possible peak (flat contact, one sample late, +4 sigma noise)."""
        travel = self.feed * (self.stop_latency + self.sample_dt)
        return (self.threshold + self.face_stiffness * travel / self.force_per_mA
                + 4.0 * self.noise)


@dataclass
class AttemptResult:
    """One insertion attempt.

    Attributes:
        y, z: [m] commanded search coordinates.
        inserted: the plug reached the target depth without passing the threshold.
        peak_current: [mA] largest current sample.
        depth: [m] depth reached past the wall face (0 if it stopped at the face).
        x: (S,) [m] actuator position of each current sample (0 = start of the stroke).
        current: (S,) [mA] current samples.
    """

    y: float
    z: float
    inserted: bool
    peak_current: float
    depth: float
    x: np.ndarray = field(repr=False)
    current: np.ndarray = field(repr=False)


class InsertionTarget(Protocol):
    """Anything that performs an attempt at (y, z) [m] (e.g. :class:`InsertionModel`)."""

    def attempt(self, y: float, z: float) -> AttemptResult: ...


class InsertionModel:
    """Pure-math insertion of a plug into one hole (see the module docstring).

    Args:
        polygon: (P, 2) [m] hole profile in (y_H, z_H), centred on the circle.
        hole_offset: (2,) [m] true circle centre relative to the leg's nominal target.
        model: CurrentModel.
        seed: seed of the current noise (each attempt draws from one stream).
    """

    def __init__(self, polygon: np.ndarray, hole_offset: tuple[float, float] | np.ndarray,
                 model: CurrentModel | None = None, seed: int = 0) -> None:
        self.polygon = np.asarray(polygon, float)
        self.hole_offset = np.asarray(hole_offset, float).reshape(2)
        self.model = model or CurrentModel()
        self._rng = np.random.default_rng(seed)

    def clearance(self, y: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
        """[m] clearance + compliance at plug positions (y, z) (any matching shapes)."""
        y, z = np.broadcast_arrays(np.asarray(y, float), np.asarray(z, float))
        p = np.stack([y.ravel(), z.ravel()], axis=1) - self.hole_offset
        return (profile_clearance(p, self.polygon) + self.model.compliance).reshape(y.shape)

    def fits(self, y: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
        """Where the plug passes (noise-free): clearance >= plug radius."""
        return self.clearance(y, z) >= self.model.plug_radius

    def contact(self, y: float, z: float) -> tuple[float, float]:
        """(x_contact [m] from the stroke start, stiffness [N/m]); x_contact = inf: no contact."""
        m = self.model
        c = float(self.clearance(y, z))
        if c >= m.plug_radius:
            return math.inf, 0.0
        if c > m.tip_radius:
            q = (c - m.tip_radius) / (m.plug_radius - m.tip_radius)
            return m.standoff + m.chamfer_length * q, m.face_stiffness * (1 - m.cone_softening * q)
        return m.standoff, m.face_stiffness

    def attempt(self, y: float, z: float) -> AttemptResult:
        """Advance the plug at (y, z) [m] until the target depth or the current threshold."""
        m = self.model
        x_c, k = self.contact(y, z)
        x_end = m.standoff + m.depth
        dx = m.feed * m.sample_dt
        xs = np.arange(0.0, x_end + 0.5 * dx, dx)
        inside = np.clip(xs - m.standoff, 0.0, None)
        force = k * np.clip(xs - x_c, 0.0, None) if math.isfinite(x_c) else np.zeros_like(xs)
        i = (m.free_current + m.friction_slope * inside + force / m.force_per_mA
             + self._rng.normal(0.0, m.noise, xs.size))
        over = np.flatnonzero(i > m.threshold)
        if over.size == 0:
            return AttemptResult(y, z, True, float(i.max()), m.depth, xs, i)
        # the host sees sample over[0] and stops the axis; it keeps moving for the latency
        n_stop = min(xs.size, over[0] + 1 + int(round(m.stop_latency / m.sample_dt)))
        xs_s, i_s = xs[:n_stop], i[:n_stop]
        depth = float(np.clip(xs_s[-1] - m.standoff, 0.0, m.depth))
        return AttemptResult(y, z, False, float(i_s.max()), depth, xs_s, i_s)


def leg_insertion_models(
    structure: Structure,
    leg: int,
    placement: tuple[float, float] | np.ndarray,
    model: CurrentModel | None = None,
    seed: int = 0,
    slot: int = 0,
) -> list[InsertionModel]:
    """One InsertionModel per level for ``leg``: hole offset = robot placement error (2,) [m]
    (constant over the levels: the frame climbs by the actuators) + the hole's deviation."""
    out = []
    for level in range(structure.spec.n_levels):
        h = structure.hole_index(level, LEG_FACE[leg], slot)
        off = np.asarray(placement, float) + structure.offset[h]
        out.append(InsertionModel(structure.profiles[h], off, model,
                                  seed=seed * 1000 + leg * 10 + level))
    return out


def sample_placement(
    rng: np.random.Generator, std: tuple[float, float] = (0.010, 0.003),
    limit: tuple[float, float] = (0.022, 0.006),
) -> np.ndarray:
    """(2,) [m] robot placement error of one leg (assumed normal, clipped to ``limit`` so that
    the hole stays inside the +-30 x +-10 mm search space)."""
    return np.clip(rng.normal(0.0, 1.0, 2) * np.asarray(std), -np.asarray(limit),
                   np.asarray(limit))


@dataclass(frozen=True)
class SearchSpace:
    """+-y_half x +-z_half [m] around the nominal target, on a ``step`` [m] grid."""

    y_half: float = 0.030
    z_half: float = 0.010
    step: float = 0.0005

    @property
    def n_y(self) -> int:
        return int(round(self.y_half / self.step))

    @property
    def n_z(self) -> int:
        return int(round(self.z_half / self.step))

    def to_index(self, y: float, z: float) -> tuple[int, int]:
        """Nearest grid indices, clipped to the space."""
        iy = int(np.clip(round(y / self.step), -self.n_y, self.n_y))
        iz = int(np.clip(round(z / self.step), -self.n_z, self.n_z))
        return iy, iz

    def to_point(self, iy: int, iz: int) -> tuple[float, float]:
        return (iy * self.step, iz * self.step)

    def contains(self, y: float, z: float) -> bool:
        eps = 1e-9
        return abs(y) <= self.y_half + eps and abs(z) <= self.z_half + eps

    def grid(self) -> np.ndarray:
        """(G, 2) int indices of every grid point."""
        iy, iz = np.meshgrid(np.arange(-self.n_y, self.n_y + 1),
                             np.arange(-self.n_z, self.n_z + 1), indexing="ij")
        return np.column_stack([iy.ravel(), iz.ravel()])



def success_region(diameter: float, height: float, model: CurrentModel | None = None,
                   space: SearchSpace | None = None, taper: float = math.radians(60.0),
                   ) -> np.ndarray:
    """(K, 2) [m] grid points (relative to the circle centre) where the plug passes a hole of
    that diameter and height (noise-free)."""
    from .structure import drop_profile

    model = model or CurrentModel()
    space = space or SearchSpace()
    g = space.grid() * space.step
    m = InsertionModel(drop_profile(diameter, height, taper), (0.0, 0.0), model)
    return g[m.fits(g[:, 0], g[:, 1])]


def expected_layer_shift(structure_spec, level: int, model: CurrentModel | None = None,
                         space: SearchSpace | None = None) -> tuple[float, float]:
    """(dy, dz) [m] expected move of the insertion optimum from ``level`` to ``level + 1``.

    The centroid of the success region of a hole with the mean table dimensions of the next
    level minus that of this level (Tab. 2.1: the 2nd level's holes are lower, so the part
    of the neck the plug fits in shrinks and the optimum moves down, about -2.6 mm).
    """
    cents = []
    for k in (level, level + 1):
        h, d = structure_spec.stats_for_level(k)
        pts = success_region(d.mean, h.mean, model, space, structure_spec.taper)
        if pts.size == 0:
            raise HoleNotFound(f"the plug does not fit a mean hole of level {k}")
        cents.append(pts.mean(axis=0))
    dy, dz = cents[1] - cents[0]
    return float(dy), float(dz)
