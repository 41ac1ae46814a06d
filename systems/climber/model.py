"""SDF description of the CM3DP climber, written from the thesis's Ch. 2 dimensions.

``python -m ura.systems.climber.model`` regenerates ``models/climber/cm3dp.sdf`` (registry
model ``cm3dp``); :func:`climber_sdf` returns the same text, so a test can check the file is
current. Pure Python (xml text), no Drake.

Bodies and joints (frame F of :mod:`ura.systems.climber.robot`: origin at the centre of the
robot frame, x along its 270 mm side, y along its 390 mm side, z up):

* ``frame``: the robot frame (Sec. 2.3.1), 390 mm (y) x 270 mm (x), two rectangular modules.
  The model's root body; the model file leaves it free (a floating base): what holds it is the
  anchored legs (or, before the first anchoring, the operator), which the diagram adds.
* ``torch_x`` (prismatic, F x) -> ``torch_carriage``, ``torch_y`` (prismatic, F y) ->
  ``torch``: the X-Y torch axes on the top module (belt drives, Eq. 2.4). Frame ``torch_tcp``.
* per leg i = 1..4, at the frame corner of :func:`~ura.systems.climber.robot.default_legs`:
  ``leg<i>_z`` (prismatic, F z) -> ``leg<i>_carriage``: the vertical ball-screw actuator
  (G-code Z of the leg board); ``leg<i>_x`` (prismatic along the leg's insertion direction) ->
  ``leg<i>_plug``: the horizontal ball-screw actuator (G-code X) carrying the anti-pullout
  plug; ``leg<i>_clamp`` (prismatic, same axis) -> ``leg<i>_screw``: the clamp's lead screw
  pushing the locking spheres (G-code E and ``L<i>``, Eq. 2.1, 2.3).

**Degrees of freedom.** The thesis counts the CM3DP's 14 DoF; my reading of Ch. 2 is the 14
motors it describes: four legs x (vertical + horizontal actuator + clamp screw) = 12, plus the
two X-Y torch axes = 14, every one a prismatic joint driven by a NEMA17 (Sec. 2.3-2.5). The
frame's own 6-DoF pose is not actuated (it follows from the anchored legs) and is not counted.
The Y motion of a leg's plug (the radial search axis) has no joint of its own: it is the
synchronised motion of the other pair's horizontal actuators ("legs 2 and 3 giving Y",
Sec. 2.3.2), as :class:`~ura.systems.climber.robot.LegGeometry.helpers` describes.

Geometry: the plug is a cylinder of radius 9.5 mm (hole 21 mm) with its tip at the origin of
``leg<i>_plug``; at X = 0 the tip is ``standoff`` (5 mm) in front of the structure's outer
face (the column of :class:`~ura.systems.climber.structure.StructureSpec` stands at the
frame's centre); at Z = 0 it is at the frame's height. Only the plugs carry proximity geometry
(compliant hydroelastic, so that the plug meets the WAAM structure's non-convex mesh); every
other shape is visual. Masses are assumed (25 kg in all, as :class:`ClimberModel`).
"""

from __future__ import annotations

import math
from pathlib import Path

from .insertion import CurrentModel
from .robot import ClimberModel
from .structure import StructureSpec

#: models/climber/ in the source tree (package data of ``ura.models``).
MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "climber"
SDF_NAME = "cm3dp.sdf"

#: The 14 actuated joints, in the order of :data:`JOINT_NAMES` (the board-model order).
JOINT_NAMES = ("torch_x", "torch_y") + tuple(
    f"leg{i}_{a}" for i in range(1, 5) for a in ("z", "x", "clamp"))

#: Plug proximity: compliant hydroelastic (modulus [Pa], Hunt-Crossley dissipation [s/m]).
PLUG_HYDROELASTIC_MODULUS = 5.0e7
PLUG_DISSIPATION = 5.0
PLUG_MU = 0.2
PLUG_LENGTH = 0.045  # [m]
CLAMP_TRAVEL = (-0.003, 0.003)  # [m] clamp screw
TORCH_EFFORT = 60.0  # [N]

#: Assumed masses [kg].
MASS = {"frame": 13.0, "torch_carriage": 1.0, "torch": 1.2, "carriage": 1.8, "plug": 0.6,
        "screw": 0.05}


def _f(*xs: float) -> str:
    return " ".join(f"{x:.6g}" if abs(x) > 1e-12 else "0" for x in xs)


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12,
            m * (sx * sx + sy * sy) / 12)


