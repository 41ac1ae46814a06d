"""What defines a capability map (thesis Sec. 3.4.1): the robot, the voxel grid, the pose set.

:class:`MapSpec` names the robot and the discretisation (resolution r, N = r^3 voxels, N_p
Fibonacci directions, N_R rolls, the cube's half side, the Panda's q7 grid). Its
:meth:`MapSpec.key` is a plain JSON-able dict of everything that defines the map and
:meth:`MapSpec.fingerprint` its stable sha256 (with the robot's kinematic parameters, so a
change of DH constants, frames or joint limits changes the fingerprint).

The kinematic parameters of the supported robots live here too (:data:`ROBOTS`), in SI units:

- UR5: DH of the issue (d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915,
  d5 = 0.09465, d6 = 0.0823 m). UR5e / UR10: Universal Robots' published DH parameters.
  The registry model's ``base_link`` is the DH base frame turned by pi about z (x and y
  flipped, same origin) and its ``tool0`` is the DH frame 6 exactly (found by comparing the
  DH forward kinematics with Drake's plant at random q; tests/test_capmaps_ik.py checks it).
- Panda: Franka's modified-DH parameters (Craig convention) from ``panda_link0`` to the
  flange (``panda_link8``, d = 0.107 m), then the registry's tool frame ``panda_hand_tcp``:
  the hand turned by -pi/4 about z, the TCP 0.1034 m further along z.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Any

import numpy as np

__all__ = [
    "KNOWN_ROBOTS",
    "PANDA_Q7_RANGE",
    "ROBOTS",
    "CapmapInputError",
    "MapSpec",
    "RobotKinematics",
    "robot_kinematics",
]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
SPEC_VERSION = 1  # bump when the meaning of a key field (grid, pose order, branch ids) changes


class CapmapInputError(ValueError):
    """A capability-map argument is malformed (unknown robot, resolution <= 0, ...)."""


@dataclasses.dataclass(frozen=True)
class RobotKinematics:
    """Kinematic parameters of one supported robot (SI units: m, rad).

    Attributes:
        name: robot name ("ur5", "ur5e", "ur10", "panda").
        family: "ur" (6-DoF closed form, 8 branches) or "panda" (7-DoF, q7 sampled).
        dh: UR: (d1, a2, a3, d4, d5, d6) [m] of the standard DH table (alpha = pi/2, 0, 0,
            pi/2, -pi/2, 0). Panda: (d1, d3, a4, a5, d5, a7, d_flange, d_tcp) [m] of the
            modified-DH table (Craig) plus the flange and TCP offsets.
        q_lower, q_upper: (n,) joint limits [rad].
        X_model_dh: (4, 4) pose of the kinematic base frame (DH frame 0) in the model's
            base frame.
        X_dh_tool: (4, 4) pose of the model's tool frame in the kinematic flange frame.
        model: the registry model name whose plant the FK checks use, or None.
        base_frame, tool_frame: the model's frame names the maps are expressed in.
        reach: [m] an upper bound of the distance from the base origin to the tool origin
            (sum of the link offsets): the default half side of the map's cube.
    """

    name: str
    family: str
    dh: tuple[float, ...]
    q_lower: tuple[float, ...]
    q_upper: tuple[float, ...]
    X_model_dh: tuple[tuple[float, ...], ...]
    X_dh_tool: tuple[tuple[float, ...], ...]
    model: str | None
    base_frame: str
    tool_frame: str
    reach: float

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.q_lower)

    def arrays(self) -> dict[str, np.ndarray]:
        """The parameters as float64 arrays (dh, q_lower, q_upper, X_model_dh, X_dh_tool)."""
        return {
            "dh": np.asarray(self.dh, dtype=np.float64),
            "q_lower": np.asarray(self.q_lower, dtype=np.float64),
            "q_upper": np.asarray(self.q_upper, dtype=np.float64),
            "X_model_dh": np.asarray(self.X_model_dh, dtype=np.float64),
            "X_dh_tool": np.asarray(self.X_dh_tool, dtype=np.float64),
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (floats as repr-exact Python floats)."""
        return {k: (list(map(list, v)) if k.startswith("X_") else v)
                for k, v in dataclasses.asdict(self).items()}


_RZ_PI = ((-1.0, 0.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0),
          (0.0, 0.0, 0.0, 1.0))
_EYE4 = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
# UR joint limits: those of the registry's UR5 model (ur_description defaults: +-2 pi, the
# elbow +-pi); the same for the UR5e / UR10 (no registry model of their own).
_UR_LO = (-_TWO_PI, -_TWO_PI, -_PI, -_TWO_PI, -_TWO_PI, -_TWO_PI)
_UR_HI = (_TWO_PI, _TWO_PI, _PI, _TWO_PI, _TWO_PI, _TWO_PI)


def _ur(name: str, dh: tuple[float, ...], model: str | None) -> RobotKinematics:
    d1, a2, a3, d4, d5, d6 = dh
    return RobotKinematics(name, "ur", dh, _UR_LO, _UR_HI, _RZ_PI, _EYE4, model, "base_link",
                           "tool0", round(abs(d1) + abs(a2) + abs(a3) + d4 + d5 + d6, 4))


# Panda hand TCP in the flange frame (panda_link8): Rz(-pi/4), then 0.1034 m along z.
_C45 = math.cos(_PI / 4)
_PANDA_TCP = ((_C45, _C45, 0.0, 0.0), (-_C45, _C45, 0.0, 0.0), (0.0, 0.0, 1.0, 0.1034),
              (0.0, 0.0, 0.0, 1.0))
