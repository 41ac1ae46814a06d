"""Execution of the harness plan on two arms (thesis Sec. 1.2.5): the schedule and the executor.

:func:`build_schedule` lays the planned operations (:mod:`.harness_plan`) out in time on their
arms: before each operation its arm makes a transfer (a quintic-law line + SLERP from where it
is to the operation's first pose, ``TRANSFER_TIME``), the other arm holds. After the sequence a
first inspection (:mod:`.harness_world` ``HarnessInspector``) at ``t_inspect``; then up to
``max_corrections`` slots, each a transfer + the corrective push of the next failed clip
(Sec. 1.2.5, "errors trigger local corrective actions"); the final inspection at ``t_final``.

:class:`HarnessExecutor` (one LeafSystem for both arms) follows each arm's TCP reference by
differential inverse kinematics on the commanded joint positions (the arms are position
controlled, UR-style)::

    qdot = J^T (J J^T + lambda^2 I)^-1 [w_ref + K e_R ; v_ref + K e_p],   q_cmd += h qdot

with J the (6, n) spatial Jacobian of the TCP in the world, e_p the position error [m], e_R the
rotation vector of R_ref R^T [rad] (Eq. 4.43), both of the commanded configuration, joint rates
clipped to ``QDOT_MAX`` and positions to the limits. The connector pull stops when the tactile
indicator (input, [m]) passes the plan's 0.2 mm threshold (Sec. 1.2.5): the reference is held
there to the pull's planned end, the retreat is shifted by the pull it did not make, and the
next transfer starts from where the retreat ended. All state in the Context: commanded joints,
the stop (time, pull offset), the latched list of failed clips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from ura import models
from ura.systems.trajectories.quaternion import quat_conjugate, quat_log, quat_multiply, slerp

from .harness_plan import INDICATOR_STOP, PlannedOp

TRANSFER_TIME = 1.5  # [s] between two operations of one arm
INSPECT_TIME = 0.5  # [s] after the sequence's end: the first inspection
QDOT_MAX = 2.0  # [rad/s]
GAIN = 10.0  # [1/s] K of the CLIK law
DAMPING = 0.01  # lambda of the damped least squares [m]
TCP_OFFSET = 0.16  # [m] along tool0's z: fingertips / taping gun (assumed)
ARMS = ("manipulation", "auxiliary")


@dataclass
class Segment:
    """One arm's motion over [t0, t1] (executor time): a transfer (``op`` None unless it leads
    to an op) or a planned op (``plan``); corrective slots carry ``slot`` >= 0."""

    arm: str
    kind: str  # "transfer", "op", "corrective_transfer", "corrective"
    t0: float
    t1: float
    plan: PlannedOp | None = None
    p0: np.ndarray | None = None
    q0: np.ndarray | None = None
    p1: np.ndarray | None = None
    q1: np.ndarray | None = None
    slot: int = -1


@dataclass
class Schedule:
    segments: list[Segment]
    t_inspect: float
    t_final: float
    slot_t0: list[float]  # corrective slot starts
    corrective: dict[str, PlannedOp]  # clip -> its push, planned from t = 0
    clips: tuple[str, ...]  # order of the failed-clip mask

    def op_window(self, index: int) -> tuple[float, float]:
        s = next(s for s in self.segments if s.kind == "op" and s.plan.index == index)
        return s.t0, s.t1


def _start(plan: PlannedOp) -> tuple[np.ndarray, np.ndarray]:
    s = plan.trajectory.evaluate(np.array([plan.t0]))
    return s.p[0], s.q[0]


def _end(plan: PlannedOp) -> tuple[np.ndarray, np.ndarray]:
    s = plan.trajectory.evaluate(np.array([plan.tf]))
    return s.p[0], s.q[0]


def build_schedule(plans: list[PlannedOp], start: dict[str, tuple[np.ndarray, np.ndarray]],
                   corrective: dict[str, PlannedOp], max_corrections: int,
                   transfer_time: float = TRANSFER_TIME) -> Schedule:
    """Segments of both arms (module docstring); ``start``: arm -> (p (3,), q wxyz (4,))."""
    park = {arm: (np.asarray(p, float), np.asarray(q, float)) for arm, (p, q) in start.items()}
    pose, parked = dict(park), {arm: True for arm in park}
    segs, t = [], 0.0

    def park_arm(arm: str, t: float) -> float:
        if parked[arm]:
            return t
        segs.append(Segment(arm, "transfer", t, t + transfer_time, None, *pose[arm],
                            *park[arm]))
        pose[arm], parked[arm] = park[arm], True
        return t + transfer_time

    for plan in plans:
        for other in park:
            if other != plan.arm:
                t = park_arm(other, t)  # out of the way first (the arms collide)
        p1, q1 = _start(plan)
        p0, q0 = pose[plan.arm]
        segs.append(Segment(plan.arm, "transfer", t, t + transfer_time, plan, p0, q0, p1, q1))
        t += transfer_time
        segs.append(Segment(plan.arm, "op", t, t + plan.tf - plan.t0, plan))
        t += plan.tf - plan.t0
        pose[plan.arm], parked[plan.arm] = _end(plan), False
    for arm in park:  # both parked for the camera and the corrective pushes
        t = park_arm(arm, t)
    t_inspect = t + INSPECT_TIME
    push_time = max((p.tf - p.t0 for p in corrective.values()), default=0.0)
    slots = [t_inspect + INSPECT_TIME + k * (transfer_time + push_time)
             for k in range(max_corrections)]
    t_final = (slots[-1] + transfer_time + push_time if slots else t_inspect) + INSPECT_TIME
    return Schedule(segs, t_inspect, t_final, slots, corrective, tuple(corrective))


def _quintic(u: float) -> tuple[float, float]:
    u = min(max(u, 0.0), 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2


def blend(p0: np.ndarray, q0: np.ndarray, p1: np.ndarray, q1: np.ndarray, tau: float,
          T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest quintic line + SLERP at local time tau of T: p, q, v, w (world)."""
    s, ds = _quintic(tau / T)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    phi = quat_log(quat_multiply(q1, quat_conjugate(q0)))  # world-frame rotation q0 -> q1
    return (p0 + (p1 - p0) * s, slerp(q0, q1, s), (p1 - p0) * ds / T, phi * ds / T)