def _inertial(m: float, size: tuple[float, float, float], pose=(0.0, 0.0, 0.0)) -> str:
    ixx, iyy, izz = _box_inertia(m, *size)
    return (f"      <inertial>\n        <pose>{_f(*pose)} 0 0 0</pose>\n"
            f"        <mass>{m:.6g}</mass>\n        <inertia><ixx>{ixx:.6g}</ixx><ixy>0</ixy>"
            f"<ixz>0</ixz><iyy>{iyy:.6g}</iyy><iyz>0</iyz><izz>{izz:.6g}</izz></inertia>\n"
            "      </inertial>\n")


def _visual_box(name: str, size, pose=(0.0, 0.0, 0.0), rgba=(0.6, 0.6, 0.65, 1.0),
                rpy=(0.0, 0.0, 0.0)) -> str:
    return (f"      <visual name=\"{name}\">\n        <pose>{_f(*pose, *rpy)}</pose>\n"
            f"        <geometry><box><size>{_f(*size)}</size></box></geometry>\n"
            f"        <material><diffuse>{_f(*rgba)}</diffuse></material>\n      </visual>\n")


def _visual_cyl(name: str, radius: float, length: float, pose, rpy, rgba) -> str:
    return (f"      <visual name=\"{name}\">\n        <pose>{_f(*pose, *rpy)}</pose>\n"
            f"        <geometry><cylinder><radius>{radius:.6g}</radius>"
            f"<length>{length:.6g}</length></cylinder></geometry>\n"
            f"        <material><diffuse>{_f(*rgba)}</diffuse></material>\n      </visual>\n")


def _visual_sphere(name: str, radius: float, pose, rgba) -> str:
    return (f"      <visual name=\"{name}\">\n        <pose>{_f(*pose)} 0 0 0</pose>\n"
            f"        <geometry><sphere><radius>{radius:.6g}</radius></sphere></geometry>\n"
            f"        <material><diffuse>{_f(*rgba)}</diffuse></material>\n      </visual>\n")


def _joint(name: str, parent: str, child: str, axis, lower: float, upper: float,
           effort: float, pose_in_child=(0.0, 0.0, 0.0), damping: float = 0.0) -> str:
    return (f"    <joint name=\"{name}\" type=\"prismatic\">\n"
            f"      <pose relative_to=\"{child}\">{_f(*pose_in_child)} 0 0 0</pose>\n"
            f"      <parent>{parent}</parent>\n      <child>{child}</child>\n"
            f"      <axis>\n        <xyz expressed_in=\"__model__\">{_f(*axis)}</xyz>\n"
            f"        <limit><lower>{lower:.6g}</lower><upper>{upper:.6g}</upper>"
            f"<effort>{effort:.6g}</effort></limit>\n"
            f"        <dynamics><damping>{damping:.6g}</damping></dynamics>\n"
            "      </axis>\n    </joint>\n")


def plug_tip_home(leg: int, model: ClimberModel | None = None,
                  current: CurrentModel | None = None,
                  spec: StructureSpec | None = None) -> tuple[float, float, float]:
    """(x, y, z) [m] in F of leg ``leg``'s plug tip at X = Z = 0: on the hole axis through
    the column's face centre, ``standoff`` in front of the outer face."""
    model = model or ClimberModel()
    current = current or CurrentModel()
    spec = spec or StructureSpec()
    d = model.leg(leg).insertion_dir
    r = spec.outer_edge / 2 + current.standoff
    return (-d[0] * r, -d[1] * r, 0.0)


def plug_tip_inserted(leg: int, x_inserted: float = 0.030, model: ClimberModel | None = None,
                      current: CurrentModel | None = None,
                      spec: StructureSpec | None = None) -> tuple[float, float, float]:
    """(x, y, z) [m] in F of leg ``leg``'s plug tip fully inserted (X = ``x_inserted``, the
    sequencer's ``ClimbConfig.x_inserted``), Z = 0: where the anchored leg holds the frame,
    i.e. the lever arm of Eq. 2.6 for this robot (the plugs anchor near the frame centre)."""
    model = model or ClimberModel()
    d = model.leg(leg).insertion_dir
    x, y, z = plug_tip_home(leg, model, current, spec)
    return (x + d[0] * x_inserted, y + d[1] * x_inserted, z)


def climber_sdf(model: ClimberModel | None = None, current: CurrentModel | None = None,
                spec: StructureSpec | None = None) -> str:
    """SDF 1.9 text of the CM3DP (see the module docstring)."""
    model = model or ClimberModel()
    current = current or CurrentModel()
    spec = spec or StructureSpec()
    out = ['<?xml version="1.0"?>',
           "<!-- GENERATED by `python -m ura.systems.climber.model` from the thesis Ch. 2 "
           "dimensions; do not edit. -->",
           '<sdf version="1.9">', '  <model name="cm3dp">']
    out += _frame_sdf(model)
    for leg in model.legs:
        out += _leg_sdf(leg, model, current, spec)
    out += ["  </model>", "</sdf>", ""]
    return "\n".join(s.rstrip("\n") for s in out)


