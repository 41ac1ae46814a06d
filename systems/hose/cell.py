"""The hose inspection cell: frames, geometry, the cell's contact model (thesis Sec. 1.3.1-1.3.3).

Frames (Fig. 1.14, 1.15), all in the cell frame (x = the insertion axis of every block, z up),
given by :class:`CellLayout` (the scenario places them):

* Sigma_EL, ``collector``: where a hose blown out of the extrusion line lies (its grip point);
* Sigma_SP, ``support_release`` / ``support_stop``: the inclined alignment support (released
  above it, the hose slides down to the mechanical stop, grip point ``support_stop``);
* Sigma_NoGo, ``blocks``: countersunk resin blocks (entrance centre = block frame origin,
  countersink diameter D, thickness to the narrow side, a pin behind it or none): the Go and
  No-Go units (D = 10 mm) and the spiral-search blocks (D = 10 and 5 mm);
* the cutter's support block (Sigma_C, a countersunk block without pin) and the microscope's
  focus point (Sigma_M): geometry placeholders (the devices are another module's);
* ``accept_bin`` / ``reject_bin`` / ``home``.

:class:`HoseCellModel` is the reduced plant of the cell seen by the tactile station's ports: the
hose grip (UR5e TCP with the Hand-E) tracks ``tcp_desired`` at a bounded speed; the hose is held
while the gripper is closed on it; its tip (``column_length`` ahead of the grasp, plus the
tip's offset in the grasp) meets the blocks: outside the countersink entrance the tip stops on
the face (axial column in series with the pads), inside it the cone guides the tip into the bore
and the pin's interference fit resists (:mod:`.fit`). The axial force shears the two pads
(k_shear each, ``ura.systems.tactile.connector.PadShearModel``) and displaces the grasp's
pressure field (a Hertz strip of the hose on the pad, Eq. 1.17-1.18, ``contact_length`` long)
along the hose; the ``pressure_field`` output feeds the tactile station's own
``TactileSensor`` -> ``TactileEstimator`` chain, whose centroid (Eq. 1.3) is what the
controllers read. So C_I comes out of the contact and the sensor model, not a formula.

Simplifications (stated): rigid-column hose (axial compliance only, no bending or buckling; the
DLO model may replace it), the cone's lateral guidance force is neglected, the hose slips in the
grasp above 2 mu F_clamp, release above the support = slide to the stop (deterministic, as the
stop is designed to make it), release elsewhere = the hose goes to the nearest bin or drops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from ura.models.hande import TACTILE_PADS
from ura.systems.tactile.connector import PadShearModel
from ura.systems.tactile.hertz import HertzLineContact
from ura.systems.tactile.taxels import ContactSamples

from .fit import HoseSpec, PinFit, face_stiffness, series_force

PAD_E, PAD_NU = 2.0e6, 0.47  # silicone of the pads (as the tactile bench)


@dataclass(frozen=True)
class BlockSpec:
    """A countersunk resin block: entrance centre ``origin`` (3,) [m], countersink diameter D
    [m], ``thickness`` [m] (entrance to the narrow side, where the pin's tip is), ``pin`` [m]
    diameter of its Go/No-Go pin (0 = none: a through bore), ``depth`` [m] of the bore
    (bottom stop), face half-size [m]."""

    origin: tuple[float, float, float]
    D: float
    thickness: float = 0.020
    pin: float = 0.0
    depth: float = 0.060
    half_size: float = 0.035


@dataclass(frozen=True)
class CellLayout:
    """Frames of the cell (module docstring) [m]."""

    collector: tuple[float, float, float] = (-0.30, 0.20, 0.05)
    support_release: tuple[float, float, float] = (-0.15, 0.25, 0.10)
    support_stop: tuple[float, float, float] = (-0.15, 0.20, 0.06)
    support_angle: float = math.radians(30.0)
    blocks: dict[str, BlockSpec] = field(default_factory=lambda: {
        "go_d10": BlockSpec((0.10, 0.00, 0.10), 0.010, pin=1.59e-3),
        "nogo_d10": BlockSpec((0.10, 0.06, 0.10), 0.010, pin=1.65e-3),
        "search_d10": BlockSpec((0.10, -0.06, 0.10), 0.010),
        "search_d5": BlockSpec((0.10, -0.12, 0.10), 0.005),
        "cutter": BlockSpec((0.10, 0.20, 0.10), 0.010, depth=0.08),
    })
    microscope: tuple[float, float, float] = (0.00, 0.35, 0.12)
    accept_bin: tuple[float, float, float] = (-0.30, -0.20, 0.08)
    reject_bin: tuple[float, float, float] = (-0.30, -0.30, 0.08)
    home: tuple[float, float, float] = (-0.10, 0.00, 0.20)

    def block(self, name: str) -> BlockSpec:
        if name not in self.blocks:
            raise KeyError(f"cell layout: no block {name!r}; blocks: {sorted(self.blocks)}")
        return self.blocks[name]

    def shifted(self, name: str, offset: np.ndarray) -> CellLayout:
        """This layout with block ``name`` moved by ``offset`` (3,) [m] (a placement error)."""
        b = self.block(name)
        o = tuple(float(v) for v in np.asarray(b.origin) + np.asarray(offset, float))
        blocks = dict(self.blocks)
        blocks[name] = BlockSpec(o, b.D, b.thickness, b.pin, b.depth, b.half_size)
        return CellLayout(self.collector, self.support_release, self.support_stop,
                          self.support_angle, blocks, self.microscope, self.accept_bin,
                          self.reject_bin, self.home)


@dataclass(frozen=True)
class GraspSpec:
    """The hose in the Hand-E: clamp force [N] per finger, contact length on the pad [m], tip
    ``column_length`` [m] ahead of the grasp, pad variant, pad friction."""

    clamp_force: float = 5.0
    contact_length: float = 0.012
    column_length: float = 0.045
    pad_variant: str = "5x5"
    mu_pad: float = 1.0

    def shear_model(self, hose: HoseSpec) -> PadShearModel:
        pad = TACTILE_PADS[self.pad_variant]
        return PadShearModel(PAD_E, PAD_NU, pad.thickness, pad.size, self.contact_length,
                             0.5 * hose.outer_diameter, self.clamp_force)

    def k_shear(self, hose: HoseSpec) -> float:
        """[N/m] one pad's shear stiffness (PadShearModel, 'spread' area)."""
        return self.shear_model(hose).stiffness("spread")


# hose locations
LOC_COLLECTOR, LOC_HELD, LOC_SUPPORT, LOC_ACCEPT, LOC_REJECT, LOC_DROPPED = range(6)
LOC_NAMES = {LOC_COLLECTOR: "collector", LOC_HELD: "held", LOC_SUPPORT: "support_stop",
             LOC_ACCEPT: "accept_bin", LOC_REJECT: "reject_bin", LOC_DROPPED: "dropped"}
CAPTURE_TOL = 3.0e-3  # [m] grip-point distance within which closing the gripper picks the hose
RELEASE_TOL = 0.02  # [m] distance to a drop place within which a release lands there
# state layout of HoseCellModel
_TCP, _HELD, _LOC, _GRIP, _OFF, _CAPT, _GPREV = 0, 3, 4, 5, 8, 11, 12
_NX = 13


class HoseCellModel(LeafSystem):
    """Reduced plant of the cell (module docstring).

    Input ports: ``tcp_desired`` (3,) [m], ``gripper`` (1,) (> 0.5 = close).
    Output ports: ``tcp_state`` (3,) [m]; ``pressure_field`` (abstract: ContactSamples in the
    pad frame, or None when nothing is held) for ``TactileSensor``; ``axial_force`` (1,) [N]
    (ground truth: the force the hose tip meets); ``hose_state`` (6,) = [location
    (LOC_NAMES), captured block index (-1 none), tip (3,) [m], held]; ``tip`` (3,) [m] the
    hose tip (held) or its resting place (e.g. for the microscope's scene).
    Discrete state (13,): tcp (3), held, location, hose grip point (3) when not held, tip
    offset in the grasp (3), captured block, previous gripper command; period ``period``.
    Fault injection (the workflow's failure paths): ``hose_present=False`` (the collector is
    empty), ``drop_depth`` [m] (the hose leaves the fingers that deep on a pin).
    """

    def __init__(self, layout: CellLayout, hose: HoseSpec, grasp: GraspSpec | None = None, *,
                 period: float = 0.02, speed: float = 0.25,
                 tcp0: np.ndarray | None = None, tip_offset_collector: np.ndarray = (0, 0, 0),
                 start_held: bool = False, tip_offset0: np.ndarray = (0, 0, 0),
                 hose_present: bool = True, drop_depth: float = math.inf) -> None:
        super().__init__()
        self._drop_depth = float(drop_depth)
        self._layout = layout
        self._hose = hose
        self._g = grasp or GraspSpec()
        self._h, self._v = float(period), float(speed)
        self._names = list(layout.blocks)
        self._blocks = [layout.blocks[n] for n in self._names]
        self._k_sh = self._g.k_shear(hose)
        self._k_col = face_stiffness(hose, self._g.column_length)
        self._k_fit = [PinFit(hose, b.pin).k_fit if b.pin > 0 else 0.0 for b in self._blocks]
        self._slip = hose.slip_force(self._g.clamp_force, self._g.mu_pad)
        self._off_collector = np.asarray(tip_offset_collector, float)
        pad = TACTILE_PADS[self._g.pad_variant]
        strip = HertzLineContact(self._g.clamp_force, 0.5 * hose.outer_diameter,
                                 PAD_E / (1 - PAD_NU**2), pad_size=pad.size,
                                 length=self._g.contact_length)
        pts, f = strip.point_loads(n_across=4, spacing=1.0e-3)
        self._pts, self._area = pts[0], np.full(f.shape[1], 1e-8)
        self._pressure = f[0] / self._area
        x0 = np.zeros(_NX)
        x0[_TCP:_TCP + 3] = layout.home if tcp0 is None else np.asarray(tcp0, float)
        x0[_LOC] = LOC_HELD if start_held else (LOC_COLLECTOR if hose_present
                                                 else LOC_DROPPED)
        x0[_HELD] = 1.0 if start_held else 0.0
        x0[_GRIP:_GRIP + 3] = layout.collector
        x0[_OFF:_OFF + 3] = tip_offset0 if start_held else self._off_collector
        x0[_CAPT] = -1
        x0[_GPREV] = 1.0 if start_held else 0.0
        self._xd = self.DeclareDiscreteState(BasicVector(x0))
        self._cmd = self.DeclareVectorInputPort("tcp_desired", 3)
        self._grip = self.DeclareVectorInputPort("gripper", 1)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        deps = {self.xd_ticket()}
        self.DeclareVectorOutputPort("tcp_state", 3, lambda c, o: o.SetFromVector(
            self._x(c)[_TCP:_TCP + 3]), prerequisites_of_calc=deps)
        self.DeclareAbstractOutputPort("pressure_field", lambda: Value[object](None),
                                       self._out_field, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("axial_force", 1, lambda c, o: o.SetFromVector(
            [self.force(self._x(c))]), prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("hose_state", 6, self._out_hose,
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("tip", 3, lambda c, o: o.SetFromVector(
            self._tip_or_rest(self._x(c))), prerequisites_of_calc=deps)

    # -- geometry and contact (pure functions of the state vector)
    @property
    def k_shear(self) -> float:
        return self._k_sh

    @property
    def block_names(self) -> list[str]:
        return list(self._names)

    def _x(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._xd).value()

    def tip(self, x: np.ndarray) -> np.ndarray:
        """(3,) [m] tip position implied by the grasp (before contact compliance)."""
        return x[_TCP:_TCP + 3] + [self._g.column_length, 0.0, 0.0] + x[_OFF:_OFF + 3]

    def _nearest(self, tip: np.ndarray) -> tuple[int, float, float]:
        """(block index, penetration past its face [m], lateral distance [m]) of the block
        whose face the tip is at (-1 if none)."""
        for i, b in enumerate(self._blocks):
            o = np.asarray(b.origin)
            lat = float(np.hypot(tip[1] - o[1], tip[2] - o[2]))
            pen = float(tip[0] - o[0])
            if lat < b.half_size and -0.01 < pen < b.depth + 0.05:
                return i, pen, lat
        return -1, 0.0, 0.0

    def force(self, x: np.ndarray) -> float:
        """[N] axial force on the hose tip (>= 0, capped by the grasp's slip force)."""
        if x[_HELD] < 0.5:
            return 0.0
        i, pen, _ = self._nearest(self.tip(x))
        if i < 0 or pen <= 0:
            return 0.0
        b = self._blocks[i]
        if int(x[_CAPT]) != i:  # on the face beside the countersink
            F = series_force(pen, self._k_col, 2 * self._k_sh)
        else:
            F = series_force(pen - b.thickness, self._k_fit[i], self._k_col, 2 * self._k_sh)
            F = F + series_force(pen - b.depth, self._k_col, 2 * self._k_sh)  # bore bottom
        return float(min(F, self._slip))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._x(context).copy()
        cmd = np.asarray(self._cmd.Eval(context), float)
        close = float(self._grip.Eval(context)[0]) > 0.5
        tip_before = self.tip(x)
        d = cmd - x[_TCP:_TCP + 3]
        n = float(np.linalg.norm(d))
        step = self._v * self._h
        x[_TCP:_TCP + 3] += d if n <= step else d * (step / n)
        self._grasp_logic(x, close)
        if x[_HELD] > 0.5:
            self._capture_logic(x, tip_before)
            self._slip_logic(x)
            self._drop_logic(x)
        x[_GPREV] = 1.0 if close else 0.0
        discrete_state.set_value(self._xd, x)

    def _grasp_logic(self, x: np.ndarray, close: bool) -> None:
        tcp = x[_TCP:_TCP + 3]
        was_closed = x[_GPREV] > 0.5
        if close and not was_closed and x[_HELD] < 0.5:
            loc = int(x[_LOC])
            if loc in (LOC_COLLECTOR, LOC_SUPPORT) and \
                    np.linalg.norm(tcp - x[_GRIP:_GRIP + 3]) < CAPTURE_TOL:
                x[_HELD], x[_LOC] = 1.0, LOC_HELD
                x[_OFF:_OFF + 3] = self._off_collector if loc == LOC_COLLECTOR else 0.0
        elif not close and was_closed and x[_HELD] > 0.5:
            x[_HELD], x[_CAPT] = 0.0, -1
            places = ((LOC_SUPPORT, self._layout.support_release, self._layout.support_stop),
                      (LOC_COLLECTOR, self._layout.collector, self._layout.collector),
                      (LOC_ACCEPT, self._layout.accept_bin, self._layout.accept_bin),
                      (LOC_REJECT, self._layout.reject_bin, self._layout.reject_bin))
            x[_LOC], x[_GRIP:_GRIP + 3] = LOC_DROPPED, tcp
            for loc, where, rest in places:
                if np.linalg.norm(tcp - np.asarray(where)) < RELEASE_TOL:
                    x[_LOC], x[_GRIP:_GRIP + 3] = loc, rest  # the support: slid to the stop
                    break

    def _capture_logic(self, x: np.ndarray, tip_before: np.ndarray) -> None:
        tip = self.tip(x)
        i, pen, lat = self._nearest(tip)
        if i < 0 or pen <= 0:
            x[_CAPT] = -1
            return
        o = np.asarray(self._blocks[i].origin)
        crossed = tip_before[0] - o[0] <= 0 < pen
        if crossed and lat < 0.5 * self._blocks[i].D:
            x[_CAPT] = i  # inside the countersink entrance: the cone guides the tip in

    def _slip_logic(self, x: np.ndarray) -> None:
        """Above the slip force the hose slides back in the grasp (tip offset shrinks)."""
        i, pen, _ = self._nearest(self.tip(x))
        if i < 0 or pen <= 0:
            return
        raw = self.force(x)
        if raw >= self._slip - 1e-9:
            x[_OFF] -= 0.5 * self._slip / (2 * self._k_sh + self._k_col)

    def _drop_logic(self, x: np.ndarray) -> None:
        """Fault injection ``drop_depth``: the hose is pulled out of the fingers once its tip is
        that deep [m] in a block with a pin (it stays in the block)."""
        i, pen, _ = self._nearest(self.tip(x))
        if i >= 0 and int(x[_CAPT]) == i and self._blocks[i].pin > 0 and pen > self._drop_depth:
            x[_GRIP:_GRIP + 3] = self.tip(x)
            x[_HELD], x[_LOC], x[_CAPT] = 0.0, LOC_DROPPED, -1

    def _out_field(self, context: Context, value: Value) -> None:
        x = self._x(context)
        if x[_HELD] < 0.5:
            value.set_value(None)
            return
        u = -0.5 * self.force(x) / self._k_sh  # each pad carries half, along the hose (pad y)
        pts = self._pts.copy()
        pts[:, 1] += u
        value.set_value(ContactSamples(pts, self._pressure, self._area))

    def _tip_or_rest(self, x: np.ndarray) -> np.ndarray:
        return self.tip(x) if x[_HELD] > 0.5 else x[_GRIP:_GRIP + 3]

    def _out_hose(self, context: Context, output: BasicVector) -> None:
        x = self._x(context)
        output.SetFromVector([x[_LOC], x[_CAPT], *self._tip_or_rest(x), x[_HELD]])


def cell_sdf(layout: CellLayout, name: str = "hose_cell") -> str:
    """SDF of the cell's geometry (visual + collision boxes, welded): collector tray, inclined
    support with its stop, the resin blocks (countersink marked by a disc of diameter D, pins),
    cutter and microscope placeholders."""
    items = []

    def box(n: str, pos: tuple, size: tuple, rgba: str, rpy: tuple = (0, 0, 0)) -> None:
        p = " ".join(f"{v:.6g}" for v in (*pos, *rpy))
        s = " ".join(f"{v:.6g}" for v in size)
        items.append(f'    <visual name="{n}"><pose>{p}</pose><geometry><box><size>{s}</size>'
                     f'</box></geometry><material><diffuse>{rgba}</diffuse></material></visual>\n'
                     f'    <collision name="{n}_c"><pose>{p}</pose><geometry><box><size>{s}'
                     f'</size></box></geometry></collision>\n')

    def cyl(n: str, pos: tuple, r: float, length: float, rgba: str, rpy: tuple) -> None:
        p = " ".join(f"{v:.6g}" for v in (*pos, *rpy))
        items.append(f'    <visual name="{n}"><pose>{p}</pose><geometry><cylinder><radius>'
                     f'{r:.6g}</radius><length>{length:.6g}</length></cylinder></geometry>'
                     f'<material><diffuse>{rgba}</diffuse></material></visual>\n')

    c = layout.collector
    box("collector_tray", (c[0], c[1], c[2] - 0.01), (0.12, 0.08, 0.005), "0.6 0.6 0.65 1")
    s, a = layout.support_stop, layout.support_angle
    box("support_plate", (s[0] + 0.04, s[1] + 0.02, s[2] - 0.012), (0.12, 0.05, 0.004),
        "0.7 0.7 0.75 1", (0.0, -a, 0.0))
    box("support_stop", (s[0] - 0.02, s[1], s[2] - 0.005), (0.005, 0.05, 0.02), "0.3 0.3 0.3 1")
    for n, b in layout.blocks.items():
        o = b.origin
        box(f"{n}_block", (o[0] + b.thickness / 2, o[1], o[2]),
            (b.thickness, 2 * b.half_size, 2 * b.half_size), "0.85 0.8 0.55 1")
        cyl(f"{n}_countersink", (o[0] - 1e-4, o[1], o[2]), b.D / 2, 1e-3, "0.2 0.2 0.2 1",
            (0.0, math.pi / 2, 0.0))
        if b.pin > 0:
            box(f"{n}_pin_block", (o[0] + b.thickness + 0.03, o[1], o[2]),
                (0.02, 2 * b.half_size, 2 * b.half_size), "0.75 0.7 0.5 1")
            cyl(f"{n}_pin", (o[0] + b.thickness + 0.01, o[1], o[2]), b.pin / 2, 0.02,
                "0.8 0.8 0.85 1", (0.0, math.pi / 2, 0.0))
    cut = layout.blocks.get("cutter")
    if cut is not None:
        o = cut.origin
        box("cutter_body", (o[0] + 0.05, o[1], o[2] - 0.04), (0.08, 0.06, 0.05), "0.2 0.3 0.6 1")
    m = layout.microscope
    cyl("microscope", (m[0], m[1], m[2] + 0.06), 0.015, 0.10, "0.15 0.15 0.15 1", (0, 0, 0))
    for n, p in (("accept_bin", layout.accept_bin), ("reject_bin", layout.reject_bin)):
        box(n, (p[0], p[1], p[2] - 0.04), (0.08, 0.08, 0.005),
            "0.2 0.7 0.2 1" if n == "accept_bin" else "0.8 0.2 0.2 1")
    body = "".join(items)
    return (f'<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="{name}">\n'
            f'    <static>true</static>\n  <link name="cell">\n{body}  </link>\n'
            f'  </model>\n</sdf>\n')


__all__ = ["BlockSpec", "CellLayout", "GraspSpec", "HoseCellModel", "LOC_NAMES", "cell_sdf"]
