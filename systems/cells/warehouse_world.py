"""The simulated surroundings of the warehouse cell: the Komax release point, the clips and
where every cable is (thesis Sec. 1.5.1, 1.5.4).

:class:`WarehouseWorld` answers what the arm's sensors would see: what is between the
fingertips (``object_diameter``, for :class:`~ura.systems.cells.gripper_2fg7.Gripper2FG7`) and
the insertion force a wrist F/T sensor would read while a held cable is pushed into a clip
pair (``insertion_force``, the clip model of :mod:`ura.systems.cells.clips`, both clips
summed). The clip force is a signal, it does not act on the plant (the station's plant has no
warehouse geometry).

Each contact of a held cable with a clip pair is one insertion attempt with its own seeded
draw (placement error: lateral and yaw, per clip; printed-ABS scatter of E, mu and the tabs'
yield strain), as in :func:`ura.systems.cells.clips.simulate_insertions`. Outcomes: an offset
beyond the guides' capture jams on the guide tabs (the force climbs at ``jam_stiffness``);
otherwise the force follows the clip's curve, and past the snap the cable is seated; if a tab
strained past its yield strain that clip does not retain the cable (``yield_events``: seated
attempts with a yielded tab, ground truth). The controller sees it only through the force:
a seated cable lifted back above the snap line while still gripped is resisted by each intact
clip (:func:`~ura.systems.cells.clips.pull_force`, read as a negative insertion force: a
pull), by nothing at a yielded one. Releasing a seated cable puts it in the slot (if a tab
yielded: lost, ``not_retained``), at the delivery point delivers it, anywhere else drops it
(rejected). Every contact after a withdrawal (the TCP back above the clips' first contact by
``withdraw_height``) is a new attempt with a new draw (a retry meets fresh tabs: the model
does not carry a yielded tab over to the next attempt).

Ports: inputs ``tcp_position`` (3,) [m] (world), ``gripper_status`` (4,) (the 2FG7's);
outputs ``object_diameter`` (1,) [m] (NaN: nothing), ``insertion_force`` (1,) [N],
``world_log`` (7,) = (held cable or -1, cables at the Komax, cables in slots, not retained,
rejected, delivered, yield events), ``delivered_order`` (n,) cable indices in delivery order
(-1 pad).
State: one abstract :class:`WorldState`, updated every ``period``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State

from .clips import (
    AbsMaterial,
    ClipGeometry,
    PlacementError,
    insertion_force,
    opening,
    pull_force,
    pull_out_lift,
    snap_depth,
    tab_stiffness,
    tab_strain,
)
from .warehouse import FillPlan

FILL, UNLOAD = "fill", "unload"


@dataclass(frozen=True)
class CellGeometry:
    """Where things are, as TCP positions in the world [m]."""

    komax_release: tuple[float, float, float] = (0.45, -0.30, 0.20)
    # TCP position at first contact with the clips of slot (0, 0, level 0); the slots
    # follow the plan's layout (x along a row, y across rows, z up).
    warehouse_origin: tuple[float, float, float] = (0.30, 0.25, 0.10)
    delivery: tuple[float, float, float] = (0.0, 0.45, 0.20)
    approach_height: float = 0.05  # above a pick / contact point
    grasp_tol: float = 0.005  # TCP within this of a cable to grip it
    jam_stiffness: float = 5.0e4  # the envelope on the guide tabs [N/m]
    withdraw_height: float = 0.004  # above first contact: the attempt is over [m]

    def contact(self, plan: FillPlan, slot_index: int) -> np.ndarray:
        """(3,) TCP position at first contact with the clips of plan slot ``slot_index``."""
        return np.asarray(self.warehouse_origin) + plan.slots[slot_index].centre(plan.layout)


@dataclass(frozen=True)
class WorldState:
    where: tuple[str, ...]  # per cable: komax / held / slot / lost / rejected / delivered
    occupied: tuple[tuple[int, int], ...]  # (slot index, cable) for the cables in slots
    next_komax: int
    held: int = -1
    attempts: tuple[int, ...] = ()
    contact_slot: int = -1  # slot of the current attempt (-1: none)
    seated: bool = False
    overloaded: bool = False
    yielded: tuple[bool, bool] = (False, False)  # per clip: a tab strained past yield
    sample: tuple[float, ...] = ()  # e1, e2, E1, E2, mu1, mu2, eps_y x4
    gripped: bool = False
    delivered: tuple[int, ...] = field(default_factory=tuple)
    not_retained: int = 0
    rejected: int = 0
    yield_events: int = 0  # seated attempts with a yielded tab (ground truth)

    def __deepcopy__(self, memo: dict) -> WorldState:
        # immutable (frozen, tuples of numbers and strings): Drake's state copies share it
        return self


class WarehouseWorld(LeafSystem):
    """Komax, clips and cables (module docstring)."""

    def __init__(self, plan: FillPlan, diameters: list[float], mode: str = FILL, *,
                 geometry: CellGeometry | None = None, clip: ClipGeometry | None = None,
                 material: AbsMaterial | None = None, error: PlacementError | None = None,
                 seed: int = 0, period: float = 0.005) -> None:
        super().__init__()
        if mode not in (FILL, UNLOAD):
            raise ValueError(f"mode must be '{FILL}' or '{UNLOAD}', got {mode!r}")
        self.plan, self.mode, self.seed = plan, mode, seed
        self.diameters = [float(d) for d in diameters]
        self.geometry = geometry or CellGeometry()
        self.clip = clip or ClipGeometry()
        self.material = material or AbsMaterial()
        self.error = error or PlacementError()
        n = len(self.diameters)
        # the Komax hands the cables out in the plan's fill order (its slots' order)
        self._production = [s.cable for s in plan.slots]
        self._contacts = np.array([self.geometry.contact(plan, k) for k in range(len(plan.slots))])
        if mode == FILL:
            state0 = WorldState(("komax",) * n, (), 0, attempts=(0,) * n)
        else:
            slot_cable = tuple((k, s.cable) for k, s in enumerate(plan.slots))
            where = ["rejected"] * n
            for _, c in slot_cable:
                where[c] = "slot"
            state0 = WorldState(tuple(where), slot_cable, n, attempts=(0,) * n)
        self._state = self.DeclareAbstractState(AbstractValue.Make(state0))
        self._tcp = self.DeclareVectorInputPort("tcp_position", 3)
        self._grip = self.DeclareVectorInputPort("gripper_status", 4)
        deps = {self.abstract_state_ticket(self._state), self._tcp.ticket()}
        self.DeclareVectorOutputPort("object_diameter", 1, self._object, deps)
        self.DeclareVectorOutputPort("insertion_force", 1, self._force, deps)
        self.DeclareVectorOutputPort("world_log", 7, self._log,
                                     {self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort("delivered_order", max(n, 1), self._order,
                                     {self.abstract_state_ticket(self._state)})
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    # ------------------------------------------------------------------ queries
    def _st(self, context: Context) -> WorldState:
        return context.get_abstract_state(int(self._state)).get_value()

    def _free_slot_cable(self, st: WorldState, tcp: np.ndarray) -> tuple[int, int]:
        """(slot index, cable) of a slot cable at the TCP with nothing on top; (-1, -1)."""
        occ = dict(st.occupied)
        for k, cable in st.occupied:
            if np.linalg.norm(self._contacts[k] - tcp) > self.geometry.grasp_tol + 0.01:
                continue
            s = self.plan.slots[k]
            above = [j for j in occ if self.plan.slots[j].block == s.block
                     and self.plan.slots[j].level > s.level]
            if not above:
                return k, cable
        return -1, -1

    def _graspable(self, st: WorldState, tcp: np.ndarray) -> tuple[int, int]:
        """(cable, slot index or -1) the fingertips would close on at ``tcp``; (-1, -1)."""
        near_komax = np.linalg.norm(tcp - np.asarray(self.geometry.komax_release))
        if st.next_komax < len(self.diameters) and near_komax <= self.geometry.grasp_tol:
            return self._production[st.next_komax], -1
        k, cable = self._free_slot_cable(st, tcp)
        return cable, k

    def _near_slot(self, tcp: np.ndarray) -> int:
        """The slot whose clips are under the TCP (within the approach region), or -1; of
        the levels of a block, the one nearest the TCP's height."""
        if not len(self._contacts):
            return -1
        dxy = np.linalg.norm(self._contacts[:, :2] - tcp[:2], axis=1)
        dz = tcp[2] - self._contacts[:, 2]
        ok = (dxy <= 0.01) & (dz >= -0.02) & (dz <= self.geometry.approach_height)
        if not ok.any():
            return -1
        return int(np.flatnonzero(ok)[np.argmin(np.abs(dz[ok]))])

    def _offsets(self, st: WorldState, tcp: np.ndarray) -> np.ndarray:
        k = st.contact_slot
        return np.asarray(st.sample[:2]) + (tcp[1] - self._contacts[k, 1])

    def _draw(self, cable: int, attempt: int) -> tuple[float, ...]:
        rng = np.random.default_rng([self.seed, cable, attempt])
        err, mat = self.error, self.material
        lateral = err.lateral_std * rng.standard_normal()
        yaw = math.radians(err.yaw_std_deg) * rng.standard_normal()
        e = [lateral - 0.5 * err.clip_pitch * yaw, lateral + 0.5 * err.clip_pitch * yaw]

        def scatter(mean: float, cov: float, size: int) -> list[float]:
            return list(mean * np.clip(1.0 + cov * rng.standard_normal(size), 0.2, None))

        return tuple(e + scatter(mat.youngs_modulus, mat.youngs_cov, 2)
                     + scatter(mat.friction, mat.friction_cov, 2)
                     + scatter(mat.yield_strain, mat.yield_cov, 4))

    def _jammed(self, offsets: np.ndarray) -> bool:
        return bool(np.any(np.abs(offsets) > self.clip.guide_capture))

    # ------------------------------------------------------------------ outputs
    def _object(self, context: Context, out: BasicVector) -> None:
        st, tcp = self._st(context), self._tcp.Eval(context)
        cable = st.held if st.held >= 0 else self._graspable(st, tcp)[0]
        out.SetFromVector([self.diameters[cable] if cable >= 0 else math.nan])

    def _force(self, context: Context, out: BasicVector) -> None:
        out.SetFromVector([self.force(self._st(context), self._tcp.Eval(context))])

    def force(self, st: WorldState, tcp: np.ndarray) -> float:
        """Insertion force [N] of the held cable at ``tcp`` (0 without a contact)."""
        if st.held < 0 or st.contact_slot < 0:
            return 0.0
        depth = float(self._contacts[st.contact_slot, 2] - tcp[2])
        if depth <= 0:
            return 0.0
        offsets = self._offsets(st, tcp)
        if self._jammed(offsets):
            return 2.0 * self.geometry.jam_stiffness * depth
        d = self.diameters[st.held]
        total = 0.0
        if st.seated:
            return self._seated_force(st, depth, d)
        for i in range(2):
            m = replace(self.material, youngs_modulus=st.sample[2 + i],
                        friction=st.sample[4 + i])
            total += float(insertion_force(np.array([depth]), self.clip, d, m, self.error,
                                           offset=float(offsets[i]))[0])
        return total  # the two clips of the cable's ends

    def _seated_force(self, st: WorldState, depth: float, d: float) -> float:
        """A seated cable: the limit tab below the seat, the intact clips' pull resistance
        (negative) above the snap line, nothing in between."""
        snap = snap_depth(self.clip, d, self.error)
        if depth >= snap:
            f = insertion_force(np.array([depth]), self.clip, d, self.material, self.error)[0]
            return 2.0 * float(f)  # 0 in the seat, the limit tab below it
        total = 0.0
        for i in range(2):
            if st.yielded[i]:
                continue
            m = replace(self.material, youngs_modulus=st.sample[2 + i],
                        friction=st.sample[4 + i])
            total -= float(pull_force(np.array([snap - depth]), self.clip, d, m, self.error)[0])
        return total

    def _log(self, context: Context, out: BasicVector) -> None:
        st = self._st(context)
        out.SetFromVector([st.held, len(self.diameters) - st.next_komax, len(st.occupied),
                           st.not_retained, st.rejected, len(st.delivered), st.yield_events])

    def _order(self, context: Context, out: BasicVector) -> None:
        st = self._st(context)
        order = np.full(out.size(), -1.0)
        order[:len(st.delivered)] = st.delivered
        out.SetFromVector(order)

    # ------------------------------------------------------------------ update
    def _update(self, context: Context, state: State) -> None:
        st = self._st(context)
        tcp = np.asarray(self._tcp.Eval(context), dtype=float)
        gripped = bool(self._grip.Eval(context)[3] > 0.5)
        if gripped and not st.gripped and st.held < 0:
            st = self._pick(st, tcp)
        elif not gripped and st.gripped and st.held >= 0:
            st = self._release(st, tcp)
        if st.held >= 0:
            st = self._track_insertion(st, tcp)
        st = replace(st, gripped=gripped)
        state.get_mutable_abstract_state(int(self._state)).set_value(st)

    def _pick(self, st: WorldState, tcp: np.ndarray) -> WorldState:
        cable, k = self._graspable(st, tcp)
        if cable < 0:
            return st
        where = list(st.where)
        where[cable] = "held"
        if k < 0:
            return replace(st, where=tuple(where), held=cable, next_komax=st.next_komax + 1)
        occupied = tuple(p for p in st.occupied if p[0] != k)
        return replace(st, where=tuple(where), held=cable, occupied=occupied)

    def _release(self, st: WorldState, tcp: np.ndarray) -> WorldState:
        where = list(st.where)
        c = st.held
        base = dict(held=-1, contact_slot=-1, seated=False, overloaded=False,
                    yielded=(False, False))
        if st.contact_slot >= 0 and st.seated:
            if st.overloaded:
                where[c] = "lost"
                return replace(st, where=tuple(where), not_retained=st.not_retained + 1, **base)
            where[c] = "slot"
            return replace(st, where=tuple(where), **base,
                           occupied=st.occupied + ((st.contact_slot, c),))
        if np.linalg.norm(tcp - np.asarray(self.geometry.delivery)) <= 0.02:
            where[c] = "delivered"
            return replace(st, where=tuple(where), delivered=st.delivered + (c,), **base)
        where[c] = "rejected"
        return replace(st, where=tuple(where), rejected=st.rejected + 1, **base)

    def _track_insertion(self, st: WorldState, tcp: np.ndarray) -> WorldState:
        if self.mode == UNLOAD:
            return st
        if st.contact_slot < 0:
            k = self._near_slot(tcp)
            if k < 0 or tcp[2] > self._contacts[k, 2]:
                return st
            attempts = list(st.attempts)
            attempts[st.held] += 1
            return replace(st, attempts=tuple(attempts), contact_slot=k, seated=False,
                           overloaded=False, yielded=(False, False),
                           sample=self._draw(st.held, attempts[st.held]))
        depth = float(self._contacts[st.contact_slot, 2] - tcp[2])
        if depth < -self.geometry.withdraw_height:  # withdrawn: the attempt is over
            return replace(st, contact_slot=-1, seated=False, overloaded=False,
                           yielded=(False, False))
        offsets = self._offsets(st, tcp)
        d = self.diameters[st.held]
        snap = snap_depth(self.clip, d, self.error)
        if st.seated:
            if not all(st.yielded) and snap - depth >= pull_out_lift(self.clip, d, self.error):
                # pulled back out of the intact tabs
                return replace(st, seated=False, overloaded=False, yielded=(False, False))
            return st
        if self._jammed(offsets) or depth < snap:
            return st
        big = opening(self.clip, d, self.error.finger_envelope)
        yielded = []
        for i in range(2):
            _, kx = tab_stiffness(self.clip, st.sample[2 + i])
            kg = self.error.lateral_stiffness
            y = min(abs(float(offsets[i])) * kg / (kg + 2.0 * kx), big)
            strains = (tab_strain(self.clip, big + y), tab_strain(self.clip, big - y))
            yielded.append(any(s > st.sample[6 + 2 * i + j] for j, s in enumerate(strains)))
        overloaded = any(yielded)
        return replace(st, seated=True, overloaded=overloaded, yielded=tuple(yielded),
                       yield_events=st.yield_events + overloaded)


__all__ = ["FILL", "UNLOAD", "CellGeometry", "WarehouseWorld", "WorldState"]
