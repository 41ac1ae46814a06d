"""What the emulated tactile gripper touches when the wrist moves (thesis Sec. 1.2.5, 1.4.4).

:class:`~ura.systems.tactile.hil.VirtualCable` is a cable centred between the jaws, fixed in
the pad frame. Two applications need more: the cable alignment moves the wrist to rotate the
pad about its normal and translate it along the pad (Fig. 1.29-1.31), and the connector pull
drags a latched plug along the cable (Fig. 1.6, 1.11). The scenes below have the same
interface as ``VirtualCable`` (``radius``, ``taxels``, ``force(gap)``, ``counts(gap, seq)``)
so ``TactileGripperHIL`` serves any of them; their pose follows a wrist source
``wrist_q() -> (3,) [x m, z m, pitch rad]`` (the emulated LCM wrist's joints).

* :class:`PadKinematics` -- the bench wrist of ``diagrams/tactile/bench.py``: left-pad rotation
  R_WP0 (3, 3) at wrist q = 0 and the height h [m] of the pitch axis above the pad centre
  (the ``TactileTask.wrist_desired_state`` convention): at q = (x, z, psi) the pad centre has
  moved by (x - h sin psi, z + h (1 - cos psi)) in world x, z and the pad is turned by
  R_y(psi) R_WP0. :meth:`PadKinematics.line_in_pad` gives a world-fixed line's (angle,
  offset) in the pad frame with the conventions of ``gripper_loop.alignment_step`` /
  ``hertz`` (angle about the pad normal, 0 = along pad y; offset along n = (cos, sin)),
  the same computation as the simulated report's ``true_cable_pose``.
* :class:`AlignedCable` -- a world-fixed cable whose pose on the pad at q = 0 is (phi0, d0):
  the tactile map shows the line at the *current* wrist pose, so corrective rotations and
  translations move it (or fail to). :meth:`AlignedCable.true_pose` is the ground truth.
* :class:`LatchedPlug` -- a plug of radius R and length L_c on the pad (the connector_pull
  geometry), held in its socket by a latch spring k_l [N/m]; the two pads grip it with the
  force law of a stiff insulation, F = F_ref (delta / d_ref)^m per pad, and their silicone
  shears with ``PadShearModel.stiffness`` k_s [N/m] per pad (the model the simulated
  scenario predicts with). Quasi-static: the wrist's pull travel x (from where the plug
  was gripped) splits into the plug's travel x_p and the pad shear u with
  k_l x_p = 2 k_s u, x = x_p + u, so u = x k_l / (k_l + 2 k_s) and the pull force is
  F = 2 k_s u; the pads slip (u capped) beyond Coulomb, 2 k_s u <= 2 mu F_n. The pressure
  map (Hertz strip of length L_c, Eq. 1.17-1.19) is displaced by u along the pull (pad y),
  so the tactile centroid (Eq. 1.3) moves with the pull force over the shear stiffness.

Units SI. Pure numpy (no Drake), read from the board's thread: the wrist source must return
a snapshot (the emulator replaces its joint array, it does not mutate it).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .hertz import HertzLineContact
from .hil import VirtualCable
from .taxels import ContactSamples, TaxelArrayParams

WristSource = Callable[[], np.ndarray]


def _zero_wrist() -> np.ndarray:
    return np.zeros(3)


@dataclass(frozen=True)
class PadKinematics:
    """The bench wrist's left-pad kinematics (module docstring): R_WP0 (3, 3), h [m]."""

    R_WP0: np.ndarray
    h: float

    def pad_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R_WP (3, 3), displacement of the pad centre from q = 0 in world (3,) [m])."""
        x, z, psi = (float(v) for v in np.asarray(q, float)[:3])
        c, s = math.cos(psi), math.sin(psi)
        R_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return R_y @ np.asarray(self.R_WP0, float), np.array(
            [x - self.h * s, 0.0, z + self.h * (1.0 - c)])

    def line_in_pad(self, q: np.ndarray, point_P0: np.ndarray, dir_P0: np.ndarray
                    ) -> tuple[float, float]:
        """(angle [rad] in (-pi/2, pi/2], offset [m]) in the pad frame at wrist q of the
        world-fixed line through ``point_P0`` along ``dir_P0`` (both in the pad frame at
        q = 0, relative to the pad centre)."""
        R0 = np.asarray(self.R_WP0, float)
        R, dp = self.pad_pose(q)
        d = R.T @ (R0 @ np.asarray(dir_P0, float))
        p = R.T @ (R0 @ np.asarray(point_P0, float) - dp)
        angle = math.atan2(-d[0], d[1])
        if angle > math.pi / 2:
            angle -= math.pi
        elif angle <= -math.pi / 2:
            angle += math.pi
        return float(angle), float(p[0] * math.cos(angle) + p[1] * math.sin(angle))


class _OnCable:
    """A scene around a virtual cable (``self.cable``): its radius, taxels and jaw force are
    the cable's (what :class:`~.hil.TactileGripperHIL` asks of a scene)."""

    @property
    def radius(self) -> float:
        return self.cable.radius

    @property
    def taxels(self) -> TaxelArrayParams:
        return self.cable.taxels

    def force(self, gap: float | np.ndarray) -> np.ndarray:
        return self.cable.force(gap)


