"""Robot programs of the wire-harness cell from its configuration (thesis Sec. 1.2.3, 1.2.5).

:func:`plan_harness` turns a :class:`~.harness_config.HarnessConfig` into one
:class:`PlannedOp` per operation of its sequence, each with an end-effector reference (a
:class:`~ura.systems.trajectories.CartesianTrajectory` of the tool centre point in the world
frame, built from the trajectory library's line and arc paths, Sec. 4.3) and what the executing
controller needs to know. Tool frame convention: z points down into the bench (the fingers'
approach), x along the motion on the bench (the wire's direction while routing).

* ``insert`` (Step 1, Fig. 1.7): above the start of the holder's track, down onto it, then a
  constant-speed pull along the holder's x axis (``PULL_SPEED``) up to the track length plus an
  over-travel; the run stops earlier, when the tactile indicator (Eq. 1.4) passes its 0.2 mm
  threshold (Sec. 1.2.5: the connector is locked, 15-20 N against fins of ~15 / ~11 N).
* ``route`` (Steps 2-3, Fig. 1.8b-c): the grasp point on the wires (Step 2): the connector's
  wires leave its rear as a flat row at the branch's pitch; the fingers take the wires
  [first, last] ``GRASP_DISTANCE`` behind the exit, centred on the subset, at the exit height;
  the finger tip must fit between the last grasped wire and its neighbour (the clear gap
  pitch - diameter >= ``FINGER_TIP``) or the plan refuses the separation. Then the route through
  the clips and vias: straight through every clip (a clip holds a straight wire: the route may
  turn by at most ``CLIP_TURN_DEG`` at a clip, and the clip's x axis must follow the route within
  ``CLIP_AXIS_DEG``), circular fillets at vias (radius ``ROUTE_RADIUS``, shrunk to fit the
  neighbouring segments, never below the wire's minimum bend radius ``BEND_FACTOR`` x diameter),
  the route's clip and via points shifted sideways by ``offset`` for parallel insertion (the
  grasp point is not: it stays on the subset's centre); the wire must be long enough for the
  route.
* ``push`` (Sec. 1.2.5): a vertical line at the chosen side of the clip, from above to
  ``PUSH_DEPTH`` below the clip frame (beyond the retention tab).
* ``tape`` (Sec. 1.2.5): the taping gun frame Sigma_t = clip frame x RotX(x_rot) x
  Trans(dx, 0, dz), for the auxiliary arm. The order follows the thesis's text: Sigma_t is the
  clip frame offset by dx along x and dz along z, "furthermore, a rotation equal to x_rot about
  the x-axis of Sigma_curr is applied": about the CLIP's x axis (the wires' axis through the
  clip), applied after the offsets, i.e. on the left of them in the clip frame. So the gun
  swings about the wires, stays dz from them and its z axis passes through them (the other
  order, Trans x RotX, would turn it about its own offset x axis and aim it dz tan(x_rot) beside
  the wires: 8.7 mm at 15 mm and 30 deg). The TCP reference is Sigma_t x ``GUN_MOUNT``
  (RotX(pi): tool z into the clip, like the other operations), coming down onto it along
  Sigma_t's z from ``APPROACH_HEIGHT`` away.

Every refusal is a :class:`HarnessPlanError` naming the operation (``sequence[k]``) and the
clip, via or branch concerned. Pure numpy / scipy, no Drake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ura.systems.trajectories import (
    CartesianTrajectory,
    CircularArcPath,
    LinearLaw,
    LinePath,
    Poly5Law,
    SlerpOrientation,
)
from ura.systems.trajectories.references import (
    constant_orientation,
    piecewise_orientation,
    piecewise_path,
)

from .harness_config import Branch, Frame, HarnessConfig, Operation

APPROACH_HEIGHT = 0.05  # [m] above a target before descending
TRACK_LENGTH = 0.03  # [m] holder track the connector is pulled along (assumed)
PULL_OVERTRAVEL = 0.01  # [m] planned beyond the track; the tactile stop ends it earlier
PULL_SPEED = 0.005  # [m/s] constant pull speed (Sec. 1.2.5: "constant speed")
INDICATOR_STOP = 0.2e-3  # [m] tactile centroid threshold of the locking stop (Sec. 1.2.5)
GRASP_DISTANCE = 0.04  # [m] behind the connector's wire exit
FINGER_TIP = 0.0008  # [m] finger tip thickness that must pass between wires (assumed)
ROUTE_RADIUS = 0.03  # [m] fillet radius at vias
BEND_FACTOR = 5.0  # minimum bend radius / wire diameter (a common PVC-wire rule)
CLIP_TURN_DEG = 10.0  # largest turn of the route at a clip
CLIP_AXIS_DEG = 15.0  # largest angle between a clip's x axis and the route through it
ROUTE_SPEED = 0.05  # [m/s] along the route
MOVE_TIME = 1.5  # [s] every approach / descent / retreat (quintic law)
PUSH_SIDE = 0.012  # [m] from the clip's centre line to the pushing finger
PUSH_DEPTH = 0.005  # [m] below the clip frame: beyond the retention tab
#: (3, 3) the auxiliary arm's tool frame relative to the taping gun frame Sigma_t: RotX(pi)
#: (the gun works along -z of Sigma_t: tool z into the clip, tool y flipped)
GUN_MOUNT = np.diag([1.0, -1.0, -1.0])


class HarnessPlanError(ValueError):
    """A configuration the planner cannot turn into motions; names the operation and item."""


@dataclass
class PlannedOp:
    """One planned operation: who moves, the TCP reference (world frame), its time span, and
    the operation's parameters for the executing controller (``info``)."""

    index: int
    op: Operation
    arm: str  # "manipulation" (UR5 with the tactile fingers) or "auxiliary" (taping tool)
    trajectory: CartesianTrajectory
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return self.trajectory.t0

    @property
    def tf(self) -> float:
        return self.trajectory.tf


