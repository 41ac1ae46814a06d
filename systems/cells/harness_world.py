"""The harness cell's surroundings as seen by the controller (thesis Sec. 1.2.2, 1.2.4-1.2.5):
the connector in its holder, the wires at the clips, the taping points, and the inspection.

The plant holds the arms only (no finger / gun / wire bodies); these models act on what the
arms' measured TCPs do, and nothing of them acts back on the plant:

* **Holder fins** (Sec. 1.2.2, Fig. 1.7): the connector, grasped, is pulled along the holder's
  track (s [m] from the track's start, along the pull axis). Force on the wires::

      F(s) = F_g                                        s < s_e - FIN_ENGAGE
           = F_g + F_fin (s - s_e + FIN_ENGAGE) / (FIN_ENGAGE - FIN_PASS)   fins deflect
           = F_g                                        s_e - FIN_PASS <= s < s_e (locked)
           = F_g + K_STOP (s - s_e)                     s >= s_e: the cage's end stop

  with s_e = the track length, F_fin the holder's FEA fin force (~15 N 6-pin, ~11 N 10/11-pin),
  F_g the guides' friction. The connector is locked once s passed s_e - FIN_PASS (the teeth
  are behind the fins). The tactile indicator (Eq. 1.4, the shear centroid displacement) is
  modelled as the pads' surface shift F / K_TACTILE, K_TACTILE = 2 k_shear of the project's
  pad shear model (:class:`~ura.systems.tactile.connector.PadShearModel`, the two pads in
  parallel) with the connector_pull bench's inputs (``PAD_SHEAR``: the Hand-E 5x5 pad's 3 mm
  silicone layer, E = 2 MPa, nu = 0.47, a R = 2 mm plug over 12 mm, 15 N clamp): 61.8 N/mm,
  the threshold 0.2 mm at 12.4 N (the connector_pull scenario stops at 12.2 N). Nothing of the
  thesis's 15-20 N goes in, so whether a holder locks is a PREDICTION: the 10/11-pin fins (1 +
  11 N) stay under the threshold and lock; the 6-pin fins (1 + 15 N) pass it first: the pull
  stops at ~12.4 N before the teeth are through (not locked). The thesis's 15-20 N would need
  75-100 N/mm (tests sweep it: it locks for K >= (F_g + F_fin) / 0.2 mm = 80 N/mm). Above
  ``SLIP_FORCE`` (30 N, the thesis's slipping limit) the grasp slips and the connector stays
  where it was.
* **Wires at the clips** (Fig. 1.8c): for every (route, clip) pass the TCP's crossing of the
  clip's y-z plane (clip frame) is recorded; the wire bundle (diameter d sqrt(n) of its n wires)
  is captured by the V-entry when |y| <= entry/2 - r and z <= ENTRY_TOP, and pulled past the
  tab into the seat by the routing tension when also |y| <= width/2 - r and z <= SEAT_PULL;
  captured but not seated, it rests on the retention tab; otherwise the clip is missed.
  ``unseated_clips`` (fault injection) makes the tab catch a captured bundle there.
* **Push** (Sec. 1.2.5): a TCP at the clip (|x| <= length/2 + 4 mm) lower than
  -PUSH_DEPTH + PUSH_TOL seats the bundles resting on that clip's tab, if the finger (half
  width ``PUSH_FINGER_HALF``) comes down beside the clip's side walls or over its passage; a
  finger over a side wall (a clip displaced sideways from where the robot believes it is)
  stops on the wall's top (z = 0) and seats nothing. The side (y) of the lowest point is
  recorded.
* **Tape**: the auxiliary TCP's closest distance to the gun frame of each tape op, and at
  that point the angle between the measured tool z (input ``auxiliary.tool_z``) and the
  planned one (Sigma_t x GUN_MOUNT: -z of Sigma_t): a gun at the right place but turned
  (e.g. the mount's RotX(pi) missing, or x_rot the wrong way) is caught by the angle.

:class:`HarnessInspector` is the inspection's "camera": it DRAWS the world's stored per-pass
state, it does not sense anything. At the schedule's inspection times the wire geometry this
world computed (each bundle's recorded crossing y in the clip frame, and the height its status
puts it at: in the seat, resting on the tab, or beside the clip on the board,
:func:`wire_polylines`) is rendered as a synthetic top-down depth cloud
(:func:`~.harness_inspect.synthetic_cloud`, with depth noise) and
:func:`~.harness_inspect.inspect_clips` classifies that cloud, each clip with its expected
passes as slots (planned lateral position, bundle diameter). The verdict comes from the cloud
alone; the cloud never reads a verdict. The real cell would give a Zivid cloud of real wires.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from ura.models.hande import TACTILE_PADS
from ura.systems.tactile.connector import PadShearModel

from .harness_config import HarnessConfig
from .harness_inspect import ClipCompartment, GeometricClipCheck, inspect_clips, synthetic_cloud
from .harness_model import board_extent
from .harness_plan import GUN_MOUNT, PUSH_DEPTH, TRACK_LENGTH, PlannedOp, taping_frame

F_GUIDE = 1.0  # [N] friction of the guiding elements (assumed)
FIN_ENGAGE = 0.006  # [m] before the track's end where the fins start to deflect (assumed)
FIN_PASS = 0.002  # [m] before the end where the teeth pass the fins: locked (assumed)
K_STOP = 20e3  # [N/m] the cage's end stop with the wires' and grasp's compliance (assumed)
#: The connector grasp's pad shear model: the connector_pull bench's inputs (ura.diagrams.
#: scenario_tactile.TactileSpec defaults, diagrams/tactile/apps.py: Hand-E 5x5 pad, plug R = 2 mm,
#: plug length 12 mm capped at the pad, 15 N clamp; tests check they agree).
PAD_SHEAR = PadShearModel(E=2.0e6, nu=0.47, thickness=TACTILE_PADS["5x5"].thickness,
                          pad_size=TACTILE_PADS["5x5"].size,
                          contact_length=min(0.012, TACTILE_PADS["5x5"].size[1]), radius=2.0e-3,
                          clamp_force=15.0)
#: [N/m] pull force per indicator displacement: both pads' shear stiffness (61.8 N/mm)
K_TACTILE = 2.0 * PAD_SHEAR.stiffness()
SLIP_FORCE = 30.0  # [N] (Sec. 1.2.5)
ENTRY_TOP = 0.008  # [m] height of the V-entry above the tab
SEAT_PULL = 0.002  # [m] TCP height above the tab up to which the tension seats the wires
PUSH_TOL = 0.0015  # [m]
END_TOL = 0.001  # [m] a TCP this close to a clip's y-z plane has reached it
PUSH_FINGER_HALF = 0.002  # [m] half width of the pushing fingertip across the clip (assumed)
SEATED, ON_TAB, MISSED = 1.0, 2.0, 3.0
_INS, _PASS, _CLIP, _TAPE = 5, 5, 3, 2  # state entries per insert, pass, clip, tape


def fin_force(s: float, fin: float) -> float:
    """Force F(s) [N] on the grasped wires at pull depth s [m] (module docstring)."""
    s_e = TRACK_LENGTH
    if s < s_e - FIN_ENGAGE:
        return F_GUIDE
    if s < s_e - FIN_PASS:
        return F_GUIDE + fin * (s - s_e + FIN_ENGAGE) / (FIN_ENGAGE - FIN_PASS)
    if s < s_e:
        return F_GUIDE
    return F_GUIDE + K_STOP * (s - s_e)


@dataclass(frozen=True)
class Pass:
    """A route's bundle through one clip."""

    op: int  # plan index of the route
    clip: str
    offset: float  # [m] the route's lateral offset
    diameter: float  # [m] of the bundle
    lateral: float = 0.0  # [m] planned crossing's y in the clip frame: the bundle's slot


