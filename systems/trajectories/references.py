"""Task references from waypoint tables (thesis Sec. 4.3), pure numpy.

What a scenario's ``joint_references`` and ``cartesian_references`` become, starting where the
robot starts:

* :func:`joint_reference` -> :class:`RobotJointReference`: per group of joints a path through
  the waypoints (``kind``: "poly5" or "linear" segments, Eq. 4.20-4.30 on lines, or a
  "cubic_spline" through all of them, Eq. 4.37), the other joints held at their start;
* :func:`cartesian_reference` -> :class:`~.wrapper.CartesianTrajectory`: the position the same
  way and the orientation by SLERP between the knot orientations (Eq. 4.38-4.39), each segment
  timed by the quintic law (the linear one for "linear").

A waypoint value ``None`` holds the previous value. The waypoint tables are duck-typed specs
(``kind``, ``times`` [s] and ``waypoints`` / ``positions`` [m] / ``rpy_deg`` [deg], plus
``joints`` for joint groups), e.g. ``ura.diagrams.scenario_tp.JointReferenceSpec``. Every
error is a :class:`ReferenceSpecError` (a ``ValueError``) whose message starts with ``where``,
the caller's name of the table.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .orientation import OrientationPath, OrientationSample, SlerpOrientation
from .paths import CubicSplinePath, LinePath, PositionPath
from .quaternion import quat_from_rpy, quat_to_rpy
from .time_laws import LinearLaw, Poly5Law, TimeLaw
from .wrapper import CartesianTrajectory, JointSample

__all__ = [
    "REFERENCE_KINDS",
    "ReferenceSpecError",
    "RobotJointReference",
    "cartesian_reference",
    "constant_orientation",
    "joint_reference",
    "piecewise_orientation",
    "piecewise_path",
]

#: the path kinds of a waypoint table
REFERENCE_KINDS = ("poly5", "linear", "cubic_spline")


class ReferenceSpecError(ValueError):
    """A waypoint table that cannot be a reference; the message names the table and key."""


class _Piecewise:
    """Paths (each with t0, tf and evaluate(t) -> NamedTuple of arrays) that follow each
    other in time; ``evaluate`` uses the segment that covers t (the first before t0, the last
    after tf; segments hold their end values outside their own span)."""

    def __init__(self, segments: Sequence[Any]) -> None:
        self.segments = list(segments)
        self.t0, self.tf = self.segments[0].t0, self.segments[-1].tf
        self._starts = np.array([s.t0 for s in self.segments[1:]])

    def evaluate(self, t: ArrayLike) -> Any:
        if np.ndim(t) == 0:
            return self.segments[int(np.searchsorted(self._starts, t, side="right"))].evaluate(t)
        t = np.asarray(t, dtype=float)
        index = np.searchsorted(self._starts, t, side="right")
        samples = [seg.evaluate(t) for seg in self.segments]
        fields = []
        for k in range(len(samples[0])):
            stacked = np.stack([s[k] for s in samples])  # (K, S..., d)
            fields.append(np.take_along_axis(stacked, index[None, ..., None], axis=0)[0])
        return type(samples[0])(*fields)


class _PiecewisePath(_Piecewise, PositionPath):
    def __init__(self, segments: Sequence[PositionPath]) -> None:
        super().__init__(segments)
        self.dim = segments[0].dim


class _PiecewiseOrientation(_Piecewise, OrientationPath):
    pass


class _ConstantOrientation(OrientationPath):
    """q(t) = q0 on [t0, tf] (ω = 0): a segment without rotation, without the SLERP cost."""

    def __init__(self, q0: np.ndarray, t0: float, tf: float) -> None:
        self.q0, self.t0, self.tf = np.asarray(q0, dtype=float), float(t0), float(tf)

    def evaluate(self, t: ArrayLike) -> OrientationSample:
        shape = np.shape(t)
        zero = np.zeros(shape + (3,))
        return OrientationSample(np.broadcast_to(self.q0, shape + (4,)).copy(), zero,
                                 zero.copy())


def piecewise_path(segments: Sequence[PositionPath]) -> PositionPath:
    """Position paths that follow each other in time (segment k's tf = segment k+1's t0) as
    one path: evaluate(t) uses the segment covering t. Raises ValueError on gaps/overlaps."""
    _check_chain("piecewise_path", segments)
    return _PiecewisePath(segments)


def piecewise_orientation(segments: Sequence[OrientationPath]) -> OrientationPath:
    """Orientation paths that follow each other in time, as one (see :func:`piecewise_path`)."""
    _check_chain("piecewise_orientation", segments)
    return _PiecewiseOrientation(segments)


def constant_orientation(q0: ArrayLike, t0: float, tf: float) -> OrientationPath:
    """q(t) = q0 (wxyz) on [t0, tf], zero angular velocity."""
    return _ConstantOrientation(np.asarray(q0, dtype=float), t0, tf)


def _check_chain(where: str, segments: Sequence[Any]) -> None:
    if not segments:
        raise ValueError(f"{where}: no segments")
    for k, (a, b) in enumerate(zip(segments, segments[1:], strict=False)):
        if abs(b.t0 - a.tf) > 1e-9 * max(1.0, abs(a.tf)):
            raise ValueError(f"{where}: segment {k + 1} starts at {b.t0} s, segment {k} ends "
                             f"at {a.tf} s (segments must follow each other)")


def _law(kind: str, t0: float, t1: float) -> TimeLaw:
    return Poly5Law(t1 - t0, t0) if kind == "poly5" else LinearLaw(t1 - t0, t0)


def _slerp_segment(q0: np.ndarray, q1: np.ndarray, law: TimeLaw) -> OrientationPath:
    if np.allclose(q0, q1, rtol=0.0, atol=1e-12):
        return _ConstantOrientation(q0, law.t0, law.tf)
    return SlerpOrientation(q0, q1, law)


def _knots(where: str, times: Sequence[float]) -> np.ndarray:
    """[0, t_1, ..., t_K] after checking the waypoint times."""
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ReferenceSpecError(f"{where}.times: give at least one waypoint time [s], got {times}")
    if not np.all(np.isfinite(t)):
        raise ReferenceSpecError(f"{where}.times: must be finite numbers, got {list(times)}")
    knots = np.concatenate([[0.0], t])
    if np.any(np.diff(knots) <= 0.0):
        raise ReferenceSpecError(f"{where}.times: must be > 0 and strictly increasing (the "
                                 f"start is the knot at t = 0), got {list(times)}")
    return knots


def _rows(where: str, start: np.ndarray, rows: Sequence[Sequence[float | None]],
          count: int, names: Sequence[str]) -> np.ndarray:
    """(K+1, n) knots: the start, then the rows with null -> the previous row's value."""
    if len(rows) != count:
        raise ReferenceSpecError(f"{where}: {len(rows)} rows for {count} times (need one per time)")
    out = [np.asarray(start, dtype=float)]
    for k, row in enumerate(rows):
        if len(row) != len(start):
            raise ReferenceSpecError(f"{where}[{k}]: {len(row)} values, expected {len(start)} "
                                     f"({list(names)})")
        values = out[-1].copy()
        for j, v in enumerate(row):
            if v is None:
                continue
            if not math.isfinite(v):
                raise ReferenceSpecError(f"{where}[{k}]: {names[j]} = {v} is not a finite number "
                                         "(use null to hold the previous value)")
            values[j] = v
        out.append(values)
    return np.array(out)


