"""Pin / hose contact model of the Go/No-Go test and the hose tip's axial contacts (Sec. 1.3.3).

Pure numpy, SI units. What the tactile fingertips feel during an insertion is the axial force
the hose carries from its tip back to the grasp: the pads' silicone shears under it and the
tactile centroid moves (Eq. 1.3-1.4, the indicator C_I). This module gives that force from the
geometry and materials only (nothing of the thesis' thresholds goes in):

* **Pin fit** (:class:`PinFit`): a hose of inner diameter d_h pushed onto a rigid pin of
  diameter d_p > d_h is expanded by the radial interference u = (d_p - d_h) / 2. The hose is a
  thick-walled elastic tube (Lame) with inner / outer radius r_i, r_o, Young's modulus E and
  Poisson's ratio nu: the contact pressure that opens the bore by u is

      p = E u / (r_i [ (r_o^2 + r_i^2) / (r_o^2 - r_i^2) + nu ])                  (Lame)

  (hoop stiffness of the wall). Coulomb friction mu over the engaged length l of the pin gives
  the axial resistance F = mu p pi d_p l, i.e. a stiffness per engaged length
  ``k_fit = mu p pi d_p`` [N/m]. A hose with clearance (d_h >= d_p) slides freely (F = 0).
* **Face stop** (:func:`face_stiffness`): the tip pressed against a rigid face (the resin
  block beside its countersink, the bottom of a bore) loads the hose as an axial column of
  free length L_f: k_ax = E A_wall / L_f.
* **Series compliance**: the robot's travel past first contact is shared by the contact (pin
  friction), the hose's axial column between the grasp and the tip and the two pads in shear
  (2 k_shear: each pad carries half): F = e / (1 / k_contact + 1 / k_ax + 1 / (2 k_shear)).

Simplifications (stated): the hose is an elastic column that neither buckles nor slips in the
grasp (checked: :meth:`HoseSpec.slip_force`), the pin has no chamfer entry force, friction is
Coulomb with one mu, the tube's wall is not thinned by the axial load. The DLO model of another
issue may replace the column later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Nominal inner diameter of the thesis' hoses [m] (Sec. 1.3.5) and the tolerance URA assumes.
NOMINAL_ID = 1.6e-3
ID_TOLERANCE = 0.05e-3


@dataclass(frozen=True)
class HoseSpec:
    """A medical hose sample (medical-grade PVC, assumed datasheet-order values).

    Attributes:
        inner_diameter: d_h [m]; outer_diameter: [m]; E: Young's modulus [Pa]; nu: Poisson's
        ratio; mu_pin: hose-on-steel-pin friction; length: sample length [m].
    """

    inner_diameter: float = NOMINAL_ID
    outer_diameter: float = 2.6e-3
    E: float = 12.0e6
    nu: float = 0.45
    mu_pin: float = 0.35
    length: float = 0.10

    def __post_init__(self) -> None:
        for name in ("inner_diameter", "outer_diameter", "E", "mu_pin", "length"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"HoseSpec.{name} must be finite and > 0, got {v!r}")
        if self.outer_diameter <= self.inner_diameter:
            raise ValueError(f"HoseSpec: outer diameter {self.outer_diameter!r} m must exceed "
                             f"the inner diameter {self.inner_diameter!r} m")
        if not 0 <= self.nu < 0.5:
            raise ValueError(f"HoseSpec.nu must be in [0, 0.5), got {self.nu!r}")

    @property
    def wall_area(self) -> float:
        """[m^2] cross-section of the wall."""
        return math.pi / 4 * (self.outer_diameter**2 - self.inner_diameter**2)

    def slip_force(self, clamp_force: float, mu_pad: float = 1.0) -> float:
        """[N] axial force at which the hose slips between two pads squeezing ``clamp_force``."""
        return 2.0 * mu_pad * clamp_force


def lame_pressure(hose: HoseSpec, pin_diameter: float) -> float:
    """[Pa] contact pressure of ``hose`` on a rigid pin (module docstring; 0 with clearance)."""
    u = 0.5 * (pin_diameter - hose.inner_diameter)
    if u <= 0:
        return 0.0
    ri, ro = 0.5 * hose.inner_diameter, 0.5 * hose.outer_diameter
    factor = (ro**2 + ri**2) / (ro**2 - ri**2) + hose.nu
    return hose.E * u / (ri * factor)


@dataclass(frozen=True)
class PinFit:
    """The hose on one Go/No-Go pin: ``k_fit`` [N/m] of axial resistance per engaged length."""

    hose: HoseSpec
    pin_diameter: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.pin_diameter) and self.pin_diameter > 0):
            raise ValueError(f"PinFit.pin_diameter must be > 0 [m], got {self.pin_diameter!r}")

    @property
    def interference(self) -> float:
        """[m] diametral interference d_p - d_h (negative: clearance)."""
        return self.pin_diameter - self.hose.inner_diameter

    @property
    def pressure(self) -> float:
        return lame_pressure(self.hose, self.pin_diameter)

    @property
    def k_fit(self) -> float:
        """[N/m] mu p pi d_p (0 with clearance)."""
        return self.hose.mu_pin * self.pressure * math.pi * self.pin_diameter


def face_stiffness(hose: HoseSpec, free_length: float) -> float:
    """[N/m] axial column stiffness E A / L_f of the hose between the grasp and its tip."""
    if not free_length > 0:
        raise ValueError(f"free_length must be > 0 [m], got {free_length!r}")
    return hose.E * hose.wall_area / free_length


def series_force(excess: np.ndarray | float, *stiffnesses: float) -> np.ndarray:
    """[N] F = max(excess, 0) / sum(1 / k_i) (``excess`` [m] of travel past first contact;
    a stiffness of 0 gives F = 0, ``math.inf`` a rigid member)."""
    e = np.maximum(np.asarray(excess, float), 0.0)
    if any(k <= 0 for k in stiffnesses):
        return np.zeros_like(e)
    compliance = sum(0.0 if math.isinf(k) else 1.0 / k for k in stiffnesses)
    if compliance <= 0:
        raise ValueError("series_force: at least one finite stiffness is needed")
    return e / compliance


__all__ = ["ID_TOLERANCE", "NOMINAL_ID", "HoseSpec", "PinFit", "face_stiffness",
           "lame_pressure", "series_force"]