@dataclass(frozen=True)
class AlignedCable(_OnCable):
    """A world-fixed cable, (phi0 [rad], d0 [m]) on the pad at wrist q = 0 (module
    docstring); ``cable`` gives radius, compliance, materials and the taxel board."""

    cable: VirtualCable
    kinematics: PadKinematics
    phi0: float
    d0: float
    wrist_q: WristSource = _zero_wrist

    def true_pose(self, q: np.ndarray | None = None) -> tuple[float, float]:
        """(angle [rad], offset [m]) of the cable on the pad at wrist q (default: now)."""
        q = self.wrist_q() if q is None else q
        phi, d = self.phi0, self.d0
        point = np.array([d * math.cos(phi), d * math.sin(phi), 0.0])
        return self.kinematics.line_in_pad(q, point, [-math.sin(phi), math.cos(phi), 0.0])

    def counts(self, gap: float, seq: int = 0, noise: bool = True) -> np.ndarray:
        """(n_channels,) ADC frame at jaw gap [m] with the cable at its current pose (no
        contact when its axis misses the pad)."""
        phi, d = self.true_pose()
        F = float(self.force(gap))
        c = self.cable
        field_ = None
        if F > 0:
            try:
                field_ = HertzLineContact(force=F, radius=c.radius, E_star=c.E_star, phi=phi,
                                          offset=d, pad_size=c.taxels.pad.size)
                field_.point_loads()
            except ValueError:  # the axis misses the pad: nothing pressed
                field_ = None
        fr = c.model.frames(field_, np.nan, frame_index0=int(seq), noise=noise)[0]
        return np.asarray(fr, dtype=np.int64)