# Franka's published limits (the registry model's URDF uses the same values).
_PANDA_LO = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
_PANDA_HI = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
PANDA_Q7_RANGE = (_PANDA_LO[6], _PANDA_HI[6])  # [rad] the q7 grid spans the joint's range

ROBOTS: dict[str, RobotKinematics] = {
    "ur5": _ur("ur5", (0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823), "ur5"),
    "ur5e": _ur("ur5e", (0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996), None),
    "ur10": _ur("ur10", (0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922), None),
    "panda": RobotKinematics(
        "panda", "panda", (0.333, 0.316, 0.0825, -0.0825, 0.384, 0.088, 0.107, 0.1034),
        _PANDA_LO, _PANDA_HI, _EYE4, _PANDA_TCP, "panda", "panda_link0", "panda_hand_tcp",
        round(0.333 + 0.316 + 2 * 0.0825 + 0.384 + 0.088 + 0.107 + 0.1034, 4)),
}
KNOWN_ROBOTS = tuple(ROBOTS)


def robot_kinematics(robot: str) -> RobotKinematics:
    """The parameters of ``robot``; CapmapInputError naming the known robots otherwise."""
    if robot not in ROBOTS:
        raise CapmapInputError(f"unknown robot {robot!r}; known: {', '.join(KNOWN_ROBOTS)}")
    return ROBOTS[robot]


def _positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise CapmapInputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


@dataclasses.dataclass(frozen=True)
class MapSpec:
    """The discretisation of one capability map (thesis Sec. 3.4.1, Eq. 3.83).

    Attributes:
        robot: "ur5", "ur5e", "ur10" or "panda" (anything else: CapmapInputError).
        resolution: r, voxels per axis; N = r**3 voxels (> 0).
        directions: N_p tool z-axis directions per voxel on the Fibonacci spiral (Eq. 3.83).
        rolls: N_R roll samples about each direction, psi_j = 2 pi j / N_R.
        half_extent_m: [m] half side of the cube centred at the robot base origin; None: the
            robot's reach bound (:attr:`RobotKinematics.reach`).
        q7_samples: Panda only: q7 on a uniform grid of this many values over the joint's
            range [-2.8973, 2.8973] rad, both ends included (1 sample: q7 = 0). Ignored (and
            left out of :meth:`key`) for the UR robots.

    P = directions * rolls poses per voxel, pose index p = k * rolls + j (direction k, roll j).
    """

    robot: str
    resolution: int
    directions: int
    rolls: int
    half_extent_m: float | None = None
    q7_samples: int = 8

    def __post_init__(self) -> None:
        kin = robot_kinematics(self.robot)
        for name in ("resolution", "directions", "rolls", "q7_samples"):
            object.__setattr__(self, name, _positive_int(name, getattr(self, name)))
        if self.half_extent_m is not None:
            h = float(self.half_extent_m)
            if not math.isfinite(h) or h <= 0.0:
                raise CapmapInputError(f"half_extent_m must be a positive finite length [m], "
                                       f"got {self.half_extent_m!r}")
            object.__setattr__(self, "half_extent_m", h)
        if kin.family != "panda":
            object.__setattr__(self, "q7_samples", 1)

    @property
    def kinematics(self) -> RobotKinematics:
        """The robot's kinematic parameters."""
        return ROBOTS[self.robot]

    @property
    def half_extent(self) -> float:
        """[m] the cube's half side actually used (half_extent_m or the robot's reach)."""
        return self.half_extent_m if self.half_extent_m is not None else self.kinematics.reach

    @property
    def n_voxels(self) -> int:
        """N = r**3."""
        return self.resolution ** 3

    @property
    def poses_per_voxel(self) -> int:
        """P = directions * rolls."""
        return self.directions * self.rolls

    @property
    def voxel_size(self) -> float:
        """[m] the voxel side Delta x = 2 * half_extent / r."""
        return 2.0 * self.half_extent / self.resolution

    @property
    def branches(self) -> int:
        """IK branches per pose: 8 for the UR robots, 8 * q7_samples for the Panda."""
        return 8 if self.kinematics.family == "ur" else 8 * self.q7_samples

    def q7_grid(self) -> np.ndarray:
        """(q7_samples,) the Panda's q7 values [rad] (see the class docstring)."""
        if self.q7_samples == 1:
            return np.zeros(1)
        return np.linspace(PANDA_Q7_RANGE[0], PANDA_Q7_RANGE[1], self.q7_samples)

    def key(self) -> dict[str, Any]:
        """Everything that defines the map, as a plain JSON-able dict."""
        out: dict[str, Any] = {
            "version": SPEC_VERSION,
            "robot": self.robot,
            "resolution": self.resolution,
            "directions": self.directions,
            "rolls": self.rolls,
            "half_extent_m": self.half_extent,
        }
        if self.kinematics.family == "panda":
            out["q7_samples"] = self.q7_samples
        return out

    def fingerprint(self) -> str:
        """Stable sha256 hex digest of :meth:`key` plus the robot's kinematic parameters."""
        blob = json.dumps({"map": self.key(), "robot": self.kinematics.to_dict()},
                          sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


from .poses import voxel_centers, voxel_poses  # noqa: E402  (the grid and the pose set)

__all__ += ["voxel_centers", "voxel_poses"]
