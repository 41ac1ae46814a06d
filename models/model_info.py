"""The types of the model registry (:mod:`.registry`): :class:`RobotInfo` (what a driver
needs), :class:`ModelInfo` (one entry) and where an entry's file comes from (a file in
models/, or a URDF converted into the cache)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import erd
from .cache import cache_dir
from .errors import ModelError

MODELS_DIR = Path(__file__).resolve().parent
KINDS = ("arm", "gripper", "base", "mobile_manipulator", "cell", "obstacle", "object")
_PI = math.pi
_BASE_JOINTS = ("base_x_joint", "base_y_joint", "base_yaw_joint")


@dataclass(frozen=True)
class RobotInfo:
    """What a driver needs to control one model instance (SI units: rad, m, N m, N)."""

    joint_names: tuple[str, ...]  # controlled joints, in command order
    base_link: str  # body welded to the parent frame by add_model
    ee_frame: str | None  # tool frame; None for bases
    q_home: tuple[float, ...]  # [rad or m] home configuration, within limits
    kp: tuple[float, ...]  # [N m/rad or N/m] suggested simulated PD gains
    kd: tuple[float, ...]  # [N m s/rad or N s/m]
    effort_limits: tuple[float, ...]  # [N m or N]
    lcm_interface: str  # "panda" (Drake's lcmt_panda_*) or "joint" (URA's joint interface)
    # "diff_drive" or "omni": the first three joints are the planar base (world x [m], world
    # y [m], yaw [rad]) and the robot can take body-velocity commands; None for fixed bases.
    base_type: str | None = None

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for attr in ("q_home", "kp", "kd", "effort_limits"):
            if len(getattr(self, attr)) != n:
                raise ValueError(
                    f"RobotInfo.{attr} has {len(getattr(self, attr))} entries, "
                    f"expected {n} (one per joint)"
                )
        if self.base_type not in (None, "diff_drive", "omni"):
            raise ValueError(f"base_type must be None, 'diff_drive' or 'omni', got "
                             f"{self.base_type!r}")
        if self.base_type is not None and tuple(self.joint_names[:3]) != _BASE_JOINTS:
            raise ValueError(f"a {self.base_type} base needs joints {_BASE_JOINTS} first")
        if self.lcm_interface not in ("panda", "joint"):
            raise ValueError(
                f"lcm_interface must be 'panda' or 'joint', got {self.lcm_interface!r}"
            )


@dataclass(frozen=True)
class ModelInfo:
    """One registry entry.

    ``instances`` maps each drivable model-instance name that ``add_model`` creates to the
    registry model whose :class:`RobotInfo` applies to it.
    """

    name: str
    description: str
    used_for: str
    source: str  # "example-robot-data" or "ura"
    kind: str  # one of KINDS
    instances: dict[str, str]
    robot: RobotInfo | None
    _source: _Source = field(default=None, repr=False, compare=False)  # type: ignore[assignment]

    def path(self) -> Path:
        """A Drake-loadable file for this model (converting/caching sources if needed)."""
        path = self._source.resolve()
        if not path.is_file():
            raise ModelError(f"model {self.name!r}: file {path} does not exist")
        return path

    def joint_names(self) -> list[str]:
        """Controlled joints; scoped ``instance::joint`` for multi-instance models."""
        from .registry import robot_info  # the registry imports this module

        if self.robot is not None:
            return list(self.robot.joint_names)
        return [
            f"{inst}::{j}"
            for inst, model in self.instances.items()
            for j in robot_info(model).joint_names
        ]

    def to_dict(self, convert: bool = True) -> dict[str, Any]:
        """JSON-ready summary.

        ``path`` is null if the file cannot be resolved (e.g. example-robot-data is missing);
        with ``convert=False`` nothing is converted and a not yet converted model's path is
        null.
        """
        path: Path | None
        if convert:
            try:
                path = self.path()
            except ModelError:
                path = None
        else:
            path = self._source.peek()
        return {
            "name": self.name,
            "kind": self.kind,
            "source": self.source,
            "description": self.description,
            "used_for": self.used_for,
            "instances": dict(self.instances),
            "joint_names": self.joint_names(),
            "path": None if path is None else str(path),
        }


# ----------------------------------------------------------------------------- sources
class _Source:
    """Where a model's file comes from."""

    def resolve(self) -> Path:  # pragma: no cover - interface
        raise NotImplementedError

    def peek(self) -> Path | None:
        """The file if it is available without converting anything, else None."""
        raise NotImplementedError  # pragma: no cover - interface


@dataclass(frozen=True)
class _UraFile(_Source):
    """A file written in models/; ``requires`` lists erd robots its package URIs refer to."""

    rel: str
    requires: tuple[str, ...] = ()

    def resolve(self) -> Path:
        for robot in self.requires:
            erd.ensure_erd_robot(robot)
        return MODELS_DIR / self.rel

    def peek(self) -> Path | None:
        ready = all((cache_dir() / erd.GROUP / r / f"{r}.urdf").is_file() for r in self.requires)
        return MODELS_DIR / self.rel if ready else None


@dataclass(frozen=True)
class _Converted(_Source):
    """A URDF generated in the cache (erd robot, or a derived model)."""

    name: str
    make: Callable[[], Path]

    def resolve(self) -> Path:
        return self.make()

    def peek(self) -> Path | None:
        pointer = cache_dir() / erd.GROUP / self.name / f"{self.name}.urdf"
        return pointer.resolve() if pointer.is_file() else None


def _erd(robot: str) -> _Converted:
    return _Converted(robot, lambda: erd.ensure_erd_robot(robot))