_GREY, _DARK, _BLUE = (0.7, 0.7, 0.72, 1.0), (0.25, 0.25, 0.28, 1.0), (0.2, 0.35, 0.8, 1.0)


def _frame_sdf(model: ClimberModel) -> list[str]:
    """The frame link (two rectangular modules, posts, IMU) and the torch's X-Y axes."""
    fr = model.frame
    hx, hy = fr.l_x / 2, fr.l_y / 2
    beam = 0.02
    grey, dark, blue = _GREY, _DARK, _BLUE
    out: list[str] = []
    body = ['    <link name="frame">\n', _inertial(MASS["frame"], (fr.l_x, fr.l_y, 0.06))]
    # two rectangular modules (lower: the legs' coupling plates, upper: the X-Y axes)
    for k, z in enumerate((0.0, 0.06)):
        body += [
            _visual_box(f"beam_x_pos_{k}", (beam, fr.l_y + beam, beam), (hx, 0, z), grey),
            _visual_box(f"beam_x_neg_{k}", (beam, fr.l_y + beam, beam), (-hx, 0, z), grey),
            _visual_box(f"beam_y_pos_{k}", (fr.l_x, beam, beam), (0, hy, z), grey),
            _visual_box(f"beam_y_neg_{k}", (fr.l_x, beam, beam), (0, -hy, z), grey)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            body.append(_visual_box(f"post_{sx:+d}{sy:+d}", (beam, beam, 0.06),
                                    (sx * hx, sy * hy, 0.03), grey))
    body.append(_visual_box("imu", (0.03, 0.02, 0.008), (hx - 0.03, 0.0, 0.014), blue))
    body.append("    </link>\n")
    out.append("".join(body))
    # torch axes on the top module
    (tx0, tx1), (ty0, ty1) = fr.torch_travel
    out.append('    <link name="torch_carriage">\n'
               '      <pose relative_to="frame">0 0 0.075 0 0 0</pose>\n'
               + _inertial(MASS["torch_carriage"], (0.04, fr.l_y, 0.02))
               + _visual_box("gantry", (0.04, fr.l_y, 0.015), (0, 0, 0), dark)
               + "    </link>\n")
    out.append(_joint("torch_x", "frame", "torch_carriage", (1, 0, 0), tx0, tx1, TORCH_EFFORT))
    out.append('    <link name="torch">\n'
               '      <pose relative_to="torch_carriage">0 0 0.02 0 0 0</pose>\n'
               + _inertial(MASS["torch"], (0.05, 0.05, 0.12), (0, 0, -0.03))
               + _visual_cyl("torch_body", 0.012, 0.12, (0, 0, -0.03), (0, 0, 0),
                             (0.8, 0.5, 0.1, 1.0))
               + _visual_box("torch_block", (0.05, 0.05, 0.03), (0, 0, 0.0), dark)
               + "    </link>\n")
    out.append(_joint("torch_y", "torch_carriage", "torch", (0, 1, 0), ty0, ty1, TORCH_EFFORT))
    out.append('    <frame name="torch_tcp" attached_to="torch">\n'
               '      <pose relative_to="torch">0 0 -0.1 0 0 0</pose>\n    </frame>\n')
    return out


def _leg_sdf(leg, model: ClimberModel, current: CurrentModel, spec: StructureSpec) -> list[str]:
    """One leg: carriage (vertical axis), plug (horizontal axis), clamp screw and spheres."""
    grey, dark = _GREY, _DARK
    r_p = current.plug_radius
    out: list[str] = []
    i = leg.index
    mx, my = leg.mount_xy
    d = leg.insertion_dir
    tip = plug_tip_home(i, model, current, spec)
    # carriage: at the corner, with an arm reaching the hole axis behind the plug
    back = (tip[0] - d[0] * 0.07, tip[1] - d[1] * 0.07)  # rail start behind the plug
    ax, ay = back[0] - mx, back[1] - my
    arm_len = math.hypot(ax, ay)
    arm_yaw = math.atan2(ay, ax)
    rail_yaw = math.atan2(d[1], d[0])
    vz = leg.vertical.travel
    hz = leg.horizontal.travel
    out.append(
        f'    <link name="leg{i}_carriage">\n'
        f'      <pose relative_to="frame">{_f(mx, my, 0.0)} 0 0 0</pose>\n'
        + _inertial(MASS["carriage"], (0.05, 0.05, 0.15))
        + _visual_box("vertical_actuator", (0.04, 0.04, 0.16), (0, 0, 0.02), dark)
        + _visual_box("arm", (arm_len, 0.025, 0.02), (ax / 2, ay / 2, -0.02), grey,
                      (0, 0, arm_yaw))
        + _visual_box("rail", (0.08, 0.03, 0.02), (ax + d[0] * 0.02, ay + d[1] * 0.02,
                                                   -0.02), dark, (0, 0, rail_yaw))
        + "    </link>\n")
    out.append(_joint(f"leg{i}_z", "frame", f"leg{i}_carriage", (0, 0, 1), vz[0], vz[1],
                      leg.vertical.max_force))
    # plug: tip at the link origin, body behind it along -insertion_dir
    plug_rpy = (0.0, math.pi / 2, rail_yaw)  # cylinder z axis -> insertion direction
    out.append(
        f'    <link name="leg{i}_plug">\n'
        f'      <pose relative_to="frame">{_f(*tip)} 0 0 0</pose>\n'
        + _inertial(MASS["plug"], (0.03, 0.03, 0.06))
        + _visual_cyl("plug", r_p, PLUG_LENGTH,
                      (-d[0] * PLUG_LENGTH / 2, -d[1] * PLUG_LENGTH / 2, 0), plug_rpy,
                      (0.75, 0.55, 0.35, 1.0))
        + _visual_box("slider", (0.05, 0.035, 0.03),
                      (-d[0] * (PLUG_LENGTH + 0.025), -d[1] * (PLUG_LENGTH + 0.025), 0),
                      dark, (0, 0, rail_yaw))
        + f'      <collision name="plug_collision">\n'
        f"        <pose>{_f(-d[0] * PLUG_LENGTH / 2, -d[1] * PLUG_LENGTH / 2, 0, *plug_rpy)}"
        "</pose>\n"
        f"        <geometry><cylinder><radius>{r_p:.6g}</radius>"
        f"<length>{PLUG_LENGTH:.6g}</length></cylinder></geometry>\n"
        "        <drake:proximity_properties>\n"
        "          <drake:compliant_hydroelastic/>\n"
        f"          <drake:hydroelastic_modulus>{PLUG_HYDROELASTIC_MODULUS:.6g}"
        "</drake:hydroelastic_modulus>\n"
        f"          <drake:mesh_resolution_hint>0.02</drake:mesh_resolution_hint>\n"
        f"          <drake:hunt_crossley_dissipation>{PLUG_DISSIPATION:.6g}"
        "</drake:hunt_crossley_dissipation>\n"
        f"          <drake:mu_dynamic>{PLUG_MU:.6g}</drake:mu_dynamic>\n"
        f"          <drake:mu_static>{PLUG_MU:.6g}</drake:mu_static>\n"
        "        </drake:proximity_properties>\n      </collision>\n"
        "    </link>\n")
    out.append(_joint(f"leg{i}_x", f"leg{i}_carriage", f"leg{i}_plug", d + (0.0,),
                      hz[0], hz[1], leg.horizontal.max_force))
    # clamp screw + the three locking spheres (Fig. 2.6) near the tip
    c = model.clamp
    out.append(
        f'    <link name="leg{i}_screw">\n'
        f'      <pose relative_to="leg{i}_plug">0 0 0 0 0 0</pose>\n'
        + _inertial(MASS["screw"], (0.01, 0.01, 0.03))
        + "".join(_visual_sphere(f"sphere{k}", c.sphere_radius,
                                 (-d[0] * 0.012, -d[1] * 0.012, 0)
                                 if k == 0 else
                                 (-d[0] * 0.012 + (-d[1]) * (r_p - c.sphere_radius) * s,
                                  -d[1] * 0.012 + d[0] * (r_p - c.sphere_radius) * s, 0),
                                 (0.85, 0.85, 0.9, 1.0))
                  for k, s in ((0, 0), (1, 1), (2, -1)))
        + "    </link>\n")
    out.append(_joint(f"leg{i}_clamp", f"leg{i}_plug", f"leg{i}_screw", d + (0.0,),
                      CLAMP_TRAVEL[0], CLAMP_TRAVEL[1], c.screw_force()))
    return out


def sdf_path() -> Path:
    """models/climber/cm3dp.sdf."""
    return MODEL_DIR / SDF_NAME


def write_sdf() -> Path:
    """(Re)write models/climber/cm3dp.sdf from :func:`climber_sdf`."""
    path = sdf_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(climber_sdf())
    return path


if __name__ == "__main__":
    print(write_sdf())