class _Layout:
    """Offsets of the world state's blocks."""

    def __init__(self, inserts: list[int], passes: list[Pass], clips: tuple[str, ...],
                 tapes: list[int]) -> None:
        self.inserts, self.passes, self.clips, self.tapes = inserts, passes, clips, tapes
        self.ins0 = 0
        self.pass0 = self.ins0 + _INS * len(inserts)
        self.clip0 = self.pass0 + _PASS * len(passes)
        self.tape0 = self.clip0 + _CLIP * len(clips)
        self.size = self.tape0 + _TAPE * len(tapes)

    def x0(self) -> np.ndarray:
        x = np.zeros(self.size)
        for i in range(len(self.passes)):
            x[self.pass0 + _PASS * i] = np.nan  # previous clip-frame x of the TCP
        x[self.clip0:self.tape0:_CLIP] = np.inf  # lowest push height at each clip
        x[self.tape0::_TAPE] = np.inf  # closest distance to the gun frame
        x[self.tape0 + 1::_TAPE] = np.nan  # tool-axis angle there
        return x

    def tape(self, x: np.ndarray, j: int) -> np.ndarray:
        """[closest distance to the gun frame [m], tool-axis angle there [rad]] of tape j."""
        return x[self.tape0 + _TAPE * j:self.tape0 + _TAPE * (j + 1)]

    def insert(self, x: np.ndarray, i: int) -> np.ndarray:
        """[s, F, peak F, locked, slipped] of insert i (a view)."""
        return x[self.ins0 + _INS * i:self.ins0 + _INS * (i + 1)]

    def pass_(self, x: np.ndarray, j: int) -> np.ndarray:
        """[prev x, status, y, z, crossed] of pass j (a view)."""
        return x[self.pass0 + _PASS * j:self.pass0 + _PASS * (j + 1)]

    def clip(self, x: np.ndarray, c: int) -> np.ndarray:
        """[lowest TCP z at the clip, pushes that seated something, the TCP's y there]
        (a view; clip frame [m])."""
        return x[self.clip0 + _CLIP * c:self.clip0 + _CLIP * (c + 1)]


