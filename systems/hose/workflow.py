"""The hose inspection workflow of Fig. 1.16 as one state-machine LeafSystem (thesis Sec. 1.3.2).

Sequence: pick the hose from the collector (Sigma_EL) -> release it above the inclined support
(it slides to the mechanical stop, Sigma_SP) -> re-pick it at the stop (a repeatable grasp)
-> the Go/No-Go branch (spiral search of the Go unit's countersink, Go test, the same on the
No-Go unit, Eq. 1.6-1.9) and/or the cut-and-inspect branch (spiral into the cutter's support
block, cut, centring and focus under the microscope) -> drop in the accept or reject bin ->
home. Every failure ends in a named outcome (:data:`OUTCOME_NAMES`) and the SAFE phase: retract
the hose out of any block along the insertion axis, go home, hold (gripper closed, so the
sample is kept for the operator); nothing waits without a deadline (each phase has a timeout,
an overrun is the TIMEOUT outcome).

Ports. Inputs: ``centroid`` (2,) [m] and ``tcp_state`` (3,) [m] (the tactile station's); for
the cut-and-inspect branch ``cutter_status`` (2,) = [state (CUTTER_*), device code],
``inspect_status`` (4,) = [state (INSPECT_*), centring iterations, focus iterations, focus
metric] and ``inspect_tcp`` (3,) [m] (the arm target of the microscope's centring / focus
loop during INSPECT); those three are read only in that branch (leave them unconnected
without it). Outputs: ``tcp_desired`` (3,), ``gripper`` (1,), ``cutter_command`` (1,)
(1 = cut requested), ``inspect_request`` (1,) (1 = hose at the microscope),
``status`` (8,) = [phase, outcome, Go decision, No-Go decision, spiral attempts, centring
iterations, focus iterations, focus metric].
All state is the discrete state vector (layout in :class:`WorkflowSupervisor`). Units SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from .cell import CellLayout
from .gonogo import AMBIGUOUS, GO, NOGO, GoNoGoParams, gonogo_reset, gonogo_step, verdict
from .spiral import (
    EXHAUSTED,
    FOUND,
    N_PROBE,
    SEARCH_FAULT,
    SEARCHING,
    SpiralParams,
    probe_reset,
    spiral_start,
    spiral_step,
)

PHASES = ("to_collector", "pick", "to_support", "release", "to_stop", "repick", "to_unit",
          "search", "test", "to_cutter", "cut_search", "cut", "to_microscope", "inspect",
          "to_bin", "drop", "to_home", "done", "safe")
PH = {n: i for i, n in enumerate(PHASES)}
OUTCOME_NAMES = ("running", "accepted", "rejected", "spiral_exhausted", "gonogo_ambiguous",
                 "cutter_fault", "focus_not_reached", "pick_failed", "timeout", "tactile_fault")
OC = {n: i for i, n in enumerate(OUTCOME_NAMES)}
CUTTER_IDLE, CUTTER_BUSY, CUTTER_DONE, CUTTER_FAULT = range(4)
INSPECT_IDLE, INSPECT_RUNNING, INSPECT_OK, INSPECT_FOCUS_FAILED, INSPECT_DEFECT = range(5)
# state layout
_PH, _OC, _T, _GO, _NOGO, _UNIT, _ATT, _GRIP, _CUT, _CIT, _FIT, _FC = range(12)
_CMD = 12
_RET = 15  # (3,) retract point of SAFE
_SAFE = 18  # 1 once SAFE's retract is done (then home)
_SUB = 19
_NSUB = 3 + N_PROBE
_NX = _SUB + _NSUB


@dataclass(frozen=True)
class WorkflowParams:
    """Settings: which branches, the spiral and Go/No-Go parameters, the blocks used (names in
    the layout), timing [s], pose tolerance [m], the column length [m] from the grip to the
    hose tip (grip targets = block entrances minus it along the axis)."""

    gonogo: bool = True
    cut_and_inspect: bool = False
    spiral_D10: SpiralParams = SpiralParams(0.010)
    spiral_cutter: SpiralParams = SpiralParams(0.010)
    test: GoNoGoParams = GoNoGoParams()
    go_block: str = "go_d10"
    nogo_block: str = "nogo_d10"
    cutter_block: str = "cutter"
    column_length: float = 0.045
    grip_wait: float = 0.1
    slide_time: float = 0.5
    move_timeout: float = 5.0
    search_timeout: float = 30.0
    device_timeout: float = 30.0
    tol: float = 0.5e-3
    period: float = 0.02


class WorkflowSupervisor(LeafSystem):
    """Fig. 1.16 as one LeafSystem (module docstring). Discrete state (``_NX``,): [phase,
    outcome, time in phase, Go decision, No-Go decision, unit (0 Go, 1 No-Go, 2 cutter),
    spiral attempts, gripper, cut done, centring its, focus its, focus metric, command (3),
    SAFE retract point (3), SAFE retracted flag, sub-behaviour state (spiral / Go-No-Go)]."""

    def __init__(self, layout: CellLayout, params: WorkflowParams | None = None) -> None:
        super().__init__()
        self._L = layout
        self._q = params or WorkflowParams()
        if not (self._q.gonogo or self._q.cut_and_inspect):
            raise ValueError("workflow: enable the Go/No-Go and/or the cut-and-inspect branch")
        self._axis = np.array([1.0, 0.0, 0.0])
        self._lat = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        self._pts = {k: p.points() for k, p in (("d10", self._q.spiral_D10),
                                                 ("cut", self._q.spiral_cutter))}
        self._c = self.DeclareVectorInputPort("centroid", 2)
        self._tcp = self.DeclareVectorInputPort("tcp_state", 3)
        self._cut_in = self.DeclareVectorInputPort("cutter_status", 2)
        self._insp_in = self.DeclareVectorInputPort("inspect_status", 4)
        self._insp_tcp = self.DeclareVectorInputPort("inspect_tcp", 3)
        x0 = np.zeros(_NX)
        x0[_CMD:_CMD + 3] = layout.home
        self._xd = self.DeclareDiscreteState(BasicVector(x0))
        self.DeclarePeriodicDiscreteUpdateEvent(self._q.period, 0.0, self._update)
        deps = {self.xd_ticket()}

        def out(fn):
            return lambda c, o: o.SetFromVector(fn(c.get_discrete_state(self._xd).value()))

        self.DeclareVectorOutputPort("tcp_desired", 3, out(lambda x: x[_CMD:_CMD + 3]),
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("gripper", 1, out(lambda x: [x[_GRIP]]),
                                     prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("cutter_command", 1, out(
            lambda x: [1.0 if int(x[_PH]) == PH["cut"] else 0.0]), prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("inspect_request", 1, out(
            lambda x: [1.0 if int(x[_PH]) == PH["inspect"] else 0.0]),
            prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("status", 8, out(lambda x: [
            x[_PH], x[_OC], x[_GO], x[_NOGO], x[_ATT], x[_CIT], x[_FIT], x[_FC]]),
            prerequisites_of_calc=deps)

    # ------------------------------------------------------------------ helpers
    def _grip_hole(self, block: str) -> np.ndarray:
        return np.asarray(self._L.block(block).origin) - self._axis * self._q.column_length

    def _unit(self, x: np.ndarray) -> tuple[str, SpiralParams, np.ndarray]:
        u = int(x[_UNIT])
        if u == 2:
            return self._q.cutter_block, self._q.spiral_cutter, self._pts["cut"]
        name = self._q.go_block if u == 0 else self._q.nogo_block
        return name, self._q.spiral_D10, self._pts["d10"]

    def _go(self, x: np.ndarray, phase: str) -> None:
        x[_PH], x[_T] = PH[phase], 0.0

    def _fail(self, x: np.ndarray, outcome: str, tcp: np.ndarray) -> None:
        """Latch ``outcome`` and enter SAFE: retract to the block's approach x first."""
        x[_OC] = OC[outcome]
        ret = tcp.copy()
        name, sp, _ = self._unit(x)
        ret[0] = min(ret[0], self._grip_hole(name)[0] - sp.standoff)
        x[_RET:_RET + 3], x[_SAFE] = ret, 0.0
        self._go(x, "safe")

    def _move(self, x: np.ndarray, target: np.ndarray, tcp: np.ndarray, nxt: str) -> None:
        x[_CMD:_CMD + 3] = target
        if np.linalg.norm(tcp - target) < self._q.tol:
            self._go(x, nxt)
        elif x[_T] > self._q.move_timeout:
            self._fail(x, "timeout", tcp)

    # ------------------------------------------------------------------ update
    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._xd).value().copy()
        tcp = np.asarray(self._tcp.Eval(context), float)
        c = np.asarray(self._c.Eval(context), float)
        x[_T] += self._q.period
        ph = PHASES[int(x[_PH])]
        if ph in ("to_collector", "pick", "to_support", "release", "to_stop", "repick"):
            self._prepare(x, ph, tcp, c)
        elif ph in ("to_unit", "search", "test"):
            self._gonogo_branch(x, ph, tcp, c)
        elif ph in ("to_cutter", "cut_search", "cut", "to_microscope", "inspect"):
            self._cut_branch(x, ph, tcp, c, context)
        elif ph in ("to_bin", "drop", "to_home"):
            self._finish(x, ph, tcp)
        elif ph == "safe":
            ret = x[_RET:_RET + 3]
            if x[_SAFE] < 0.5 and np.linalg.norm(tcp - ret) < self._q.tol:
                x[_SAFE] = 1.0  # out of every block: now home
            x[_CMD:_CMD + 3] = self._L.home if x[_SAFE] > 0.5 else ret
        discrete_state.set_value(self._xd, x)

    def _prepare(self, x: np.ndarray, ph: str, tcp: np.ndarray, c: np.ndarray) -> None:
        """Pick from the collector, align on the support, re-pick at the stop (Fig. 1.15)."""
        L, q = self._L, self._q
        if ph == "to_collector":
            x[_GRIP] = 0.0
            self._move(x, np.asarray(L.collector), tcp, "pick")
        elif ph in ("pick", "repick"):
            x[_GRIP] = 1.0
            if x[_T] >= q.grip_wait:
                if not np.all(np.isfinite(c)):  # nothing on the pads: no hose in the grasp
                    self._fail(x, "pick_failed", tcp)
                else:
                    self._go(x, "to_support" if ph == "pick" else "to_unit")
                    x[_UNIT] = 0 if q.gonogo else 2
                    if ph == "repick" and not q.gonogo:
                        self._go(x, "to_cutter")
        elif ph == "to_support":
            self._move(x, np.asarray(L.support_release), tcp, "release")
        elif ph == "release":
            x[_GRIP] = 0.0
            if x[_T] >= q.slide_time:
                self._go(x, "to_stop")
        elif ph == "to_stop":
            self._move(x, np.asarray(L.support_stop), tcp, "repick")

    def _search(self, x: np.ndarray, tcp: np.ndarray, c: np.ndarray, nxt: str) -> None:
        name, sp, pts = self._unit(x)
        sub, cmd = spiral_step(x[_SUB:_SUB + _NSUB], sp, pts, self._grip_hole(name),
                               self._axis, self._lat, tcp, c)
        x[_SUB:_SUB + _NSUB], x[_CMD:_CMD + 3] = sub, cmd
        st = int(sub[0])
        if st == FOUND:
            x[_ATT] += sub[2]
            self._go(x, nxt)
        elif st == EXHAUSTED:
            x[_ATT] += sub[2]
            self._fail(x, "spiral_exhausted", tcp)
        elif st == SEARCH_FAULT:
            self._fail(x, "tactile_fault", tcp)
        elif x[_T] > self._q.search_timeout:
            self._fail(x, "timeout", tcp)

    def _gonogo_branch(self, x: np.ndarray, ph: str, tcp: np.ndarray, c: np.ndarray) -> None:
        name, sp, pts = self._unit(x)
        if ph == "to_unit":
            start = spiral_start(sp, pts, self._grip_hole(name), self._axis, self._lat, 0)
            self._move(x, start, tcp, "search")
            if int(x[_PH]) == PH["search"]:
                x[_SUB:_SUB + _NSUB] = np.concatenate([[SEARCHING, 0, 0], probe_reset()])
        elif ph == "search":
            self._search(x, tcp, c, "test")
            if int(x[_PH]) == PH["test"]:
                k = int(x[_SUB + 1])
                x[_SUB:_SUB + _NSUB] = 0.0
                x[_SUB:_SUB + 1 + N_PROBE] = gonogo_reset()
                x[_SUB + 1 + N_PROBE] = k  # the found point, kept for the test's start
        else:  # test
            k = int(x[_SUB + 1 + N_PROBE])
            start = spiral_start(sp, pts, self._grip_hole(name), self._axis, self._lat, k)
            sub, cmd = gonogo_step(x[_SUB:_SUB + 1 + N_PROBE], self._q.test, start,
                                   self._axis, tcp, c)
            x[_SUB:_SUB + 1 + N_PROBE], x[_CMD:_CMD + 3] = sub, cmd
            dec = int(sub[0])
            if dec == 0:
                if x[_T] > self._q.search_timeout:
                    self._fail(x, "timeout", tcp)
                return
            x[_GO if int(x[_UNIT]) == 0 else _NOGO] = dec
            if dec == AMBIGUOUS:
                self._fail(x, "gonogo_ambiguous", tcp)
            elif int(x[_UNIT]) == 0:
                x[_UNIT] = 1
                self._go(x, "to_unit")
            elif self._q.cut_and_inspect:
                x[_UNIT] = 2
                self._go(x, "to_cutter")
            else:
                self._go(x, "to_bin")

    def _cut_branch(self, x: np.ndarray, ph: str, tcp: np.ndarray, c: np.ndarray,
                    context: Context) -> None:
        name, sp, pts = self._unit(x)
        if ph == "to_cutter":
            start = spiral_start(sp, pts, self._grip_hole(name), self._axis, self._lat, 0)
            self._move(x, start, tcp, "cut_search")
            if int(x[_PH]) == PH["cut_search"]:
                x[_SUB:_SUB + _NSUB] = np.concatenate([[SEARCHING, 0, 0], probe_reset()])
        elif ph == "cut_search":
            self._search(x, tcp, c, "cut")
        elif ph == "cut":
            state = int(round(float(self._cut_in.Eval(context)[0])))
            if state == CUTTER_FAULT:
                self._fail(x, "cutter_fault", tcp)
            elif state == CUTTER_DONE and x[_T] > 2 * self._q.period:
                x[_CUT] = 1.0
                self._go(x, "to_microscope")
            elif x[_T] > self._q.device_timeout:
                self._fail(x, "cutter_fault", tcp)
        elif ph == "to_microscope":
            out = tcp.copy()
            out[0] = min(out[0], self._grip_hole(name)[0] - sp.standoff)
            if tcp[0] > out[0] + self._q.tol:  # first out of the cutter block along the axis
                x[_CMD:_CMD + 3] = out
            else:
                self._move(x, np.asarray(self._L.microscope), tcp, "inspect")
        else:  # inspect: the microscope's loop drives the arm
            st = np.asarray(self._insp_in.Eval(context), float)
            x[_CMD:_CMD + 3] = np.asarray(self._insp_tcp.Eval(context), float)
            x[_CIT], x[_FIT], x[_FC] = st[1], st[2], st[3]
            code = int(round(st[0]))
            if code == INSPECT_OK:
                self._go(x, "to_bin")
            elif code == INSPECT_DEFECT:
                x[_CUT] = 2.0  # defect (burr): reject
                self._go(x, "to_bin")
            elif code == INSPECT_FOCUS_FAILED:
                self._fail(x, "focus_not_reached", tcp)
            elif x[_T] > self._q.device_timeout:
                self._fail(x, "focus_not_reached", tcp)

    def accepted(self, x: np.ndarray) -> bool:
        """Whether the tests passed: Go/No-Go verdict (if run) and no defect (if inspected)."""
        ok = True
        if self._q.gonogo:
            ok = verdict(int(x[_GO]), int(x[_NOGO])) == "accept"
        if self._q.cut_and_inspect:
            ok = ok and int(x[_CUT]) == 1
        return ok

    def _finish(self, x: np.ndarray, ph: str, tcp: np.ndarray) -> None:
        ok = self.accepted(x)
        if ph == "to_bin":
            name, sp, _ = self._unit(x)
            if tcp[0] > self._grip_hole(name)[0] - sp.standoff + self._q.tol:
                out = tcp.copy()
                out[0] = self._grip_hole(name)[0] - sp.standoff
                x[_CMD:_CMD + 3] = out
                return
            self._move(x, np.asarray(self._L.accept_bin if ok else self._L.reject_bin), tcp,
                       "drop")
        elif ph == "drop":
            x[_GRIP] = 0.0
            if x[_T] >= self._q.grip_wait:
                self._go(x, "to_home")
        else:
            self._move(x, np.asarray(self._L.home), tcp, "done")
            if int(x[_PH]) == PH["done"]:
                x[_OC] = OC["accepted"] if ok else OC["rejected"]


def outcome_name(code: float) -> str:
    i = int(round(code))
    return OUTCOME_NAMES[i] if 0 <= i < len(OUTCOME_NAMES) else f"unknown({code!r})"


def decision_counts(go: float, nogo: float) -> dict[str, bool]:
    return {"go_passed": int(go) == GO, "nogo_passed": int(nogo) == NOGO}


__all__ = ["OUTCOME_NAMES", "PHASES", "WorkflowParams", "WorkflowSupervisor", "outcome_name",
           "decision_counts"]
