"""Taxel pressures from a hydroelastic contact surface (thesis Sec. 1.1, 1.2.5, 1.4.1).

Pure numpy (no Drake import): the LeafSystem :class:`ura.systems.tactile.hydro.
HydroelasticPadSampler` extracts the contact surface of a pad from Drake's ContactResults
(``HydroelasticContactInfo.contact_surface()``: its mesh and linear pressure field), expresses
it in the pad frame and calls these functions.

Inputs. The surface as triangles (polygons fan-triangulated; the field is linear on each
polygon, so it is exactly linear on each fan triangle): ``vertices`` (V, 3) [m] in the pad
frame P (z = outward pad normal, ``ura.models.hande``), ``pressure`` (V,) [Pa] vertex values
of the field, ``triangles`` (T, 3) vertex indices.

* :func:`surface_samples`: the field as a quadrature for the taxel model (one sample per
  triangle at its centroid, weight = area projected on the pad plane). The pad-normal force of
  a face is ``p n_z dA = p dA_proj``, so ``sum p A_proj`` is the normal force F_N of Eq. 1.2
  and the samples feed :class:`ura.systems.tactile.taxels.TaxelArrayModel` unchanged.
* :func:`pressure_at`: the field evaluated at given pad-plane points (the taxel centres),
  projecting along the pad normal (barycentric interpolation in the containing triangle; 0
  outside the surface).
* :func:`shear_shift`: the silicone's shear compliance, which hydroelastic contact does not
  model (Sec. 1.2.5): a tangential force F_t on the pad displaces its surface, and with it the
  pressure map, by ``u = F_t / k_shear`` with ``k_shear = G A / t`` (thin layer in simple
  shear, ``G = E / (2 (1 + nu))``). With the thesis' numbers (pad 21 x 21 mm, 3 mm, E ~ 2 MPa,
  nu = 0.47) k_shear ~ 1.0e5 N/m, i.e. 0.2 mm at ~20 N: the centroid indicator of Sec. 1.2.5
  (threshold 0.2 mm at 15-20 N) follows from the layer's elasticity.

Hydroelastic vs Hertz (the comparison of tests/test_tactile_hydro.py). A rigid cylinder of
radius R pressed by delta into a compliant-hydroelastic box pad of thickness t and modulus E_h
sees ``p(s) = E_h (delta - s^2 / 2R) / (t / 2)`` (Drake's box field is E_h times the depth
over half the smallest box dimension): a *parabolic* strip (the elastic-foundation / Winkler
model of a thin layer), half-width ``a = sqrt(2 R delta)``, force per length
``F / L = (2/3) (E_h / (t/2)) a^3 / R``, peak ``p0 = 3 F / (4 a L)``. Hertz (Eq. 1.17-1.18,
Johnson's factor for a half-space) gives an *elliptic* strip with ``a_H^2 = 4 F R / (pi L E*)``
and ``p_max = 2 F / (pi a L)``. :func:`winkler_equivalent_modulus` picks E_h so that both
half-widths agree at a reference force; then peak ratio p0 / p_max = 3 pi / 8 = 1.18 at that
force, and the widths drift as (F / F_ref)^(1/3 - 1/2) away from it (+-12 % over a factor of 2
in load). That is the tolerance the comparison can honestly ask for.
"""

from __future__ import annotations

import math

import numpy as np

from .taxels import ContactSamples


