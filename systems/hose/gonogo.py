"""Go/No-Go inner-diameter test with the tactile indicator (thesis Sec. 1.3.3, Eq. 1.8-1.9).

A testing unit is a countersunk resin block and a perforated one holding a pin (Fig. 1.17b). The
robot inserts the hose from the countersunk side along the unit's axis, monitoring the traveled
distance s and the tactile indicator C_I (Eq. 1.3-1.4):

    Go test passed     <=>  (s > s_t) and (C_I < C_It)                          (1.8)
    No-Go test passed  <=>  (s < s_t) and (C_I > C_It)                          (1.9)

with s_t = 40 mm and C_It = 0.04 mm (Sec. 1.3.5). URA reads the two tests as the two pins of a
plug gauge: the **Go pin** (at the lower diameter limit) must slide in (Eq. 1.8), the **No-Go
pin** (at the upper limit) must be felt before s_t (Eq. 1.9); the diameter verification passes
only if both do ("considered successful only if both conditions are satisfied"). Anything else
(the target reached with the indicator above threshold, a stall, a tactile fault) is
AMBIGUOUS, a named outcome of the workflow, never a guess.

Pin diameters (:func:`gauge_pins`): a plain plug gauge at the limits would accept hoses just
under the lower limit, whose interference is too small for the indicator to rise above C_It
within s_t (the dead band of the tactile test, computed by :func:`min_detected_interference`
from the contact model of :mod:`.fit` and the pad's shear stiffness). URA guard-bands the Go
pin by that dead band (ISO 14253-1 style: conformance is proven inside the tolerance less the
test's uncertainty), so no undersized hose passes; the cost is false No-Go on in-tolerance hoses
next to the limits, reported as ``false_nogo_rate``.

:class:`GoNoGoController` runs one test (one probe of :mod:`.spiral` with s_target = s_t) from
a start pose and retracts; its ``status`` carries the decision. Units SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from .fit import ID_TOLERANCE, NOMINAL_ID, HoseSpec, PinFit, face_stiffness, series_force
from .spiral import (
    C_IT,
    CONTACT,
    DONE,
    N_PROBE,
    REACHED,
    P,
    ProbeParams,
    probe_reset,
    probe_step,
)

S_T = 0.040  # [m] insertion depth threshold of the Go/No-Go decision (Sec. 1.3.5)

# decisions
UNDECIDED, GO, NOGO, AMBIGUOUS = range(4)
DECISION_NAMES = {UNDECIDED: "undecided", GO: "go", NOGO: "no_go", AMBIGUOUS: "ambiguous"}


def decide(s: float, ci: float, s_t: float = S_T, C_It: float = C_IT) -> int:
    """GO (Eq. 1.8), NOGO (Eq. 1.9) or AMBIGUOUS from the stop's s [m] and C_I [m]."""
    if not (math.isfinite(s) and math.isfinite(ci)):
        return AMBIGUOUS
    if s > s_t and ci < C_It:
        return GO
    if s < s_t and ci > C_It:
        return NOGO
    return AMBIGUOUS


def verdict(go_test: int, nogo_test: int) -> str:
    """"accept" (Go pin passed Eq. 1.8 and No-Go pin passed Eq. 1.9), "reject" (a test gave
    the other decision) or "ambiguous" (a test was AMBIGUOUS)."""
    if AMBIGUOUS in (go_test, nogo_test) or UNDECIDED in (go_test, nogo_test):
        return "ambiguous"
    return "accept" if (go_test == GO and nogo_test == NOGO) else "reject"


@dataclass(frozen=True)
class GaugeGeometry:
    """Where the pin sits along the insertion: ``engage_depth`` [m] of travel from the probe's
    start at which the hose mouth meets the pin tip (standoff + countersunk block thickness),
    ``column_length`` [m] of hose between the grasp and its tip, the pads' shear stiffness
    ``k_shear`` [N/m] per pad."""

    engage_depth: float = 0.022
    column_length: float = 0.045
    k_shear: float = 2.75e4


def insertion_force(hose: HoseSpec, pin_diameter: float, s: np.ndarray | float,
                    g: GaugeGeometry) -> np.ndarray:
    """[N] axial force on the grasp at robot travel s [m] (fit module: pin friction in series
    with the hose column and the two pads in shear)."""
    k_fit = PinFit(hose, pin_diameter).k_fit
    return series_force(np.asarray(s, float) - g.engage_depth, k_fit,
                        face_stiffness(hose, g.column_length), 2.0 * g.k_shear)


def min_detected_interference(hose: HoseSpec, g: GaugeGeometry, s_t: float = S_T,
                              C_It: float = C_IT, margin: float = 1.5) -> float:
    """[m] smallest diametral interference whose static indicator F / (2 k_shear) reaches
    ``margin`` x C_It before s_t (bisection on the pin diameter): the tactile test's dead band."""
    lo, hi = 0.0, 0.5 * hose.inner_diameter

    def felt(delta: float) -> bool:
        F = float(insertion_force(hose, hose.inner_diameter + delta, s_t, g))
        return F / (2.0 * g.k_shear) >= margin * C_It

    if not felt(hi):
        raise ValueError("min_detected_interference: even a large interference is not felt")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if felt(mid) else (mid, hi)
    return hi