def _path(kind: str, knots: np.ndarray, points: np.ndarray) -> PositionPath:
    if kind == "cubic_spline":
        return CubicSplinePath(knots, points)
    return _PiecewisePath([LinePath(points[i], points[i + 1], _law(kind, knots[i], knots[i + 1]))
                           for i in range(len(knots) - 1)])


def _kind(where: str, kind: str) -> str:
    if kind not in REFERENCE_KINDS:
        raise ReferenceSpecError(f"{where}.kind: '{kind}' is not one of {list(REFERENCE_KINDS)}")
    return kind


class RobotJointReference:
    """q_r(t) (n,) of all joints of one robot: joint groups follow their paths, the other
    joints hold their start values. ``evaluate(t)`` -> JointSample (q, v, a) [rad, rad/s,
    rad/s²] (or m for the base's x, y); t scalar or (S,)."""

    def __init__(self, q0: ArrayLike, groups: Sequence[tuple[np.ndarray, PositionPath]],
                 joint_names: Sequence[str], held: ArrayLike | None = None) -> None:
        self.q0 = np.asarray(q0, dtype=float)
        self.groups = [(np.asarray(idx, dtype=int), path) for idx, path in groups]
        self.joint_names = tuple(joint_names)
        self.tf = max([path.tf for _, path in self.groups], default=0.0)
        #: (n,) joints held at their start value (null in every waypoint, or in no group)
        self.held = np.ones(self.num_joints, dtype=bool)
        if held is not None:
            self.held = np.asarray(held, dtype=bool)
        else:
            for idx, _ in self.groups:
                self.held[idx] = False

    @property
    def num_joints(self) -> int:
        return self.q0.size

    @property
    def final(self) -> np.ndarray:
        """q_r after the last knot (n,)."""
        return self.evaluate(self.tf).q

    def evaluate(self, t: ArrayLike) -> JointSample:
        shape = np.shape(t) + (self.num_joints,)
        q = np.broadcast_to(self.q0, shape).copy()
        v = np.zeros(shape)
        a = np.zeros(shape)
        for idx, path in self.groups:
            s = path.evaluate(t)
            q[..., idx] = s.p
            v[..., idx] = s.v
            a[..., idx] = s.a
        return JointSample(q, v, a)


