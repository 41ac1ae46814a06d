"""The model registry: every robot, gripper, base and cell that URA can load.

Each :class:`ModelInfo` names a Drake-loadable file (converted lazily for models from
example-robot-data) and, for drivable models, a :class:`RobotInfo` with what a driver needs.
``add_model`` parses a model into a ``MultibodyPlant`` and welds it in place.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import erd
from .cache import cache_dir, ensure_cache_folder
from .errors import ModelError, UnknownModelError

if TYPE_CHECKING:  # pydrake is imported lazily so that listing models stays cheap
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import PackageMap
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import Frame, ModelInstanceIndex

MODELS_DIR = Path(__file__).resolve().parent
KINDS = ("arm", "gripper", "base", "mobile_manipulator", "cell", "obstacle", "object")
_PI = math.pi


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


OMNI_BASE_URDF = MODELS_DIR / "bases" / "omni_base.urdf"
_MERGE_VERSION = "1"  # bump when merge_arm_on_base changes its output


def merge_arm_on_base(
    base_text: str,
    arm_text: str,
    robot_name: str,
    mount_link: str,
    arm_root: str,
    mount_joint: str = "arm_mount_joint",
) -> str:
    """URDF text of ``arm`` welded (fixed joint ``mount_joint``) onto ``mount_link`` of
    ``base``, as one robot named ``robot_name``.

    Link, joint and transmission names must not clash; ``arm_root`` is the arm's root link.
    The base's elements come first, so its root link stays the tree root.
    """
    base, arm = ET.fromstring(base_text), ET.fromstring(arm_text)
    base.set("name", robot_name)
    for tag in ("link", "joint", "transmission"):
        clash = {e.get("name") for e in base.findall(tag)} & {
            e.get("name") for e in arm.findall(tag)
        }
        if clash:
            raise ModelError(f"cannot merge: {tag} names {sorted(clash)} exist in both")
    base_materials = {e.get("name") for e in base.findall("material")}
    for child in arm:
        if child.tag == "material" and child.get("name") in base_materials:
            continue
        base.append(child)
    mount = ET.SubElement(base, "joint", name=mount_joint, type="fixed")
    ET.SubElement(mount, "parent", link=mount_link)
    ET.SubElement(mount, "child", link=arm_root)
    ET.SubElement(mount, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.indent(base)
    header = (
        '<?xml version="1.0"?>\n<!-- GENERATED by ura.models.registry.merge_arm_on_base'
        " from models/bases/omni_base.urdf and the converted UR5; do not edit. -->\n"
    )
    return header + ET.tostring(base, encoding="unicode") + "\n"


def _make_ur5_omni() -> Path:
    ur5 = erd.ensure_erd_robot("ur5")
    return erd.ensure_derived(
        "ur5_omni",
        OMNI_BASE_URDF,
        {"ur5": ur5},
        lambda base, deps: merge_arm_on_base(
            base, deps["ur5"], "ur5_omni", "omni_base_mount", "base_link", "ur5_mount_joint"
        ),
        version=_MERGE_VERSION,
    )


# ----------------------------------------------------------------------------- robots
_PANDA = RobotInfo(
    joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
    base_link="panda_link0",
    ee_frame="panda_hand_tcp",
    q_home=(0.0, -_PI / 4, 0.0, -3 * _PI / 4, 0.0, _PI / 2, _PI / 4),
    # joint-impedance gains of Franka's example controllers
    kp=(600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0),
    kd=(50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0),
    effort_limits=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
    lcm_interface="panda",
)
_UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
_UR5_HOME = (0.0, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0)
_UR5_KP = (600.0, 600.0, 400.0, 80.0, 80.0, 40.0)
_UR5_KD = (60.0, 60.0, 40.0, 8.0, 8.0, 4.0)
_UR5_EFFORT = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
_UR5 = RobotInfo(
    _UR5_JOINTS, "base_link", "tool0", _UR5_HOME, _UR5_KP, _UR5_KD, _UR5_EFFORT, "joint"
)
_TIAGO = RobotInfo(
    joint_names=("torso_lift_joint",) + tuple(f"arm_{i}_joint" for i in range(1, 8)),
    base_link="base_footprint",
    ee_frame="arm_tool_link",
    q_home=(0.15, 0.20, -1.34, -0.20, 1.94, -1.57, 1.37, 0.0),  # PAL's "home" motion
    kp=(2.0e4, 200.0, 200.0, 80.0, 80.0, 10.0, 10.0, 10.0),
    kd=(2.0e3, 30.0, 30.0, 10.0, 10.0, 1.0, 1.0, 1.0),
    effort_limits=(2000.0, 39.0, 39.0, 17.86, 17.86, 3.0, 6.6, 6.6),
    lcm_interface="joint",
)
_BASE_JOINTS = ("base_x_joint", "base_y_joint", "base_yaw_joint")
_UR5_OMNI = RobotInfo(
    joint_names=_BASE_JOINTS + _UR5_JOINTS,
    base_link="omni_base_root",
    ee_frame="tool0",
    q_home=(0.0, 0.0, 0.0) + _UR5_HOME,
    kp=(4000.0, 4000.0, 400.0) + _UR5_KP,  # base: ~1 Hz for 113 kg / ~10 kg m^2
    kd=(1300.0, 1300.0, 120.0) + _UR5_KD,
    effort_limits=(800.0, 800.0, 300.0) + _UR5_EFFORT,
    lcm_interface="joint",
    base_type="omni",
)
_OMNI_BASE = RobotInfo(
    _BASE_JOINTS,
    "omni_base_root",
    None,
    (0.0, 0.0, 0.0),
    (3500.0, 3500.0, 300.0),
    (1200.0, 1200.0, 100.0),
    (800.0, 800.0, 300.0),
    "joint",
    base_type="omni",
)
# The base's own wheel controller tracks the commanded motion tightly: ~5 Hz, critically
# damped, for 33 kg and ~0.76 kg m^2 about the yaw axis.
_TIAGO_BASE = RobotInfo(
    _BASE_JOINTS,
    "tiago_base_root",
    None,
    (0.0, 0.0, 0.0),
    (32600.0, 32600.0, 750.0),
    (2070.0, 2070.0, 48.0),
    (600.0, 600.0, 80.0),
    "joint",
    base_type="diff_drive",
)


def _hande(variant: str) -> RobotInfo:
    from .hande import MAX_GRIP_FORCE, STROKE_PER_FINGER

    return RobotInfo(
        ("left_finger_joint", "right_finger_joint"),
        "hande_base",
        "hande_tcp",
        (STROKE_PER_FINGER, STROKE_PER_FINGER),
        (500.0, 500.0),
        (10.0, 10.0),
        (MAX_GRIP_FORCE, MAX_GRIP_FORCE),
        "joint",
    )


# The tactile scenarios generate their objects' SDF text per run (seeded masses, lengths,
# friction) with the generators these files come from; the files are the defaults, to load
# by hand.
_TACTILE_OBJECT_USE = (
    "default-parameter snapshot of ura.systems.tactile.objects (to load by hand); the "
    "tactile scenarios generate their own objects with the same generators; not drivable"
)


def _entries() -> list[ModelInfo]:
    erd_src, ura = "example-robot-data", "ura"
    models = [
        ModelInfo(
            "panda",
            "Franka Emika Panda, 7-DoF arm with Franka Hand (two prismatic "
            "fingers, the second mimics the first)",
            "task-priority control, RDF distances and depth-camera collision avoidance "
            "(scenarios panda_joint_trajectory, panda_ee_limits, panda_hand_avoidance, "
            "panda_reflections; thesis Sec. 3.3, 4.5)",
            erd_src,
            "arm",
            {"panda": "panda"},
            _PANDA,
            _erd("panda"),
        ),
        ModelInfo(
            "ur5",
            "Universal Robots UR5, 6-DoF arm (world weld of the URDF removed)",
            "the cable warehouse's arm (scenarios warehouse_fill, warehouse_unload; thesis "
            "Sec. 1.5), capability maps (ura capmap, thesis Sec. 3.4), the arm of ur5_omni and "
            "of harness_cell",
            erd_src,
            "arm",
            {"ur5": "ur5"},
            _UR5,
            _erd("ur5"),
        ),
        ModelInfo(
            "tiago",
            "PAL TIAGo (no hand): PMB2 base, prismatic torso, 7-DoF arm, "
            "2-DoF head; base welded in place (see tiago_base for planar motion)",
            "loadable model only: no scenario or controller uses it yet (tiago_base reuses its "
            "PMB2 base meshes)",
            erd_src,
            "mobile_manipulator",
            {"tiago": "tiago"},
            _TIAGO,
            _erd("tiago"),
        ),
        ModelInfo(
            "omni_base",
            "omnidirectional (mecanum) base, 95 kg, planar x/y/yaw joints",
            "omnidirectional base tracking, Eq. 4.58-4.60 (scenario omni_bezier; thesis "
            "Sec. 4.2.1, 4.5.1)",
            ura,
            "base",
            {"omni_base": "omni_base"},
            _OMNI_BASE,
            _UraFile("bases/omni_base.urdf"),
        ),
        ModelInfo(
            "ur5_omni",
            "mobile manipulator: UR5 on the omnidirectional base, one model "
            "instance with 9 joints (base x, y, yaw + 6 arm)",
            "base + arm joint trajectories (J_JT = I_9) and base-arm task priority "
            "(scenarios omni_ur5_joint, ur5_omni_velocity, base_arm_hierarchy; thesis Sec. 4.5)",
            ura,
            "mobile_manipulator",
            {"ur5_omni": "ur5_omni"},
            _UR5_OMNI,
            _Converted("ur5_omni", _make_ur5_omni),
        ),
        ModelInfo(
            "tiago_base",
            "differential-drive base with TIAGo's PMB2 geometry, planar "
            "x/y/yaw joints (non-holonomic constraint left to the base controller)",
            "observer-based differential-drive tracking, Eq. 4.51-4.57 (scenarios "
            "diffdrive_bezier_short, diffdrive_bezier_long, diffdrive_bezier_robust; thesis "
            "Sec. 4.5.1)",
            ura,
            "base",
            {"tiago_base": "tiago_base"},
            _TIAGO_BASE,
            _UraFile("bases/tiago_base.urdf", ("tiago",)),
        ),
        ModelInfo(
            "dual_panda_cell",
            "table with two Pandas (panda_left, panda_right) 0.8 m apart on its surface",
            "dual-arm task-priority control with RDF-based self, inter-robot and table "
            "collision avoidance (scenarios dual_panda_joint, dual_panda_joint_trajectory, "
            "dual_panda_pick_place; thesis Sec. 3.3, 4.5)",
            ura,
            "cell",
            {"panda_left": "panda", "panda_right": "panda"},
            None,
            _UraFile("cells/dual_panda_cell.dmd.yaml", ("panda",)),
        ),
        ModelInfo(
            "harness_cell",
            "wire-harness pinboard (holders, clips) with two UR5s: ur5_manip and ur5_aux (a "
            "UR5 stands in for the thesis's Doosan M0609, which has no model package here)",
            "dual-arm wire-harness assembly: insertion, routing, pushing, spot taping "
            "(scenario harness_assembly; thesis Sec. 1.2)",
            ura,
            "cell",
            {"ur5_manip": "ur5", "ur5_aux": "ur5"},
            None,
            _UraFile("cells/harness_cell.dmd.yaml", ("ur5",)),
        ),
        ModelInfo(
            "hand_obstacle",
            "a person's hand (palm, fingers, thumb) on prismatic x/y/z joints from the world",
            "scripted moving obstacle seen by the depth camera (scenario "
            "panda_hand_avoidance; thesis Sec. 4.5)",
            ura,
            "obstacle",
            {},
            None,
            _UraFile("obstacles/hand_obstacle.urdf"),
        ),
    ]
    for variant, use in (
        ("5x5", "tactile force estimation, calibration and grasping (scenarios "
                "tactile_calibration, grasp_and_lift, connector_pull, cable_alignment; thesis "
                "Sec. 1.1, 1.2.5, 1.4)"),
        ("2x6", "2x6 pads with the time-of-flight channel (ura.systems.tactile.taxels); "
                "accepted by the tactile bench, no scenario uses it yet (thesis Sec. 1.1)"),
    ):
        name = f"hande_tactile_{variant}"
        models.append(
            ModelInfo(
                name,
                f"Robotiq Hand-E style parallel gripper (50 mm stroke) with {variant} "
                "tactile pads (compliant hydroelastic, frames left_pad/right_pad)",
                use,
                ura,
                "gripper",
                {name: name},
                _hande(variant),
                _UraFile(f"grippers/{name}.sdf"),
            )
        )
    # --- tactile models (cables, tubes, fixtures) ---
    for name, desc in (
        ("cable_r1", "cable segment R = 1 mm (rigid hydroelastic), lumped mass of 0.7 m"),
        ("cable_r2", "cable segment R = 2 mm (rigid hydroelastic), lumped mass of 0.9 m"),
        ("cable_r3", "cable segment R = 3 mm (rigid hydroelastic), lumped mass of 0.75 m"),
        ("al_tube", "aluminium tube R = 2.75 mm, 0.5 mm wall, lumped mass of 0.325 m"),
        ("connector_fixture", "socket + latched cable plug on a prismatic latch joint"),
    ):
        kind = "cell" if name == "connector_fixture" else "object"  # self-welded / free
        models.append(ModelInfo(name, desc, _TACTILE_OBJECT_USE, ura, kind, {}, None,
                                _UraFile(f"tactile/{name}.sdf")))
    # --- end tactile models ---
    # --- climber models ---
    # CM3DP climbing WAAM printer (thesis Ch. 2), generated by ura.systems.climber.model.
    # 14 actuated prismatic joints (4 legs x vertical/horizontal/clamp + torch X-Y); the
    # frame is the model's root (the climber diagram leaves it floating, held by the legs).
    _cm3dp_joints = ("torch_x", "torch_y") + tuple(
        f"leg{i}_{a}" for i in range(1, 5) for a in ("z", "x", "clamp"))
    _cm3dp_kp = tuple(2.0e4 if j.startswith("torch") else 3.0e5 if j.endswith("_x")
                      else 1.0e6 if j.endswith("_z") else 1.0e5 for j in _cm3dp_joints)
    _cm3dp_effort = tuple(60.0 if j.startswith("torch") else 1825.0 if j.endswith("clamp")
                          else 200.0 for j in _cm3dp_joints)
    models.append(
        ModelInfo(
            "cm3dp",
            "CM3DP climbing WAAM printer: 390 x 270 mm frame with X-Y torch axes, four "
            "legs (vertical + horizontal ball-screw actuators, anti-pullout clamp screw); "
            "14 prismatic joints, plugs with compliant hydroelastic contact",
            "climbing, anchor insertion search (Eq. 2.7) and levelling (Eq. 2.5-2.6) on a "
            "WAAM structure (scenario climber_two_levels; thesis Ch. 2)",
            ura,
            "mobile_manipulator",
            {"cm3dp": "cm3dp"},
            RobotInfo(
                joint_names=_cm3dp_joints,
                base_link="frame",
                ee_frame="torch_tcp",
                q_home=(0.0,) * len(_cm3dp_joints),
                kp=_cm3dp_kp,
                kd=tuple(2.0 * (k * 2.0) ** 0.5 for k in _cm3dp_kp),
                effort_limits=_cm3dp_effort,
                lcm_interface="joint",
            ),
            _UraFile("climber/cm3dp.sdf"),
        )
    )
    # --- end climber models ---
    return models


_REGISTRY: dict[str, ModelInfo] = {m.name: m for m in _entries()}


# ----------------------------------------------------------------------------- public API
def list_models() -> list[ModelInfo]:
    """Every registered model, in registry order."""
    return list(_REGISTRY.values())


def get_model(name: str) -> ModelInfo:
    """The registry entry ``name``; raises UnknownModelError listing the known names."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise UnknownModelError(name, _REGISTRY) from None


