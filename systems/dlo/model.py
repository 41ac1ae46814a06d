"""Mass-spring-damper cable (thesis Sec. 3.1.1, Eq. 3.1-3.6): parameters, forces, energies.

Pure numpy + numba, no Drake. A cable of length ``L`` is ``n`` point masses ``m = rho A L / n``
(uniform lumps) joined by ``n - 1`` linear springs of rest length ``l0 = L / (n - 1)`` and
stiffness ``k_s = E A / l0`` (Eq. 3.2-3.3), with ``n - 2`` bending springs on the angle between
consecutive segments ``E_b = k_b beta^2 / 2``, ``k_b = E I / l0`` (Eq. 3.4-3.6). Each mass feels
the absolute damping ``-k_d v`` of Eq. 3.1, gravity, and (optionally) the contact with a
horizontal plate ``z = plate_z`` and spring-damper attachments to anchor points (grippers).

Eq. 3.5 writes ``beta = arctan(|l_{i+1} x l_i| / (l_{i+1} . l_i))``; we evaluate it as
``atan2(|l_{i+1} x l_i|, l_{i+1} . l_i)`` (the same angle below 90 deg, continuous beyond), and its
gradient exactly (``beta / s`` taken as ``1 / c`` at ``s -> 0`` with ``c > 0``, so a straight
cable has a finite, zero bending force; near a fold, ``c <= 0``, ``beta / s`` itself, finite
forces; at an exact fold, ``s == 0``, no bending force).

Plate contact (a stated penalty model): each mass is a sphere of the cable's radius ``r``; at a
penetration ``d = plate_z + r - z > 0`` the normal force is ``max(0, k_c d - c_c v_z)``
(a spring-damper that never pulls), and a regularised Coulomb friction ``-mu F_n v_t /
sqrt(|v_t|^2 + v_eps^2)``. The spring's energy ``k_c d^2 / 2`` counts as elastic energy.

Attachment (an end held by a gripper or fixed to the world): a spring ``k_a`` + damper ``c_a``
between the mass and its anchor point; the body holding the anchor feels the opposite force.
The damper scales with the node mass, ``c_a = 2 zeta sqrt(k_a m)`` (``zeta`` =
``attachment_damping_ratio``, default 1: the anchored mass on its spring critically damped),
unless ``attachment_damping`` gives c_a in N s/m (the former fixed 2 N s/m: zeta = 0.33 on the
default 0.9 m cable, zeta ~ 20 and c_a / m ~ 2e6 1/s on a 2 cm DR cable of 1e-6 kg masses,
where it, not the cable, set the explicit step bound).

Units SI throughout: positions [m] (n, 3), velocities [m/s] (n, 3), forces [N] (n, 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ura.systems.common.numba_jit import jit

__all__ = ["CableParams", "cable_forces", "forces_into", "energies", "elastic_energy",
           "elastic_gradient", "straight_cable", "params_arrays"]

GRAVITY = 9.81  # [m/s^2]
FRICTION_V_EPS = 1e-3  # [m/s] regularisation of Coulomb friction


@dataclass(frozen=True)
class CableParams:
    """One cable. Defaults: a cable of the thesis's catalogue (Table 1.3 ``cable_r2``: radius
    2 mm, 0.7-1.1 m long, here 0.9 m; Cu core + PVC jacket, effective density 4.1e3 kg/m^3,
    as :mod:`ura.systems.tactile.objects`) with E = 12.6 MPa (Table 3.1 row 1).

    Attributes (SI): length [m], radius [m], density [kg/m^3], youngs_modulus [Pa], n [-]
    masses (>= 3), damping k_d [N s/m] per mass (Eq. 3.1), contact: plate_z [m] (None: no
    plate), contact_stiffness [N/m] and contact_damping [N s/m] per mass, friction [-];
    attachment_stiffness [N/m], attachment_damping [N s/m] (None: from
    attachment_damping_ratio [-], module docstring; :attr:`attachment_c` is the value used).
    """

    length: float = 0.9
    radius: float = 2.0e-3
    density: float = 0.36 * 8900.0 + 0.64 * 1400.0
    youngs_modulus: float = 12.6e6
    n: int = 10
    damping: float = 1.0e-3
    gravity: float = GRAVITY
    plate_z: float | None = None
    contact_stiffness: float = 300.0
    contact_damping: float = 0.5
    friction: float = 0.5
    # A discrete plant holds the attachment force over its step h (zero-order hold), which
    # acts as a negative damping k_a h / 2 on the body: keep c_a > k_a h / 2 (1 N s/m at
    # h = 1 ms with these defaults, i.e. m > k_a h^2 / (16 zeta^2) = 1.25e-4 kg at zeta = 1;
    # the env's masses are >= 7.7e-4 kg; 0.2 mm sag under 0.45 N).
    attachment_stiffness: float = 2.0e3
    attachment_damping: float | None = None
    attachment_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        if self.n < 3:
            raise ValueError(f"a cable needs n >= 3 masses (bending), got {self.n}")
        for name in ("length", "radius", "density", "youngs_modulus"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CableParams.{name} must be > 0, got {getattr(self, name)}")
        if self.damping < 0:
            raise ValueError(f"CableParams.damping must be >= 0, got {self.damping}")
        if self.attachment_damping is not None and self.attachment_damping < 0:
            raise ValueError("CableParams.attachment_damping must be >= 0 or None, got "
                             f"{self.attachment_damping}")
        if self.attachment_damping_ratio < 0:
            raise ValueError("CableParams.attachment_damping_ratio must be >= 0, got "
                             f"{self.attachment_damping_ratio}")

    @property
    def area(self) -> float:
        """Cross-section A = pi r^2 [m^2]."""
        return math.pi * self.radius**2

    @property
    def second_moment(self) -> float:
        """Second moment of area of the solid circular section I = pi r^4 / 4 [m^4]."""
        return math.pi * self.radius**4 / 4.0

    @property
    def segment_length(self) -> float:
        """Rest length l0 = L / (n - 1) [m]."""
        return self.length / (self.n - 1)

    @property
    def mass(self) -> float:
        """Mass of one node m = rho A L / n [kg]."""
        return self.density * self.area * self.length / self.n

    @property
    def total_mass(self) -> float:
        """[kg]."""
        return self.density * self.area * self.length

    @property
    def attachment_c(self) -> float:
        """The attachment damper c_a [N s/m]: ``attachment_damping``, or 2 zeta sqrt(k_a m)."""
        if self.attachment_damping is not None:
            return float(self.attachment_damping)
        return 2.0 * self.attachment_damping_ratio * math.sqrt(
            self.attachment_stiffness * self.mass)

    @property
    def k_s(self) -> float:
        """Linear spring stiffness E A / l0 [N/m] (Eq. 3.3)."""
        return self.youngs_modulus * self.area / self.segment_length

    @property
    def k_b(self) -> float:
        """Bending spring stiffness E I / l0 [N m / rad] (Eq. 3.6)."""
        return self.youngs_modulus * self.second_moment / self.segment_length

    def with_(self, **changes: float) -> CableParams:
        """A copy with fields changed."""
        return replace(self, **changes)


def params_arrays(p: CableParams) -> np.ndarray:
    """The scalars the kernels take, packed: [m, k_s, l0, k_b, k_d, g, plate_on, plate_z,
    k_c, c_c, mu, r, k_a, c_a] (float64, shape (14,))."""
    return np.array([p.mass, p.k_s, p.segment_length, p.k_b, p.damping, p.gravity,
                     0.0 if p.plate_z is None else 1.0,
                     0.0 if p.plate_z is None else p.plate_z,
                     p.contact_stiffness, p.contact_damping, p.friction, p.radius,
                     p.attachment_stiffness, p.attachment_c], dtype=float)


def straight_cable(p: CableParams, start: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(n, 3) rest positions [m] from ``start`` along ``direction`` (normalised)."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    return np.asarray(start, float)[None, :] + np.arange(p.n)[:, None] * p.segment_length * d


@jit
def _grad_into(x: np.ndarray, pa: np.ndarray, anchor_idx: np.ndarray, anchor_p: np.ndarray,
               g: np.ndarray) -> None:
    """Write d E_elastic / d x (n, 3) [N] into ``g`` (scalar loops, no allocation)."""
    n = x.shape[0]
    k_s, l0, k_b = pa[1], pa[2], pa[3]
    g[:, :] = 0.0
    for i in range(n - 1):
        d0 = x[i + 1, 0] - x[i, 0]
        d1 = x[i + 1, 1] - x[i, 1]
        d2 = x[i + 1, 2] - x[i, 2]
        L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        c = k_s * (L - l0) / max(L, 1e-15)
        g[i, 0] -= c * d0
        g[i, 1] -= c * d1
        g[i, 2] -= c * d2
        g[i + 1, 0] += c * d0
        g[i + 1, 1] += c * d1
        g[i + 1, 2] += c * d2
    for i in range(n - 2):
        a0 = x[i + 1, 0] - x[i, 0]
        a1 = x[i + 1, 1] - x[i, 1]
        a2 = x[i + 1, 2] - x[i, 2]
        b0 = x[i + 2, 0] - x[i + 1, 0]
        b1 = x[i + 2, 1] - x[i + 1, 1]
        b2 = x[i + 2, 2] - x[i + 1, 2]
        w0 = a1 * b2 - a2 * b1
        w1 = a2 * b0 - a0 * b2
        w2 = a0 * b1 - a1 * b0
        s = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        c = a0 * b0 + a1 * b1 + a2 * b2
        den = (a0 * a0 + a1 * a1 + a2 * a2) * (b0 * b0 + b1 * b1 + b2 * b2)
        beta = math.atan2(s, c)
        # d beta = (c ds - s dc) / |a|^2 |b|^2, ds/da = b x w / s, ds/db = w x a / s, so
        # d(k_b beta^2 / 2) = k_b [(beta / s) c (b x w, w x a) - beta s (b, a)] / den, with
        # beta / s -> 1 / c on a straight pair (s -> 0, c > 0); near a fold (c <= 0) beta -> pi
        # and beta / s stays the formula (s > 0: the forces k_b beta / |a| are finite); at an
        # exact fold (s == 0) the direction is undefined: no bending force (ratio 0, q = 0).
        if s > 1e-9 * math.sqrt(den):
            ratio = beta / s
        elif c > 0.0:
            ratio = 1.0 / c
        elif s > 0.0:
            ratio = beta / s
        else:
            ratio = 0.0
        p = k_b * ratio * c / den
        q = k_b * beta * s / den
        ga0 = p * (b1 * w2 - b2 * w1) - q * b0
        ga1 = p * (b2 * w0 - b0 * w2) - q * b1
        ga2 = p * (b0 * w1 - b1 * w0) - q * b2
        gb0 = p * (w1 * a2 - w2 * a1) - q * a0
        gb1 = p * (w2 * a0 - w0 * a2) - q * a1
        gb2 = p * (w0 * a1 - w1 * a0) - q * a2
        g[i, 0] -= ga0
        g[i, 1] -= ga1
        g[i, 2] -= ga2
        g[i + 1, 0] += ga0 - gb0
        g[i + 1, 1] += ga1 - gb1
        g[i + 1, 2] += ga2 - gb2
        g[i + 2, 0] += gb0
        g[i + 2, 1] += gb1
        g[i + 2, 2] += gb2
    if pa[6] > 0.5:
        for i in range(n):
            pen = pa[7] + pa[11] - x[i, 2]
            if pen > 0.0:
                g[i, 2] -= pa[8] * pen
    for j in range(anchor_idx.shape[0]):
        i = anchor_idx[j]
        for k in range(3):
            g[i, k] += pa[12] * (x[i, k] - anchor_p[j, k])


@jit
def elastic_gradient(x: np.ndarray, pa: np.ndarray, anchor_idx: np.ndarray,
                     anchor_p: np.ndarray) -> np.ndarray:
    """d E_elastic / d x (n, 3) [N]: linear springs (Eq. 3.2), bending springs (Eq. 3.4, exact
    gradient of Eq. 3.5's angle), plate contact and attachment springs (conservative parts)."""
    g = np.empty_like(x)
    _grad_into(x, pa, anchor_idx, anchor_p, g)
    return g


@jit
def elastic_energy(x: np.ndarray, pa: np.ndarray, anchor_idx: np.ndarray,
                   anchor_p: np.ndarray) -> float:
    """Elastic energy [J]: sum of Eq. 3.2 and Eq. 3.4 energies + contact + attachment springs."""
    n = x.shape[0]
    k_s, l0, k_b = pa[1], pa[2], pa[3]
    e = 0.0
    for i in range(n - 1):
        d = x[i + 1] - x[i]
        L = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        e += 0.5 * k_s * (L - l0) ** 2
    for i in range(n - 2):
        a = x[i + 1] - x[i]
        b = x[i + 2] - x[i + 1]
        w = np.cross(a, b)
        s = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
        c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        e += 0.5 * k_b * math.atan2(s, c) ** 2
    if pa[6] > 0.5:
        for i in range(n):
            pen = pa[7] + pa[11] - x[i, 2]
            if pen > 0.0:
                e += 0.5 * pa[8] * pen * pen
    for j in range(anchor_idx.shape[0]):
        d = x[anchor_idx[j]] - anchor_p[j]
        e += 0.5 * pa[12] * (d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    return e


@jit
def forces_into(x: np.ndarray, v: np.ndarray, pa: np.ndarray, anchor_idx: np.ndarray,
                anchor_p: np.ndarray, anchor_v: np.ndarray, f: np.ndarray,
                fa: np.ndarray) -> float:
    """Write the total force on each mass (n, 3) [N] (right-hand side of Eq. 3.1 with the
    -k_d v term moved over) into ``f`` and the attachment forces on the anchors (k, 3) [N]
    into ``fa``; return the dissipated power P_d [W] (>= 0): MINUS the power of the
    non-conservative forces (k_d, contact damper and the normal force's clip, friction,
    attachment damper; velocities relative to the anchors), so that d E_mech / dt = -P_d and
    E_mech + D is constant with D = integral of P_d dt >= 0 (CableSystem's ``energy`` output:
    total = kinetic + elastic + gravity + D)."""
    n = x.shape[0]
    m, k_d, grav = pa[0], pa[4], pa[5]
    _grad_into(x, pa, anchor_idx, anchor_p, f)
    p_diss = 0.0
    for i in range(n):
        for k in range(3):
            f[i, k] = -f[i, k] - k_d * v[i, k]
            p_diss += k_d * v[i, k] * v[i, k]
        f[i, 2] -= m * grav
    if pa[6] > 0.5:
        k_c, c_c, mu = pa[8], pa[9], pa[10]
        for i in range(n):
            pen = pa[7] + pa[11] - x[i, 2]
            if pen > 0.0:
                fn = max(0.0, k_c * pen - c_c * v[i, 2])
                nc = fn - k_c * pen  # non-conservative normal part
                f[i, 2] += nc
                p_diss -= nc * v[i, 2]
                vt = math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2 + FRICTION_V_EPS ** 2)
                for k in range(2):
                    ft = -mu * fn * v[i, k] / vt
                    f[i, k] += ft
                    p_diss -= ft * v[i, k]
    for j in range(anchor_idx.shape[0]):
        i = anchor_idx[j]
        for k in range(3):
            dv = v[i, k] - anchor_v[j, k]
            fd = -pa[13] * dv
            f[i, k] += fd
            p_diss += pa[13] * dv * dv
            fa[j, k] = pa[12] * (x[i, k] - anchor_p[j, k]) - fd
    return p_diss


@jit
def cable_forces(x: np.ndarray, v: np.ndarray, pa: np.ndarray, anchor_idx: np.ndarray,
                 anchor_p: np.ndarray, anchor_v: np.ndarray) -> tuple:
    """(forces (n, 3) [N], dissipated power [W], attachment forces on the anchors (k, 3) [N]):
    :func:`forces_into` with fresh arrays."""
    f = np.empty_like(x)
    fa = np.zeros((anchor_idx.shape[0], 3))
    p = forces_into(x, v, pa, anchor_idx, anchor_p, anchor_v, f, fa)
    return f, p, fa


def energies(x: np.ndarray, v: np.ndarray, pa: np.ndarray, anchor_idx: np.ndarray,
             anchor_p: np.ndarray) -> tuple[float, float, float]:
    """(kinetic, elastic, gravity) energies [J]; gravity relative to z = 0."""
    kin = 0.5 * pa[0] * float(np.sum(v * v))
    grav = pa[0] * pa[5] * float(np.sum(x[:, 2]))
    return kin, float(elastic_energy(x, pa, anchor_idx, anchor_p)), grav