def passes_of(cfg: HarnessConfig, plans: list[PlannedOp]) -> list[Pass]:
    out = []
    for p in plans:
        if p.op.op != "route":
            continue
        b = cfg.branches[p.op.branch]
        first, last = p.op.wires or (0, b.pins - 1)
        d = b.wire_diameter * math.sqrt(last - first + 1)
        lat = p.info.get("clip_lateral_m", {})
        out += [Pass(p.index, c, p.op.offset, d, lat.get(c, 0.0)) for c in p.info["clips"]]
    return out


class HarnessWorld(LeafSystem):
    """Inputs ``manipulation.tcp`` / ``auxiliary.tcp`` (3,) [m] measured TCPs,
    ``auxiliary.tool_z`` (3,) the auxiliary tool's measured z axis, ``active`` (3,)
    (:class:`~.harness_exec.HarnessExecutor`). Outputs ``indicator`` (1,) [m], ``state`` (the
    world state vector, :class:`_Layout`), ``force`` (1,) [N] on the grasped wires."""

    def __init__(self, cfg: HarnessConfig, plans: list[PlannedOp], clip_frames: dict,
                 period: float, unseated_clips: tuple[str, ...] = (),
                 compartment: ClipCompartment | None = None, k_tactile: float = K_TACTILE,
                 ) -> None:
        super().__init__()
        self.cfg, self.plans = cfg, plans
        self.k_tactile = float(k_tactile)  # [N/m] (a parameter, not state)
        self.c = compartment or ClipCompartment()
        self.frames = clip_frames
        self.unseated = set(unseated_clips)
        inserts = [p.index for p in plans if p.op.op == "insert"]
        tapes = [p.index for p in plans if p.op.op == "tape"]
        self.layout = _Layout(inserts, passes_of(cfg, plans), tuple(clip_frames), tapes)
        self._gun = {p.index: taping_frame(cfg, p.op) for p in plans if p.op.op == "tape"}
        self._x = self.DeclareDiscreteState(self.layout.x0())
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._tcp = {a: self.DeclareVectorInputPort(f"{a}.tcp", 3)
                     for a in ("manipulation", "auxiliary")}
        self._tool_z = self.DeclareVectorInputPort("auxiliary.tool_z", 3)
        self._active = self.DeclareVectorInputPort("active", 3)
        self.DeclareVectorOutputPort("indicator", 1, self._indicator, {self.xd_ticket()})
        self.DeclareVectorOutputPort("force", 1, self._force, {self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "state", self.layout.size,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._x).get_value()),
            {self.xd_ticket()})

    def _current_force(self, x: np.ndarray) -> float:
        return max((self.layout.insert(x, i)[1] for i in range(len(self.layout.inserts))),
                   default=0.0)

    def _force(self, c: Context, out: BasicVector) -> None:
        out.SetFromVector([self._current_force(c.get_discrete_state(self._x).get_value())])

    def _indicator(self, c: Context, out: BasicVector) -> None:
        out.SetFromVector([self._current_force(c.get_discrete_state(self._x).get_value())
                           / self.k_tactile])

    def _update(self, c: Context, xd: DiscreteValues) -> None:
        x = c.get_discrete_state(self._x).get_value().copy()
        op, corr, tau = self._active.Eval(c)
        p = self._tcp["manipulation"].Eval(c)
        L = self.layout
        for i in range(len(L.inserts)):
            L.insert(x, i)[1] = 0.0  # the force acts only while the connector is grasped
        if op >= 0:
            plan = self.plans[int(op)]
            kind = plan.op.op
            if kind == "insert":
                self._insert(x, plan, p, tau)
            elif kind == "route":
                self._route(x, plan, p)
            elif kind == "push":
                self._push(x, plan.op.clip, p)
            else:
                st = L.tape(x, L.tapes.index(plan.index))
                T = self._gun[plan.index]
                d = np.linalg.norm(self._tcp["auxiliary"].Eval(c) - T[:3, 3])
                if d < st[0]:
                    z_plan = T[:3, :3] @ GUN_MOUNT[:, 2]
                    z = np.asarray(self._tool_z.Eval(c), float)
                    cos = float(z @ z_plan) / max(float(np.linalg.norm(z)), 1e-12)
                    st[0], st[1] = d, math.acos(min(1.0, max(-1.0, cos)))
        elif corr >= 0:
            self._push(x, L.clips[int(corr)], p)
        xd.set_value(self._x, x)

    def _insert(self, x: np.ndarray, plan: PlannedOp, p: np.ndarray, tau: float) -> None:
        info = plan.info
        st = self.layout.insert(x, self.layout.inserts.index(plan.index))
        if not info["pull_start_s"] <= tau <= info["pull_end_s"] or st[4] > 0.5:
            return
        start = plan.trajectory.evaluate(np.array([info["pull_start_s"]])).p[0]
        s = max(float(np.dot(p - start, np.asarray(info["pull_direction"]))), st[0])
        F = fin_force(s, info["fin_force_N"])
        if F > SLIP_FORCE:
            st[4] = 1.0  # the wires slip out of the fingers; the connector stays
            return
        st[0], st[1], st[2] = s, F, max(st[2], F)
        if s >= TRACK_LENGTH - FIN_PASS:
            st[3] = 1.0

    def _route(self, x: np.ndarray, plan: PlannedOp, p: np.ndarray) -> None:
        c = self.c
        for j, ps in enumerate(self.layout.passes):
            if ps.op != plan.index:
                continue
            st = self.layout.pass_(x, j)
            X = self.frames[ps.clip]
            pc = X[:3, :3].T @ (p - X[:3, 3])
            # through the clip's y-z plane, or onto it (a route ends at its last clip)
            crossed = (np.isfinite(st[0]) and st[0] * pc[0] <= 0.0 and st[0] != pc[0]) or (
                abs(pc[0]) <= END_TOL)
            st[0] = pc[0]
            if not crossed or st[4] > 0.5 or abs(pc[1]) > c.length * 3:
                continue
            r = ps.diameter / 2
            st[2], st[3], st[4] = pc[1], pc[2], 1.0
            if abs(pc[1]) <= c.entry_width / 2 - r and pc[2] <= ENTRY_TOP:
                seat = abs(pc[1]) <= c.width / 2 - r and pc[2] <= SEAT_PULL
                st[1] = ON_TAB if (not seat or ps.clip in self.unseated) else SEATED
            else:
                st[1] = MISSED

    def _push(self, x: np.ndarray, clip: str, p: np.ndarray) -> None:
        X = self.frames[clip]
        pc = X[:3, :3].T @ (p - X[:3, 3])
        k = self.layout.clips.index(clip)
        st = self.layout.clip(x, k)
        if abs(pc[0]) > self.c.length / 2 + 0.004:
            return
        c = self.c
        on_wall = (c.width / 2 - PUSH_FINGER_HALF < abs(pc[1])
                   < c.width / 2 + c.wall + PUSH_FINGER_HALF)
        z = max(pc[2], 0.0) if on_wall else pc[2]  # a wall under the finger stops it
        if z < st[0]:
            st[0], st[2] = z, pc[1]
        if z <= -PUSH_DEPTH + PUSH_TOL:
            seated = False
            for j, ps in enumerate(self.layout.passes):
                pj = self.layout.pass_(x, j)
                if ps.clip == clip and pj[1] == ON_TAB:
                    pj[1], seated = SEATED, True
            st[1] += 1.0 if seated else 0.0