def gauge_pins(hose: HoseSpec, g: GaugeGeometry, nominal: float = NOMINAL_ID,
               tol: float = ID_TOLERANCE) -> tuple[float, float]:
    """(Go pin, No-Go pin) diameters [m] (module docstring): Go = lower limit + dead band,
    No-Go = upper limit."""
    lower = nominal - tol
    probe = HoseSpec(lower, hose.outer_diameter, hose.E, hose.nu, hose.mu_pin, hose.length)
    return lower + min_detected_interference(probe, g), nominal + tol


@dataclass(frozen=True)
class GoNoGoParams:
    """One test: s_t [m], the probe (C_It, speed), extra travel past s_t [m]."""

    s_t: float = S_T
    probe: ProbeParams = ProbeParams()
    overtravel: float = 0.5e-3


def gonogo_step(x: np.ndarray, q: GoNoGoParams, start: np.ndarray, axis: np.ndarray,
                tcp: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One period of a test. ``x`` = [decision, probe state...]: (new x, TCP command)."""
    x = x.copy()
    pr, cmd = probe_step(x[1:], start, axis, tcp, c, q.probe, q.s_t + q.overtravel,
                         retract_on_reach=True)
    x[1:] = pr
    if int(pr[P["phase"]]) == DONE and int(x[0]) == UNDECIDED:
        res = int(pr[P["result"]])
        if res in (CONTACT, REACHED):
            ci = pr[P["ci_max"]] if res == REACHED else pr[P["ci"]]
            x[0] = decide(pr[P["s_stop"]], ci, q.s_t, q.probe.C_It)
        else:
            x[0] = AMBIGUOUS
    return x, cmd


def gonogo_reset() -> np.ndarray:
    return np.concatenate([[UNDECIDED], probe_reset()])


class GoNoGoController(LeafSystem):
    """One Go/No-Go insertion from ``start`` along ``axis`` (module docstring).

    Input ports: ``centroid`` (2,) [m], ``tcp_state`` (3,) [m]. Output ports: ``tcp_desired``
    (3,) [m], ``gripper`` (1,) (1 = closed), ``status`` (5,) = [decision (DECISION_NAMES),
    probe phase, s at the stop [m], C_I at the stop [m], max C_I [m]].
    Discrete state: [decision, probe (PROBE_FIELDS), command (3,)]; it starts after ``delay``
    [s] (the grasp settling on a plant).
    """

    def __init__(self, params: GoNoGoParams, start: np.ndarray,
                 axis: np.ndarray = (1, 0, 0), delay: float = 0.0) -> None:
        super().__init__()
        self._q = params
        self._delay = float(delay)
        self._start = np.asarray(start, float)
        self._axis = np.asarray(axis, float)
        self._c = self.DeclareVectorInputPort("centroid", 2)
        self._tcp = self.DeclareVectorInputPort("tcp_state", 3)
        self._n = 1 + N_PROBE
        self._xd = self.DeclareDiscreteState(BasicVector(
            np.concatenate([gonogo_reset(), self._start])))
        self.DeclarePeriodicDiscreteUpdateEvent(params.probe.period, 0.0, self._update)
        self.DeclareVectorOutputPort("tcp_desired", 3, self._out_cmd,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("gripper", 1, lambda c, o: o.SetFromVector([1.0]),
                                     prerequisites_of_calc={self.nothing_ticket()})
        self.DeclareVectorOutputPort("status", 5, self._out_status,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = context.get_discrete_state(self._xd).value()
        if context.get_time() < self._delay:  # e.g. the fingers still closing
            return
        xs, cmd = gonogo_step(x[: self._n], self._q, self._start, self._axis,
                              np.asarray(self._tcp.Eval(context), float),
                              np.asarray(self._c.Eval(context), float))
        discrete_state.set_value(self._xd, np.concatenate([xs, cmd]))

    def _out_cmd(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._xd).value()[self._n:])

    def _out_status(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._xd).value()
        pr = x[1: self._n]
        output.SetFromVector([x[0], pr[P["phase"]], pr[P["s_stop"]], pr[P["ci"]],
                              pr[P["ci_max"]]])


def confusion(truth_ok: np.ndarray, accepted: np.ndarray) -> dict[str, object]:
    """2x2 confusion [[accept | in tol, reject | in tol], [accept | out, reject | out]] and the
    false Go (out of tolerance accepted) / false No-Go (in tolerance rejected) rates."""
    t = np.asarray(truth_ok, bool)
    a = np.asarray(accepted, bool)
    m = [[int(np.sum(t & a)), int(np.sum(t & ~a))], [int(np.sum(~t & a)), int(np.sum(~t & ~a))]]
    n_in, n_out = int(t.sum()), int((~t).sum())
    return {"confusion": m, "confusion_rows": ["in_tolerance", "out_of_tolerance"],
            "confusion_cols": ["accepted", "rejected"],
            "false_go_rate": m[1][0] / n_out if n_out else 0.0,
            "false_nogo_rate": m[0][1] / n_in if n_in else 0.0}


__all__ = ["AMBIGUOUS", "DECISION_NAMES", "GO", "NOGO", "S_T", "GaugeGeometry",
           "GoNoGoController", "GoNoGoParams", "confusion", "decide", "gauge_pins",
           "gonogo_reset", "gonogo_step", "insertion_force", "min_detected_interference",
           "verdict"]