def robot_info(model_name: str) -> RobotInfo:
    """The RobotInfo of a single-robot model; raises ModelError for cells and unknowns."""
    info = get_model(model_name)
    if info.robot is None:
        raise ModelError(
            f"model {model_name!r} ({info.kind}) has no RobotInfo; its "
            f"instances use: {info.instances}"
        )
    return info.robot


def configure_package_map(package_map: PackageMap) -> None:
    """Register ``ura_models`` (the models/ folder) and ``ura_erd`` (converted cache).

    Registering does not convert anything: files under ``package://ura_erd/<robot>/`` exist
    once ``get_model(...).path()`` (or ``add_model``) has run for a model that needs them.
    """
    erd_dir = ensure_cache_folder(cache_dir() / erd.GROUP)
    for name, path in (("ura_models", MODELS_DIR), (f"ura_{erd.GROUP}", erd_dir)):
        if package_map.Contains(name):
            if Path(package_map.GetPath(name)).resolve() != path.resolve():
                raise ModelError(
                    f"package {name!r} is already mapped to {package_map.GetPath(name)}, not {path}"
                )
            continue
        package_map.Add(name, str(path))


def add_model(
    plant: MultibodyPlant,
    name: str,
    instance_name: str | None = None,
    X_PB: RigidTransform | None = None,
    parent_frame: Frame | None = None,
) -> dict[str, ModelInstanceIndex]:
    """Parse registry model ``name`` into ``plant`` and weld it in place.

    Single-instance models are renamed to ``instance_name`` if given (else Drake's
    auto-renaming keeps names unique), their ``RobotInfo.base_link`` (or root body) is
    welded to ``parent_frame`` (default: world) at ``X_PB`` (default: identity), and the
    default positions of their controlled joints are set to ``RobotInfo.q_home``. Cells weld
    themselves to the world (and set their own defaults); for them ``instance_name``, a
    non-identity ``X_PB`` or a non-world ``parent_frame`` is an error.

    Returns:
        {model-instance name: ModelInstanceIndex} for every instance added.
    """
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser

    info = get_model(name)
    if plant.is_finalized():
        raise ModelError(f"cannot add {name!r}: the plant is already finalized")
    if info.kind == "cell":
        moved = X_PB is not None and not X_PB.IsExactlyIdentity()
        reparented = parent_frame is not None and parent_frame.index() != (
            plant.world_frame().index()
        )
        if instance_name or moved or reparented:
            raise ModelError(
                f"{name!r} is a cell that welds its own instances at fixed poses; "
                "instance_name, a non-identity X_PB and a parent_frame other than the world "
                "are not supported for it"
            )
    if instance_name is not None and plant.HasModelInstanceNamed(instance_name):
        raise ModelError(
            f"cannot add {name!r} as {instance_name!r}: the plant already has "
            "a model instance of that name"
        )
    path = info.path()
    parser = Parser(plant)
    configure_package_map(parser.package_map())
    parser.SetAutoRenaming(True)
    try:
        instances = parser.AddModels(str(path))
    except RuntimeError as e:
        raise ModelError(f"Drake could not parse model {name!r} from {path}: {e}") from e
    if info.kind != "cell":
        if len(instances) != 1:
            raise ModelError(f"model {name!r} produced {len(instances)} instances, expected 1")
        (instance,) = instances
        if instance_name is not None:
            plant.RenameModelInstance(instance, instance_name)
        if info.robot is not None:
            child = plant.GetFrameByName(info.robot.base_link, instance)
            for joint_name, q in zip(info.robot.joint_names, info.robot.q_home, strict=True):
                plant.GetJointByName(joint_name, instance).set_default_positions([q])
        else:
            child = plant.get_body(plant.GetBodyIndices(instance)[0]).body_frame()
        if info.kind == "object":  # a free body: the caller sets its pose
            return {plant.GetModelInstanceName(i): i for i in instances}
        plant.WeldFrames(
            parent_frame if parent_frame is not None else plant.world_frame(),
            child,
            X_PB if X_PB is not None else RigidTransform(),
        )
    return {plant.GetModelInstanceName(i): i for i in instances}
