"""Blind Archimedean spiral search for the countersink entrance (thesis Sec. 1.3.3, Eq. 1.6-1.7).

Planner (pure numpy): :func:`spiral_points` gives the testing points of the spiral
rho = b theta, b = r / (2 pi), r = D / 2 (Eq. 1.6), with theta_{k+1} = theta_k + Delta theta_k
(Eq. 1.7) and Delta theta_k chosen for a uniform arc spacing ``spacing`` (default r):
Delta theta_k = spacing / sqrt(rho_k^2 + b^2) (the arc length of the spiral is
ds = sqrt(rho^2 + b^2) d theta). Consecutive points are then ~``spacing`` = D / 2 apart, always
closer than D (checked), and consecutive turns r apart, so every point of the searched disc lies
within ~0.35 D of a testing point: a countersink entrance of diameter D around it is found.

Insertion probe (pure): :func:`probe_step` is one control period of the short insertion made at
every point (and, with s_target = s_t, of the Go/No-Go insertion): approach the start pose, settle
and average the tactile centroid c0 over ``n_settle`` frames, advance along the insertion axis
at ``insert_speed`` while computing the indicator C_I = |c - c0| (Eq. 1.3-1.4), stop on
C_I > C_It (contact) or when the traveled distance s reaches s_target, retract on contact.
The probe's whole state is a vector (:data:`PROBE_FIELDS`) so LeafSystems keep it in their
discrete state.

:class:`SpiralSearchController`: the LeafSystem state machine of the search (points in order,
contact -> retract -> next point, s >= s_st -> FOUND, points exhausted -> EXHAUSTED, a bad
tactile frame -> FAULT); it drives the hose grip (TCP) through ``tcp_desired`` and reads
``centroid`` (the tactile station's Eq. 1.3 port) and ``tcp_state``. Units SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

#: Thesis Sec. 1.3.5 thresholds.
C_IT = 0.04e-3  # [m] contact threshold of the tactile indicator
S_ST = 0.020  # [m] centring validation depth of the spiral search

PROBE_FIELDS = ("phase", "n", "c0x", "c0y", "s_cmd", "ci", "ci_max", "s_stop", "result", "t")
P = {name: i for i, name in enumerate(PROBE_FIELDS)}
N_PROBE = len(PROBE_FIELDS)
# probe phases
APPROACH, SETTLE, INSERT, RETRACT, DONE = range(5)
# probe results
NONE, CONTACT, REACHED, FAULT, STALL = range(5)
RESULT_NAMES = {NONE: "none", CONTACT: "contact", REACHED: "reached", FAULT: "tactile_fault",
                STALL: "stall"}


def spiral_points(D: float, max_radius: float, spacing: float | None = None,
                  max_points: int = 500) -> np.ndarray:
    """(N, 2) [m] testing points (lateral offsets) of the spiral of countersink diameter ``D``
    (module docstring) out to radius ``max_radius``; the first is the centre."""
    if not (math.isfinite(D) and D > 0):
        raise ValueError(f"countersink diameter D must be > 0 [m], got {D!r}")
    if not max_radius >= 0:
        raise ValueError(f"max_radius must be >= 0 [m], got {max_radius!r}")
    r = D / 2.0
    b = r / (2.0 * math.pi)  # Eq. 1.6
    ds = r if spacing is None else float(spacing)
    if not 0 < ds < D:
        raise ValueError(f"spacing must be in (0, D) = (0, {D!r}) m, got {ds!r}")
    theta, pts = 0.0, []
    while len(pts) < max_points:
        rho = b * theta
        if rho > max_radius:
            break
        pts.append((rho * math.cos(theta), rho * math.sin(theta)))
        theta += ds / math.sqrt(rho**2 + b**2)  # Eq. 1.7, uniform arc spacing
    out = np.asarray(pts, float)
    if len(out) > 1:
        gaps = np.linalg.norm(np.diff(out, axis=0), axis=1)
        if np.any(gaps >= D):
            raise ValueError(f"spiral: consecutive points {gaps.max():.4g} m apart (>= D)")
    return out


@dataclass(frozen=True)
class ProbeParams:
    """The insertion probe: thresholds and motion.

    Attributes: C_It [m] contact threshold (thesis 0.04 mm); insert_speed [m/s]; n_settle
    frames averaged into c0; tol [m] pose tolerance of the approach / retract; stall [m]
    commanded-minus-measured travel that aborts an insertion; period [s] control period.
    """

    C_It: float = C_IT
    insert_speed: float = 0.04
    n_settle: int = 2
    tol: float = 0.3e-3
    stall: float = 5.0e-3
    period: float = 0.02

    def __post_init__(self) -> None:
        for name in ("C_It", "insert_speed", "tol", "stall", "period"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ProbeParams.{name} must be > 0, got {v!r}")
        if self.n_settle < 1:
            raise ValueError(f"ProbeParams.n_settle must be >= 1, got {self.n_settle!r}")


def probe_reset() -> np.ndarray:
    """A fresh probe state (phase APPROACH)."""
    return np.zeros(N_PROBE)


def probe_step(p: np.ndarray, start: np.ndarray, axis: np.ndarray, tcp: np.ndarray,
               c: np.ndarray, q: ProbeParams, s_target: float, retract_on_reach: bool = False
               ) -> tuple[np.ndarray, np.ndarray]:
    """One control period of the probe (module docstring): (new state, TCP command (3,)).

    ``start`` (3,) [m] the pose before the face, ``axis`` (3,) unit insertion direction,
    ``tcp`` (3,) measured grip position, ``c`` (2,) tactile centroid [m] (NaN: no contact on
    the pad = the hose is not held: FAULT).
    """
    p = p.copy()
    ph = int(p[P["phase"]])
    p[P["t"]] += q.period
    near = float(np.linalg.norm(tcp - start)) < q.tol
    inserted = start + axis * p[P["s_cmd"]]
    if ph == APPROACH:
        if near:
            p[P["phase"]], p[P["n"]], p[P["c0x"]], p[P["c0y"]] = SETTLE, 0, 0.0, 0.0
        return p, start.copy()
    if ph == SETTLE:
        if not np.all(np.isfinite(c)):
            p[P["result"]], p[P["phase"]] = FAULT, DONE
            return p, start.copy()
        p[P["c0x"]] += c[0]
        p[P["c0y"]] += c[1]
        p[P["n"]] += 1
        if p[P["n"]] >= q.n_settle:
            p[P["c0x"]] /= p[P["n"]]
            p[P["c0y"]] /= p[P["n"]]
            p[P["phase"]], p[P["s_cmd"]] = INSERT, 0.0
        return p, start.copy()
    if ph == INSERT:
        s = float(np.dot(tcp - start, axis))
        if not np.all(np.isfinite(c)):
            p[P["result"]], p[P["s_stop"]], p[P["phase"]] = FAULT, s, RETRACT
            return p, start.copy()
        ci = math.hypot(c[0] - p[P["c0x"]], c[1] - p[P["c0y"]])  # Eq. 1.4
        p[P["ci"]] = ci
        p[P["ci_max"]] = max(p[P["ci_max"]], ci)
        if ci > q.C_It:
            p[P["result"]], p[P["s_stop"]], p[P["phase"]] = CONTACT, s, RETRACT
            return p, start.copy()
        if s >= s_target:
            p[P["result"]], p[P["s_stop"]] = REACHED, s
            p[P["phase"]] = RETRACT if retract_on_reach else DONE
            return p, (start.copy() if retract_on_reach else inserted)
        if p[P["s_cmd"]] - s > q.stall:
            p[P["result"]], p[P["s_stop"]], p[P["phase"]] = STALL, s, RETRACT
            return p, start.copy()
        p[P["s_cmd"]] = min(p[P["s_cmd"]] + q.insert_speed * q.period, s_target + q.tol)
        return p, start + axis * p[P["s_cmd"]]
    if ph == RETRACT:
        if near:
            p[P["phase"]] = DONE
        return p, start.copy()
    # DONE: hold (inserted if the target was reached and not retracted)
    if int(p[P["result"]]) == REACHED and not retract_on_reach:
        return p, inserted
    return p, start.copy()


@dataclass(frozen=True)
class SpiralParams:
    """Spiral search settings: countersink D [m], validation depth s_st [m], standoff [m] of
    each probe's start before the face, searched radius [m], the probe's parameters."""

    D: float
    s_st: float = S_ST
    standoff: float = 2.0e-3
    max_radius: float = 10.0e-3
    probe: ProbeParams = ProbeParams()

    def points(self) -> np.ndarray:
        return spiral_points(self.D, self.max_radius)


# search phases
SEARCHING, FOUND, EXHAUSTED, SEARCH_FAULT = range(4)
SEARCH_NAMES = {SEARCHING: "searching", FOUND: "found", EXHAUSTED: "exhausted",
                SEARCH_FAULT: "fault"}


def spiral_start(params: SpiralParams, points: np.ndarray, hole: np.ndarray,
                 axis: np.ndarray, lateral: np.ndarray, k: int) -> np.ndarray:
    """(3,) [m] start pose of point k: ``standoff`` before the nominal entrance ``hole``,
    offset by points[k] along the two ``lateral`` unit vectors (2, 3)."""
    kk = min(k, len(points) - 1)
    return hole - axis * params.standoff + points[kk] @ lateral


def spiral_step(x: np.ndarray, params: SpiralParams, points: np.ndarray, hole: np.ndarray,
                axis: np.ndarray, lateral: np.ndarray, tcp: np.ndarray, c: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """One period of the search. ``x`` = [search phase, k, attempts, probe state...]:
    returns (new x, TCP command)."""
    x = x.copy()
    start = spiral_start(params, points, hole, axis, lateral, int(x[1]))
    if int(x[0]) != SEARCHING:
        pr = x[3:]
        hold = start + axis * pr[P["s_cmd"]] if int(x[0]) == FOUND else start
        return x, hold
    pr, cmd = probe_step(x[3:], start, axis, tcp, c, params.probe, params.s_st)
    x[3:] = pr
    if int(pr[P["phase"]]) == DONE:
        res = int(pr[P["result"]])
        x[2] = x[1] + 1  # attempts so far
        if res == REACHED:
            x[0] = FOUND
        elif res == CONTACT:
            if int(x[1]) + 1 >= len(points):
                x[0] = EXHAUSTED
            else:
                x[1] += 1
                x[3:] = probe_reset()
        else:
            x[0] = SEARCH_FAULT
    return x, cmd


class SpiralSearchController(LeafSystem):
    """The spiral search as a LeafSystem (module docstring).

    Input ports: ``centroid`` (2,) [m] (pad frame, Eq. 1.3), ``tcp_state`` (3,) [m].
    Output ports: ``tcp_desired`` (3,) [m]; ``gripper`` (1,) 1 = closed (the hose stays held;
    with ``release_when_done`` it opens once the search has ended, handing the hose over);
    ``status`` (5,) = [search phase (SEARCH_NAMES), point index, attempts, C_I [m], s [m]].
    Discrete state: [search phase, k, attempts, probe (PROBE_FIELDS), command (3,)], updated
    every ``params.probe.period``.
    """

    def __init__(self, params: SpiralParams, hole: np.ndarray, axis: np.ndarray = (1, 0, 0),
                 lateral: np.ndarray = ((0, 1, 0), (0, 0, 1)),
                 release_when_done: bool = False) -> None:
        super().__init__()
        self._q = params
        self._pts = params.points()
        self._hole = np.asarray(hole, float)
        self._axis = np.asarray(axis, float)
        self._lat = np.asarray(lateral, float)
        self._c = self.DeclareVectorInputPort("centroid", 2)
        self._tcp = self.DeclareVectorInputPort("tcp_state", 3)
        start = spiral_start(params, self._pts, self._hole, self._axis, self._lat, 0)
        x0 = np.concatenate([[SEARCHING, 0, 0], probe_reset(), start])
        self._n = 3 + N_PROBE
        self._xd = self.DeclareDiscreteState(BasicVector(x0))
        self.DeclarePeriodicDiscreteUpdateEvent(params.probe.period, 0.0, self._update)
        self.DeclareVectorOutputPort("tcp_desired", 3, self._out_cmd,
                                     prerequisites_of_calc={self.xd_ticket()})
        self._release = bool(release_when_done)
        self.DeclareVectorOutputPort("gripper", 1, self._out_grip,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("status", 5, self._out_status,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _out_grip(self, context: Context, output: BasicVector) -> None:
        done = int(context.get_discrete_state(self._xd).value()[0]) != SEARCHING
        output.SetFromVector([0.0 if (done and self._release) else 1.0])

    @property
    def points(self) -> np.ndarray:
        return self._pts

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._xd).value()
        c = np.asarray(self._c.Eval(context), float)
        tcp = np.asarray(self._tcp.Eval(context), float)
        xs, cmd = spiral_step(x[: self._n], self._q, self._pts, self._hole, self._axis,
                              self._lat, tcp, c)
        discrete_state.set_value(self._xd, np.concatenate([xs, cmd]))

    def _out_cmd(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).value()[self._n:])

    def _out_status(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._xd).value()
        pr = x[3: self._n]
        output.SetFromVector([x[0], x[1], x[2], pr[P["ci"]], pr[P["s_stop"]]])


__all__ = ["C_IT", "S_ST", "PROBE_FIELDS", "ProbeParams", "SpiralParams",
           "SpiralSearchController", "probe_reset", "probe_step", "spiral_points",
           "spiral_start", "spiral_step"]