def wire_polylines(layout: _Layout, x: np.ndarray, frames: dict,
                   compartment: ClipCompartment) -> tuple[list[np.ndarray], list[float]]:
    """World centre lines (a 12 cm straight piece through each clip) and diameters of every
    bundle where the world state says it is: y = its recorded crossing (kept inside the seat
    when seated / on the tab), z from its status (the seat's middle, resting on the tab, on the
    board beside the clip). Drawn from the world's state, never from an inspection result."""
    c, lines, diams = compartment, [], []
    for j, ps in enumerate(layout.passes):
        st = layout.pass_(x, j)
        if st[4] < 0.5:
            continue
        r = ps.diameter / 2
        y = float(np.clip(st[2], -(c.width / 2 - r), c.width / 2 - r))
        if st[1] == SEATED:
            z = 0.5 * (c.seat_low + c.seat_high)
        elif st[1] == ON_TAB:
            z = r + 0.5 * c.tab_clearance
        else:  # beside the clip, on the board
            y = math.copysign(max(abs(st[2]), c.width / 2 + c.wall + r), st[2] or 1.0)
            z = -frames[ps.clip][2, 3] + r
        local = np.array([[-0.06, y, z], [0.06, y, z]])
        X = frames[ps.clip]
        lines.append(local @ X[:3, :3].T + X[:3, 3])
        diams.append(ps.diameter)
    return lines, diams