class ArmKinematics:
    """FK and Jacobian of a registry arm welded at X_WB, TCP ``tcp_offset`` along its ee z.
    The context is a scratch buffer overwritten at every call (no memory between calls)."""

    def __init__(self, robot_model: str, X_WB: RigidTransform, tcp_offset: float = TCP_OFFSET,
                 ) -> None:
        self.plant = MultibodyPlant(0.0)
        models.add_model(self.plant, robot_model, X_PB=X_WB)
        self.plant.Finalize()
        self.info = models.robot_info(robot_model)
        self.ee = self.plant.GetFrameByName(self.info.ee_frame)
        self.offset = np.array([0.0, 0.0, tcp_offset])
        self._ctx = self.plant.CreateDefaultContext()
        self.lower = self.plant.GetPositionLowerLimits()
        self.upper = self.plant.GetPositionUpperLimits()

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) [m] and rotation (3, 3) in the world."""
        self.plant.SetPositions(self._ctx, q)
        X = self.plant.CalcRelativeTransform(self._ctx, self.plant.world_frame(), self.ee)
        return X @ self.offset, X.rotation().matrix()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n) [w; v] of the TCP point in the world."""
        self.plant.SetPositions(self._ctx, q)
        return self.plant.CalcJacobianSpatialVelocity(
            self._ctx, JacobianWrtVariable.kQDot, self.ee, self.offset,
            self.plant.world_frame(), self.plant.world_frame())