@dataclass
class LatchedPlug(_OnCable):
    """A latched plug between the pads (module docstring).

    Attributes: cable (radius, force law F_ref / d_ref / exponent, materials, taxels);
    contact_length L_c [m]; k_shear [N/m] per pad; latch_stiffness k_l [N/m]; mu: pad-plug
    friction coefficient (Coulomb cap of the grip); wrist_q: the wrist source.
    ``peak_pull_force`` [N]: the largest pull force of the frames sent so far (the stop
    force: after the indicator's stop the wrist holds, later the gripper opens).
    """

    cable: VirtualCable
    contact_length: float
    k_shear: float
    latch_stiffness: float
    mu: float = 1.0
    wrist_q: WristSource = _zero_wrist
    peak_pull_force: float = field(default=0.0, init=False)  # [N] largest pull of a frame
    _x_grip: float | None = field(default=None, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("contact_length", "k_shear", "latch_stiffness", "mu"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"LatchedPlug.{name} must be finite and > 0, got {v!r}")

    def _travel(self, gap: float, x_wrist: float | None) -> tuple[float, float]:
        """(wrist travel [m] since the pads last gripped, normal force [N]) at jaw gap [m]
        and wrist x [m] (default: now); while the pads do not press, the grip point follows
        the wrist."""
        x = float(self.wrist_q()[0]) if x_wrist is None else float(x_wrist)
        F_n = float(self.force(gap))
        with self._lock:
            if F_n <= 0 or self._x_grip is None:
                self._x_grip = x
            return x - self._x_grip, F_n

    def shear(self, gap: float, x_wrist: float | None = None) -> float:
        """Pad shear u [m] at jaw gap [m] and wrist x [m] (default: now). Updates where the
        plug was gripped: while the pads do not press it, the grip point follows the wrist."""
        travel, F_n = self._travel(gap, x_wrist)
        u = travel * self.latch_stiffness / (self.latch_stiffness + 2.0 * self.k_shear)
        u_slip = self.mu * F_n / self.k_shear  # Coulomb: 2 k_s u <= 2 mu F_n
        return float(np.clip(u, -u_slip, u_slip))

    def pull_force(self, gap: float, x_wrist: float | None = None) -> float:
        """[N] the pull on the plug (= the latch spring's force, both pads): 2 k_s u."""
        return 2.0 * self.k_shear * abs(self.shear(gap, x_wrist))

    def counts(self, gap: float, seq: int = 0, noise: bool = True) -> np.ndarray:
        """(n_channels,) ADC frame: the plug's Hertz strip shifted by the pad shear."""
        F = float(self.force(gap))
        c = self.cable
        u = self.shear(gap)
        self.peak_pull_force = max(self.peak_pull_force, 2.0 * self.k_shear * abs(u))
        field_ = None
        if F > 0:
            strip = HertzLineContact(force=F, radius=c.radius, E_star=c.E_star,
                                     pad_size=c.taxels.pad.size, length=self.contact_length)
            pts, f = strip.point_loads()
            pts = pts[0].copy()
            pts[:, 1] += u  # the pull is along the pad y axis (the cable)
            field_ = ContactSamples(pts, f[0], np.ones_like(f[0]))
        fr = c.model.frames(field_, np.nan, frame_index0=int(seq), noise=noise)[0]
        return np.asarray(fr, dtype=np.int64)


__all__ = ["AlignedCable", "LatchedPlug", "PadKinematics"]


@dataclass
class HoseOnPin(LatchedPlug):
    """A hose between the pads pushed onto a Go/No-Go pin (thesis Sec. 1.3.3; the emulated
    bench of ``ura.diagrams.hose.hardware``): ``engage`` [m] of wrist travel before the pin's
    tip, ``k_unit`` [N/m] pin fit + hose column in series (0 = clearance). The pad shear is
    the pin's axial resistance ``F = (x - engage) / (1 / k_unit + 1 / 2 k_s)``
    (``ura.systems.hose.fit.series_force``) over the two pads, ``u = F / (2 k_s)``, capped by
    the Coulomb grip. The latch fields of LatchedPlug are unused (latch_stiffness = 1)."""

    engage: float = 0.022
    k_unit: float = 0.0

    def shear(self, gap: float, x_wrist: float | None = None) -> float:
        """Pad shear u [m] = F / (2 k_shear), F the pin's axial resistance at the travel since
        the grasp; capped by the Coulomb grip."""
        from ura.systems.hose.fit import series_force

        travel, F_n = self._travel(gap, x_wrist)
        F = float(series_force(travel - self.engage, self.k_unit, 2.0 * self.k_shear)) \
            if self.k_unit > 0 else 0.0
        u = F / (2.0 * self.k_shear)
        return float(min(u, self.mu * F_n / self.k_shear))


__all__ += ["HoseOnPin"]