def fan_triangles(polygons: list[np.ndarray] | list[list[int]]) -> np.ndarray:
    """(T, 3) int triangles of a list of polygons (vertex-index lists, k >= 3) by fans."""
    tris = [(poly[0], poly[i], poly[i + 1]) for poly in polygons for i in range(1, len(poly) - 1)]
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _check(vertices: np.ndarray, pressure: np.ndarray, triangles: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    V = np.asarray(vertices, float)
    p = np.asarray(pressure, float).ravel()
    T = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if V.ndim != 2 or V.shape[1] != 3 or p.shape[0] != V.shape[0]:
        raise ValueError(f"contact surface: vertices {V.shape} and pressures {p.shape} must be "
                         "(V, 3) and (V,)")
    if T.size and (T.min() < 0 or T.max() >= len(V)):
        raise ValueError("contact surface: triangle index out of range")
    if not (np.all(np.isfinite(V)) and np.all(np.isfinite(p))):
        raise ValueError("contact surface: non-finite vertex or pressure")
    return V, p, T


def surface_samples(vertices: np.ndarray, pressure: np.ndarray, triangles: np.ndarray
                    ) -> ContactSamples:
    """One sample per triangle: centroid (T, 3) [m], mean vertex pressure (T,) [Pa] (exact
    at the centroid of a linear field), area projected on the pad plane (T,) [m^2]."""
    V, p, T = _check(vertices, pressure, triangles)
    if T.size == 0:
        return ContactSamples(np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                        - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    return ContactSamples((a + b + c) / 3.0, np.clip(p[T].mean(axis=1), 0.0, None), area)


def pressure_at(points: np.ndarray, vertices: np.ndarray, pressure: np.ndarray,
                triangles: np.ndarray) -> np.ndarray:
    """Field value [Pa] (N,) at pad-plane points (N, 2|3) (z ignored; projection along the
    pad normal). Points outside every triangle: 0; on several (a folded surface): the max."""
    V, p, T = _check(vertices, pressure, triangles)
    q = np.asarray(points, float)[:, :2]
    if T.size == 0:
        return np.zeros(len(q))
    a, b, c = V[T[:, 0], :2], V[T[:, 1], :2], V[T[:, 2], :2]  # (T, 2)
    v0, v1 = b - a, c - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]  # (T,)
    ok = np.abs(det) > 1e-18
    d = q[:, None, :] - a[None, :, :]  # (N, T, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) / det
        l2 = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) / det
    l0 = 1.0 - l1 - l2
    eps = 1e-9
    inside = ok & (l0 >= -eps) & (l1 >= -eps) & (l2 >= -eps)
    val = l0 * p[T[:, 0]] + l1 * p[T[:, 1]] + l2 * p[T[:, 2]]
    return np.clip(np.where(inside, val, -np.inf).max(axis=1, initial=-np.inf), 0.0, None)


def normal_force(samples: ContactSamples) -> float:
    """F_N [N] = sum p A_proj (Eq. 1.2 on the true field)."""
    return float(np.sum(np.asarray(samples.pressure) * np.asarray(samples.area)))


def pressure_centroid(samples: ContactSamples) -> np.ndarray:
    """(2,) [m] pressure-weighted centroid of the samples (NaN without load)."""
    w = np.asarray(samples.pressure) * np.asarray(samples.area)
    if w.sum() <= 0:
        return np.full(2, np.nan)
    return (w @ np.asarray(samples.points)[:, :2]) / w.sum()


def shear_stiffness(E: float, nu: float, area: float, thickness: float) -> float:
    """k_shear [N/m] = G A / t of a thin silicone layer in simple shear (module docstring)."""
    for name, v in (("E", E), ("area", area), ("thickness", thickness)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"shear_stiffness: {name} must be > 0, got {v!r}")
    if not 0 <= nu < 0.5:
        raise ValueError(f"shear_stiffness: Poisson's ratio must be in [0, 0.5), got {nu!r}")
    return E / (2.0 * (1.0 + nu)) * area / thickness


def shear_shift(samples: ContactSamples, force_t: np.ndarray, k_shear: float
                ) -> ContactSamples:
    """Samples displaced in the pad plane by u = F_t / k_shear (force_t (2,) [N] on the pad,
    in the pad frame; k_shear [N/m]; ``math.inf`` = no shear compliance)."""
    if math.isinf(k_shear):
        return samples
    if not k_shear > 0:
        raise ValueError(f"k_shear must be > 0 [N/m], got {k_shear!r}")
    u = np.zeros(3)
    u[:2] = np.asarray(force_t, float)[:2] / k_shear
    pts = np.asarray(samples.points, float).copy()
    pts[:, :2] += u[:2]
    return ContactSamples(pts, samples.pressure, samples.area)


# ----------------------------------------------------------------------------- design


def winkler_equivalent_modulus(E_star: float, radius: float, length: float, force: float,
                               thickness: float) -> float:
    """E_h [Pa] of a box pad of ``thickness`` t whose hydroelastic strip has Hertz's half-width
    (Johnson's line contact, a^2 = 4 F R / (pi L E*)) at ``force`` (module docstring):
    ``E_h = 3 F R (t / 2) / (2 L a^3)``."""
    for name, v in (("E_star", E_star), ("radius", radius), ("length", length),
                    ("force", force), ("thickness", thickness)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"winkler_equivalent_modulus: {name} must be > 0, got {v!r}")
    a = math.sqrt(4.0 * force * radius / (math.pi * length * E_star))
    return 3.0 * force * radius * (thickness / 2.0) / (2.0 * length * a**3)


def hydro_strip(force_per_length: float, radius: float, E_h: float, thickness: float
                ) -> tuple[float, float]:
    """(half-width a [m], peak p0 [Pa]) of the hydroelastic strip of a rigid cylinder on a box
    pad (module docstring) carrying ``force_per_length`` [N/m]."""
    h = thickness / 2.0
    a = (1.5 * force_per_length * radius * h / E_h) ** (1.0 / 3.0)
    return a, 0.75 * force_per_length / a