def _rot_quat(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


class HarnessExecutor(LeafSystem):
    """Both arms' TCP references -> joint position commands (module docstring).

    Inputs: ``manipulation.position_measured``, ``auxiliary.position_measured`` (n,) [rad],
    ``indicator`` (1,) [m] tactile indicator, ``failed_clips`` (C,) 1 = failed (latched at
    ``t_inspect`` + two periods: the inspector has inspected by then). Outputs:
    ``<arm>.position_command`` (n,) [rad],
    ``<arm>.tcp_measured`` (3,) [m] (FK of the measured joints), ``<arm>.tool_z_measured``
    (3,) the tool's z axis in the world (FK of the measured joints), ``<arm>.tcp_reference`` (3,)
    [m], ``active`` (3,) = [plan op index or -1, corrective clip index or -1, op local time
    (plan time of the op) or NaN]."""

    def __init__(self, schedule: Schedule, arms: dict[str, ArmKinematics],
                 q0: dict[str, np.ndarray], period: float) -> None:
        super().__init__()
        self.sched, self.arms, self.h = schedule, arms, period
        self.n = {a: arms[a].plant.num_positions() for a in ARMS}
        self._segs = {a: [s for s in schedule.segments if s.arm == a] for a in ARMS}
        self._start = {a: arms[a].pose(np.asarray(q0[a], float)) for a in ARMS}
        nc = len(schedule.clips)
        self.n_ops = 1 + max((s.plan.index for s in schedule.segments if s.plan is not None),
                             default=0)
        # state: [q_manip, q_aux, t_stop (N ops, NaN: none), dp (3 N), latched, failed (nc)]
        x0 = np.concatenate([q0["manipulation"], q0["auxiliary"], np.full(self.n_ops, np.nan),
                             np.zeros(3 * self.n_ops), [0.0], np.zeros(nc)])
        self._x = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._qm = {a: self.DeclareVectorInputPort(f"{a}.position_measured", self.n[a])
                    for a in ARMS}
        self._ind = self.DeclareVectorInputPort("indicator", 1)
        self._failed = self.DeclareVectorInputPort("failed_clips", max(nc, 1))
        off = {"manipulation": 0, "auxiliary": self.n["manipulation"]}
        self._off = off
        for a in ARMS:
            self.DeclareVectorOutputPort(
                f"{a}.position_command", self.n[a],
                lambda c, o, a=a: o.SetFromVector(self._q(c, a)),
                {self.xd_ticket()})
            self.DeclareVectorOutputPort(
                f"{a}.tcp_measured", 3,
                lambda c, o, a=a: o.SetFromVector(self.arms[a].pose(self._qm[a].Eval(c))[0]),
                {self._qm[a].ticket()})
            self.DeclareVectorOutputPort(
                f"{a}.tool_z_measured", 3,
                lambda c, o, a=a: o.SetFromVector(
                    self.arms[a].pose(self._qm[a].Eval(c))[1][:, 2]),
                {self._qm[a].ticket()})
            self.DeclareVectorOutputPort(
                f"{a}.tcp_reference", 3,
                lambda c, o, a=a: o.SetFromVector(self.reference(c, a, c.get_time())[0]),
                {self.xd_ticket(), self.time_ticket()})
        self.DeclareVectorOutputPort("active", 3, self._active,
                                     {self.xd_ticket(), self.time_ticket()})
        self.DeclareVectorOutputPort(
            "pull_stops", self.n_ops,
            lambda c, o: o.SetFromVector(self.stops(self._state(c))), {self.xd_ticket()})

    # ------------------------------------------------------------------ state helpers
    def _state(self, c: Context) -> np.ndarray:
        return c.get_discrete_state(self._x).get_value()

    def _q(self, c: Context, arm: str) -> np.ndarray:
        k = self._off[arm]
        return self._state(c)[k:k + self.n[arm]]

    def _tail(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """(t_stop (N,), dp (N, 3), latched, failed (nc,)) views of the state."""
        k, n = self.n["manipulation"] + self.n["auxiliary"], self.n_ops
        return (x[k:k + n], x[k + n:k + 4 * n].reshape(n, 3), x[k + 4 * n],
                x[k + 4 * n + 1:])

    def stops(self, x: np.ndarray) -> np.ndarray:
        """(N,) plan time of each op's pull stop [s] (NaN: none)."""
        return self._tail(x)[0].copy()

    def failed_clips(self, x: np.ndarray) -> list[str]:
        _, _, latched, failed = self._tail(x)
        return [c for c, f in zip(self.sched.clips, failed, strict=False) if f > 0.5] \
            if latched > 0.5 else []

    # ------------------------------------------------------------------ references
    def _segment(self, arm: str, t: float) -> tuple[Segment | None, Segment | None]:
        """(active segment, last finished one) of an arm at time t."""
        prev = None
        for s in self._segs[arm]:
            if s.t0 <= t < s.t1:
                return s, prev
            if s.t1 <= t:
                prev = s
        return None, prev

    def _op_ref(self, plan: PlannedOp, tau: float, x: np.ndarray):
        """Plan reference at plan time tau with the pull stop applied."""
        t_stops, dps, _, _ = self._tail(x)
        t_stop = t_stops[plan.index]
        if np.isfinite(t_stop):
            pull_end = plan.info["pull_end_s"]
            if tau <= pull_end:
                s = plan.trajectory.evaluate(np.array([min(tau, t_stop)]))
                return s.p[0], s.q[0], np.zeros(3), np.zeros(3)
            s = plan.trajectory.evaluate(np.array([tau]))
            return s.p[0] + dps[plan.index], s.q[0], s.v[0], s.w[0]
        s = plan.trajectory.evaluate(np.array([tau]))
        return s.p[0], s.q[0], s.v[0], s.w[0]

    def _end_pose(self, seg: Segment, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if seg.kind in ("op", "corrective"):
            plan = seg.plan
            p, q, _, _ = self._op_ref(plan, plan.tf, x)
            return p, q
        return seg.p1, seg.q1

    def reference(self, c: Context, arm: str, t: float):
        """p, q (wxyz), v, w of ``arm``'s TCP reference at time t."""
        x = self._state(c)
        return self._reference(x, arm, t)

    def _reference(self, x: np.ndarray, arm: str, t: float):
        zero = np.zeros(3)
        if arm == "manipulation" and self.sched.slot_t0 and t >= self.sched.slot_t0[0]:
            out = self._corrective(x, t)
            if out is not None:
                return out
        seg, prev = self._segment(arm, t)
        if seg is None:
            p, q = self._end_pose(prev, x) if prev is not None else self._start[arm]
            if prev is None:
                q = _rot_quat(q)
            return p, q, zero, zero
        if seg.kind == "op":
            return self._op_ref(seg.plan, t - seg.t0 + seg.plan.t0, x)
        p0, q0 = (self._end_pose(prev, x) if prev is not None else
                  (self._start[arm][0], _rot_quat(self._start[arm][1])))
        return blend(p0, q0, seg.p1, seg.q1, t - seg.t0, seg.t1 - seg.t0)

    def _corrective(self, x: np.ndarray, t: float):
        """Reference in the corrective phase, or None before its first slot is used."""
        failed = self.failed_clips(x)
        sched = self.sched
        push_time = next(iter(sched.corrective.values())).tf if sched.corrective else 0.0
        last = self._end_pose(self._segs["manipulation"][-1], x) \
            if self._segs["manipulation"] else (self._start["manipulation"][0],
                                                _rot_quat(self._start["manipulation"][1]))
        zero = np.zeros(3)
        for j, t0 in enumerate(sched.slot_t0):
            if j >= len(failed):
                break
            plan = sched.corrective[failed[j]]
            ps, qs = _start(plan)
            if t < t0:
                return last[0], last[1], zero, zero
            if t < t0 + TRANSFER_TIME:
                return blend(last[0], last[1], ps, qs, t - t0, TRANSFER_TIME)
            if t < t0 + TRANSFER_TIME + push_time:
                s = plan.trajectory.evaluate(np.array([t - t0 - TRANSFER_TIME]))
                return s.p[0], s.q[0], s.v[0], s.w[0]
            last = _end(plan)
        if not failed or t < sched.slot_t0[0]:
            return None
        return last[0], last[1], zero, zero

    def active_at(self, x: np.ndarray, t: float) -> np.ndarray:
        for arm in ARMS:
            seg, _ = self._segment(arm, t)
            if seg is not None and seg.kind == "op":
                return np.array([seg.plan.index, -1.0, t - seg.t0 + seg.plan.t0])
        failed = self.failed_clips(x)
        for j, t0 in enumerate(self.sched.slot_t0[:len(failed)]):
            plan = self.sched.corrective[failed[j]]
            t1 = t0 + TRANSFER_TIME
            if t1 <= t < t1 + plan.tf:
                return np.array([-1.0, self.sched.clips.index(failed[j]), t - t1])
        return np.array([-1.0, -1.0, np.nan])

    def _active(self, c: Context, out: BasicVector) -> None:
        out.SetFromVector(self.active_at(self._state(c), c.get_time()))

    # ------------------------------------------------------------------ update
    def _update(self, c: Context, xd: DiscreteValues) -> None:
        x = self._state(c).copy()
        t = c.get_time()
        t_stops, dps, latched, failed = self._tail(x)  # views: written in place
        seg, _ = self._segment("manipulation", t)
        if seg is not None and seg.kind == "op" and seg.plan.op.op == "insert":
            k, info = seg.plan.index, seg.plan.info
            tau = t - seg.t0 + seg.plan.t0
            if (not np.isfinite(t_stops[k]) and info["pull_start_s"] <= tau <= info["pull_end_s"]
                    and self._ind.Eval(c)[0] > INDICATOR_STOP):
                traj = seg.plan.trajectory
                t_stops[k] = tau
                dps[k] = (traj.evaluate(np.array([tau])).p[0]
                          - traj.evaluate(np.array([info["pull_end_s"]])).p[0])
        if latched < 0.5 and t >= self.sched.t_inspect + 2 * self.h:
            k = self.n["manipulation"] + self.n["auxiliary"] + 4 * self.n_ops
            x[k] = 1.0
            failed[:] = self._failed.Eval(c)[:failed.size]
        for arm in ARMS:
            k = self._off[arm]
            q = x[k:k + self.n[arm]]
            p_ref, q_ref, v_ref, w_ref = self._reference(x, arm, t + self.h)
            kin = self.arms[arm]
            p, R = kin.pose(q)
            e_p = p_ref - p
            e_r = quat_log(quat_multiply(q_ref, quat_conjugate(_rot_quat(R))))
            J = kin.jacobian(q)
            twist = np.concatenate([w_ref + GAIN * e_r, v_ref + GAIN * e_p])
            W = np.diag([0.2] * 3 + [1.0] * 3)  # rotation error weighed in metres: 0.2 m/rad
            Jw = W @ J
            qdot = Jw.T @ np.linalg.solve(Jw @ Jw.T + DAMPING ** 2 * np.eye(6), W @ twist)
            qdot = np.clip(qdot, -QDOT_MAX, QDOT_MAX)
            x[k:k + self.n[arm]] = np.clip(q + self.h * qdot, kin.lower, kin.upper)
        xd.set_value(self._x, x)


__all__ = ["ARMS", "TCP_OFFSET", "TRANSFER_TIME", "ArmKinematics", "HarnessExecutor",
           "Schedule", "Segment", "blend", "build_schedule"]