class HarnessInspector(LeafSystem):
    """At each inspection time (first update at or after it): the synthetic cloud of the world
    state, inspected per clip. Input ``world_state``; outputs ``failed`` (C,) of the latest
    inspection (1 = failed, only clips some route passes), ``probabilities`` (2 C,) of the
    first and the second inspection (NaN before / for clips no route passes).

    The cloud is drawn in the world's (actual) clip frames; the crops are taken at
    ``crop_frames``, the configured clip frames (thesis Sec. 1.2.4: "given the known clip
    poses"), which are what the robot believes; default: the world's."""

    def __init__(self, world: HarnessWorld, times: tuple[float, float], period: float,
                 noise_std: float = 0.2e-3, seed: int = 0, crop_frames: dict | None = None,
                 ) -> None:
        super().__init__()
        self.world, self.times = world, times
        self.crop_frames = dict(crop_frames or world.frames)
        self.noise, self.seed = noise_std, seed
        cfg = world.cfg
        lo, hi = board_extent(cfg)
        B = cfg.bench.matrix()
        corners = np.array([[lo[0], lo[1], 0, 1], [hi[0], hi[1], 0, 1]]) @ B.T
        self.bench_xy = ((min(corners[:, 0]), max(corners[:, 0])),
                         (min(corners[:, 1]), max(corners[:, 1])))
        self.bench_z = float(B[2, 3])
        nc = len(world.layout.clips)
        self._routed = np.array([any(p.clip == c for p in world.layout.passes)
                                 for c in world.layout.clips])
        # state: [done (2), failed (C), p (2 C)]
        self._x = self.DeclareDiscreteState(np.concatenate([np.zeros(2 + nc),
                                                             np.full(2 * nc, np.nan)]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._w = self.DeclareVectorInputPort("world_state", world.layout.size)
        self.DeclareVectorOutputPort(
            "failed", max(nc, 1),
            lambda c, o: o.SetFromVector(self._state(c)[2:2 + max(nc, 1)]), {self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "probabilities", 2 * nc,
            lambda c, o: o.SetFromVector(self._state(c)[2 + nc:]), {self.xd_ticket()})

    def _state(self, c: Context) -> np.ndarray:
        return c.get_discrete_state(self._x).get_value()

    def inspect(self, world_state: np.ndarray, k: int) -> np.ndarray:
        """(C,) probabilities of the clips (NaN where no route passes)."""
        w = self.world
        lines, diams = wire_polylines(w.layout, world_state, w.frames, w.c)
        cloud = synthetic_cloud(w.frames, lines, diams, self.bench_z, self.bench_xy,
                                noise_std=self.noise, rng=np.random.default_rng(self.seed + k),
                                compartment=w.c)
        frames = {c: self.crop_frames[c]
                  for c, r in zip(w.layout.clips, self._routed, strict=True) if r}
        slots = {c: tuple((ps.lateral, ps.diameter) for ps in w.layout.passes if ps.clip == c)
                 for c in frames}
        res = inspect_clips(cloud, frames, {c: GeometricClipCheck(compartment=w.c,
                                                                  slots=slots[c])
                                            for c in frames}, compartment=w.c)
        return np.array([res[c].probability if c in res else np.nan for c in w.layout.clips])

    def _update(self, c: Context, xd: DiscreteValues) -> None:
        x = self._state(c).copy()
        t = c.get_time()
        nc = len(self.world.layout.clips)
        for k, tk in enumerate(self.times):
            if x[k] < 0.5 and t >= tk:
                p = self.inspect(self._w.Eval(c), k)
                x[k] = 1.0
                x[2 + nc + k * nc:2 + nc + (k + 1) * nc] = p
                x[2:2 + nc] = np.where(self._routed, (np.nan_to_num(p, nan=1.0) < 0.5), 0.0)
        xd.set_value(self._x, x)


__all__ = ["K_TACTILE", "PAD_SHEAR", "PUSH_FINGER_HALF", "SLIP_FORCE", "HarnessInspector",
           "HarnessWorld", "Pass", "fin_force", "passes_of", "wire_polylines"]