def joint_reference(where: str, specs: Sequence[Any], q0: ArrayLike,
                    joint_names: Sequence[str]) -> RobotJointReference:
    """The reference of one robot's joint task from its scenario groups (see the module doc)."""
    q0 = np.asarray(q0, dtype=float)
    names = list(joint_names)
    used: dict[str, int] = {}
    groups = []
    held = np.ones(len(names), dtype=bool)
    for g, spec in enumerate(specs):
        at = f"{where}.joint_references[{g}]"
        kind = _kind(at, spec.kind)
        group = list(spec.joints) or names
        unknown = [j for j in group if j not in names]
        if unknown:
            raise ReferenceSpecError(f"{at}.joints: {unknown} are not joints of the robot; joints: "
                                     f"{names}")
        twice = [j for j in group if j in used or group.count(j) > 1]
        if twice:
            raise ReferenceSpecError(f"{at}.joints: {sorted(set(twice))} already have a reference")
        idx = np.array([names.index(j) for j in group])
        knots = _knots(at, spec.times)
        points = _rows(f"{at}.waypoints", q0[idx], spec.waypoints, knots.size - 1, group)
        groups.append((idx, _path(kind, knots, points)))
        used.update({j: g for j in group})
        for c, j in enumerate(idx):
            held[j] = all(len(row) != len(group) or row[c] is None for row in spec.waypoints)
    return RobotJointReference(q0, groups, names, held)


def cartesian_reference(where: str, spec: Any, p0: ArrayLike,
                        q0: ArrayLike) -> CartesianTrajectory:
    """The end-effector reference of one frame from its initial pose (p0 [m], q0 wxyz)."""
    kind = _kind(where, spec.kind)
    knots = _knots(where, spec.times)
    points = _rows(f"{where}.positions", np.asarray(p0, dtype=float), spec.positions,
                   knots.size - 1, ("x", "y", "z"))
    q0 = np.asarray(q0, dtype=float)
    if spec.rpy_deg:
        rpy0 = np.degrees(quat_to_rpy(q0))
        rpy = _rows(f"{where}.rpy_deg", rpy0, spec.rpy_deg, knots.size - 1,
                    ("roll", "pitch", "yaw"))
        quats = quat_from_rpy(np.radians(rpy))
        quats[0] = q0
    else:
        quats = np.tile(q0, (knots.size, 1))
    for k in range(1, len(quats)):  # one hemisphere: the short way between knots
        if np.dot(quats[k - 1], quats[k]) < 0.0:
            quats[k] = -quats[k]
    # Orientation: SLERP between the knot orientations (Eq. 4.38-4.39), each segment timed by
    # the quintic law for "poly5" and "cubic_spline" (ω continuous, zero at the knots) or the
    # linear one for "linear". (The Kochanek-Bartels spline of the library, Eq. 4.44, costs
    # milliseconds per evaluation, too slow for a 1 kHz control loop.)
    law_kind = "linear" if kind == "linear" else "poly5"
    orientation = _PiecewiseOrientation([
        _slerp_segment(quats[i], quats[i + 1], _law(law_kind, knots[i], knots[i + 1]))
        for i in range(knots.size - 1)])
    return CartesianTrajectory().set(_path(kind, knots, points), orientation)