def _quat(R: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0 else -q


def tool_quaternion(R: np.ndarray) -> np.ndarray:
    """wxyz quaternion (w >= 0) of a (3, 3) rotation."""
    return _quat(R)


def _tool_rotation(direction: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Tool z = -up, tool x = ``direction`` projected on the bench plane."""
    z = -up / np.linalg.norm(up)
    x = direction - np.dot(direction, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class _Builder:
    """Consecutive TCP segments (line / arc paths with their orientation) from time t0."""

    def __init__(self, t0: float, p0: np.ndarray, R0: np.ndarray) -> None:
        self.t, self.p, self.q = t0, np.asarray(p0, float), _quat(R0)
        self.paths: list[Any] = []
        self.orients: list[Any] = []

    def _orient(self, q1: np.ndarray, law: Any) -> None:
        if np.dot(q1, self.q) < 0:
            q1 = -q1
        self.orients.append(constant_orientation(self.q, law.t0, law.tf)
                            if np.allclose(q1, self.q, atol=1e-12)
                            else SlerpOrientation(self.q, q1, law))
        self.q = q1

    def move(self, p1: np.ndarray, R1: np.ndarray | None = None, duration: float = MOVE_TIME,
             ) -> None:
        """Rest-to-rest line (quintic law) to p1, rotating to R1."""
        law = Poly5Law(duration, self.t)
        self.paths.append(LinePath(self.p, p1, law))
        self._orient(self.q if R1 is None else _quat(R1), law)
        self.t, self.p = self.t + duration, np.asarray(p1, float)

    def line(self, p1: np.ndarray, R1: np.ndarray, speed: float) -> None:
        """Constant-speed line to p1 (tangent-continuous with arcs of a route)."""
        duration = max(np.linalg.norm(p1 - self.p) / speed, 1e-3)
        law = LinearLaw(duration, self.t)
        self.paths.append(LinePath(self.p, p1, law))
        self._orient(_quat(R1), law)
        self.t, self.p = self.t + duration, np.asarray(p1, float)

    def arc(self, center: np.ndarray, axis: np.ndarray, angle: float, R1: np.ndarray,
            speed: float) -> None:
        radius = np.linalg.norm(self.p - center)
        law = LinearLaw(max(abs(angle) * radius / speed, 1e-3), self.t)
        path = CircularArcPath(center, self.p, axis, angle, law)
        self.paths.append(path)
        self._orient(_quat(R1), law)
        self.t, self.p = law.tf, path.evaluate(law.tf).p

    def trajectory(self) -> CartesianTrajectory:
        return CartesianTrajectory().set(piecewise_path(self.paths),
                                         piecewise_orientation(self.orients))


def _world(cfg: HarnessConfig, frame: Frame) -> np.ndarray:
    return cfg.bench.matrix() @ frame.matrix()


def plan_harness(cfg: HarnessConfig, t0: float = 0.0) -> list[PlannedOp]:
    """One PlannedOp per operation of ``cfg.sequence``, each arm's operations one after the
    other in time from ``t0`` (the arms' ops alternate as the sequence orders them)."""
    up = cfg.bench.rotation()[:, 2]
    plans, t = [], t0
    for k, op in enumerate(cfg.sequence):
        where = f"{cfg.source}: sequence[{k}] ({op.op})"
        if op.op == "insert":
            traj, info = _insert(cfg, op, up, t)
        elif op.op == "route":
            traj, info = _route(cfg, op, up, t, where)
        elif op.op == "push":
            traj, info = _push(cfg, op, up, t)
        else:
            traj, info = _tape(cfg, op, t)
        plans.append(PlannedOp(k, op, "auxiliary" if op.op == "tape" else "manipulation",
                               traj, info))
        t = traj.tf
    return plans


def _insert(cfg: HarnessConfig, op: Operation, up: np.ndarray, t: float):
    holder = cfg.holders[cfg.branches[op.branch].connector]
    T = _world(cfg, holder.frame)
    x_h, p_h = T[:3, 0], T[:3, 3]
    R = _tool_rotation(x_h, up)
    start = p_h - x_h * TRACK_LENGTH
    b = _Builder(t, start + up * APPROACH_HEIGHT, R)
    b.move(start)
    b.line(p_h + x_h * PULL_OVERTRAVEL, R, PULL_SPEED)
    b.move(b.p + up * APPROACH_HEIGHT)
    return b.trajectory(), {"holder": holder.name, "pull_direction": x_h.tolist(),
                            "fin_force_N": holder.fin_force, "indicator_stop_m": INDICATOR_STOP,
                            "pull_start_s": t + MOVE_TIME,
                            "pull_end_s": t + MOVE_TIME + (TRACK_LENGTH + PULL_OVERTRAVEL)
                            / PULL_SPEED}


def grasp_point(cfg: HarnessConfig, branch: Branch, wires: tuple[int, int] | None,
                toward: np.ndarray, where: str) -> tuple[np.ndarray, float]:
    """(3,) world grasp point of wires [first, last] and the finger opening [m] (Step 2)."""
    holder = cfg.holders[branch.connector]
    T = _world(cfg, holder.frame)
    up = cfg.bench.rotation()[:, 2]
    exit_ = T[:3, 3] + up * holder.exit_height
    d = toward - exit_
    d -= np.dot(d, up) * up
    d /= np.linalg.norm(d)
    side = np.cross(up, d)
    first, last = wires if wires is not None else (0, branch.pins - 1)
    gap = branch.pitch - branch.wire_diameter
    if (first > 0 or last < branch.pins - 1) and gap < FINGER_TIP:
        raise HarnessPlanError(f"{where}: cannot separate wires {first}-{last} of {branch.name}:"
                               f" the gap between wires is {gap * 1e3:.2f} mm, the finger tip "
                               f"needs {FINGER_TIP * 1e3:.2f} mm")
    lateral = (0.5 * (first + last) - 0.5 * (branch.pins - 1)) * branch.pitch
    opening = (last - first) * branch.pitch + branch.wire_diameter + min(gap, 2 * FINGER_TIP)
    return exit_ + d * GRASP_DISTANCE + side * lateral, opening


def _route_points(cfg: HarnessConfig, op: Operation, up: np.ndarray, where: str):
    """World vertices of the route, whether each is a clip, and the clips' x axes."""
    pts, is_clip, axes = [], [], []
    for name in op.through:
        if name in cfg.clips:
            T = _world(cfg, cfg.clips[name])
            pts.append(T[:3, 3])
            axes.append(T[:3, 0])
            is_clip.append(True)
        else:
            pts.append(cfg.bench.matrix()[:3, :3] @ np.array(cfg.vias[name])
                       + cfg.bench.matrix()[:3, 3])
            axes.append(None)
            is_clip.append(False)
    return pts, is_clip, axes


def _offset(pts: list[np.ndarray], up: np.ndarray, offset: float) -> list[np.ndarray]:
    """Vertices shifted sideways by ``offset`` (miter-scaled at corners)."""
    if offset == 0.0:
        return pts
    out = []
    for k, p in enumerate(pts):
        d_in = pts[k] - pts[k - 1] if k > 0 else pts[1] - pts[0]
        d_out = pts[k + 1] - pts[k] if k + 1 < len(pts) else d_in
        d_in, d_out = d_in / np.linalg.norm(d_in), d_out / np.linalg.norm(d_out)
        bis = d_in + d_out
        bis /= np.linalg.norm(bis)
        n = np.cross(up, bis)
        out.append(p + n * offset / max(np.dot(bis, d_in), 0.2))
    return out


def _route(cfg: HarnessConfig, op: Operation, up: np.ndarray, t: float, where: str):
    branch = cfg.branches[op.branch]
    pts, is_clip, axes = _route_points(cfg, op, up, where)
    grasp, opening = grasp_point(cfg, branch, op.wires, pts[0], where)
    # the parallel-insertion offset shifts the route through the clips and vias only; the
    # grasp stays on the wire subset's centre (where its wires leave the connector)
    verts = [grasp, *_offset([grasp, *pts], up, op.offset)[1:]]
    for a, b_ in zip(verts, verts[1:], strict=False):
        if np.linalg.norm(b_ - a) < 1e-4:
            raise HarnessPlanError(f"{where}: two consecutive route points coincide")
    _check_clips(verts, is_clip, axes, op, where)
    r_min = BEND_FACTOR * branch.wire_diameter
    b = _Builder(t, verts[0] + up * APPROACH_HEIGHT, _tool_rotation(verts[1] - verts[0], up))
    b.move(verts[0])
    length = 0.0
    for k in range(1, len(verts)):
        d_in = verts[k] - b.p
        R_in = _tool_rotation(d_in, up)
        if k + 1 == len(verts) or is_clip[k - 1]:
            length += np.linalg.norm(verts[k] - b.p)
            b.line(verts[k], R_in, ROUTE_SPEED)
            continue
        length += _fillet(b, verts[k - 1], verts[k], verts[k + 1], up, r_min, where,
                          op.through[k - 1])
    b.move(b.p + up * APPROACH_HEIGHT)
    holder = cfg.holders[branch.connector]
    exit_len = np.linalg.norm(grasp - _world(cfg, holder.frame)[:3, 3])
    if length + exit_len > branch.length:
        raise HarnessPlanError(f"{where}: the route of {branch.name} needs "
                               f"{length + exit_len:.3f} m of wire, the branch is "
                               f"{branch.length:.3f} m long")
    # where the route crosses each clip, sideways in the clip frame (y) [m]: the bundle's slot
    lateral = {name: float(_world(cfg, cfg.clips[name])[:3, 1]
                           @ (v - _world(cfg, cfg.clips[name])[:3, 3]))
               for name, v in zip(op.through, verts[1:], strict=True) if name in cfg.clips}
    return b.trajectory(), {"branch": branch.name, "grasp_point": grasp.tolist(),
                            "finger_opening_m": float(opening), "route_length_m": float(length),
                            "clips": [n for n in op.through if n in cfg.clips],
                            "clip_lateral_m": lateral}


def _check_clips(verts, is_clip, axes, op: Operation, where: str) -> None:
    for k, clip in enumerate(is_clip):
        if not clip:
            continue
        v = verts[k + 1]
        d_in = v - verts[k]
        d_in /= np.linalg.norm(d_in)
        d_out = (verts[k + 2] - v) / np.linalg.norm(verts[k + 2] - v) \
            if k + 2 < len(verts) else d_in
        turn = math.degrees(math.acos(np.clip(np.dot(d_in, d_out), -1, 1)))
        if turn > CLIP_TURN_DEG:
            raise HarnessPlanError(f"{where}: the route turns {turn:.0f} deg at clip "
                                   f"{op.through[k]} (at most {CLIP_TURN_DEG:.0f}: a clip holds "
                                   "a straight wire; add a via before or after it)")
        d = d_in + d_out
        d /= np.linalg.norm(d)
        mis = math.degrees(math.acos(min(1.0, abs(float(np.dot(d, axes[k]))))))
        if mis > CLIP_AXIS_DEG:
            raise HarnessPlanError(f"{where}: clip {op.through[k]}'s x axis is {mis:.0f} deg "
                                   f"off the route through it (at most {CLIP_AXIS_DEG:.0f})")


def _fillet(b: _Builder, prev: np.ndarray, via: np.ndarray, nxt: np.ndarray, up: np.ndarray,
            r_min: float, where: str, name: str) -> float:
    """Line to the fillet's start, the arc at ``via``; returns the length added [m]."""
    d1 = (via - prev) / np.linalg.norm(via - prev)
    d2 = (nxt - via) / np.linalg.norm(nxt - via)
    theta = math.acos(np.clip(np.dot(d1, d2), -1.0, 1.0))  # turning angle
    if theta < 1e-6:
        b.line(via, _tool_rotation(d1, up), ROUTE_SPEED)
        return float(np.linalg.norm(via - prev))
    room = 0.5 * min(np.linalg.norm(via - b.p), np.linalg.norm(nxt - via))
    r = min(ROUTE_RADIUS, room / math.tan(theta / 2))
    if r < r_min:
        raise HarnessPlanError(f"{where}: no room to bend the wire at via {name}: radius "
                               f"{r * 1e3:.1f} mm < minimum {r_min * 1e3:.1f} mm")
    tangent = r * math.tan(theta / 2)
    start, axis = via - d1 * tangent, np.cross(d1, d2)
    axis /= np.linalg.norm(axis)
    center = start + np.cross(axis, d1) * r
    added = float(np.linalg.norm(start - b.p)) + r * theta
    b.line(start, _tool_rotation(d1, up), ROUTE_SPEED)
    b.arc(center, axis, theta, _tool_rotation(d2, up), ROUTE_SPEED)
    return added


def _push(cfg: HarnessConfig, op: Operation, up: np.ndarray, t: float):
    T = _world(cfg, cfg.clips[op.clip])
    side = T[:3, 1] * (PUSH_SIDE if op.side == "left" else -PUSH_SIDE)
    R = _tool_rotation(T[:3, 0], up)
    top = T[:3, 3] + side + up * APPROACH_HEIGHT
    b = _Builder(t, top, R)
    b.move(T[:3, 3] + side - up * PUSH_DEPTH)
    b.move(top)
    return b.trajectory(), {"clip": op.clip, "side": op.side}


def taping_frame(cfg: HarnessConfig, op: Operation) -> np.ndarray:
    """(4, 4) world pose of the taping gun frame Sigma_t (Sec. 1.2.5): clip frame x
    RotX(x_rot) x Trans(dx, 0, dz): the clip frame offset by dx along its x and dz along its z,
    then turned by x_rot about the clip's x axis (module docstring for the order)."""
    T = _world(cfg, cfg.clips[op.clip])
    a = math.radians(op.x_rot_deg)
    rot, trans = np.eye(4), np.eye(4)
    rot[:3, :3] = [[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]]
    trans[:3, 3] = [op.dx, 0.0, op.dz]
    return T @ rot @ trans


def _tape(cfg: HarnessConfig, op: Operation, t: float):
    T = taping_frame(cfg, op)
    # Sigma_t's z is the clip's opening (up, tilted by x_rot); the gun works along -z of
    # Sigma_t, so the tool frame is Sigma_t x GUN_MOUNT (tool z down into the clip, as for the
    # other operations) and the approach comes down from above along Sigma_t's z.
    R_tool = T[:3, :3] @ GUN_MOUNT
    back = T[:3, 3] + T[:3, 2] * APPROACH_HEIGHT
    b = _Builder(t, back, R_tool)
    b.move(T[:3, 3])
    b.move(back)
    return b.trajectory(), {"clip": op.clip, "tape_frame": T.tolist()}


__all__ = ["GUN_MOUNT", "HarnessPlanError", "PlannedOp", "grasp_point", "plan_harness",
           "taping_frame", "tool_quaternion"]
